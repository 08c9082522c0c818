"""The scripted expert: privileged planning from a task to low-level actions.

The expert follows the task's high-level program (:func:`ecl_sim.programs.build_program`,
ALFRED's ``high_pddl``) and binds each class in it to a concrete instance with
ground truth: the nearest eligible apple, the nearest counter. Each subgoal
becomes low-level actions: shortest paths on the navigable grid
(:mod:`ecl_sim.planner`) to a pose from which the target is visible and within
reach (checked by rendering the candidate view), then interactions whose masks
are the target's ground-truth instance mask. Receptacles it opens to fetch
something it closes again.

The expert is a generator driven by its caller (:func:`run_expert` or the
evaluation harness): it yields an action dict and receives the ``info`` of the
resulting step. Anything it cannot do raises :class:`ExpertFailure` with a short
reason, which dataset generation counts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from ecl_sim.actions import HORIZON_MAX, HORIZON_MIN, INTERACT_DISTANCE, LOOK_STEP, PLANNING_REACH
from ecl_sim.camera import CameraPose
from ecl_sim.catalog import CATALOG
from ecl_sim.fit import footprint_at
from ecl_sim.geometry import point_rect_distance
from ecl_sim.planner import actions_to, heading, look_actions, search
from ecl_sim.programs import build_program
from ecl_sim.tasks import STATE_CHANGES, knife_class, validate_task

MIN_PIXELS_300 = 12  # pixels of the target needed in a 300 x 300 view (scaled by area)
MAX_CANDIDATES = 40
# When no pose within PLANNING_REACH sees a target (an object deep in a low, open drawer:
# the camera is 1.5 m up), plan with nearly the whole interaction range instead.
FALLBACK_REACH = INTERACT_DISTANCE - 0.02
SPOT_REACH = INTERACT_DISTANCE - 0.05  # camera to a free spot the expert puts into


class ExpertFailure(RuntimeError):
    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


class Expert:
    """Plans and acts for one task in one loaded :class:`~ecl_sim.sim.Simulator`."""

    def __init__(self, sim, task: dict):
        self.sim = sim
        self.task = validate_task(task)
        knife = knife_class(sim.spec)
        self.program = build_program(self.task, knife=knife or "Knife")
        self.subgoal = 0  # index of the high-level subgoal being executed
        self.bound: dict[str, str] = {}
        self.delivered: list[str] = []
        self.opened: list[str] = []
        self.put_poses: dict[str, tuple] = {}  # object -> agent pose when it was put down

    # --- driving ------------------------------------------------------------------------
    def actions(self) -> Iterator[dict]:
        """Yield action dicts; expects the step's ``info`` to be sent back after each."""
        for k, sg in enumerate(self.program):
            self.subgoal = k
            yield from getattr(self, f"_sg_{sg['action']}")(sg, k)
        self.subgoal = len(self.program)
        yield from self._act("Stop")

    def _act(self, name: str, target: str | None = None):
        act: dict = {"action": name}
        if target is not None:
            act["mask"] = self._mask(target)
        held = self.sim.held
        info = yield act
        if name == "PutObject" and info and info["success"] and held is not None:
            a = self.sim.agent
            self.put_poses[held] = (a.x, a.y, a.yaw, a.horizon)
        if info is None:
            raise ExpertFailure("driver error", "no step info was sent back")
        if not info["success"]:
            raise ExpertFailure(f"{name} failed", f"{info['error']} (target {target})")
        return info

    def _mask(self, thing_id: str) -> np.ndarray:
        return self.sim.instance_mask(thing_id)

    # --- binding classes to instances ---------------------------------------------------
    def _live(self, cls: str) -> list[str]:
        return [i for i, s in self.sim.states.items() if s.cls == cls and not s.sliced]

    def _nearest(self, ids: list[str]) -> list[str]:
        a = self.sim.agent
        def d(i):
            lo, hi = self.sim.world.aabb(i)
            return point_rect_distance(a.x, a.y, 1.5, lo, hi)
        return sorted(ids, key=lambda i: (d(i), i))

    def _pick_candidates(self, cls: str) -> list[str]:
        t = self.task
        ids = self._live(cls)
        if cls == self._goal_cls() and t["object_sliced"]:
            whole = self.bound.get(t["object_target"])
            ids = [i for i in ids if self.sim.states[i].slice_of == whole
                   and i not in self.delivered]
            ids = [i for i in ids if self._fits_destinations(i)] or ids  # slices differ
        elif cls == t["object_target"]:
            parent_cls = t["parent_target"]
            def placed(i):
                par = self.sim.states[i].parent
                return par is not None and self.sim.states[par].cls == parent_cls
            ids = [i for i in ids if i not in self.delivered and
                   not (t["task_type"] in ("pick_and_place_simple", "pick_two_obj_and_place")
                        and placed(i))]
            fitting = [i for i in ids if self._fits_destinations(i)]
            ids = fitting or ids
        elif cls == t.get("mrecep_target") and cls in self.bound:
            return [self.bound[cls]]
        return self._nearest(ids)

    def _fits_destinations(self, obj: str) -> bool:
        """Does ``obj`` fit in free space of every place the task must put it? For the
        first of two_obj's objects: together with some partner still to deliver."""
        t = self.task
        dests = [STATE_CHANGES[t["task_type"]][2]] if t["task_type"] in STATE_CHANGES else []
        dests += [c for c in (t["mrecep_target"] or t["parent_target"],) if c]
        size = self.sim.spec_of(obj).size
        return all(any(self._has_room(r, obj, size, c == t["parent_target"])
                       for r in self._live(c)) for c in dests)

    def _has_room(self, recep: str, obj: str, size, parent: bool) -> bool:
        """Room in ``recep`` for ``obj`` (of ``size``), and, when two_obj's first object
        goes into the ``parent``, for a partner next to it."""
        first = (parent and self.task["task_type"] == "pick_two_obj_and_place"
                 and not self.delivered)
        if not first:
            return self.sim.has_room(recep, [size], exclude=(obj,))
        return any(self.sim.has_room(recep, [size, self.sim.spec_of(p).size],
                                     exclude=(obj, p)) for p in self._partners(obj))

    def _partners(self, obj: str) -> list[str]:
        """The target objects that could be delivered together with ``obj``."""
        t = self.task
        if t["object_sliced"]:
            whole = self.bound.get(t["object_target"])
            return [i for i in self._live(self._goal_cls())
                    if i != obj and self.sim.states[i].slice_of == whole]
        parent = t["parent_target"]
        return [i for i in self._live(t["object_target"]) if i != obj
                and not (self.sim.states[i].parent is not None
                         and self.sim.states[self.sim.states[i].parent].cls == parent)]

    def _goal_cls(self) -> str | None:
        t = self.task
        cls = t["object_target"]
        return CATALOG[cls].slices_into if t["object_sliced"] else cls

    def _receptacle(self, cls: str) -> str:
        """The instance of ``cls`` to use: bound before, else the nearest that can take
        what the agent holds (when it accepts it), else the nearest."""
        if cls in self.bound:
            return self.bound[cls]
        ids = self._nearest(self._live(cls))
        if not ids:
            raise ExpertFailure("missing receptacle", cls)
        held = self.sim.held
        if held is not None and self.sim.states[held].cls in CATALOG[cls].accepts:
            roomy = [i for i in ids if self._has_room(i, held, self.sim.held_size(),
                                                      cls == self.task["parent_target"])]
            if not roomy:
                raise ExpertFailure("no room", f"no {cls} has room for {held}")
            ids = roomy
        self.bound[cls] = ids[0]
        return ids[0]

    def _target_of(self, sg: dict) -> str:
        """The instance a subgoal acts on (binding it if needed)."""
        action, cls = sg["action"], sg.get("receptacle") or sg["target"]
        if action == "PickupObject":
            cands = self._pick_candidates(sg["target"])
            if not cands:
                raise ExpertFailure("no object to pick up", sg["target"])
            return cands[0]
        if action in ("SliceObject", "HeatObject", "CoolObject", "CleanObject"):
            if action == "SliceObject":
                if sg["target"] in self.bound:
                    return self.bound[sg["target"]]
                ids = self._nearest(self._live(sg["target"]))
                if not ids:
                    raise ExpertFailure("no object to slice", sg["target"])
                self.bound[sg["target"]] = ids[0]
                return ids[0]
            appliance = {"HeatObject": "Microwave", "CoolObject": "Fridge",
                         "CleanObject": "SinkBasin"}[action]
            return self._receptacle(appliance)
        return self._receptacle(cls)

    # --- subgoals -----------------------------------------------------------------------
    def _next_target(self, k: int) -> str:
        nxt = self.program[k + 1] if k + 1 < len(self.program) else None
        if nxt is None:
            raise ExpertFailure("bad program", "GotoLocation at the end")
        return self._target_of(nxt)

    def _sg_GotoLocation(self, sg, k):
        target = self._next_target(k)
        yield from self._goto(self._closed_holder(target) or target)

    def _closed_holder(self, thing_id: str) -> str | None:
        """The closed door or drawer an object is behind, if any."""
        parent = self.sim.states[thing_id].parent
        if parent is not None and CATALOG[self.sim.states[parent].cls].openable \
                and not self.sim.is_open(parent):
            return parent
        return None

    def _sg_PickupObject(self, sg, k):
        cands = self._pick_candidates(sg["target"])
        for attempt, target in enumerate(cands[:3]):
            try:
                yield from self._pickup(target)
                self.bound[sg["target"]] = target
                return
            except ExpertFailure as e:
                if attempt == min(2, len(cands) - 1) or self.sim.held is not None:
                    raise
                if e.reason not in ("not visible", "unreachable"):
                    raise
        raise ExpertFailure("no object to pick up", sg["target"])

    def _pickup(self, target: str):
        parent = self._closed_holder(target)
        closed = parent is not None
        if closed:
            yield from self._goto(parent)
            yield from self._act("OpenObject", parent)
        yield from self._goto(target)
        holder = self.sim.states[target].parent
        yield from self._act("PickupObject", target)
        if not closed and holder in self.opened:  # opened earlier (to slice): close it now
            self.opened.remove(holder)
            parent, closed = holder, True
        if closed:
            yield from self._goto(parent)
            yield from self._act("CloseObject", parent)

    def _sg_PutObject(self, sg, k):
        recep = self._receptacle(sg["receptacle"])
        yield from self._goto_put(recep)
        held = self.sim.held
        yield from self._act("PutObject", recep)
        if sg["target"] == self.task["object_target"] or sg["target"] == self._goal_cls():
            self.delivered.append(held)
        if sg["receptacle"] == self.task.get("mrecep_target"):
            self.bound[sg["receptacle"]] = recep

    def _sg_OpenObject(self, sg, k):
        target = self._receptacle(sg["target"])
        yield from self._goto(target)
        if not self.sim.is_open(target):
            yield from self._act("OpenObject", target)

    def _sg_CloseObject(self, sg, k):
        target = self._receptacle(sg["target"])
        yield from self._goto(target)
        if self.sim.is_open(target):
            yield from self._act("CloseObject", target)

    def _sg_ToggleObject(self, sg, k):
        target = self._receptacle(sg["target"])
        yield from self._goto(target)
        yield from self._act("ToggleObjectOn", target)

    def _sg_SliceObject(self, sg, k):
        target = self._target_of(sg)
        holder = self._closed_holder(target)
        if holder is not None:  # slice it where it is; close the door after taking a slice
            yield from self._goto(holder)
            yield from self._act("OpenObject", holder)
            self.opened.append(holder)
        yield from self._goto(target)
        yield from self._act("SliceObject", target)
        self.bound[sg["target"]] = target

    def _sg_HeatObject(self, sg, k):
        yield from self._appliance_cycle(self._receptacle("Microwave"), toggle=True)

    def _sg_CoolObject(self, sg, k):
        yield from self._appliance_cycle(self._receptacle("Fridge"), toggle=False)

    def _appliance_cycle(self, appliance: str, toggle: bool):
        held = self.sim.held
        yield from self._goto(appliance)
        if not self.sim.is_open(appliance):
            yield from self._act("OpenObject", appliance)
        yield from self._goto_put(appliance)  # the door is open: now free spots can be seen
        yield from self._act("PutObject", appliance)
        yield from self._act("CloseObject", appliance)
        if toggle:
            yield from self._act("ToggleObjectOn", appliance)
            yield from self._act("ToggleObjectOff", appliance)
        yield from self._act("OpenObject", appliance)
        yield from self._goto(held)
        yield from self._act("PickupObject", held)
        yield from self._goto(appliance)
        yield from self._act("CloseObject", appliance)

    def _sg_CleanObject(self, sg, k):
        basin = self._receptacle("SinkBasin")
        faucets = self.sim.faucets_of(basin)
        if not faucets:
            raise ExpertFailure("missing receptacle", "Faucet")
        held = self.sim.held
        yield from self._goto_put(basin)
        yield from self._act("PutObject", basin)
        yield from self._goto(faucets[0])
        yield from self._act("ToggleObjectOn", faucets[0])
        yield from self._act("ToggleObjectOff", faucets[0])
        yield from self._goto(held)
        yield from self._act("PickupObject", held)

    # --- navigation ---------------------------------------------------------------------
    def _goto(self, target: str):
        """Walk to a pose from which ``target`` is interactable (if it is not already)."""
        if interactable(self.sim, target):
            return
        accept = None
        if self._can_put_in(target) and not self._closed(target):
            accept = _sees_free_spot(self.sim, target)
        yield from self._navigate(target, accept)

    def _goto_put(self, recep: str):
        """Walk to a pose from which ``recep`` is interactable *and* a free spot for the held
        object is in view and within reach, so PutObject leaves it where it can be fetched
        again. Falls back to :meth:`_goto` when no reachable pose sees a free spot."""
        sim = self.sim
        accept = _sees_free_spot(sim, recep)
        if interactable(sim, recep) and accept(sim.agent.camera(), sim.last_view):
            return
        plan = plan_to(sim, recep, accept=accept) or plan_to(sim, recep, FALLBACK_REACH, accept)
        if plan is None:
            yield from self._goto(recep)
            return
        yield from self._walk(plan, recep)

    def _navigate(self, target: str, accept=None):
        plan = None
        if accept is not None:
            plan = plan_to(self.sim, target, accept=accept)
        plan = plan or plan_to(self.sim, target)
        if plan is None and target in self.put_poses:  # back to where it was put down
            plan = plan_to_pose(self.sim, self.put_poses[target])
        if plan is None:  # e.g. deep in a low drawer: use the whole interaction range
            plan = plan_to(self.sim, target, reach=FALLBACK_REACH)
        if plan is None:
            raise ExpertFailure("not visible", f"no reachable pose sees {target}")
        yield from self._walk(plan, target)

    def _walk(self, plan: list[str], target: str):
        for action in plan:
            yield from self._act(action)
        if not interactable(self.sim, target):
            raise ExpertFailure("not visible", f"{target} not interactable after navigating")

    def _can_put_in(self, target: str) -> bool:
        held = self.sim.held
        return held is not None and \
            self.sim.states[held].cls in CATALOG[self.sim.states[target].cls].accepts

    def _closed(self, target: str) -> bool:
        """A closed openable: nothing inside can be seen, so free spots cannot be either."""
        return CATALOG[self.sim.states[target].cls].openable and not self.sim.is_open(target)


