"""SceneSpec: the plain, JSON-serialisable description of one room.

A spec is what the room generator (:mod:`ecl_sim.layout`) produces, what the
benchmark files in ``scenes/`` hold, and what the builder (:mod:`ecl_sim.builder`)
turns into a PyBullet world. It holds no simulator handles.

Frames and units: metres and degrees; world z is up and the floor is z = 0. The
room's footprint is a rectilinear polygon in the xy plane. Every pose gives the
*bottom centre* of the thing's bounding box and a yaw about z. In a thing's local
frame x is its width, y its depth and z its height; a fixture's front (doors,
drawers, the side an agent uses) faces local **+y**.

``from_dict`` checks structure and names (missing fields, wrong types, unknown
classes, dangling references) and raises :class:`SpecError` with the path of
the offending field, e.g. ``fixtures[3].pose.yaw: missing field``. Geometric
checks (inside the room, no overlap, reachability) live in :mod:`ecl_sim.validate`.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ecl_sim.catalog import ROOM_TYPES, CATALOG

SPEC_VERSION = 1


class SpecError(ValueError):
    """A scene spec is malformed; the message starts with the offending field's path."""


@dataclass
class Pose:
    x: float
    y: float
    z: float
    yaw: float  # degrees about +z


@dataclass
class FixtureSpec:
    id: str
    cls: str
    pose: Pose
    size: list[float]  # [width, depth, height] of the local bounding box
    style: dict[str, Any] = field(default_factory=dict)
    parent: str | None = None  # fixture this one is mounted on or in
    joint: dict[str, Any] | None = None  # articulation (see ecl_sim.meshes.articulation)


@dataclass
class ObjectSpec:
    id: str
    cls: str
    pose: Pose
    size: list[float]
    style: dict[str, Any] = field(default_factory=dict)
    receptacle: str | None = None  # id of the fixture or object holding it
    states: dict[str, bool] = field(default_factory=dict)  # initial states, e.g. dirty


@dataclass
class AgentStart:
    x: float
    y: float
    yaw: float  # multiple of 90
    horizon: float = 30.0  # degrees, positive looks down


@dataclass
class SceneSpec:
    scene_id: str
    layout_id: str
    room_type: str
    layout_seed: int
    placement_seed: int
    footprint: list[list[float]]  # polygon vertices [[x, y], ...], counter-clockwise
    wall_height: float
    materials: dict[str, Any]
    fixtures: list[FixtureSpec]
    objects: list[ObjectSpec]
    agent_start: AgentStart
    version: int = SPEC_VERSION

    # --- lookups -----------------------------------------------------------------
    def things(self) -> list[FixtureSpec | ObjectSpec]:
        return [*self.fixtures, *self.objects]

    def get(self, thing_id: str) -> FixtureSpec | ObjectSpec:
        for t in self.things():
            if t.id == thing_id:
                return t
        raise KeyError(f"scene {self.scene_id} has no fixture or object {thing_id!r}")

    # --- serialisation -----------------------------------------------------------
    def to_dict(self) -> dict:
        return asdict(self)

    def to_json(self) -> str:
        """Canonical JSON: sorted keys, fixed float formatting, trailing newline."""
        return json.dumps(_round_floats(self.to_dict()), sort_keys=True, indent=1) + "\n"

    @classmethod
    def from_dict(cls, data: Any) -> "SceneSpec":
        return _parse_scene(data)

    @classmethod
    def from_json(cls, text: str, source: str = "<string>") -> "SceneSpec":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise SpecError(f"{source}: not valid JSON ({e})") from None
        try:
            return _parse_scene(data)
        except SpecError as e:
            raise SpecError(f"{source}: {e}") from None

    @classmethod
    def load(cls, path: str | Path) -> "SceneSpec":
        path = Path(path)
        return cls.from_json(path.read_text(), source=str(path))


