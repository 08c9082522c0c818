"""The room generator: ``seed -> SceneSpec`` for kitchens and bathrooms.

Generation runs in two stages so that seen splits can reuse training layouts:

1. :func:`generate_layout` (``layout_seed``): footprint (rectangle or L), wall
   materials, and the fixtures — counter runs of cabinets and drawers under a
   counter top with a sink, stove burners, fridge, microwave, coffee machine and
   toaster in kitchens; toilet, vanity, bathtub, towel holders, shelves and
   cabinets in bathrooms; garbage cans, lamps, tables and islands where they fit.
2. :func:`place_objects` (``placement_seed``): small objects sampled onto
   compatible receptacle regions (counters, shelves, inside cabinets, drawers and
   the fridge, into bowls and pots...) without overlap, with initial states.

:func:`ecl_sim.scene_sampler.sample_scene` wraps both with validation
(:mod:`ecl_sim.validate`): a layout or placement that fails is resampled with the next
attempt number and the reason is counted; nothing invalid is returned. This module is
stage 1; stage 2 is :mod:`ecl_sim.placement`.

All randomness comes from ``numpy.random.default_rng`` seeded with the seeds and
the attempt number, so a seed fixes a scene exactly.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ecl_sim import meshes
from ecl_sim.geometry import (Rect, footprint, local_to_world, polygon_bounds, polygon_edges,
                              rect_in_polygon, rects_overlap, rotate)
from ecl_sim.materials import sample_materials
from ecl_sim.spec import FixtureSpec, Pose

COUNTER_HEIGHT = 0.9
COUNTER_DEPTH = 0.58
SLAB = 0.04
WALL_HEIGHT = 2.6
FRONT_CLEARANCE = 0.7  # free floor kept in front of every floor-standing fixture
AGENT_HEIGHT = 1.6  # fixtures whose bottom is below this block the agent's body
MAX_ATTEMPTS = 40


class GenerationError(RuntimeError):
    """No valid scene was found within the attempt budget; carries the reasons."""

    def __init__(self, message: str, reasons: Counter | None = None):
        self.message, self.reasons = message, Counter(reasons or {})
        super().__init__(f"{message}; rejections: {dict(self.reasons)}")

    def __reduce__(self):  # picklable across worker processes
        return (GenerationError, (self.message, dict(self.reasons)))


@dataclass
class Layout:
    """Stage-1 result: the room without small objects."""

    layout_id: str
    room_type: str
    layout_seed: int
    footprint: list[list[float]]
    materials: dict
    fixtures: list[FixtureSpec]


# --- working state -----------------------------------------------------------------

@dataclass
class _Room:
    rng: np.random.Generator
    room_type: str
    footprint: list[list[float]]
    fixtures: list[FixtureSpec] = field(default_factory=list)
    solid: list[Rect] = field(default_factory=list)  # floor rects of blocking fixtures
    keepout: list[Rect] = field(default_factory=list)  # clearance in front of fixtures
    counts: Counter = field(default_factory=Counter)

    def new_id(self, cls: str) -> str:
        i = self.counts[cls]
        self.counts[cls] += 1
        return f"{cls}_{i}"

    def add(self, cls: str, pose: Pose, size, parent: str | None = None,
            style: dict | None = None) -> FixtureSpec:
        style = style if style is not None else meshes.sample_style(cls, self.rng)
        size = [float(v) for v in size]
        fx = FixtureSpec(id=self.new_id(cls), cls=cls, pose=pose, size=size, style=style,
                         parent=parent, joint=meshes.articulation(cls, size, style))
        self.fixtures.append(fx)
        return fx


def _uniform(rng, lo: float, hi: float, step: float = 0.05) -> float:
    """A uniform draw snapped to ``step`` (keeps specs readable)."""
    return round(round(rng.uniform(lo, hi) / step) * step, 4)


# --- footprints ----------------------------------------------------------------------

_ROOM_SIZE = {"kitchen": ((3.5, 7.5), (3.0, 7.0)), "bathroom": ((2.6, 5.0), (2.4, 4.5))}
_L_MIN = {"kitchen": 4.5, "bathroom": 3.6}


def _sample_footprint(rng, room_type: str) -> list[list[float]]:
    (wlo, whi), (dlo, dhi) = _ROOM_SIZE[room_type]
    w, d = _uniform(rng, wlo, whi), _uniform(rng, dlo, dhi)
    if min(w, d) >= _L_MIN[room_type] and rng.random() < 0.35:
        cw = _uniform(rng, 0.3 * w, 0.45 * w)
        cd = _uniform(rng, 0.3 * d, 0.45 * d)
        # Cut the (w, d) corner: counter-clockwise L.
        return [[0.0, 0.0], [w, 0.0], [w, d - cd], [w - cw, d - cd], [w - cw, d], [0.0, d]]
    return [[0.0, 0.0], [w, 0.0], [w, d], [0.0, d]]


# --- placing against walls -----------------------------------------------------------

def _walls(room: _Room, min_len: float = 0.0):
    """Wall edges (p0, direction u, inward normal n, length), longest first, shuffled ties."""
    walls = []
    for p0, p1, n in polygon_edges(room.footprint):
        length = math.hypot(p1[0] - p0[0], p1[1] - p0[1])
        if length >= min_len:
            walls.append((p0, ((p1[0] - p0[0]) / length, (p1[1] - p0[1]) / length), n, length))
    order = room.rng.permutation(len(walls))
    return [walls[i] for i in order]


def _wall_pose(p0, u, n, t: float, depth: float, z: float = 0.0, gap: float = 0.005) -> Pose:
    x = p0[0] + u[0] * t + n[0] * (depth / 2 + gap)
    y = p0[1] + u[1] * t + n[1] * (depth / 2 + gap)
    yaw = math.degrees(math.atan2(-n[0], n[1]))
    return Pose(round(x, 4), round(y, 4), round(z, 4), float(round(yaw)) % 360)


def _fits(room: _Room, rect: Rect, clear: Rect | None, blocking: bool) -> bool:
    if not rect_in_polygon(rect, room.footprint):
        return False
    if any(rects_overlap(rect, r) for r in room.solid):
        return False
    if blocking and any(rects_overlap(rect, k) for k in room.keepout):
        return False
    if clear is not None:
        if not rect_in_polygon(clear, room.footprint):
            return False
        if any(rects_overlap(clear, r) for r in room.solid):
            return False
    return True


def _clearance(pose: Pose, size, depth: float = FRONT_CLEARANCE) -> Rect:
    """The floor rectangle in front (+y local) of a fixture."""
    dx, dy = rotate(0.0, size[1] / 2 + depth / 2, pose.yaw)
    front = Pose(pose.x + dx, pose.y + dy, 0.0, pose.yaw)
    return footprint(front, (size[0], depth))


def _find_wall_spot(room: _Room, width: float, depth: float, *, z: float = 0.0,
                    blocking: bool = True, clearance: float = FRONT_CLEARANCE,
                    walls=None, step: float = 0.05):
    """Find a random free spot against a wall for a ``width`` x ``depth`` footprint.

    Returns (pose, wall) or None. ``blocking`` footprints must avoid other fixtures'
    front clearance; wall-mounted things above the agent's body pass ``blocking=False``.
    """
    walls = walls if walls is not None else _walls(room)
    for wall in walls:
        p0, u, n, length = wall
        if length < width + 0.02:
            continue
        ts = np.arange(width / 2 + 0.01, length - width / 2 - 0.01 + 1e-9, step)
        for t in room.rng.permutation(ts):
            pose = _wall_pose(p0, u, n, float(t), depth, z)
            rect = footprint(pose, (width, depth))
            clear = _clearance(pose, (width, depth), clearance) if clearance > 0 else None
            if _fits(room, rect, clear, blocking):
                return pose, wall
    return None


def _claim(room: _Room, pose: Pose, size, clearance: float = FRONT_CLEARANCE,
           blocking: bool = True) -> None:
    if blocking:
        room.solid.append(footprint(pose, size))
    if clearance > 0:
        room.keepout.append(_clearance(pose, size, clearance))


def _offset(pose: Pose, dx: float, dy: float, z: float, yaw: float | None = None) -> Pose:
    x, y, _ = local_to_world(pose, (dx, dy, 0.0))
    return Pose(round(x, 4), round(y, 4), round(z, 4), pose.yaw if yaw is None else yaw)


# --- counter runs ----------------------------------------------------------------------

def _base_module(room: _Room, kind: str, pose: Pose, width: float, depth: float,
                 height: float) -> None:
    """Cabinet or a stack of drawers under a counter (pose = module bottom centre)."""
    if kind == "drawers":
        n = int(room.rng.integers(2, 4))
        h = height / n
        for i in range(n):
            room.add("Drawer", Pose(pose.x, pose.y, round(i * h, 4), pose.yaw),
                     [width, depth, round(h, 4)])
    else:
        room.add("Cabinet", pose, [width, depth, height])


def _counter_run(room: _Room, modules: list[tuple[str, float]], height: float = COUNTER_HEIGHT,
                 depth: float = COUNTER_DEPTH, walls=None):
    """Place a counter top over contiguous base modules; returns (countertop, module poses)."""
    total = sum(w for _, w in modules)
    spot = _find_wall_spot(room, total, depth, walls=walls)
    if spot is None:
        return None
    pose, _ = spot
    _claim(room, pose, (total, depth))
    base_h = round(height - SLAB, 4)
    base_d = round(depth - 0.04, 4)
    top = room.add("CounterTop", Pose(pose.x, pose.y, base_h, pose.yaw), [total, depth, SLAB])
    placed = []
    x = -total / 2
    for kind, w in modules:
        mpose = _offset(pose, x + w / 2, -0.02, 0.0)
        _base_module(room, "drawers" if kind == "drawers" else "cabinet", mpose, w, base_d, base_h)
        placed.append((kind, w, x + w / 2))
        x += w
    return top, placed


def _on_counter(room: _Room, top: FixtureSpec, cls: str, x_local: float, size,
                y_local: float | None = None, style: dict | None = None) -> FixtureSpec:
    """Put a fixture on a counter top at local x (back against the wall by default)."""
    if y_local is None:
        y_local = -top.size[1] / 2 + size[1] / 2 + 0.03
    pose = _offset(top.pose, x_local, y_local, top.pose.z + top.size[2])
    return room.add(cls, pose, size, parent=top.id, style=style)


def _sink(room: _Room, top: FixtureSpec, x_local: float, width: float) -> None:
    """A basin on the counter with its faucet behind it; the spout reaches over the basin."""
    back = -top.size[1] / 2
    faucet = meshes.sample_size("Faucet", room.rng)
    bw = min(width - 0.15, _uniform(room.rng, 0.42, 0.6))
    bd = min(_uniform(room.rng, 0.34, 0.42), top.size[1] - 0.16)
    bh = _uniform(room.rng, 0.15, 0.2)
    _on_counter(room, top, "SinkBasin", x_local, [bw, bd, bh], y_local=back + 0.12 + bd / 2)
    _on_counter(room, top, "Faucet", x_local, faucet, y_local=back + 0.01 + faucet[1] / 2)


def _stove(room: _Room, top: FixtureSpec, x_local: float, width: float) -> None:
    """Two burners side by side, or four in a square when the module is wide enough."""
    four = width >= 0.7 and room.rng.random() < 0.6
    size = meshes.sample_size("StoveBurner", room.rng)
    style = meshes.sample_style("StoveBurner", room.rng)
    spots = ([(-0.16, -0.14), (0.16, -0.14), (-0.16, 0.14), (0.16, 0.14)] if four
             else [(-0.14, 0.0), (0.14, 0.0)])
    for dx, dy in spots:
        _on_counter(room, top, "StoveBurner", x_local + dx, size, y_local=dy, style=dict(style))


def _appliance(room: _Room, top: FixtureSpec, cls: str, x_local: float, width: float) -> bool:
    size = meshes.sample_size(cls, room.rng)
    if size[0] > width - 0.04 or size[1] > top.size[1] - 0.08:
        return False
    _on_counter(room, top, cls, x_local, size)
    return True


def _kitchen_modules(rng, length: float, needs: list[str]) -> list[tuple[str, float]]:
    """Modules for one counter run: the needed special ones plus filler cabinets/drawers."""
    modules = []
    for kind in needs:
        w = {"sink": _uniform(rng, 0.7, 0.9), "stove": _uniform(rng, 0.6, 0.8)}.get(kind)
        modules.append((kind, w if w else _uniform(rng, 0.5, 0.8)))
    target = _uniform(rng, max(1.2, 0.45 * length), max(1.25, 0.85 * length))
    while sum(w for _, w in modules) < target - 0.45:
        modules.append(("drawers" if rng.random() < 0.35 else "cabinet", _uniform(rng, 0.45, 0.8)))
    order = rng.permutation(len(modules))
    return [modules[i] for i in order]


def _kitchen(room: _Room) -> None:
    rng = room.rng
    walls = [w for w in _walls(room) if w[3] >= 1.6]
    fridge_size = meshes.sample_size("Fridge", rng)
    # Counter runs: 1 to 3 walls, the first carries sink and stove.
    n_runs = min(len(walls), int(rng.integers(1, 4)))
    needs_per_run = [["sink", "stove", "drawers"]] + [[] for _ in range(n_runs - 1)]
    if n_runs >= 2 and rng.random() < 0.5:  # sometimes the stove gets its own run
        needs_per_run = [["sink", "drawers"], ["stove"]] + [[] for _ in range(n_runs - 2)]
    tops = []
    for i, needs in enumerate(needs_per_run):
        wall = walls[i]
        budget = wall[3] - (fridge_size[0] + 0.1 if i == 0 else 0.0)
        run = _counter_run(room, _kitchen_modules(rng, budget, needs), walls=[wall])
        if run is None and i == 0:
            run = _counter_run(room, _kitchen_modules(rng, budget * 0.6, needs), walls=walls)
        if run is not None:
            tops.append(run)
    if not tops:
        raise AttemptRejected("no counter run fits")
    free_modules = []
    for top, placed in tops:
        for kind, w, x in placed:
            if kind == "sink":
                _sink(room, top, x, w)
            elif kind == "stove":
                _stove(room, top, x, w)
            else:
                free_modules.append((top, w, x))
    kinds = {k for _, placed in tops for k, _, _ in placed}
    if "sink" not in kinds or "stove" not in kinds:
        raise AttemptRejected("sink or stove module missing")
    _fridge(room, fridge_size)
    # Appliances on free counter modules, at the back.
    order = rng.permutation(len(free_modules))
    slots = [free_modules[i] for i in order]
    for cls, p in (("Microwave", 0.95), ("CoffeeMachine", 0.8), ("Toaster", 0.5)):
        if slots and rng.random() < p:
            top, w, x = slots.pop()
            _appliance(room, top, cls, x, w)
    _wall_cabinets(room, tops, rng.integers(0, 4))
    _table_or_island(room)
    _floor_extras(room, shelf_p=0.3, lamp_p=0.5)


def _fridge(room: _Room, size) -> None:
    spot = _find_wall_spot(room, size[0], size[1] + 0.02, clearance=0.9)
    if spot is None:
        raise AttemptRejected("fridge does not fit")
    pose, _ = spot
    _claim(room, pose, size, clearance=0.9)
    room.add("Fridge", pose, size)


def _wall_cabinets(room: _Room, tops, n: int) -> None:
    """Cabinets hung above counter modules (they do not block the floor)."""
    candidates = [(top, w, x, kind) for top, placed in tops for kind, w, x in placed
                  if kind not in ("sink", "stove")]
    order = room.rng.permutation(len(candidates))
    for i in order[:n]:
        top, w, x, _ = candidates[i]
        d = _uniform(room.rng, 0.3, 0.36)
        h = _uniform(room.rng, 0.55, 0.7)
        pose = _offset(top.pose, x, -top.size[1] / 2 + d / 2 + 0.005,
                       _uniform(room.rng, 1.5, 1.6))
        room.add("Cabinet", pose, [w, d, h], style={**meshes.sample_style("Cabinet", room.rng),
                                                   "wall_mounted": True})


def _table_or_island(room: _Room) -> None:
    rng = room.rng
    if rng.random() > 0.7:
        return
    x0, y0, x1, y1 = polygon_bounds(room.footprint)
    island = rng.random() < 0.35
    size = ([_uniform(rng, 1.0, 1.6), _uniform(rng, 0.7, 0.9), SLAB] if island
            else meshes.sample_size("DiningTable", rng))
    for _ in range(30):
        x, y = rng.uniform(x0 + 1.2, x1 - 1.2), rng.uniform(y0 + 1.2, y1 - 1.2)
        yaw = float(rng.choice([0.0, 90.0, 180.0, 270.0]))
        pose = Pose(round(x, 2), round(y, 2), 0.0, yaw)
        rect = footprint(pose, size)
        ring = footprint(pose, size, margin=0.75)
        if not rect_in_polygon(ring, room.footprint):
            continue
        if any(rects_overlap(ring, r) for r in room.solid + room.keepout):
            continue
        room.solid.append(rect)
        room.keepout.append(ring)
        if island:
            top = room.add("CounterTop", Pose(pose.x, pose.y, COUNTER_HEIGHT - SLAB, yaw), size)
            base_w = round(size[0] - 0.1, 4)
            room.add("Cabinet", _offset(top.pose, 0.0, 0.0, 0.0),
                     [base_w, round(size[1] - 0.1, 4), COUNTER_HEIGHT - SLAB])
        else:
            table = room.add("DiningTable", pose, size)
            if rng.random() < 0.3:
                room.add("DeskLamp", _offset(table.pose, size[0] / 2 - 0.2, 0.0, size[2]),
                         meshes.sample_size("DeskLamp", rng), parent=table.id)
        return


def _floor_extras(room: _Room, shelf_p: float, lamp_p: float) -> None:
    rng = room.rng
    for _ in range(1 if rng.random() < 0.7 else 2):
        size = meshes.sample_size("GarbageCan", rng)
        spot = _find_wall_spot(room, size[0], size[1], clearance=0.5)
        if spot:
            _claim(room, spot[0], size, clearance=0.5)
            room.add("GarbageCan", spot[0], size)
    if rng.random() < shelf_p:
        size = meshes.sample_size("Shelf", rng)
        spot = _find_wall_spot(room, size[0], size[1])
        if spot:
            _claim(room, spot[0], size)
            room.add("Shelf", spot[0], size)
    if rng.random() < lamp_p:
        size = meshes.sample_size("FloorLamp", rng)
        spot = _find_wall_spot(room, size[0], size[1], clearance=0.5)
        if spot:
            _claim(room, spot[0], size, clearance=0.5)
            room.add("FloorLamp", spot[0], size)


# --- bathrooms -----------------------------------------------------------------------------

def _bathroom(room: _Room) -> None:
    rng = room.rng
    tub = meshes.sample_size("BathtubBasin", rng)
    spot = _find_wall_spot(room, tub[0], tub[1], clearance=0.6)
    if spot is None:
        raise AttemptRejected("bathtub does not fit")
    _claim(room, spot[0], tub, clearance=0.6)
    room.add("BathtubBasin", spot[0], tub)
    _towel_holder(room, "TowelHolder", "Towel", z=(1.0, 1.25))
    toilet = meshes.sample_size("Toilet", rng)
    spot = _find_wall_spot(room, toilet[0] + 0.3, toilet[1], clearance=0.6)
    if spot is None:
        raise AttemptRejected("toilet does not fit")
    _claim(room, spot[0], (toilet[0] + 0.3, toilet[1]), clearance=0.6)
    room.add("Toilet", spot[0], toilet)
    hanger = meshes.sample_size("ToiletPaperHanger", rng)
    side = float(rng.choice([-1.0, 1.0]))
    room.add("ToiletPaperHanger",
             _offset(spot[0], side * (toilet[0] / 2 + 0.08), -toilet[1] / 2 + hanger[1] / 2 + 0.005,
                     _uniform(rng, 0.65, 0.75)), hanger)
    _vanity(room)
    _towel_holder(room, "HandTowelHolder", "HandTowel", z=(1.1, 1.3))
    if rng.random() < 0.5:
        w = _uniform(rng, 0.5, 0.8)
        d, h = _uniform(rng, 0.25, 0.32), _uniform(rng, 0.5, 0.7)
        spot = _find_wall_spot(room, w, d, z=_uniform(rng, 1.45, 1.6), blocking=False,
                               clearance=0.0)
        if spot:
            room.add("Cabinet", spot[0], [w, d, h],
                     style={**meshes.sample_style("Cabinet", rng), "wall_mounted": True})
    _floor_extras(room, shelf_p=0.7, lamp_p=0.3)


def _vanity(room: _Room) -> None:
    rng = room.rng
    n_sinks = 2 if rng.random() < 0.25 else 1
    modules = [("sink", _uniform(rng, 0.7, 0.85)) for _ in range(n_sinks)]
    if rng.random() < 0.5:
        modules.append(("drawers", _uniform(rng, 0.4, 0.55)))
    run = _counter_run(room, modules, height=_uniform(rng, 0.8, 0.88), depth=0.55)
    if run is None:
        raise AttemptRejected("vanity does not fit")
    top, placed = run
    for kind, w, x in placed:
        if kind == "sink":
            _sink(room, top, x, w)
    if rng.random() < 0.3:
        room.add("DeskLamp", _offset(top.pose, top.size[0] / 2 - 0.12, -0.12,
                                     top.pose.z + SLAB), meshes.sample_size("DeskLamp", rng),
                 parent=top.id)


def _towel_holder(room: _Room, holder: str, item: str, z: tuple[float, float]) -> None:
    size = meshes.sample_size(holder, room.rng)
    spot = _find_wall_spot(room, max(size[0], 0.5), size[1], blocking=False, clearance=0.0,
                           z=_uniform(room.rng, *z))
    if spot is None:
        return
    pose, _ = spot
    # The hanging item needs room below the holder: keep the floor under it clear.
    below = footprint(pose, (size[0], 0.3))
    if any(rects_overlap(below, r) for r in room.solid):
        return
    room.solid.append(footprint(pose, (size[0], size[1])))
    room.add(holder, pose, size)


class AttemptRejected(Exception):
    """A layout or placement attempt failed; the message is the reason (the next attempt
    is sampled: :mod:`ecl_sim.scene_sampler`)."""


# --- stage 1 --------------------------------------------------------------------------------

def layout_id_for(room_type: str, layout_seed: int) -> str:
    return f"{room_type}_{layout_seed:04d}"


def generate_layout(room_type: str, layout_seed: int, attempt: int = 0) -> Layout:
    """One layout attempt (may raise AttemptRejected); deterministic in its arguments."""
    if room_type not in _ROOM_SIZE:
        raise ValueError(f"room_type: expected one of {sorted(_ROOM_SIZE)}, got {room_type!r}")
    rng = np.random.default_rng([layout_seed, attempt, 0 if room_type == "kitchen" else 1])
    room = _Room(rng=rng, room_type=room_type, footprint=_sample_footprint(rng, room_type))
    (_kitchen if room_type == "kitchen" else _bathroom)(room)
    return Layout(layout_id=layout_id_for(room_type, layout_seed), room_type=room_type,
                  layout_seed=layout_seed, footprint=room.footprint,
                  materials=sample_materials(rng, room_type), fixtures=room.fixtures)