def min_pixels(sim) -> int:
    return max(1, round(MIN_PIXELS_300 * sim.width * sim.height / 300 ** 2))


def interactable(sim, target: str) -> bool:
    """Is ``target`` in the last observation with enough pixels, and within reach?"""
    pixels = int(sim.instance_mask(target).sum())
    return pixels >= min_pixels(sim) and sim.distance_to(target) <= INTERACT_DISTANCE


def _free_cells(sim) -> np.ndarray:
    """Navigable cells, minus those blocked by open doors and drawers."""
    grid = sim.grid
    free = grid.free.copy()
    doors = sim.door_rects()  # computed once, not per cell
    for i, j in zip(*np.nonzero(free)):
        x, y = grid.point(i, j)
        if sim.door_blocks(x, y, doors):
            free[i, j] = False
    return free


class SpotTest:
    """A pose test for putting: some free spot in ``target`` is in view and within reach.

    ``could_see(pose)`` is the cheap, geometric half (a spot within reach projects into
    the image); calling the test with the rendered ``view`` also checks that the spot
    itself shows (nothing hides it). Planning uses the cheap half to spend its
    renders only on poses that could pass.
    """

    def __init__(self, sim, target: str):
        self.sim, self.target = sim, target
        spots = sim.put_spots(target)
        size = sim.held_size()
        self.spots = np.array([pos for pos, _ in spots], dtype=float).reshape(-1, 3)
        # The boxes of the held object put at each spot: reach is measured to them.
        boxes = [(footprint_at(*pos[:2], yaw, size), pos[2]) for pos, yaw in spots]
        self.lo = np.array([(r[0], r[1], z) for r, z in boxes], dtype=float).reshape(-1, 3)
        self.hi = np.array([(r[2], r[3], z + size[2]) for r, z in boxes],
                           dtype=float).reshape(-1, 3)

    def _candidates(self, pose: CameraPose) -> np.ndarray:
        cam = pose.position
        gap = np.maximum(np.maximum(self.lo - cam, cam - self.hi), 0.0)
        spots = self.spots[np.linalg.norm(gap, axis=1) <= SPOT_REACH]
        return spots[self.sim.in_image(spots, pose)] if len(spots) else spots

    def could_see(self, pose: CameraPose) -> bool:
        return len(self._candidates(pose)) > 0

    def __call__(self, pose: CameraPose, view) -> bool:
        return any(self.sim.sees_point(self.target, s, pose, view)
                   for s in self._candidates(pose))


