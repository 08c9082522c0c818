"""Scene validation: what every shipped SceneSpec must satisfy.

Static checks (from the spec alone): every fixture and object inside the room,
no two fixtures interpenetrate, each object lies over the receptacle that
holds it, the agent starts on a free cell, the navigable floor is one connected
piece and every fixture and object is within interaction distance of it.

Physical checks (in a built world): after settling nothing moved more than
``MAX_SETTLE_MOVE`` or left its receptacle, no object interpenetrates anything
but its holder, and every thing is visible (an unoccluded ray from the camera)
from at least one reachable pose with doors and drawers open.

Failures raise :class:`ValidationError`, whose message starts with the path of
the offending field (``objects[4].receptacle: ...``) and whose ``reason`` is a
short key used to count rejections.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from ecl_sim.actions import PLANNING_REACH
from ecl_sim.camera import CAMERA_HEIGHT
from ecl_sim.geometry import footprint, point_rect_distance, rect_in_polygon, rotate
from ecl_sim.navgrid import navgrid_for
from ecl_sim.spec import SceneSpec
MAX_SETTLE_MOVE = 0.03
OVERLAP_TOL = 0.004
MAX_PENETRATION = 0.01
MIN_RAY_HITS = 3  # of the 26 target points, seen from one pose


class ValidationError(ValueError):
    def __init__(self, message: str, reason: str):
        super().__init__(message)
        self.reason = reason


def _box3(t) -> tuple[np.ndarray, np.ndarray]:
    x0, y0, x1, y1 = footprint(t.pose, t.size)
    return np.array([x0, y0, t.pose.z]), np.array([x1, y1, t.pose.z + t.size[2]])


def _overlap3(a, b, tol: float = OVERLAP_TOL) -> bool:
    return bool(np.all(a[0] < b[1] - tol) and np.all(b[0] < a[1] - tol))


def _may_overlap(a, b) -> bool:
    """A faucet's spout reaches over its basin: the one allowed fixture overlap."""
    return {a.cls, b.cls} == {"Faucet", "SinkBasin"} and a.parent == b.parent


# --- static checks ----------------------------------------------------------------------

def check_fixtures(footprint_poly, fixtures, wall_height: float = 2.6) -> None:
    boxes = [_box3(f) for f in fixtures]
    for i, f in enumerate(fixtures):
        if not rect_in_polygon(footprint(f.pose, f.size, margin=-0.002), footprint_poly):
            raise ValidationError(f"fixtures[{i}].pose: {f.id} lies outside the room footprint",
                                  "fixture outside room")
        if f.pose.z < -1e-6 or f.pose.z + f.size[2] > wall_height + 1e-6:
            raise ValidationError(f"fixtures[{i}].pose.z: {f.id} is below the floor or above "
                                  "the ceiling", "fixture outside room")
        for j in range(i):
            if _overlap3(boxes[i], boxes[j]) and not _may_overlap(f, fixtures[j]):
                raise ValidationError(f"fixtures[{i}]: {f.id} overlaps {fixtures[j].id} "
                                      f"(fixtures[{j}])", "overlapping fixtures")


def check_objects(spec: SceneSpec) -> None:
    for i, o in enumerate(spec.objects):
        if not rect_in_polygon(footprint(o.pose, o.size, margin=-0.002), spec.footprint) or \
                not (0.0 <= o.pose.z <= spec.wall_height):
            raise ValidationError(f"objects[{i}].pose: {o.id} lies outside the room",
                                  "object outside room")
        if o.receptacle is None:
            continue
        holder = spec.get(o.receptacle)
        lo, hi = _box3(holder)
        if not (lo[0] - 0.01 <= o.pose.x <= hi[0] + 0.01 and lo[1] - 0.01 <= o.pose.y <= hi[1] + 0.01
                and lo[2] - 0.01 <= o.pose.z <= hi[2] + 0.01):
            raise ValidationError(f"objects[{i}].receptacle: {o.id} is not on or in "
                                  f"{holder.id}", "object off its receptacle")


def reachable_cells(footprint_poly, fixtures) -> list[tuple[float, float]]:
    grid = navgrid_for(footprint_poly, fixtures)
    cells = grid.cells()
    if not cells:
        raise ValidationError("footprint: no navigable floor", "no navigable floor")
    if grid.components() != 1:
        raise ValidationError(f"fixtures: the navigable floor is split into "
                              f"{grid.components()} pieces", "floor not connected")
    return cells


