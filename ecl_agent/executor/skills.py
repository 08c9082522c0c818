"""The executor's skills: what it sees (proposals of a class in view and reach, where a
proposal is, the mapped instance to go to), how it moves (navigate, face, approach, a
second vantage point, tilting) and how it acts (interact, close what it opened).

Every skill is a generator of action dicts whose return value says how it went; between
two actions the agent updates the :class:`~ecl_agent.executor.world.World` it reads.
:class:`Skills` is the base of :class:`~ecl_agent.executor.runner.Executor`; the search
strategies (:mod:`ecl_agent.executor.search`) call these methods on it.
"""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np

from ecl_agent.executor import search
from ecl_agent.executor.config import ExecutorConfig
from ecl_agent.executor.geometry import (
    approach_radii,
    axis_band,
    bbox_centre,
    disc,
    front_band,
    front_side,
    horizon_toward,
    in_box,
    is_low,
    main_part,
    on_lattice,
    ring_mask,
    same_part,
    split_long,
    tilt_actions,
    turn_actions,
    yaw_toward,
)
from ecl_agent.executor.memory import SearchMemory
from ecl_agent.executor.world import SubgoalFailed, Unreachable, World, act
from ecl_sim.actions import HORIZON_MAX, HORIZON_MIN

SWEEP = (15, 30, -15, -30)  # degrees of horizon from the current one, tried in this order


