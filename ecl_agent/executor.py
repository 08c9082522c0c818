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
  may be kept in (the world's container prior) are opened one by one, and closed again
  -- the one it came out of after the pickup.

A subgoal that cannot be completed ends the episode with ``Stop`` after logging an
event the harness's error analysis reads (``target_not_found``, ``interaction_failed``,
``navigation_failed``).
"""

from __future__ import annotations

import math
from typing import Iterator, Protocol

import numpy as np

from ecl_agent import navigation
from ecl_sim.actions import HORIZON_MAX, HORIZON_MIN, INTERACT_DISTANCE, LOOK_STEP
from ecl_sim.camera import CAMERA_HEIGHT
from ecl_sim.catalog import CATALOG

REACH = INTERACT_DISTANCE - 0.06  # metres: candidates beyond this are not tried
APPROACH = (0.4, 1.0)  # metres: ring of goal cells around a target instance
CLOSE_APPROACH = (0.2, 0.6)
HEAD_ON = 0.25  # metres: half-width of the band square in front of a receptacle
STRETCH = 0.6  # metres: a long receptacle is searched in stretches this long
SECOND_VIEW = 0.5  # metres: a second look into a receptacle is from at least this far aside
MAX_PARTS = 4  # doors or drawers opened per receptacle stretch
PUT_SPOT = 0.25  # metres: an object put down is looked for this close to where it went
MAX_NAV_STEPS = 120  # per navigation leg
MAX_SEARCH_LEGS = 12  # exploration legs per GotoLocation before giving up
MAX_LOOK_INSIDE = 10  # doors and drawers opened per episode to search inside
MIN_INSTANCE_PROB = 0.45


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

    def containers(self, cls: str) -> list[str]: ...  # closed receptacle classes to search

    def set_nav_goal(self, xy) -> None: ...


def _in_box(xyz, box, margin: float) -> bool:
    """Whether the point lies in the (xmin, ymin, zmin, xmax, ymax, zmax) box, grown by
    ``margin`` metres in x and y."""
    return (box[0] - margin <= xyz[0] <= box[3] + margin
            and box[1] - margin <= xyz[1] <= box[4] + margin)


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


def axis_band(xy, grid, half_width: float = HEAD_ON) -> np.ndarray:
    """BEV cells within ``half_width`` m of the x or y line through ``xy``."""
    xs, ys = grid.centres
    return (np.abs(xs - xy[0]) <= half_width) | (np.abs(ys - xy[1]) <= half_width)


class Executor:
    """Runs one program; ``run()`` yields action dicts until ``Stop``."""

    def __init__(self, world: World, program: list[dict], seed: int = 0):
        self.world = world
        self.program = program
        self.rng = np.random.default_rng(seed)
        self.subgoal = 0
        self.placed_on: list[tuple] = []  # bboxes of receptacles the goal object went to
        self.receptacle_xy: dict[str, tuple] = {}  # class -> where it was used last
        self.visited: list[tuple] = []  # exploration goals already reached or tried
        self.searched: list[tuple] = []  # receptacle instances visited to look inside
        self.opened: list[tuple] = []  # points of the doors and drawers opened to look
        self.left_open: list[str] = []  # receptacles the next pickup came out of
        self.gone: list[tuple] = []  # mapped objects found missing up close (moved)
        self.last_target: tuple | None = None  # where the last successful interaction aimed

    # --- driving -----------------------------------------------------------------------
    def run(self) -> Iterator[dict]:
        yield from self.look_around()
        try:
            for k, sg in enumerate(self.program):
                self.subgoal = k
                yield from getattr(self, f"_sg_{sg['action']}")(sg)
        except SubgoalFailed as e:
            self.world.event(e.event, target=e.target, subgoal=self.subgoal)
        self.subgoal = len(self.program)
        yield _act("Stop")

    def look_around(self) -> Iterator[dict]:
        for _ in range(4):
            yield _act("RotateLeft")

    # --- finding things ----------------------------------------------------------------
    def _excluded(self, xyz) -> bool:
        return any(_in_box(xyz, b, 0.05) for b in self.placed_on)

    def find(self, cls: str, avoid_placed: bool = False) -> dict | None:
        """The mapped instance of ``cls`` to go to: near where this class was used before,
        else the nearest to the agent."""
        insts = [i for i in self.world.map.instances(cls, min_prob=MIN_INSTANCE_PROB)
                 if all(math.dist(i["centroid"][:3], g) > 0.2 for g in self.gone)]
        if avoid_placed:
            insts = [i for i in insts if not self._excluded(i["centroid"])]
        if not insts:
            return None
        ref = self.receptacle_xy.get(cls, self.world.pose[:2])
        return min(insts, key=lambda i: math.hypot(i["centroid"][0] - ref[0],
                                                   i["centroid"][1] - ref[1]))

    def navigate(self, goal_mask: np.ndarray, stop_when=None) -> Iterator[dict]:
        """Walk toward ``goal_mask``; returns True on arrival, False when stuck or out of
        steps, or early (True) when ``stop_when()`` holds."""
        blocked = 0
        for _ in range(MAX_NAV_STEPS):
            if stop_when is not None and stop_when():
                return True
            try:
                action = self.world.plan_step(goal_mask)
            except Unreachable:
                return False
            if action is None:
                return True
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
        cands = self.world.percept.candidates(cls, max_distance=REACH)
        if inside is not None:
            def within(c):
                xyz = self._point(c[0])
                return xyz is not None and _in_box(xyz, inside, 0.1)
            cands = [c for c in cands if within(c)]
        if avoid_placed and self.placed_on:
            keep = []
            for c in cands:
                xyz = self._point(c[0])
                if xyz is None or not self._excluded(xyz):
                    keep.append(c)
            cands = keep
        return cands

    def _ring(self, inst: dict, close: bool) -> np.ndarray:
        """The free cells to stand on to reach a mapped instance (see :func:`approach_radii`)."""
        w = self.world
        return ring_mask(inst["cells"], w.map.grid, approach_radii(inst["bbox"][5], close),
                         w.map.obstacle())

    def _point(self, k: int):
        """World xyz of proposal ``k`` of the current frame (None without depth)."""
        return self.world.mask_point(self.world.percept.masks[k])

    def approach(self, inst: dict, close: bool = False, head_on: bool = False) -> Iterator[dict]:
        """Walk to the ring around a mapped instance and face it; returns arrival. With
        ``head_on``, only ring cells square in front of it (where a 90° heading looks
        straight at it, e.g. into an open fridge) are goals, when there are any."""
        w = self.world
        mask = self._ring(inst, close)
        if head_on:
            square = mask & axis_band(inst["centroid"], w.map.grid)
            mask = square if square.any() else mask
        w.set_nav_goal(inst["centroid"][:2])
        arrived = yield from self.navigate(mask)
        yield from self.face(inst["centroid"])
        return arrived

    def goto(self, cls: str, avoid_placed: bool = False, close: bool = False,
             head_on: bool = False) -> Iterator[dict]:
        """GotoLocation: returns True when an instance of ``cls`` is in view and in reach.
        Maps and explores first; when that finds nothing, looks inside closed
        receptacles."""
        w = self.world
        head_on = head_on or CATALOG[cls].openable  # to see into it (once open)
        for _ in range(MAX_SEARCH_LEGS):
            inst = self.find(cls, avoid_placed)
            if inst is not None:
                arrived = yield from self.approach(inst, close, head_on)
                if self.visible(cls, avoid_placed):
                    return True
                if arrived and close and CATALOG[cls].pickupable:
                    self.gone.append(tuple(inst["centroid"][:3]))  # moved away since mapped
                if arrived:
                    close = True  # there, but not in reach: come closer next time
                continue
            goal = w.search_goal(cls, self.rng, self.visited)
            if goal is None:
                break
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
        found = yield from self.look_inside(cls, avoid_placed)
        return found

    # --- looking inside closed receptacles ---------------------------------------------
    def _unsearched(self, recep: str) -> list[dict]:
        """Stretches of the mapped instances of ``recep`` (a row of drawers is one
        instance; see :func:`split_long`) not visited to look inside, nearest first."""
        x, y = self.world.pose[:2]
        grid = self.world.map.grid
        insts = [part for i in self.world.map.instances(recep, min_prob=MIN_INSTANCE_PROB)
                 for part in split_long(i, grid)
                 if all(math.dist(part["centroid"][:3], s) > 0.25 for s in self.searched)]
        return sorted(insts, key=lambda i: math.hypot(i["centroid"][0] - x, i["centroid"][1] - y))

    def look_inside(self, cls: str, avoid_placed: bool = False) -> Iterator[dict]:
        """Visit the mapped closed receptacles ``cls`` may be kept in (the container
        prior's order, nearest first) and open each door or drawer there until it shows.
        Returns found."""
        for recep in self.world.containers(cls):
            for inst in self._unsearched(recep):
                if len(self.opened) >= MAX_LOOK_INSIDE:
                    return False
                self.searched.append(tuple(inst["centroid"][:3]))
                self.world.event("look_inside", target=cls, receptacle=recep)
                yield from self.approach(inst, close=True, head_on=True)
                found = yield from self.open_each(inst, recep, cls, avoid_placed)
                if found:
                    self.searched.pop()  # a second object may wait in there too
                    return True
        return False

    def open_each(self, inst: dict, recep: str, cls: str, avoid_placed: bool
                  ) -> Iterator[dict]:
        """Open the unopened ``recep`` parts in reach one by one (a chest's drawers are
        one mapped instance), closing each that does not hold ``cls``; the one that does
        stays open until the pickup. Returns found."""
        for _ in range(MAX_PARTS):
            if len(self.opened) >= MAX_LOOK_INSIDE:
                return False
            yield from self.face(inst["centroid"])  # the same view each time: parts compare
            fresh = [(k, xyz) for k, xyz in self._parts_in_view(recep)
                     if not any(_same_part(xyz, o) for o in self.opened)]
            if not fresh:
                return False
            k, xyz = fresh[0]
            self.opened.append(xyz)
            yield _act("OpenObject", self.world.percept.masks[k], recep)
            if not self.world.last_success:
                continue
            found = yield from self.seek_in_view(cls, avoid_placed, around=inst)
            if found:
                self.opened.remove(xyz)  # a second object may wait in there too
                self.left_open.append(recep)
                return True
            yield from self.close_opened(recep)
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
        return self.find(cls, avoid_placed) or self._seen_farther(cls)

    def second_view(self, inst: dict) -> Iterator[dict]:
        """Walk to the part of the approach ring around ``inst`` farthest from here (at
        least ``SECOND_VIEW`` m away) and face it; returns whether it got there."""
        w = self.world
        ring = self._ring(inst, close=True)
        xs, ys = w.map.grid.centres
        x, y = w.pose[:2]
        ring &= np.hypot(xs - x, ys - y) >= SECOND_VIEW
        if not ring.any():
            return False
        arrived = yield from self.navigate(ring)
        yield from self.face(inst["centroid"])
        return arrived

    def _seen_farther(self, cls: str) -> dict | None:
        """A stand-in instance at the most likely ``cls`` proposal in view beyond reach
        (seen too briefly or too small for the map to hold it yet)."""
        for k, _, _ in self.world.percept.candidates(cls):
            xyz = self._point(k)
            if xyz is not None:
                i, j = self.world.map.grid.world_to_cell(xyz[0], xyz[1])
                return {"cells": np.array([[i, j]]), "centroid": tuple(xyz),
                        "bbox": (*xyz, *xyz)}
        return None

    def close_opened(self, recep: str) -> Iterator[dict]:
        """Close the open ``recep`` in view, if any is (best effort: never raises)."""
        for _ in range(2):
            cands = self.visible(recep)
            if not cands:
                found = yield from self.sweep(recep)
                if not found:
                    return
                cands = self.visible(recep)
            yield _act("CloseObject", self.world.percept.masks[cands[0][0]], recep)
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
        tried: set = set()
        for attempt in range(4):
            cands = [c for c in self.visible(cls, avoid_placed, inside) if c[0] not in tried]
            if not cands:
                found = yield from self.sweep(cls, avoid_placed, inside)
                if not found:  # come closer (to the container it is in) and look again
                    yield from self.goto(container or cls, avoid_placed,
                                         close=attempt > 0 or inside is not None)
                    found = bool(self.visible(cls, avoid_placed, inside))
                    if not found and inside is not None:
                        found = yield from self.sweep(cls, avoid_placed, inside)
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
            yield _act(action, self.world.percept.masks[k], cls)
            if self.world.last_success:
                self.last_target = None if at is None else tuple(float(v) for v in at)
                return
        raise SubgoalFailed("interaction_failed", f"{action} {cls}")

    # --- subgoals ----------------------------------------------------------------------
    def _is_second_pick(self, sg) -> bool:
        return any(p["action"] == "PutObject" and p["target"] == sg["target"]
                   for p in self.program[:self.subgoal])

    def _sg_GotoLocation(self, sg) -> Iterator[dict]:
        nxt = self.program[self.subgoal + 1] if self.subgoal + 1 < len(self.program) else None
        avoid = nxt is not None and nxt["action"] == "PickupObject" and self._is_second_pick(nxt)
        basin = nxt is not None and nxt["action"] == "CleanObject"  # to see into the basin
        found = yield from self.goto(sg["target"], avoid_placed=avoid, close=basin, head_on=basin)
        if not found:
            raise SubgoalFailed("target_not_found", sg["target"])

    def _sg_PickupObject(self, sg) -> Iterator[dict]:
        yield from self.interact("PickupObject", sg["target"], self._is_second_pick(sg))
        while self.left_open:
            yield from self.close_opened(self.left_open.pop())

    def _sg_PutObject(self, sg) -> Iterator[dict]:
        recep = sg["receptacle"]
        yield from self.interact("PutObject", recep)
        self._remember(recep)

    def _remember(self, recep: str) -> None:
        inst = self.find(recep)
        if inst is not None:
            self.receptacle_xy[recep] = inst["centroid"][:2]
            self.placed_on.append(inst["bbox"])

    def _sg_OpenObject(self, sg) -> Iterator[dict]:
        yield from self.interact("OpenObject", sg["target"])

    def _sg_CloseObject(self, sg) -> Iterator[dict]:
        yield from self.interact("CloseObject", sg["target"])

    def _sg_ToggleObject(self, sg) -> Iterator[dict]:
        yield from self.interact("ToggleObjectOn", sg["target"])

    def _sg_SliceObject(self, sg) -> Iterator[dict]:
        yield from self.interact("SliceObject", sg["target"])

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
            self.receptacle_xy["Faucet"] = ((basin[0] + basin[3]) / 2, (basin[1] + basin[4]) / 2)
        found = yield from self.goto("Faucet")
        if not found:
            raise SubgoalFailed("target_not_found", "Faucet")
        yield from self.interact("ToggleObjectOn", "Faucet")
        yield from self.interact("ToggleObjectOff", "Faucet")
        found = yield from self.goto("SinkBasin")
        yield from self.interact("PickupObject", sg["target"], inside=basin,
                                 container="SinkBasin")