def _round_floats(obj: Any, digits: int = 5) -> Any:
    if isinstance(obj, float):
        r = round(obj, digits)
        return 0.0 if r == 0 else r
    if isinstance(obj, dict):
        return {k: _round_floats(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_round_floats(v, digits) for v in obj]
    return obj


# --- parsing with field paths --------------------------------------------------------

def _field(data: dict, key: str, path: str) -> Any:
    if key not in data:
        raise SpecError(f"{path}.{key}: missing field" if path else f"{key}: missing field")
    return data[key]


def _num(v: Any, path: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SpecError(f"{path}: expected a number, got {v!r}")
    return float(v)


def _int(v: Any, path: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise SpecError(f"{path}: expected an integer, got {v!r}")
    return v


def _str(v: Any, path: str) -> str:
    if not isinstance(v, str) or not v:
        raise SpecError(f"{path}: expected a non-empty string, got {v!r}")
    return v


def _obj(v: Any, path: str) -> dict:
    if not isinstance(v, dict):
        raise SpecError(f"{path}: expected an object, got {type(v).__name__}")
    return v


def _list(v: Any, path: str) -> list:
    if not isinstance(v, list):
        raise SpecError(f"{path}: expected a list, got {type(v).__name__}")
    return v


def _vec(v: Any, n: int, path: str, positive: bool = False) -> list[float]:
    v = _list(v, path)
    if len(v) != n:
        raise SpecError(f"{path}: expected {n} numbers, got {len(v)}")
    out = [_num(x, f"{path}[{i}]") for i, x in enumerate(v)]
    if positive and min(out) <= 0:
        raise SpecError(f"{path}: sizes must be positive, got {out}")
    return out


def _class(v: Any, path: str) -> str:
    name = _str(v, path)
    if name not in CATALOG:
        raise SpecError(f"{path}: unknown object class {name!r}")
    return name


def _pose(d: Any, path: str) -> Pose:
    d = _obj(d, path)
    return Pose(**{k: _num(_field(d, k, path), f"{path}.{k}") for k in ("x", "y", "z", "yaw")})


def _fixture(d: Any, path: str) -> FixtureSpec:
    d = _obj(d, path)
    joint = d.get("joint")
    parent = d.get("parent")
    return FixtureSpec(
        id=_str(_field(d, "id", path), f"{path}.id"),
        cls=_class(_field(d, "cls", path), f"{path}.cls"),
        pose=_pose(_field(d, "pose", path), f"{path}.pose"),
        size=_vec(_field(d, "size", path), 3, f"{path}.size", positive=True),
        style=_obj(d.get("style", {}), f"{path}.style"),
        parent=None if parent is None else _str(parent, f"{path}.parent"),
        joint=None if joint is None else _obj(joint, f"{path}.joint"),
    )


def _object(d: Any, path: str) -> ObjectSpec:
    d = _obj(d, path)
    rec = d.get("receptacle")
    states = _obj(d.get("states", {}), f"{path}.states")
    for k, v in states.items():
        if not isinstance(v, bool):
            raise SpecError(f"{path}.states.{k}: expected true or false, got {v!r}")
    return ObjectSpec(
        id=_str(_field(d, "id", path), f"{path}.id"),
        cls=_class(_field(d, "cls", path), f"{path}.cls"),
        pose=_pose(_field(d, "pose", path), f"{path}.pose"),
        size=_vec(_field(d, "size", path), 3, f"{path}.size", positive=True),
        style=_obj(d.get("style", {}), f"{path}.style"),
        receptacle=None if rec is None else _str(rec, f"{path}.receptacle"),
        states=dict(states),
    )


def _parse_scene(data: Any) -> SceneSpec:
    d = _obj(data, "scene")
    version = _int(_field(d, "version", ""), "version")
    if version != SPEC_VERSION:
        raise SpecError(f"version: expected {SPEC_VERSION}, got {version}")
    room_type = _str(_field(d, "room_type", ""), "room_type")
    if room_type not in ROOM_TYPES:
        raise SpecError(f"room_type: expected one of {list(ROOM_TYPES)}, got {room_type!r}")
    footprint = [_vec(p, 2, f"footprint[{i}]")
                 for i, p in enumerate(_list(_field(d, "footprint", ""), "footprint"))]
    if len(footprint) < 4:
        raise SpecError(f"footprint: expected at least 4 vertices, got {len(footprint)}")
    a = _obj(_field(d, "agent_start", ""), "agent_start")
    spec = SceneSpec(
        scene_id=_str(_field(d, "scene_id", ""), "scene_id"),
        layout_id=_str(_field(d, "layout_id", ""), "layout_id"),
        room_type=room_type,
        layout_seed=_int(_field(d, "layout_seed", ""), "layout_seed"),
        placement_seed=_int(_field(d, "placement_seed", ""), "placement_seed"),
        footprint=footprint,
        wall_height=_num(_field(d, "wall_height", ""), "wall_height"),
        materials=_obj(_field(d, "materials", ""), "materials"),
        fixtures=[_fixture(f, f"fixtures[{i}]")
                  for i, f in enumerate(_list(_field(d, "fixtures", ""), "fixtures"))],
        objects=[_object(o, f"objects[{i}]")
                 for i, o in enumerate(_list(_field(d, "objects", ""), "objects"))],
        agent_start=AgentStart(
            **{k: _num(_field(a, k, "agent_start"), f"agent_start.{k}")
               for k in ("x", "y", "yaw", "horizon")}),
        version=version,
    )
    _check_references(spec)
    return spec


def _check_references(spec: SceneSpec) -> None:
    seen: dict[str, str] = {}
    for group, items in (("fixtures", spec.fixtures), ("objects", spec.objects)):
        for i, t in enumerate(items):
            if t.id in seen:
                raise SpecError(f"{group}[{i}].id: duplicate id {t.id!r} (also {seen[t.id]})")
            seen[t.id] = f"{group}[{i}]"
    for i, f in enumerate(spec.fixtures):
        if f.parent is not None and f.parent not in seen:
            raise SpecError(f"fixtures[{i}].parent: no fixture called {f.parent!r}")
    for i, o in enumerate(spec.objects):
        if o.receptacle is None:
            continue
        if o.receptacle not in seen:
            raise SpecError(f"objects[{i}].receptacle: no fixture or object called {o.receptacle!r}")
        holder = spec.get(o.receptacle)
        if o.cls not in CATALOG[holder.cls].accepts:
            raise SpecError(f"objects[{i}].receptacle: {holder.cls} {holder.id!r} "
                            f"does not accept {o.cls}")