class Skills:
    """The skills over one ``world``, spending within ``config``, remembering in ``memory``."""

    def __init__(self, world: World, config: ExecutorConfig, memory: SearchMemory):
        self.world = world
        self.config = config
        self.memory = memory
        self.taking_back = False  # in a pickup of what the agent itself put somewhere

    # --- what is in view ---------------------------------------------------------------
    def point(self, k: int):
        """World xyz of proposal ``k`` of the current frame (None without depth)."""
        return self.world.mask_point(self.world.percept.masks[k])

    def visible(self, cls: str, avoid_placed: bool = False,
                inside: tuple | None = None) -> list[tuple[int, float, float]]:
        """Candidates for ``cls`` in the current frame, within reach; with ``inside`` (a
        bbox), only those whose points lie in it (what the agent put there, when taking
        it back). Spots where acting on ``cls`` failed are passed over, and with
        ``avoid_placed`` the receptacles an object of ``cls`` was put in. Besides the
        proposals this frame grounds surely enough, the weaker ones the map vouches for
        (see :meth:`vouched`)."""
        m, cfg = self.memory, self.config
        every = self.world.percept.candidates(
            cls, max_distance=cfg.reach, min_prob=min(cfg.min_act_prob, cfg.vouched_act_prob))
        cands = [c for c in every if c[1] >= cfg.min_act_prob]
        cands = cands + self.vouched(cls, [c for c in every if c[1] < cfg.min_act_prob])
        if inside is not None:
            cands = [c for c in cands if self._point_in(c[0], inside)]
            if not cands and self.taking_back:  # the agent put it there: what lies there
                return self.put_there(cls, inside)
        if (avoid_placed and m.placed_on) or m.rejected:
            cands = [c for c in cands if not self._passed_over(c[0], cls, avoid_placed)]
        return cands

    def vouched(self, cls: str, weak: list) -> list[tuple[int, float, float]]:
        """Of the ``weak`` candidates (grounded as ``cls`` in this frame only down to the
        config's ``vouched_act_prob``), those whose point lies in a mapped instance of
        ``cls``: the map fused many views of that spot, and one frame's grounding of a
        small object swings from view to view. Likeliest first."""
        if not weak:
            return []
        insts = self.live_instances(cls, self.config.min_instance_prob)
        return [c for c in weak if any(self._point_in(c[0], i["bbox"], margin=0.05)
                                       for i in insts)]

    def _point_in(self, k: int, box, margin: float = 0.1) -> bool:
        xyz = self.point(k)
        return xyz is not None and in_box(xyz, box, margin)

    def _passed_over(self, k: int, cls: str, avoid_placed: bool) -> bool:
        xyz = self.point(k)
        return xyz is not None and ((avoid_placed and self.memory.excluded(xyz, cls))
                                    or self.memory.rejected_at(xyz, cls))

    def put_there(self, cls: str, box: tuple) -> list[tuple[int, float, float]]:
        """Proposals in reach lying in ``box``, where the agent itself put a ``cls`` (into
        an appliance or a basin), that are object-sized and not certainly something else:
        ``(index, probability of cls, distance)``, likeliest first. The agent knows what it
        put there even when grounding does not recognise it there (a learned perception's
        small objects); a ``cls`` with zero probability is never taken."""
        p, cfg = self.world.percept, self.config
        out = []
        for c in p.candidates(cls, max_distance=cfg.reach, min_ratio=0.0,
                              min_prob=cfg.put_there_min_prob):
            if p.masks[c[0]].mean() > cfg.put_there_max_area:
                continue
            xyz = self.point(c[0])
            if xyz is not None and in_box(xyz, box, 0.1) \
                    and not self.memory.rejected_at(xyz, cls):
                out.append(c)
        return out

    def seen_farther(self, cls: str, avoid_placed: bool = False,
                     min_prob: float = 0.0) -> dict | None:
        """A stand-in instance at the most likely ``cls`` proposal in view beyond reach
        (at least ``min_prob`` likely; seen too briefly or too small for the map to hold
        it yet, or read too far by the depth)."""
        m = self.memory
        for k, _, _ in self.world.percept.candidates(cls, min_prob=min_prob):
            xyz = self.point(k)
            if xyz is not None and not m.rejected_at(xyz, cls) \
                    and not (avoid_placed and m.excluded(xyz, cls)):
                i, j = self.world.map.grid.world_to_cell(xyz[0], xyz[1])
                return {"cells": np.array([[i, j]]), "centroid": tuple(xyz),
                        "bbox": (*xyz, *xyz)}
        return None

    def parts_in_view(self, recep: str) -> list[tuple[int, tuple]]:
        """(proposal, point) of each ``recep`` in view and reach: its doors and drawers."""
        out = []
        for k, _, _ in self.visible(recep):
            xyz = self.point(k)
            if xyz is not None:
                out.append((k, tuple(float(v) for v in xyz)))
        return out

    # --- what is mapped ----------------------------------------------------------------
    def find(self, cls: str, avoid_placed: bool = False,
             min_prob: float | None = None) -> dict | None:
        """The mapped instance of ``cls`` (at least ``min_prob`` likely, by default the
        config's ``min_instance_prob``) to go to, of those not given up: near where this
        class was used before, else the nearest to the agent."""
        m = self.memory
        if min_prob is None:
            min_prob = self.config.min_instance_prob
        insts = self.live_instances(cls, min_prob)
        if avoid_placed:
            insts = [i for i in insts if not m.excluded(i["centroid"], cls)]
        if not insts:
            return None
        ref = m.where_used(cls, self.world.pose[:2])
        return min(insts, key=lambda i: math.hypot(i["centroid"][0] - ref[0],
                                                   i["centroid"][1] - ref[1]))

    def live_instances(self, cls: str, min_prob: float) -> list[dict]:
        """The mapped instances of ``cls`` at least ``min_prob`` likely that were neither
        given up nor cover a spot where acting on ``cls`` failed."""
        m = self.memory
        return [i for i in self.world.map.instances(cls, min_prob=min_prob)
                if not m.is_gone(i["centroid"][:3]) and not m.rejected_instance(i, cls)]

    def nearest_mapped(self, cls: str, xy, within: tuple | None = None) -> dict | None:
        """The mapped instance of ``cls`` whose centroid is nearest ``xy`` (in the plane),
        of those whose centroid lies ``within`` a bbox when one is given; None if none."""
        insts = self.world.map.instances(cls, min_prob=self.config.min_instance_prob)
        if within is not None:
            insts = [i for i in insts if in_box(i["centroid"], within, 0.1)]
        return min(insts, key=lambda i: math.dist(i["centroid"][:2], xy), default=None)

    def stretches(self, recep: str, length: float | None = None) -> list[dict]:
        """The mapped instances of ``recep`` cut into stretches about ``length`` m long
        (by default the config's ``stretch``; a row of drawers is one instance, see
        :func:`~ecl_agent.executor.geometry.split_long`)."""
        grid = self.world.map.grid
        length = self.config.stretch if length is None else length
        return [part for i in self.world.map.instances(recep,
                                                       min_prob=self.config.min_instance_prob)
                for part in split_long(i, grid, length)]

    def nearest_stretch(self, inst: dict) -> dict:
        """Of a long instance (a row of cabinets), the stretch nearest the agent."""
        x, y = self.world.pose[:2]
        return min(split_long(inst, self.world.map.grid, self.config.stretch),
                   key=lambda i: math.hypot(i["centroid"][0] - x, i["centroid"][1] - y))

    # --- where to stand ----------------------------------------------------------------
    def ring(self, inst: dict, close: bool) -> np.ndarray:
        """The free cells to stand on to reach a mapped instance (see
        :func:`~ecl_agent.executor.geometry.approach_radii`)."""
        w = self.world
        return ring_mask(inst["cells"], w.map.grid,
                         approach_radii(inst["bbox"][5], close, self.config), w.map.obstacle())

    def front(self, inst: dict) -> tuple[int, int]:
        """The side a fixture faces, judged once (see :meth:`SearchMemory.front`)."""
        w = self.world
        return self.memory.front(inst["centroid"], lambda: front_side(
            inst["bbox"], w.map.grid, w.map.explored() & ~w.map.obstacle(), w.pose[:2],
            self.config))

    def goal_disc(self, xy, radius: float = 0.5) -> np.ndarray:
        """Free cells within ``radius`` m of ``xy``: a navigation goal at a point."""
        return disc(self.world.map.grid, xy, radius) & ~self.world.map.obstacle()

    def reachable(self, goal_mask: np.ndarray) -> bool:
        """Whether a path leads to ``goal_mask`` on the current map."""
        try:
            self.world.plan_step(goal_mask)
        except Unreachable:
            return False
        return True

    # --- moving ------------------------------------------------------------------------
    def navigate(self, goal_mask: np.ndarray, stop_when=None) -> Iterator[dict]:
        """Walk toward ``goal_mask``; returns True on arrival, False when stuck or out of
        steps, or early (True) when ``stop_when()`` holds."""
        cfg, w = self.config, self.world
        blocked = turns = 0
        for _ in range(cfg.max_nav_steps):
            if stop_when is not None and stop_when():
                return True
            try:
                action = w.plan_step(goal_mask)
            except Unreachable:
                return False
            if action is None:
                return True
            turns = turns + 1 if action != "MoveAhead" else 0
            if turns > cfg.max_turns:  # two full turns on the spot: the planner is stuck
                return False
            yield act(action)
            if action == "MoveAhead" and not w.last_success:
                w.map.mark_blocked(w.pose)
                blocked += 1
                if blocked >= cfg.max_blocked:
                    return False
        return False

    def face(self, xyz) -> Iterator[dict]:
        """Turn, then tilt (from the heading turned to), toward the point ``xyz``."""
        pose = self.world.pose
        for a in turn_actions(pose[2], yaw_toward(pose, xyz)):
            yield act(a)
        pose = self.world.pose
        for a in tilt_actions(pose[3], horizon_toward(pose, xyz)):
            yield act(a)

    def look_around(self) -> Iterator[dict]:
        """A full turn on the spot, to map all around."""
        for _ in range(4):
            yield act("RotateLeft")

    def sweep(self, cls: str, avoid_placed: bool = False, inside=None) -> Iterator[dict]:
        """Tilt through the horizon range until ``cls`` is visible; returns success."""
        h = self.world.pose[3]
        for goal in (h + d for d in SWEEP):
            if not HORIZON_MIN <= goal <= HORIZON_MAX:
                continue
            for a in tilt_actions(self.world.pose[3], goal):
                yield act(a)
            if self.visible(cls, avoid_placed, inside):
                return True
        return False

    def approach(self, inst: dict, close: bool = False, head_on: bool = False) -> Iterator[dict]:
        """Walk to the ring around a mapped instance and face it; returns arrival. With
        ``head_on``, only ring cells square in front of it (where a 90° heading looks
        straight into it, e.g. into an open fridge) are goals: in front of the side it
        faces (:func:`~ecl_agent.executor.geometry.front_band`), else on any side, else
        anywhere on the ring -- the first of these a path leads to (an open door may
        stand in front)."""
        w, half = self.world, self.config.head_on
        mask = self.ring(inst, close)
        if head_on:
            for band in (front_band(inst["bbox"], w.map.grid, self.front(inst), half),
                         axis_band(inst["centroid"], w.map.grid, half)):
                square = on_lattice(mask & band, w.map.grid)
                if square.any() and self.reachable(square):
                    mask = square
                    break
        w.set_nav_goal(inst["centroid"][:2])
        arrived = yield from self.navigate(mask)
        yield from self.face(inst["centroid"])
        return arrived

    def second_view(self, inst: dict) -> Iterator[dict]:
        """Walk to the part of the approach ring around ``inst`` farthest from here (at
        least the config's ``second_view`` m away) and face it; returns whether it got
        there."""
        w, grid = self.world, self.world.map.grid
        ring = self.ring(inst, close=is_low(inst, self.config.tall))
        xs, ys = grid.centres
        x, y = w.pose[:2]
        ring &= np.hypot(xs - x, ys - y) >= self.config.second_view
        if not ring.any():
            return False
        front = ring & front_band(inst["bbox"], grid, self.front(inst), self.config.head_on)
        ring = on_lattice(front if front.any() else ring, grid)
        arrived = yield from self.navigate(ring)
        yield from self.face(inst["centroid"])
        return arrived

    def goto(self, cls: str, avoid_placed: bool = False, close: bool = False,
             head_on: bool = False) -> Iterator[dict]:
        """GotoLocation: returns True when an instance of ``cls`` is in view and in reach
        (the search strategies of :mod:`ecl_agent.executor.search`, in their order)."""
        found = yield from search.goto(self, cls, avoid_placed, close, head_on)
        return found

    # --- bringing a thing into reach ---------------------------------------------------
    def close_in(self, cls: str, avoid_placed: bool) -> Iterator[dict]:
        """Walk up to a ``cls`` in view that reads beyond reach from where the map says
        it is within reach (an estimated depth reads near things too far); returns
        whether it is in view and reach then."""
        seen = self.seen_farther(cls, avoid_placed, self.config.min_act_prob)
        if seen is None:
            return False
        yield from self.approach(seen, close=True)
        return bool(self.visible(cls, avoid_placed))

    def seek_in_view(self, cls: str, avoid_placed: bool, around: dict | None = None
                     ) -> Iterator[dict]:
        """Bring a just-revealed ``cls`` into reach: tilt for it; walk up to it if the
        map has caught it farther away; else look again into the receptacle ``around``
        from a second vantage point (an open door may hide the inside from the first).
        Returns whether it is visible in reach."""
        seen = yield from self.look(cls, avoid_placed)
        if seen is True:
            return True
        if seen is None and around is not None and (yield from self.second_view(around)):
            seen = yield from self.look(cls, avoid_placed)
            if seen is True:
                return True
        if seen is None:
            return False
        yield from self.approach(seen, close=True)
        return bool(self.visible(cls, avoid_placed))

    def look(self, cls: str, avoid_placed: bool) -> Iterator[dict]:
        """True when ``cls`` is in view and reach here (after tilting); else where it was
        seen farther away (an instance), or None."""
        if self.visible(cls, avoid_placed):
            return True
        found = yield from self.sweep(cls, avoid_placed)
        if found:
            return True
        return self.find(cls, avoid_placed) or self.seen_farther(cls, avoid_placed)

    # --- acting ------------------------------------------------------------------------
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
        """Try the visible candidates one by one, the likeliest first; when none is left,
        look again (:meth:`_look_again`) and start over on what is seen then."""
        tried: set = set()
        for attempt in range(self.config.max_interact_attempts):
            cands = [c for c in self.visible(cls, avoid_placed, inside) if c[0] not in tried]
            if not cands:
                found, inside = yield from self._look_again(cls, avoid_placed, inside,
                                                            container, attempt)
                if not found:
                    raise SubgoalFailed("target_not_found", cls)
                tried.clear()
                continue
            k = cands[0][0]
            tried.add(k)
            at = self.point(k)
            yield act(action, main_part(self.world.percept.masks[k]), cls)
            if self.world.last_success:
                self.memory.last_target = None if at is None else tuple(float(v) for v in at)
                return
            if action in self.config.rejecting and at is not None:  # no cls there
                self.memory.reject(cls, at)
        raise SubgoalFailed("interaction_failed", f"{action} {cls}")

    def _look_again(self, cls, avoid_placed, inside, container, attempt) -> Iterator[dict]:
        """No candidate in view: tilt; face where the map saw it go ``inside``; walk up to
        it when seen beyond reach; else come closer (to the ``container`` it is in) and
        look again; not seen in there, take any. Returns (found, the ``inside`` to use)."""
        found = yield from self.sweep(cls, avoid_placed, inside)
        if not found and inside is not None:  # where the map saw it go
            found = yield from self.face_mapped(cls, avoid_placed, inside)
        far = None if (found or inside is not None or avoid_placed) else self.seen_farther(cls)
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
                found = yield from self.view_again(cls, avoid_placed, inside, container)
        if not found and inside is not None:  # not seen in there: take any
            inside = None
            found = bool(self.visible(cls, avoid_placed))
        return found, inside

    def face_mapped(self, cls: str, avoid_placed: bool, inside: tuple) -> Iterator[dict]:
        """Turn and tilt toward the mapped instance of ``cls`` ``inside`` a bbox, walking
        up to it when that is not enough (an object put on a fridge's bottom shelf is
        below a sweep's tilts, or beyond reach from where the door was opened); returns
        whether it is then visible in there."""
        inst = self.nearest_mapped(cls, bbox_centre(inside), within=inside)
        if inst is None:
            return False
        yield from self.face(inst["centroid"])
        if not self.visible(cls, avoid_placed, inside):
            yield from self.approach(inst, close=True)
        return bool(self.visible(cls, avoid_placed, inside))

    def view_again(self, cls: str, avoid_placed: bool, inside: tuple, container: str
                   ) -> Iterator[dict]:
        """Look for ``cls`` ``inside`` the ``container`` it was put in from a second
        vantage point on the container's ring (a basin's rim or a fridge door may hide it
        from the first); returns whether it is visible in there."""
        inst = self.nearest_mapped(container, bbox_centre(inside))
        if inst is None:
            return False
        if not (yield from self.second_view(inst)):
            return False
        if self.visible(cls, avoid_placed, inside):
            return True
        found = yield from self.sweep(cls, avoid_placed, inside)
        return found

    def close_opened(self, recep: str, near: tuple | None = None) -> Iterator[dict]:
        """Close the open ``recep`` in view, if any is: of the parts near the point
        ``near`` where it was opened, the nearest to the camera first (an open drawer or
        door sticks out toward the agent), then the next (best effort: never raises)."""
        tried: list[tuple] = []
        for _ in range(self.config.max_close_attempts):
            parts = self.parts_in_view(recep)
            if not parts:
                found = yield from self.sweep(recep)
                if not found:
                    return
                parts = self.parts_in_view(recep)
            parts = [p for p in parts if not any(same_part(p[1], t) for t in tried)]
            if not parts:
                return
            if near is not None:  # stable sort: the nearest to the camera first still
                parts.sort(key=lambda p: math.dist(p[1][:2], near[:2]) > self.config.same_spot)
            k, xyz = parts[0]
            tried.append(xyz)
            yield act("CloseObject", self.world.percept.masks[k], recep)
            if self.world.last_success:
                return
