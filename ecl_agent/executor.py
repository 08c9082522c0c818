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

REACH = INTERACT_DISTANCE - 0.06  # metres: candidates beyond this are not tried
APPROACH = (0.4, 1.0)  # metres: ring of goal cells around a target instance
CLOSE_APPROACH = (0.2, 0.6)
MAX_NAV_STEPS = 120  # per navigation leg
MAX_SEARCH_LEGS = 12  # exploration legs per GotoLocation before giving up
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
        insts = self.world.map.instances(cls, min_prob=MIN_INSTANCE_PROB)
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
                xyz = self.world.mask_point(self.world.percept.masks[c[0]])
                return xyz is not None and _in_box(xyz, inside, 0.1)
            cands = [c for c in cands if within(c)]
        if avoid_placed and self.placed_on:
            keep = []
            for c in cands:
                xyz = self.world.mask_point(self.world.percept.masks[c[0]])
                if xyz is None or not self._excluded(xyz):
                    keep.append(c)
            cands = keep
        return cands

    def goto(self, cls: str, avoid_placed: bool = False, close: bool = False) -> Iterator[dict]:
        """GotoLocation: returns True when an instance of ``cls`` is in view and in reach."""
        w = self.world
        for _ in range(MAX_SEARCH_LEGS):
            inst = self.find(cls, avoid_placed)
            if inst is not None:
                mask = ring_mask(inst["cells"], w.map.grid, approach_radii(inst["bbox"][5], close),
                                 w.map.obstacle())
                w.set_nav_goal(inst["centroid"][:2])
                arrived = yield from self.navigate(mask)
                yield from self.face(inst["centroid"])
                if self.visible(cls, avoid_placed):
                    return True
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
        return bool(self.visible(cls, avoid_placed))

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
                if not found:
                    yield from self.goto(container or cls, avoid_placed, close=attempt > 0)
                    found = bool(self.visible(cls, avoid_placed, inside))
                if not found and inside is not None:  # not seen in there: take any
                    inside = None
                    found = bool(self.visible(cls, avoid_placed))
                if not found:
                    raise SubgoalFailed("target_not_found", cls)
                tried.clear()
                continue
            k = cands[0][0]
            tried.add(k)
            yield _act(action, self.world.percept.masks[k], cls)
            if self.world.last_success:
                return
        raise SubgoalFailed("interaction_failed", f"{action} {cls}")

    # --- subgoals ----------------------------------------------------------------------
    def _is_second_pick(self, sg) -> bool:
        return any(p["action"] == "PutObject" and p["target"] == sg["target"]
                   for p in self.program[:self.subgoal])

    def _sg_GotoLocation(self, sg) -> Iterator[dict]:
        nxt = self.program[self.subgoal + 1] if self.subgoal + 1 < len(self.program) else None
        avoid = nxt is not None and nxt["action"] == "PickupObject" and self._is_second_pick(nxt)
        found = yield from self.goto(sg["target"], avoid_placed=avoid)
        if not found:
            raise SubgoalFailed("target_not_found", sg["target"])

    def _sg_PickupObject(self, sg) -> Iterator[dict]:
        yield from self.interact("PickupObject", sg["target"], self._is_second_pick(sg))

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

    def _appliance(self, appliance: str, obj: str, toggle: bool) -> Iterator[dict]:
        box = self._box_of(appliance)
        yield from self.interact("OpenObject", appliance)
        yield from self.interact("PutObject", appliance)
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

    def _box_of(self, cls: str) -> tuple | None:
        """The bbox of the mapped instance of ``cls`` nearest the agent (where it acts)."""
        inst = self.find(cls)
        return None if inst is None else inst["bbox"]

    def _sg_CleanObject(self, sg) -> Iterator[dict]:
        basin = self._box_of("SinkBasin")
        yield from self.interact("PutObject", "SinkBasin")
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