def _sees_free_spot(sim, target: str) -> SpotTest:
    return SpotTest(sim, target)


def _search_from_agent(sim, also_free=None):
    """BFS over (cell, heading) from the agent's pose; its own cell (and ``also_free``)
    count as free even if an open door now overlaps them."""
    a = sim.agent
    start_ij = sim.grid.index(a.x, a.y)
    free = _free_cells(sim)
    free[start_ij] = True
    if also_free is not None:
        free[also_free] = True
    return search((*start_ij, heading(a.yaw)), free)


def plan_to(sim, target: str, reach: float = PLANNING_REACH, accept=None) -> list[str] | None:
    """The shortest action sequence to a pose from which ``target`` is interactable.

    Candidate poses (cell, heading, horizon) within reach are ranked by path length
    and checked by rendering the view; None if no reachable pose sees the target.
    ``accept(pose, view)`` adds a test of the rendered view; when it also offers a
    cheap ``could_see(pose)`` (:class:`SpotTest`), poses failing that are never
    rendered and do not count against :data:`MAX_CANDIDATES`.
    """
    grid = sim.grid
    a = sim.agent
    dist, parent = _search_from_agent(sim)
    lo, hi = sim.world.aabb(target)
    center = (lo + hi) / 2
    cands = []
    for (i, j, k), d in dist.items():
        x, y = grid.point(i, j)
        if point_rect_distance(x, y, 1.5, lo, hi) > reach:
            continue
        bearing = math.degrees(math.atan2(center[1] - y, center[0] - x))
        off = abs((bearing - 90 * k + 180) % 360 - 180)
        if off > 50:
            continue
        h = _horizon_to(x, y, center)
        cost = d + abs(h - a.horizon) / LOOK_STEP + off / 90.0
        cands.append((cost, (i, j, k), h))
    cands.sort(key=lambda c: (c[0], c[1]))
    idx = sim.instance_ids.index(target)
    could_see = getattr(accept, "could_see", None)
    if could_see is not None:  # spend the render budget on poses that could pass
        cands = [c for c in cands if any(could_see(pose) for pose in _poses(grid, *c[1:]))]
    for _, state, h in cands[:MAX_CANDIDATES]:
        for pose in _poses(grid, state, h):
            if could_see is not None and not could_see(pose):
                continue
            view = sim.view_from(pose)
            if int((view[0] == idx).sum()) >= min_pixels(sim) and (accept is None
                                                                   or accept(pose, view)):
                return actions_to(state, parent) + look_actions(a.horizon, pose.horizon)
    return None