def reachable_cells_of_layout(layout) -> list[tuple[float, float]]:
    return reachable_cells(layout.footprint, layout.fixtures)


def _near_cells(box, cells, limit: float = PLANNING_REACH):
    d = [(point_rect_distance(x, y, CAMERA_HEIGHT, box[0], box[1]), (x, y)) for x, y in cells]
    return [c for dist, c in sorted(d) if dist <= limit]


def open_shift(holder) -> np.ndarray:
    """World displacement of a drawer's contents when the drawer is fully open."""
    j = getattr(holder, "joint", None)
    if not j or j["type"] != "prismatic":
        return np.zeros(3)
    ax, ay = rotate(j["axis"][0], j["axis"][1], holder.pose.yaw)
    return float(j["upper"]) * np.array([ax, ay, j["axis"][2]])


def _reach_box(t, holders) -> tuple[np.ndarray, np.ndarray]:
    """A thing's box where it can be reached: drawer contents with the drawer open."""
    lo, hi = _box3(t)
    holder = holders.get(getattr(t, "receptacle", None))
    shift = open_shift(holder) if holder is not None else np.zeros(3)
    return lo + shift, hi + shift


def check_reach(things, cells, group: str, holders: dict | None = None) -> None:
    holders = holders or {}
    for i, t in enumerate(things):
        if not _near_cells(_reach_box(t, holders), cells):
            raise ValidationError(f"{group}[{i}]: {t.id} is farther than {PLANNING_REACH} m "
                                  "from every navigable pose", f"{group[:-1]} unreachable")


def reach_test(layout, cells):
    """A predicate for the room generator: could the agent interact with a box here?"""
    from ecl_sim.spec import ObjectSpec

    def reachable(pose, size, holder) -> bool:
        probe = ObjectSpec(id="probe", cls="Apple", pose=pose, size=list(size),
                           receptacle=holder.id)
        return bool(_near_cells(_reach_box(probe, {holder.id: holder}), cells))
    return reachable


def check_layout(layout) -> None:
    check_fixtures(layout.footprint, layout.fixtures)
    cells = reachable_cells(layout.footprint, layout.fixtures)
    check_reach(layout.fixtures, cells, "fixtures")


def check_static(spec: SceneSpec) -> list[tuple[float, float]]:
    """All checks that need no physics; returns the navigable cells."""
    check_fixtures(spec.footprint, spec.fixtures, spec.wall_height)
    check_objects(spec)
    cells = reachable_cells(spec.footprint, spec.fixtures)
    grid = navgrid_for(spec.footprint, spec.fixtures)
    a = spec.agent_start
    if not grid.is_free(a.x, a.y):
        raise ValidationError(f"agent_start: ({a.x}, {a.y}) is not a free navigable cell",
                              "bad agent start")
    if a.yaw % 90 != 0:
        raise ValidationError(f"agent_start.yaw: expected a multiple of 90, got {a.yaw}",
                              "bad agent start")
    check_reach(spec.fixtures, cells, "fixtures")
    check_reach(spec.objects, cells, "objects", {f.id: f for f in spec.fixtures})
    return cells


# --- physical checks ----------------------------------------------------------------------

_BUILDER = None


def _builder():
    global _BUILDER
    if _BUILDER is None:
        from ecl_sim.builder import Builder
        _BUILDER = Builder()
    return _BUILDER


def _check_object_settled(world, i: int, o, related=None) -> None:
    pos = world.position(o.id)
    moved = float(np.linalg.norm(pos - np.array([o.pose.x, o.pose.y, o.pose.z])))
    if moved > MAX_SETTLE_MOVE:
        raise ValidationError(f"objects[{i}].pose: {o.id} moved {moved:.3f} m while settling",
                              "object moved in settling")
    if o.receptacle is not None:
        lo, hi = world.aabb(o.receptacle)
        if not (lo[0] - 0.01 <= pos[0] <= hi[0] + 0.01 and lo[1] - 0.01 <= pos[1] <= hi[1] + 0.01
                and pos[2] >= lo[2] - 0.01):
            raise ValidationError(f"objects[{i}].receptacle: {o.id} left {o.receptacle} "
                                  "while settling", "object left receptacle")
    related = related if related is not None else _related(world.spec)
    for cp in p.getContactPoints(bodyA=world.body(o.id), physicsClientId=world.client):
        other = world.things.get(cp[2])
        if cp[8] < -MAX_PENETRATION and other is not None and other not in related[o.id]:
            raise ValidationError(f"objects[{i}]: {o.id} interpenetrates {other} by "
                                  f"{-cp[8]:.3f} m", "interpenetration")


