"""The program executor (ECL paper, Sec. 3.4): subgoal programs to low-level actions.

The executor is a generator of actions. Between two actions the agent updates its
world model (pose, map, current percept) from the new observation; the executor reads
it through the small :class:`World` interface below, so the same executor drives the
learned agent and the oracle ablation, and scripted worlds in tests.

Skills, all deterministic given the world:

* ``GotoLocation(c)``: the nearest mapped instance of ``c`` (the map keeps instances);
  if none is mapped yet, a goal sampled from the semantic search prior (where ``c``
  tends to be, in the episode-start frame) or, failing that, the nearest unexplored
  frontier; fast-marching navigation to a ring of cells around the goal, re-planned
  every step as the map grows; then turn and tilt to face the target.
* interactions: the interaction mask is the grounded proposal of the target class in
  the current frame, the most likely first, within reach; when none is visible the
  agent tilts, then re-approaches; a failed interaction tries the next proposal.
* the Heat / Cool / Clean macros open, use and close the appliance as ALFRED's do.
* looking inside: when mapping and exploring find no ``c``, the closed receptacles it
  may be kept in are opened one by one, most likely first (the world's container prior
  spread over the mapped instances), and closed again -- the one it came out of after
  the pickup. The search stops after ``SEARCH_FAILURES`` failed opens (learned
  perception opens what is no door, or a door already open whose point moved as it
  swung), so that it never spends the episode's allowance of failed actions, or after
  ``MAX_INSIDE_VISITS`` stretches walked up to (a receptacle learned perception does not
  recognise up close shows no part to open; its mapped centroid drifts as the map
  grows, and it would be visited again and again).
* facing fixtures: receptacles to open or look into, and basins to rinse in, are
  approached square in front of the side they face -- the side with free floor before
  it and not behind it, along the thin axis of one mapped only as a slab, toward where
  it was seen from between near ties (:func:`front_side`); of a long row of cabinets,
  the nearest stretch.
* weakly mapped targets (probability ``WEAK_INSTANCE_PROB`` up to ``MIN_INSTANCE_PROB``)
  are walked up to and looked at again before closed receptacles are searched.
* closing in: a target in view from its approach ring but read beyond reach (an
  estimated depth reads near things too far) is walked up to where it is seen.
* looking on: an object still not found, not even inside closed receptacles, is
  looked for up close on the mapped open receptacles that accept it (counters, tables,
  shelves, basins), nearest first, in stretches of ``SURFACE_STRETCH`` m: seen from
  afar a small object is too few pixels for grounding.
* giving up on map instances: one found missing up close (moved, or a false detection)
  or that cannot be reached after ``MAX_MISSES`` tries is forgotten, and the search goes
  on.
* after slicing, the slices are looked for where the object was cut (the agent's map
  forgets what it knew there, so they map as slices); a receptacle an object was put
  in is excluded only for that object's class.
* "the lamp" read as one kind of lamp when the room has only the other: the other.
* a pickup that fails on a proposal in reach rejects that spot for that class (the
  learned perception's false detections: a table read as a knife); the spot's proposals
  and the map instances over it are passed over, and the search goes on elsewhere.

A subgoal that cannot be completed logs an event the harness's error analysis reads
(``target_not_found``, ``interaction_failed``, ``navigation_failed``). A goto, pickup,
put or toggle is then tried again, up to ``MAX_RETRIES`` times per episode, with the
mapped instances of its class around the agent given up (learned perception maps
false detections, and a true one may be out of reach from every cell it tried): the
search resumes elsewhere, on a map that has grown. Any other failure (inside a heat,
cool or clean macro, which is not safe to restart) ends the episode with ``Stop``.
"""

from __future__ import annotations

import math
from typing import Iterator, Protocol

import numpy as np
from scipy import ndimage

from ecl_agent import navigation
from ecl_sim.actions import HORIZON_MAX, HORIZON_MIN, INTERACT_DISTANCE, LOOK_STEP, MOVE_STEP
from ecl_sim.camera import CAMERA_HEIGHT
from ecl_sim.catalog import CATALOG

REACH = INTERACT_DISTANCE - 0.06  # metres: candidates beyond this are not tried
APPROACH = (0.4, 1.0)  # metres: ring of goal cells around a target instance
CLOSE_APPROACH = (0.2, 0.6)
HEAD_ON = 0.25  # metres: half-width of the band square in front of a receptacle
CLEARANCE = 1.5  # metres: free floor looked at to tell a fixture's front from its back
THIN = 0.15  # metres: a fixture mapped thinner than this along one axis is only its face
TIE = 0.3  # metres of clearance within which two sides could both be a fixture's front
STRETCH = 0.6  # metres: a long receptacle is searched in stretches this long
SECOND_VIEW = 0.5  # metres: a second look into a receptacle is from at least this far aside
MAX_PARTS = 4  # doors or drawers opened per receptacle stretch
PUT_SPOT = 0.25  # metres: an object put down is looked for this close to where it went
MAX_NAV_STEPS = 120  # per navigation leg
MAX_SEARCH_LEGS = 12  # exploration legs per GotoLocation before giving up
MAX_APPROACHES = 12  # walks up to mapped instances per GotoLocation (false ones are given up)
MAX_LOOK_INSIDE = 10  # doors and drawers opened per episode to search inside
MAX_INSIDE_VISITS = 12  # closed receptacle stretches walked up to per episode to search inside
MAX_LOOK_ON = 8  # open receptacle stretches walked up to per search, to look at up close
SURFACE_STRETCH = 1.2  # metres: a long counter is looked over in stretches this long
SURFACES = tuple(c for c, v in CATALOG.items()
                 if v.receptacle and not v.openable and not v.pickupable)