def _poses(grid, state, h: float) -> list[CameraPose]:
    """The views tried from a candidate (cell, heading): its horizon, then up to two
    steps up or down."""
    x, y = grid.point(state[0], state[1])
    return [CameraPose(x, y, 90.0 * state[2], h + dh)
            for dh in (0.0, LOOK_STEP, -LOOK_STEP, 2 * LOOK_STEP, -2 * LOOK_STEP)
            if HORIZON_MIN <= h + dh <= HORIZON_MAX]


def plan_to_pose(sim, pose: tuple) -> list[str] | None:
    """The shortest action sequence to an exact (x, y, yaw, horizon) pose."""
    goal_ij = sim.grid.index(pose[0], pose[1])
    if goal_ij is None:
        return None
    dist, parent = _search_from_agent(sim, also_free=goal_ij)
    goal = (*goal_ij, heading(pose[2]))
    if goal not in dist:
        return None
    return actions_to(goal, parent) + look_actions(sim.agent.horizon, pose[3])


def _horizon_to(x: float, y: float, center) -> float:
    """The 15-degree horizon step that best centres a point in view."""
    horiz = math.hypot(center[0] - x, center[1] - y)
    angle = math.degrees(math.atan2(1.5 - center[2], max(horiz, 1e-3)))
    snapped = LOOK_STEP * round(angle / LOOK_STEP)
    return float(min(max(snapped, HORIZON_MIN), HORIZON_MAX))


def run_expert(env, task: dict, on_step: Callable | None = None) -> dict:
    """Drive the expert in an env already reset with ``task``; returns a summary.

    ``on_step(action, obs, info, subgoal_index)`` is called after every step.
    """
    expert = Expert(env.unwrapped.sim, task)
    gen = expert.actions()
    info = None
    steps = 0
    try:
        action = next(gen)
        while True:
            sg = expert.subgoal
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            if on_step:
                on_step(action, obs, info, sg)
            if terminated or truncated:
                if action["action"] != "Stop":
                    raise ExpertFailure("episode limit", f"after {steps} steps")
                break
            action = gen.send(info)
    except StopIteration:
        pass
    met, total = info["privileged"]["goal_conditions"] if info else (0, 0)
    return {"steps": steps, "goal_met": met, "goal_total": total,
            "success": total > 0 and met == total, "program": expert.program}