def _related(spec) -> dict[str, set]:
    related = {o.id: {o.receptacle} for o in spec.objects}
    for o in spec.objects:
        if o.receptacle in related:
            related[o.receptacle].add(o.id)
    return related


def check_settled(world) -> None:
    related = _related(world.spec)
    for i, o in enumerate(world.spec.objects):
        _check_object_settled(world, i, o, related)


def failing_objects(spec: SceneSpec) -> dict[str, str]:
    """Objects that fail a physical check in a freshly built world: id -> reason."""
    world = _builder().build(spec, settle=True)
    bad: dict[str, str] = {}
    for i, o in enumerate(spec.objects):
        try:
            _check_object_settled(world, i, o)
        except ValidationError as e:
            bad[o.id] = e.reason
    if not bad:
        cells = reachable_cells(spec.footprint, spec.fixtures)
        for o in spec.objects:
            if not _visible(world, o, cells):
                bad[o.id] = "object not visible"
    return bad


def _targets(lo: np.ndarray, hi: np.ndarray) -> list[np.ndarray]:
    """Points spread over a box's upper half (rays are aimed through them)."""
    c = (lo + hi) / 2
    ext = hi - lo
    pts = [c]
    fracs = (-0.45, -0.25, 0.0, 0.25, 0.45)
    for fx in fracs:
        for fy in fracs:
            pts.append(np.array([c[0] + fx * ext[0], c[1] + fy * ext[1], hi[2] - 0.2 * ext[2]]))
    return pts


class _opened:
    """Context: the given doors and drawers open (drawer contents carried along)."""

    def __init__(self, world, ids):
        self.world = world
        self.fixtures = [f for f in world.spec.fixtures if f.id in ids and f.joint is not None]

    def _move_contents(self, sign: float) -> None:
        world = self.world
        for f in self.fixtures:
            shift = open_shift(f)
            if not shift.any():
                continue
            for o in world.spec.objects:
                if o.receptacle == f.id:
                    b = world.body(o.id)
                    pos, orn = p.getBasePositionAndOrientation(b, physicsClientId=world.client)
                    p.resetBasePositionAndOrientation(b, (np.array(pos) + sign * shift).tolist(),
                                                      orn, physicsClientId=world.client)

    def __enter__(self):
        for f in self.fixtures:
            self.world.set_joint(f.id, float(f.joint["upper"]))
        self._move_contents(+1.0)
        return self.world

    def __exit__(self, *exc):
        self._move_contents(-1.0)
        for f in self.fixtures:
            self.world.set_joint(f.id, 0.0)
        return False


def _visible(world, thing, cells) -> bool:
    """Visible with its own door or drawer (or its receptacle's) open, the rest closed."""
    ids = {thing.id, getattr(thing, "receptacle", None)}
    with _opened(world, ids):
        return _visible_from_somewhere(world, thing, cells)


def check_visible(world, cells) -> None:
    """Every thing is hit first by some camera ray from a reachable pose."""
    for group, things in (("fixtures", world.spec.fixtures), ("objects", world.spec.objects)):
        for i, t in enumerate(things):
            if not _visible(world, t, cells):
                raise ValidationError(f"{group}[{i}]: {t.id} is not visible from any "
                                      "reachable pose", f"{group[:-1]} not visible")


def _visible_from_somewhere(world, thing, cells, max_cells: int = 16) -> bool:
    """Some reachable camera sees at least MIN_RAY_HITS of the thing's target points."""
    lo, hi = world.aabb(thing.id)
    near = _near_cells((lo, hi), cells)[:max_cells]
    if not near:
        return False
    body = world.body(thing.id)
    targets = _targets(lo, hi)
    starts, ends = [], []
    for x, y in near:
        cam = np.array([x, y, CAMERA_HEIGHT])
        for tgt in targets:
            starts.append(cam.tolist())
            ends.append((cam + 1.5 * (tgt - cam)).tolist())  # past the point: hollow things
    hits = np.array([h[0] == body for h in p.rayTestBatch(starts, ends,
                                                          physicsClientId=world.client)])
    return bool((hits.reshape(len(near), len(targets)).sum(axis=1) >= MIN_RAY_HITS).any())


def check_scene(spec: SceneSpec) -> None:
    """Every check, static and physical; raises ValidationError on the first failure."""
    cells = check_static(spec)
    world = _builder().build(spec, settle=True)
    check_settled(world)
    check_visible(world, cells)