SAME_SPOT = 0.5  # metres: an opened part is looked for this close to where it was opened
MAX_MISSES = 2  # failed approaches after which a mapped instance is given up
MIN_INSTANCE_PROB = 0.45
WEAK_INSTANCE_PROB = 0.25  # when nothing surer is mapped: such instances are walked up to
MAX_WEAK = 4  # weak instances checked up close per GotoLocation
MIN_ACT_PROB = 0.5  # a proposal is acted on only when at least this likely the target
MAX_FAILED_OPENS = 2  # per receptacle stretch looked into: then the next one
SEARCH_FAILURES = 4  # failed opens per episode spent looking inside: then no more
TALL = 1.3  # metres: receptacles whose top is higher are looked into from farther away
REJECT_RADIUS = 0.2  # metres: proposals this close to a failed pickup's spot are passed over
REJECTING = ("PickupObject",)  # a failure of these in reach says "not that class"
PUT_THERE_MIN_PROB = 0.01  # an object the agent put away is taken back at least this likely
PUT_THERE_MAX_AREA = 0.2  # image fraction: bigger proposals are the receptacle, not it
MAX_RETRIES = 2  # failed subgoals tried again per episode, the instances there given up
RETRYABLE = ("GotoLocation", "PickupObject", "PutObject", "ToggleObject")  # start afresh
GIVE_UP_RADIUS = 1.5  # metres: mapped instances this close when a subgoal fails are given up


# Classes one common word names ("lamp", "light"): when the parser's choice is nowhere to
# be found, the executor goes for the other. Only for toggled lights, where either serves
# the instruction; an object to carry or put stays the one the parser read.
SAME_WORD = {"DeskLamp": "FloorLamp", "FloorLamp": "DeskLamp"}


class Unreachable(Exception):
    """No path leads to the navigation goal on the current map."""


class SubgoalFailed(Exception):
    def __init__(self, event: str, target: str):
        super().__init__(f"{event}: {target}")
        self.event, self.target = event, target


class World(Protocol):
    """What the executor reads and asks of the agent."""

    map: object  # ecl_agent.semantic_map.SemanticMap
    percept: object  # ecl_agent.perception.Percept of the current frame
    last_success: bool

    @property
    def pose(self) -> tuple[float, float, float, float]: ...

    def plan_step(self, goal_mask: np.ndarray) -> str | None: ...  # action, None = arrived
    # raises Unreachable when no path exists

    def search_goal(self, cls: str, rng: np.random.Generator, visited=()) -> tuple | None: ...

    def mask_point(self, mask: np.ndarray) -> np.ndarray | None: ...  # world xyz of a mask

    def event(self, name: str, **fields) -> None: ...

    def containers(self, cls: str) -> dict[str, float]: ...  # receptacle class -> P(holds cls)

    def set_nav_goal(self, xy) -> None: ...


def _in_box(xyz, box, margin: float) -> bool:
    """Whether the point lies in the (xmin, ymin, zmin, xmax, ymax, zmax) box, grown by
    ``margin`` metres in x and y."""
    return (box[0] - margin <= xyz[0] <= box[3] + margin
            and box[1] - margin <= xyz[1] <= box[4] + margin)


def main_part(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected part of a mask. The simulator acts on the instance a mask
    overlaps most, so a thin knife's mask with slivers of the counter's edge strayed into
    it would pick up the counter."""
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    if n <= 1:
        return mask
    return labels == np.argmax(np.bincount(labels.ravel())[1:]) + 1


def bbox_centre(box) -> tuple[float, float]:
    """The (x, y) middle of an (xmin, ymin, zmin, xmax, ymax, zmax) box."""
    return (box[0] + box[3]) / 2, (box[1] + box[4]) / 2


def _acted_on(sg: dict) -> str:
    """The class a subgoal acts on: a put's receptacle, else its target."""
    return sg.get("receptacle") or sg["target"]


def _act(name: str, mask=None, intent: str | None = None) -> dict:
    a = {"action": name}
    if mask is not None:
        a["mask"] = mask
        a["intent"] = intent
    return a


def yaw_toward(pose, xy) -> float:
    """The multiple of 90° nearest to the bearing from ``pose`` to ``xy``."""
    bearing = math.degrees(math.atan2(xy[1] - pose[1], xy[0] - pose[0]))
    return (round(bearing / 90.0) * 90.0) % 360.0


def horizon_toward(pose, xyz) -> float:
    """The look-step multiple of horizon that centres the point ``xyz``."""
    dist = max(math.hypot(xyz[0] - pose[0], xyz[1] - pose[1]), 0.2)
    angle = math.degrees(math.atan2(CAMERA_HEIGHT - xyz[2], dist))
    h = round(angle / LOOK_STEP) * LOOK_STEP
    return float(min(max(h, HORIZON_MIN), HORIZON_MAX))


def turn_actions(yaw_now: float, yaw_goal: float) -> list[str]:
    diff = (yaw_goal - yaw_now + 180.0) % 360.0 - 180.0
    n = int(round(abs(diff) / 90.0))
    return ["RotateLeft" if diff > 0 else "RotateRight"] * n


def tilt_actions(h_now: float, h_goal: float) -> list[str]:
    n = int(round(abs(h_goal - h_now) / LOOK_STEP))
    return ["LookDown" if h_goal > h_now else "LookUp"] * n


def approach_radii(top_z: float, close: bool) -> tuple[float, float]:
    """Horizontal distances (m) to stand at so that a target whose top is at ``top_z`` m
    lies within reach of the camera."""
    lo, hi = CLOSE_APPROACH if close else APPROACH
    vertical = CAMERA_HEIGHT - top_z
    limit = math.sqrt(max(REACH ** 2 - vertical ** 2, 0.0)) - 0.1
    hi = max(min(hi, limit), lo + 0.15)
    return lo, hi


def ring_mask(instance_cells: np.ndarray, grid, radii: tuple[float, float],
              obstacle: np.ndarray) -> np.ndarray:
    """BEV cells between ``radii`` metres of an instance's cells, off obstacles."""
    return navigation.goal_near(instance_cells, grid, *radii) & ~obstacle


def _same_part(a, b) -> bool:
    """Whether two points seen on receptacle parts are on the same door or drawer."""
    return math.hypot(a[0] - b[0], a[1] - b[1]) < 0.3 and abs(a[2] - b[2]) < 0.2


def split_long(inst: dict, grid, length: float = STRETCH) -> list[dict]:
    """An instance cut into stretches about ``length`` m long along its longer horizontal
    side (each with its own cells, centroid and bbox), so each can be walked up to."""
    lo, hi = inst["bbox"][:2], inst["bbox"][3:5]
    axis = int(hi[1] - lo[1] > hi[0] - lo[0])
    span = hi[axis] - lo[axis]
    n = max(1, int(round(span / length)))
    if n == 1:
        return [inst]
    xy = np.stack(grid.cell_to_world(inst["cells"][:, 0], inst["cells"][:, 1]), axis=1)
    piece = np.minimum(((xy[:, axis] - lo[axis]) / span * n).astype(int), n - 1)
    out = []
    for k in range(n):
        sel = piece == k
        if not sel.any():
            continue
        c = xy[sel].mean(axis=0)
        box = list(inst["bbox"])
        box[axis], box[3 + axis] = xy[sel, axis].min(), xy[sel, axis].max() + grid.resolution
        out.append({**inst, "cells": inst["cells"][sel], "bbox": tuple(box),
                    "centroid": (float(c[0]), float(c[1]), float(inst["centroid"][2]))})
    return out


def _low(inst: dict) -> bool:
    """Whether a receptacle instance is low enough to look into from up close (a drawer,
    a cabinet); a tall one (a fridge) is looked into from the normal approach ring, where
    its open door and shelves fit the view."""
    return inst["bbox"][5] < TALL


def axis_band(xy, grid, half_width: float = HEAD_ON) -> np.ndarray:
    """BEV cells within ``half_width`` m of the x or y line through ``xy``."""
    xs, ys = grid.centres
    return (np.abs(xs - xy[0]) <= half_width) | (np.abs(ys - xy[1]) <= half_width)


def on_lattice(mask: np.ndarray, grid, step: float = MOVE_STEP) -> np.ndarray:
    """The cells of ``mask`` on the agent's lattice (multiples of ``step`` m from the
    episode start), where it can stand; all of ``mask`` when none is. Navigation
    arrives within a tolerance of a goal cell, so without this a narrow goal band
    would be "reached" from a lattice point beside it."""
    xs, ys = grid.centres
    tol = 0.6 * grid.resolution

    def near(v):
        return np.abs((v + step / 2) % step - step / 2) <= tol
    on = mask & near(xs) & near(ys)
    return on if on.any() else mask


SIDES = ((1, 0), (-1, 0), (0, 1), (0, -1))  # +x, -x, +y, -y


def clearance(bbox, side, grid, free: np.ndarray, limit: float = CLEARANCE) -> float:
    """Metres of free floor straight out from the middle of ``bbox``'s ``side`` (a unit
    axis direction) within ``limit`` m, counting past what stands in the way (the counter
    a microwave stands on)."""
    axis = 0 if side[0] else 1
    sign = side[axis]
    mid = list(bbox_centre(bbox))
    edge = bbox[3 + axis] if sign > 0 else bbox[axis]
    res = grid.resolution
    n = 0
    for k in range(int(limit / res)):
        point = list(mid)
        point[axis] = edge + sign * (k + 1.5) * res
        i, j = grid.world_to_cell(*point)
        n += bool(grid.inside(i, j) and free[i, j])
    return n * res


def front_side(bbox, grid, free: np.ndarray, seen_from=None) -> tuple[int, int]:
    """The side a fixture faces: the one with the most free floor in front of it compared
    with behind it (a fridge's back and a counter's back stand against a wall). A fixture
    mapped only as a thin slab (its front, seen from afar) faces along its thin axis.
    Sides within ``TIE`` m of the best (a microwave at the end of a counter has free
    floor before it and beside it) go to the one facing ``seen_from`` (x, y), where the
    agent saw it from."""
    sides = SIDES
    extent = (bbox[3] - bbox[0], bbox[4] - bbox[1])
    if min(extent) < THIN and max(extent) >= 2 * THIN:
        thin = int(np.argmin(extent))
        sides = tuple(d for d in SIDES if d[thin])
    out = {d: clearance(bbox, d, grid, free) for d in sides}  # each side's opposite is in too
    score = {d: out[d] - out[(-d[0], -d[1])] for d in sides}
    best = max(sides, key=score.get)
    if seen_from is None:
        return best
    cx, cy = bbox_centre(bbox)
    near = [d for d in sides if score[d] >= score[best] - TIE]
    return max(near, key=lambda d: d[0] * (seen_from[0] - cx) + d[1] * (seen_from[1] - cy))


def front_band(bbox, grid, side, half_width: float = HEAD_ON) -> np.ndarray:
    """BEV cells square in front of a fixture's ``side`` (see :func:`front_side`): within
    ``half_width`` m of the line out of the middle of that side, beyond it."""
    axis = 0 if side[0] else 1
    xs, ys = grid.centres
    along, across = (xs, ys) if axis == 0 else (ys, xs)
    mid = (bbox[1 - axis] + bbox[4 - axis]) / 2
    edge = bbox[3 + axis] if side[axis] > 0 else bbox[axis]
    return (np.abs(across - mid) <= half_width) & ((along - edge) * side[axis] > 0)


class Executor:
    """Runs one program; ``run()`` yields action dicts until ``Stop``."""

    def __init__(self, world: World, program: list[dict], seed: int | list[int] = 0):
        self.world = world
        self.program = program
        self.rng = np.random.default_rng(seed)
        self.subgoal = 0
        self.placed_on: list[tuple] = []  # (class, bbox of the receptacle it was put in)
        self.receptacle_xy: dict[str, tuple] = {}  # class -> where it was used last
        self.visited: list[tuple] = []  # exploration goals already reached or tried
        self.searched: list[tuple] = []  # receptacle instances visited to look inside
        self.surveyed: list[tuple] = []  # (class, open receptacle stretch) looked over
        self.opened: list[tuple] = []  # points of the doors and drawers opened to look
        self.search_failures = 0  # failed opens spent looking inside (SEARCH_FAILURES)
        self.left_open: list[tuple] = []  # (receptacle, part point) the next pickup came out of
        self.gone: list[tuple] = []  # mapped objects found missing up close (moved)
        self.misses: dict[tuple, int] = {}  # mapped instance -> approaches that failed
        self.fronts: dict[tuple, tuple] = {}  # fixture (centroid) -> the side it faces
        self.last_target: tuple | None = None  # where the last successful interaction aimed
        self.rejected: list[tuple] = []  # (class, xyz): where acting on that class failed
        self.taking_back = False  # in a pickup of what the agent itself put somewhere

    # --- driving -----------------------------------------------------------------------
    def run(self) -> Iterator[dict]:
        yield from self.look_around()
        retries = 0
        k = 0
        while k < len(self.program):
            self.subgoal = k
            sg = self.program[k]  # read now: a subgoal may rewrite the rest
            try:
                yield from getattr(self, f"_sg_{sg['action']}")(sg)
            except SubgoalFailed as e:
                self.world.event(e.event, target=e.target, subgoal=k)
                if retries >= MAX_RETRIES or sg["action"] not in RETRYABLE:
                    break
                retries += 1
                given_up = self.give_up_near(_acted_on(sg))
                self.world.event("retry", subgoal=k, given_up=given_up)
                continue
            k += 1
        self.subgoal = len(self.program)
        yield _act("Stop")

    def give_up_near(self, cls: str) -> int:
        """Forget the mapped instances of ``cls`` around the agent (where a subgoal on it
        just failed: a false detection, or one it cannot act on from anywhere it
        reached), so that the next try goes elsewhere; returns how many."""
        x, y = self.world.pose[:2]
        near = [tuple(i["centroid"][:3])
                for i in self.world.map.instances(cls, min_prob=WEAK_INSTANCE_PROB)
                if math.hypot(i["centroid"][0] - x, i["centroid"][1] - y) <= GIVE_UP_RADIUS]
        self.gone.extend(near)
        return len(near)

    def look_around(self) -> Iterator[dict]:
        for _ in range(4):
            yield _act("RotateLeft")

    # --- finding things ----------------------------------------------------------------
    def _excluded(self, xyz, cls: str) -> bool:
        """Whether ``xyz`` lies in a receptacle an object of ``cls`` was put in (the
        knife put on the counter does not exclude the slices beside it)."""
        return any(c == cls and _in_box(xyz, b, 0.05) for c, b in self.placed_on)

    def _rejected_at(self, xyz, cls: str) -> bool:
        """Whether acting on ``cls`` failed near ``xyz`` before."""
        return any(c == cls and math.dist(xyz, p) < REJECT_RADIUS for c, p in self.rejected)

    def _rejected_instance(self, inst: dict, cls: str) -> bool:
        """Whether a mapped instance of ``cls`` covers a spot where acting on it failed."""
        return any(c == cls and (_in_box(p, inst["bbox"], 0.05)
                                 or math.dist(inst["centroid"][:3], p) < REJECT_RADIUS)
                   for c, p in self.rejected)

    def find(self, cls: str, avoid_placed: bool = False,
             min_prob: float = MIN_INSTANCE_PROB) -> dict | None:
        """The mapped instance of ``cls`` (at least ``min_prob`` likely) to go to: near
        where this class was used before, else the nearest to the agent."""
        insts = [i for i in self.world.map.instances(cls, min_prob=min_prob)
                 if all(math.dist(i["centroid"][:3], g) > 0.2 for g in self.gone)
                 and not self._rejected_instance(i, cls)]
        if avoid_placed:
            insts = [i for i in insts if not self._excluded(i["centroid"], cls)]
        if not insts:
            return None
        ref = self.receptacle_xy.get(cls, self.world.pose[:2])
        return min(insts, key=lambda i: math.hypot(i["centroid"][0] - ref[0],
                                                   i["centroid"][1] - ref[1]))

    def navigate(self, goal_mask: np.ndarray, stop_when=None) -> Iterator[dict]:
        """Walk toward ``goal_mask``; returns True on arrival, False when stuck or out of
        steps, or early (True) when ``stop_when()`` holds."""
        blocked = turns = 0
        for _ in range(MAX_NAV_STEPS):
            if stop_when is not None and stop_when():
                return True
            try:
                action = self.world.plan_step(goal_mask)
            except Unreachable:
                return False
            if action is None:
                return True
            turns = turns + 1 if action != "MoveAhead" else 0
            if turns > 8:  # two full turns on the spot: the planner is stuck here
                return False
            yield _act(action)
            if action == "MoveAhead" and not self.world.last_success:
                self.world.map.mark_blocked(self.world.pose)
                blocked += 1
                if blocked >= 8:
                    return False
        return False

    def face(self, xyz) -> Iterator[dict]:
        pose = self.world.pose
        for a in turn_actions(pose[2], yaw_toward(pose, xyz)):
            yield _act(a)
        pose = self.world.pose
        for a in tilt_actions(pose[3], horizon_toward(pose, xyz)):
            yield _act(a)

    def visible(self, cls: str, avoid_placed: bool = False,
                inside: tuple | None = None) -> list[tuple[int, float, float]]:
        """Candidates for ``cls`` in the current frame, within reach; with ``inside`` (a
        bbox), those whose points lie in it come first."""
        cands = self.world.percept.candidates(cls, max_distance=REACH, min_prob=MIN_ACT_PROB)
        if inside is not None:
            def within(c):
                xyz = self._point(c[0])
                return xyz is not None and _in_box(xyz, inside, 0.1)
            cands = [c for c in cands if within(c)]
            if not cands and self.taking_back:  # the agent put it there: what lies there
                return self.put_there(cls, inside)
        if (avoid_placed and self.placed_on) or self.rejected:
            keep = []
            for c in cands:
                xyz = self._point(c[0])
                if xyz is None or not ((avoid_placed and self._excluded(xyz, cls))
                                       or self._rejected_at(xyz, cls)):
                    keep.append(c)
            cands = keep
        return cands

    def _ring(self, inst: dict, close: bool) -> np.ndarray:
        """The free cells to stand on to reach a mapped instance (see :func:`approach_radii`)."""
        w = self.world
        return ring_mask(inst["cells"], w.map.grid, approach_radii(inst["bbox"][5], close),
                         w.map.obstacle())

    def _front(self, inst: dict) -> tuple[int, int]:
        """The side a fixture faces, judged once (an open door or drawer sticking out
        changes the free floor around it, not its front)."""
        key = tuple(round(float(v), 1) for v in inst["centroid"][:2])
        if key not in self.fronts:
            w = self.world
            self.fronts[key] = front_side(inst["bbox"], w.map.grid,
                                          w.map.explored() & ~w.map.obstacle(), w.pose[:2])
        return self.fronts[key]

    def _point(self, k: int):
        """World xyz of proposal ``k`` of the current frame (None without depth)."""
        return self.world.mask_point(self.world.percept.masks[k])

    def approach(self, inst: dict, close: bool = False, head_on: bool = False) -> Iterator[dict]:
        """Walk to the ring around a mapped instance and face it; returns arrival. With
        ``head_on``, only ring cells square in front of it (where a 90° heading looks
        straight into it, e.g. into an open fridge) are goals: in front of the side it
        faces (:func:`front_band`), else on any side, else anywhere on the ring -- the
        first of these a path leads to (an open door may stand in front)."""
        w = self.world
        mask = self._ring(inst, close)
        if head_on:
            for band in (front_band(inst["bbox"], w.map.grid, self._front(inst)),
                         axis_band(inst["centroid"], w.map.grid)):
                square = on_lattice(mask & band, w.map.grid)
                if square.any() and self._reachable(square):
                    mask = square
                    break
        w.set_nav_goal(inst["centroid"][:2])
        arrived = yield from self.navigate(mask)
        yield from self.face(inst["centroid"])
        return arrived

    def _reachable(self, goal_mask: np.ndarray) -> bool:
        try:
            self.world.plan_step(goal_mask)
        except Unreachable:
            return False
        return True

    def goto(self, cls: str, avoid_placed: bool = False, close: bool = False,
             head_on: bool = False) -> Iterator[dict]:
        """GotoLocation: returns True when an instance of ``cls`` is in view and in reach.
        Maps and explores first; when that finds nothing, looks inside closed
        receptacles, then over open ones up close."""
        w = self.world
        head_on = head_on or CATALOG[cls].openable  # to see into it (once open)
        legs = approaches = 0
        while legs < MAX_SEARCH_LEGS and approaches < MAX_APPROACHES:
            inst = self.find(cls, avoid_placed)
            if inst is not None:
                approaches += 1
                # of a row of cabinets, the stretch nearest: its front
                part = self._nearest_stretch(inst) if head_on else inst
                arrived = yield from self.approach(part, close, head_on)
                if self.visible(cls, avoid_placed):
                    return True
                if arrived and close and (yield from self.close_in(cls, avoid_placed)):
                    return True
                where = tuple(inst["centroid"][:3])
                if arrived and close and (CATALOG[cls].pickupable
                                          or not self.world.percept.candidates(cls)):
                    # moved away since mapped, or (a fixture) not there at all: a false
                    # detection the map held
                    self.gone.append(where)
                if not arrived:
                    self.misses[where] = self.misses.get(where, 0) + 1
                    if self.misses[where] >= MAX_MISSES:  # no way there: look elsewhere
                        self.gone.append(where)
                if arrived:
                    close = True  # there, but not in reach: come closer next time
                continue
            goal = w.search_goal(cls, self.rng, self.visited)
            if goal is None:
                break
            legs += 1
            self.visited.append(goal)
            w.set_nav_goal(goal)
            yield from self.navigate(self._goal_disc(goal),
                                     stop_when=lambda: self.find(cls, avoid_placed) is not None)
            if self.find(cls, avoid_placed) is None:
                yield from self.look_around()
        if self.visible(cls, avoid_placed):
            return True
        if self.find(cls, avoid_placed) is not None:
            return False  # mapped but out of reach: not hidden
        if (yield from self.check_weak(cls, avoid_placed)):
            return True
        if (yield from self.look_inside(cls, avoid_placed)):
            return True
        found = yield from self.look_on(cls, avoid_placed)
        return found

    def close_in(self, cls: str, avoid_placed: bool) -> Iterator[dict]:
        """Walk up to a ``cls`` in view that reads beyond reach from where the map says
        it is within reach (an estimated depth reads near things too far); returns
        whether it is in view and reach then."""
        seen = self._seen_farther(cls, avoid_placed, MIN_ACT_PROB)
        if seen is None:
            return False
        yield from self.approach(seen, close=True)
        return bool(self.visible(cls, avoid_placed))

    def check_weak(self, cls: str, avoid_placed: bool) -> Iterator[dict]:
        """Walk up to the instances the map holds as only weakly ``cls`` (seen small or
        far, where grounding is least sure) and look again up close; returns whether one
        is ``cls`` in view and reach. Those that are not are given up."""
        for _ in range(MAX_WEAK):
            inst = self.find(cls, avoid_placed, min_prob=WEAK_INSTANCE_PROB)
            if inst is None:
                return False
            yield from self.approach(inst, close=True)
            if self.visible(cls, avoid_placed):
                return True
            self.gone.append(tuple(inst["centroid"][:3]))
        return False

    def look_on(self, cls: str, avoid_placed: bool = False) -> Iterator[dict]:
        """Walk up to the mapped open receptacles an object of ``cls`` may lie on
        (counters, tables, shelves, basins: the catalog's affordances), nearest first,
        and look over each from up close; returns whether ``cls`` is in view and reach.
        A small object seen only from afar is a few pixels that grounding misses; up
        close it fills a proposal of its own."""
        if not CATALOG[cls].pickupable:
            return False
        for _ in range(MAX_LOOK_ON):
            nxt = self._next_surface(cls)
            if nxt is None:
                return False
            recep, inst = nxt
            self.surveyed.append((cls, tuple(inst["centroid"][:3])))
            self.world.event("look_on", target=cls, receptacle=recep)
            yield from self.approach(inst, close=True)
            if (yield from self.seek_in_view(cls, avoid_placed)):
                return True
        return False

    def _next_surface(self, cls: str) -> tuple[str, dict] | None:
        """The nearest (receptacle class, stretch) of the mapped open receptacles that
        accept ``cls`` and were not looked over for it yet."""
        x, y = self.world.pose[:2]
        done = [xyz for c, xyz in self.surveyed if c == cls]
        best, best_d = None, math.inf
        for recep in SURFACES:
            if cls not in CATALOG[recep].accepts:
                continue
            for part in self._stretches(recep, SURFACE_STRETCH):
                if any(math.dist(part["centroid"][:3], s) <= 0.25 for s in done):
                    continue
                d = math.hypot(part["centroid"][0] - x, part["centroid"][1] - y)
                if d < best_d:
                    best, best_d = (recep, part), d
        return best

    def _nearest_stretch(self, inst: dict) -> dict:
        x, y = self.world.pose[:2]
        return min(split_long(inst, self.world.map.grid),
                   key=lambda i: math.hypot(i["centroid"][0] - x, i["centroid"][1] - y))

    # --- looking inside closed receptacles ---------------------------------------------
    def _stretches(self, recep: str, length: float = STRETCH) -> list[dict]:
        """The mapped instances of ``recep`` cut into stretches about ``length`` m long (a
        row of drawers is one instance; see :func:`split_long`)."""
        grid = self.world.map.grid
        return [part for i in self.world.map.instances(recep, min_prob=MIN_INSTANCE_PROB)
                for part in split_long(i, grid, length)]

    def look_inside(self, cls: str, avoid_placed: bool = False) -> Iterator[dict]:
        """Visit the mapped closed receptacles ``cls`` may be kept in and open each door
        or drawer there until it shows. Most likely first: a class's probability (the
        world's container prior) spread over its mapped stretches, so a lone fridge
        comes before one of seven cabinets; nearest first among equals. Returns found."""
        while (len(self.opened) < MAX_LOOK_INSIDE and self.search_failures < SEARCH_FAILURES
               and len(self.searched) < MAX_INSIDE_VISITS):
            nxt = self._next_to_search(cls)
            if nxt is None:
                return False
            recep, inst = nxt
            self.searched.append(tuple(inst["centroid"][:3]))
            self.world.event("look_inside", target=cls, receptacle=recep)
            yield from self.approach(inst, close=_low(inst), head_on=True)
            found = yield from self.open_each(inst, recep, cls, avoid_placed)
            if found:
                self.searched.pop()  # a second object may wait in there too
                return True
        return False

    def _next_to_search(self, cls: str) -> tuple[str, dict] | None:
        """The (receptacle class, stretch) most likely to hold ``cls`` not yet searched."""
        x, y = self.world.pose[:2]
        best, best_key = None, None
        for rank, (recep, weight) in enumerate(self.world.containers(cls).items()):
            stretches = self._stretches(recep)
            for inst in stretches:
                if any(math.dist(inst["centroid"][:3], s) <= 0.25 for s in self.searched):
                    continue
                key = (-weight / len(stretches), rank,
                       math.hypot(inst["centroid"][0] - x, inst["centroid"][1] - y))
                if best_key is None or key < best_key:
                    best, best_key = (recep, inst), key
        return best

    def open_each(self, inst: dict, recep: str, cls: str, avoid_placed: bool
                  ) -> Iterator[dict]:
        """Open the unopened ``recep`` parts in reach one by one (a chest's drawers are
        one mapped instance), closing each that does not hold ``cls``; the one that does
        stays open until the pickup. Returns found."""
        stand = self.world.pose[:2]  # where the approach brought it: in front
        failed = 0
        for _ in range(MAX_PARTS):
            if len(self.opened) >= MAX_LOOK_INSIDE:
                return False
            # back to the same view each time (a second view may have moved the agent):
            # the parts seen compare with those opened before
            back = yield from self.navigate(self._goal_disc(stand, radius=0.1))
            if back:
                yield from self.face(inst["centroid"])
            else:
                yield from self.approach(inst, close=_low(inst), head_on=True)
            fresh = [(k, xyz) for k, xyz in self._parts_in_view(recep)
                     if not any(_same_part(xyz, o) for o in self.opened)]
            if not fresh:
                return False
            k, xyz = fresh[0]
            self.opened.append(xyz)
            yield _act("OpenObject", self.world.percept.masks[k], recep)
            if not self.world.last_success:
                failed += 1  # each failed action counts toward the episode's limit
                self.search_failures += 1
                if failed >= MAX_FAILED_OPENS or self.search_failures >= SEARCH_FAILURES:
                    return False
                continue
            found = yield from self.seek_in_view(cls, avoid_placed, around=inst)
            if found:
                self.opened.remove(xyz)  # a second object may wait in there too
                self.left_open.append((recep, xyz))
                return True
            yield from self.close_opened(recep, near=xyz)
        return False

    def _parts_in_view(self, recep: str) -> list[tuple[int, tuple]]:
        out = []
        for k, _, _ in self.visible(recep):
            xyz = self._point(k)
            if xyz is not None:
                out.append((k, tuple(float(v) for v in xyz)))
        return out

    def seek_in_view(self, cls: str, avoid_placed: bool, around: dict | None = None
                     ) -> Iterator[dict]:
        """Bring a just-revealed ``cls`` into reach: tilt for it; walk up to it if the
        map has caught it farther away; else look again into the receptacle ``around``
        from a second vantage point (an open door may hide the inside from the first).
        Returns whether it is visible in reach."""
        seen = yield from self._look(cls, avoid_placed)
        if seen is True:
            return True
        if seen is None and around is not None and (yield from self.second_view(around)):
            seen = yield from self._look(cls, avoid_placed)
            if seen is True:
                return True
        if seen is None:
            return False
        yield from self.approach(seen, close=True)
        return bool(self.visible(cls, avoid_placed))

    def _look(self, cls: str, avoid_placed: bool) -> Iterator[dict]:
        """True when ``cls`` is in view and reach here (after tilting); else where it was
        seen farther away (an instance), or None."""
        if self.visible(cls, avoid_placed):
            return True
        found = yield from self.sweep(cls, avoid_placed)
        if found:
            return True
        return self.find(cls, avoid_placed) or self._seen_farther(cls, avoid_placed)

    def second_view(self, inst: dict) -> Iterator[dict]:
        """Walk to the part of the approach ring around ``inst`` farthest from here (at
        least ``SECOND_VIEW`` m away) and face it; returns whether it got there."""
        w = self.world
        ring = self._ring(inst, close=_low(inst))
        xs, ys = w.map.grid.centres
        x, y = w.pose[:2]
        ring &= np.hypot(xs - x, ys - y) >= SECOND_VIEW
        if not ring.any():
            return False
        front = ring & front_band(inst["bbox"], w.map.grid, self._front(inst))
        ring = on_lattice(front if front.any() else ring, w.map.grid)
        arrived = yield from self.navigate(ring)
        yield from self.face(inst["centroid"])
        return arrived

    def _seen_farther(self, cls: str, avoid_placed: bool = False,
                      min_prob: float = 0.0) -> dict | None:
        """A stand-in instance at the most likely ``cls`` proposal in view beyond reach
        (at least ``min_prob`` likely; seen too briefly or too small for the map to hold
        it yet, or read too far by the depth)."""
        for k, _, _ in self.world.percept.candidates(cls, min_prob=min_prob):
            xyz = self._point(k)
            if xyz is not None and not self._rejected_at(xyz, cls) \
                    and not (avoid_placed and self._excluded(xyz, cls)):
                i, j = self.world.map.grid.world_to_cell(xyz[0], xyz[1])
                return {"cells": np.array([[i, j]]), "centroid": tuple(xyz),
                        "bbox": (*xyz, *xyz)}
        return None

    def close_opened(self, recep: str, near: tuple | None = None) -> Iterator[dict]:
        """Close the open ``recep`` in view, if any is: of the parts near the point
        ``near`` where it was opened, the nearest to the camera first (an open drawer or
        door sticks out toward the agent), then the next (best effort: never raises)."""
        tried: list[tuple] = []
        for _ in range(3):
            parts = self._parts_in_view(recep)
            if not parts:
                found = yield from self.sweep(recep)
                if not found:
                    return
                parts = self._parts_in_view(recep)
            parts = [p for p in parts if not any(_same_part(p[1], t) for t in tried)]
            if not parts:
                return
            if near is not None:  # stable sort: the nearest to the camera first still
                parts.sort(key=lambda p: math.dist(p[1][:2], near[:2]) > SAME_SPOT)
            k, xyz = parts[0]
            tried.append(xyz)
            yield _act("CloseObject", self.world.percept.masks[k], recep)
            if self.world.last_success:
                return

    def _goal_disc(self, xy, radius: float = 0.5) -> np.ndarray:
        xs, ys = self.world.map.grid.centres
        return (np.hypot(xs - xy[0], ys - xy[1]) <= radius) & ~self.world.map.obstacle()

    def sweep(self, cls: str, avoid_placed: bool = False, inside=None) -> Iterator[dict]:
        """Tilt through the horizon range until ``cls`` is visible; returns success."""
        h = self.world.pose[3]
        for goal in (h + 15, h + 30, h - 15, h - 30):
            if not HORIZON_MIN <= goal <= HORIZON_MAX:
                continue
            for a in tilt_actions(self.world.pose[3], goal):
                yield _act(a)
            if self.visible(cls, avoid_placed, inside):
                return True
        return False

    def interact(self, action: str, cls: str, avoid_placed: bool = False,
                 inside: tuple | None = None, container: str | None = None) -> Iterator[dict]:
        """Act on a visible ``cls`` (only one ``inside`` a bbox, when given, e.g. the object
        just put into a sink); re-approach (the ``container``) when none is visible;
        raises SubgoalFailed."""
        # taking back what the agent put ``inside``: what lies there counts as visible
        # (:meth:`put_there`); an interaction nested in this one (opening a door on the
        # way) restores the outer one's setting
        outer, self.taking_back = self.taking_back, action == "PickupObject" and inside is not None
        try:
            yield from self._interact(action, cls, avoid_placed, inside, container)
        finally:
            self.taking_back = outer

    def _interact(self, action, cls, avoid_placed, inside, container) -> Iterator[dict]:
        tried: set = set()
        for attempt in range(4):
            cands = [c for c in self.visible(cls, avoid_placed, inside) if c[0] not in tried]
            if not cands:
                found = yield from self.sweep(cls, avoid_placed, inside)
                if not found and inside is not None:  # where the map saw it go
                    found = yield from self._face_mapped(cls, avoid_placed, inside)
                far = None if (found or inside is not None or avoid_placed) \
                    else self._seen_farther(cls)
                if far is not None:  # in view but out of reach (an open door's inside)
                    yield from self.approach(far, close=True)
                    found = bool(self.visible(cls))
                if not found:  # come closer (to the container it is in) and look again
                    yield from self.goto(container or cls, avoid_placed,
                                         close=attempt > 0 or inside is not None)
                    found = bool(self.visible(cls, avoid_placed, inside))
                    if not found and inside is not None:
                        found = yield from self.sweep(cls, avoid_placed, inside)
                    if not found and inside is not None and container is not None:
                        found = yield from self._view_again(cls, avoid_placed, inside, container)
                if not found and inside is not None:  # not seen in there: take any
                    inside = None
                    found = bool(self.visible(cls, avoid_placed))
                if not found:
                    raise SubgoalFailed("target_not_found", cls)
                tried.clear()
                continue
            k = cands[0][0]
            tried.add(k)
            at = self._point(k)
            yield _act(action, main_part(self.world.percept.masks[k]), cls)
            if self.world.last_success:
                self.last_target = None if at is None else tuple(float(v) for v in at)
                return
            if action in REJECTING and at is not None:  # not a cls there: look elsewhere
                self.rejected.append((cls, tuple(float(v) for v in at)))
        raise SubgoalFailed("interaction_failed", f"{action} {cls}")

    def put_there(self, cls: str, box: tuple) -> list[tuple[int, float, float]]:
        """Proposals in reach lying in ``box``, where the agent itself put a ``cls`` (into
        an appliance or a basin), that are object-sized and not certainly something else:
        ``(index, probability of cls, distance)``, likeliest first. The agent knows what it
        put there even when grounding does not recognise it there (a learned perception's
        small objects); a ``cls`` with zero probability is never taken."""
        p = self.world.percept
        out = []
        for c in p.candidates(cls, max_distance=REACH, min_ratio=0.0,
                              min_prob=PUT_THERE_MIN_PROB):
            if p.masks[c[0]].mean() > PUT_THERE_MAX_AREA:
                continue
            xyz = self._point(c[0])
            if xyz is not None and _in_box(xyz, box, 0.1) and not self._rejected_at(xyz, cls):
                out.append(c)
        return out

    def _nearest_mapped(self, cls: str, xy, within: tuple | None = None) -> dict | None:
        """The mapped instance of ``cls`` whose centroid is nearest ``xy`` (in the plane),
        of those whose centroid lies ``within`` a bbox when one is given; None if none."""
        insts = self.world.map.instances(cls, min_prob=MIN_INSTANCE_PROB)
        if within is not None:
            insts = [i for i in insts if _in_box(i["centroid"], within, 0.1)]
        return min(insts, key=lambda i: math.dist(i["centroid"][:2], xy), default=None)

    def _face_mapped(self, cls: str, avoid_placed: bool, inside: tuple) -> Iterator[dict]:
        """Turn and tilt toward the mapped instance of ``cls`` ``inside`` a bbox, walking
        up to it when that is not enough (an object put on a fridge's bottom shelf is
        below a sweep's tilts, or beyond reach from where the door was opened); returns
        whether it is then visible in there."""
        inst = self._nearest_mapped(cls, bbox_centre(inside), within=inside)
        if inst is None:
            return False
        yield from self.face(inst["centroid"])
        if not self.visible(cls, avoid_placed, inside):
            yield from self.approach(inst, close=True)
        return bool(self.visible(cls, avoid_placed, inside))

    def _view_again(self, cls: str, avoid_placed: bool, inside: tuple, container: str
                    ) -> Iterator[dict]:
        """Look for ``cls`` ``inside`` the ``container`` it was put in from a second
        vantage point on the container's ring (a basin's rim or a fridge door may hide it
        from the first); returns whether it is visible in there."""
        inst = self._nearest_mapped(container, bbox_centre(inside))
        if inst is None:
            return False
        if not (yield from self.second_view(inst)):
            return False
        if self.visible(cls, avoid_placed, inside):
            return True
        found = yield from self.sweep(cls, avoid_placed, inside)
        return found

    # --- subgoals ----------------------------------------------------------------------
    def _is_second_pick(self, sg) -> bool:
        return any(p["action"] == "PutObject" and p["target"] == sg["target"]
                   for p in self.program[:self.subgoal])

    def _sg_GotoLocation(self, sg) -> Iterator[dict]:
        nxt = self.program[self.subgoal + 1] if self.subgoal + 1 < len(self.program) else None
        avoid = nxt is not None and nxt["action"] == "PickupObject" and self._is_second_pick(nxt)
        basin = nxt is not None and nxt["action"] == "CleanObject"  # to see into the basin
        found = yield from self.goto(sg["target"], avoid_placed=avoid, close=basin, head_on=basin)
        other = SAME_WORD.get(sg["target"])
        if not found and other is not None:  # "the lamp" may be the other kind of lamp
            found = yield from self.goto(other, avoid_placed=avoid, close=basin, head_on=basin)
            if found:
                self.world.event("substituted", target=sg["target"], by=other)
                self._substitute(sg["target"], other)
        if not found:
            raise SubgoalFailed("target_not_found", sg["target"])

    def _substitute(self, old: str, new: str) -> None:
        """Read ``new`` for ``old`` in the rest of the program."""
        self.program = self.program[:self.subgoal] + [
            {k: (new if v == old else v) for k, v in sg.items()}
            for sg in self.program[self.subgoal:]]

    def _sg_PickupObject(self, sg) -> Iterator[dict]:
        yield from self.interact("PickupObject", sg["target"], self._is_second_pick(sg))
        while self.left_open:
            recep, xyz = self.left_open.pop()
            yield from self.close_opened(recep, near=xyz)

    def _sg_PutObject(self, sg) -> Iterator[dict]:
        recep = sg["receptacle"]
        yield from self.interact("PutObject", recep)
        box = self._put_spot(recep)  # the receptacle instance the put aimed at
        if box is not None:
            self.receptacle_xy[recep] = bbox_centre(box)
            self.placed_on.append((sg["target"], box))

    def _sg_OpenObject(self, sg) -> Iterator[dict]:
        yield from self.interact("OpenObject", sg["target"])

    def _sg_CloseObject(self, sg) -> Iterator[dict]:
        yield from self.interact("CloseObject", sg["target"])

    def _sg_ToggleObject(self, sg) -> Iterator[dict]:
        yield from self.interact("ToggleObjectOn", sg["target"])

    def _sg_SliceObject(self, sg) -> Iterator[dict]:
        yield from self.interact("SliceObject", sg["target"])
        if self.last_target is not None:  # its slices lie there: look for them there first
            self.receptacle_xy[f"{sg['target']}Sliced"] = self.last_target[:2]

    def _put_spot(self, recep: str) -> tuple | None:
        """The bbox of the mapped ``recep`` the last interaction (a put) aimed at: the one
        holding that point, else the nearest to it; a small box around the point when
        none is mapped."""
        if self.last_target is None:
            return None
        x, y, z = self.last_target
        insts = self.world.map.instances(recep, min_prob=MIN_INSTANCE_PROB)
        holding = [i for i in insts if _in_box(self.last_target, i["bbox"], 0.05)]
        if holding or insts:
            near = min(holding or insts, key=lambda i: math.dist(i["centroid"][:2], (x, y)))
            if math.dist(near["centroid"][:2], (x, y)) < 0.6:
                return near["bbox"]
        return (x - PUT_SPOT, y - PUT_SPOT, z - 1.0, x + PUT_SPOT, y + PUT_SPOT, z + 1.0)

    def _appliance(self, appliance: str, obj: str, toggle: bool) -> Iterator[dict]:
        yield from self.interact("OpenObject", appliance)
        yield from self.interact("PutObject", appliance)
        box = self._put_spot(appliance)
        yield from self.interact("CloseObject", appliance)
        if toggle:
            yield from self.interact("ToggleObjectOn", appliance)
            yield from self.interact("ToggleObjectOff", appliance)
        yield from self.interact("OpenObject", appliance)
        yield from self.interact("PickupObject", obj, inside=box, container=appliance)
        yield from self.interact("CloseObject", appliance)

    def _sg_HeatObject(self, sg) -> Iterator[dict]:
        yield from self._appliance("Microwave", sg["target"], toggle=True)

    def _sg_CoolObject(self, sg) -> Iterator[dict]:
        yield from self._appliance("Fridge", sg["target"], toggle=False)

    def _sg_CleanObject(self, sg) -> Iterator[dict]:
        yield from self.interact("PutObject", "SinkBasin")
        basin = self._put_spot("SinkBasin")
        if basin is not None:  # the faucet of this basin: the nearest one
            self.receptacle_xy["Faucet"] = bbox_centre(basin)
        found = yield from self.goto("Faucet")
        if not found:
            raise SubgoalFailed("target_not_found", "Faucet")
        yield from self.interact("ToggleObjectOn", "Faucet")
        yield from self.interact("ToggleObjectOff", "Faucet")
        found = yield from self.goto("SinkBasin")
        yield from self.interact("PickupObject", sg["target"], inside=basin,
                                 container="SinkBasin")
