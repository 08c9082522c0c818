"""How ``GotoLocation`` finds a class: one ordered list of search strategies.

:data:`STRATEGIES` is the whole search, tried in its order until one finds the target in
view and in reach or says to stop::

    MapAndExplore -> InViewOrMapped -> WeakInstances -> LookInside -> LookOn

Each strategy is a class of its own whose docstring says when it applies. Its ``run(ex,
target)`` is a generator of action dicts over the executor ``ex`` (a
:class:`~ecl_agent.executor.skills.Skills`) that returns an :class:`Outcome`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Iterator

from ecl_agent.executor.geometry import is_low, tilt_actions
from ecl_agent.executor.world import act
from ecl_sim.catalog import CATALOG

# receptacles an object may lie on in the open: looked over up close by LookOn
SURFACES = tuple(c for c, v in CATALOG.items()
                 if v.receptacle and not v.openable and not v.pickupable)


class Outcome(enum.Enum):
    FOUND = "found"  # the target is in view and in reach: the search ends
    NEXT = "next"  # not found: the next strategy goes on
    STOP = "stop"  # not found, and the strategies after this one would not help


@dataclass(frozen=True)
class Target:
    """What one search looks for: a class, passing over the receptacles an object of it
    was put in (``avoid_placed``: the second object of a two-object task), approached
    from close up (``close``) and square in front (``head_on``)."""

    cls: str
    avoid_placed: bool = False
    close: bool = False
    head_on: bool = False


class MapAndExplore:
    """Always first. While a mapped instance of the class is left, walk up to the likeliest
    place (near where the class was used, else the nearest); when none is, walk an
    exploration leg toward a goal of the world's search prior (or a frontier), stopping
    as soon as one is mapped. Up to ``max_search_legs`` legs and ``max_approaches``
    approaches; an instance missing up close, or out of reach ``max_misses`` times, is
    given up."""

    def run(self, ex, t: Target) -> Iterator[dict]:
        cfg = ex.config
        close = t.close
        legs = approaches = 0
        while legs < cfg.max_search_legs and approaches < cfg.max_approaches:
            inst = ex.find(t.cls, t.avoid_placed)
            if inst is not None:
                approaches += 1
                found, arrived = yield from self.approach(ex, t, inst, close)
                if found:
                    return Outcome.FOUND
                if arrived:
                    close = True  # there, but not in reach: come closer next time
                continue
            goal = ex.world.search_goal(t.cls, ex.rng, ex.memory.visited)
            if goal is None:
                break
            legs += 1
            yield from self.explore(ex, t, goal)
        return Outcome.NEXT

    @staticmethod
    def approach(ex, t: Target, inst: dict, close: bool) -> Iterator[dict]:
        """Walk up to a mapped instance (of a row of cabinets, the nearest stretch: its
        front); returns (found, arrived)."""
        part = ex.nearest_stretch(inst) if t.head_on else inst
        arrived = yield from ex.approach(part, close, t.head_on)
        if ex.visible(t.cls, t.avoid_placed):
            return True, arrived
        if arrived and close and (yield from ex.close_in(t.cls, t.avoid_placed)):
            return True, arrived
        where = tuple(inst["centroid"][:3])
        if arrived and close and (CATALOG[t.cls].pickupable
                                  or not ex.world.percept.candidates(t.cls)):
            # moved away since mapped, or (a fixture) not there at all: a false
            # detection the map held
            ex.memory.give_up(where)
        if not arrived and ex.memory.miss(where) >= ex.config.max_misses:
            ex.memory.give_up(where)  # no way there: look elsewhere
        return False, arrived

    @staticmethod
    def explore(ex, t: Target, goal) -> Iterator[dict]:
        """One exploration leg to ``goal``, at the config's ``explore_horizon``; a full
        turn there when nothing was mapped, unless the last full turn was made there."""
        ex.memory.visited.append(goal)
        for a in tilt_actions(ex.world.pose[3], ex.config.explore_horizon):
            yield act(a)
        ex.world.set_nav_goal(goal)
        yield from ex.navigate(ex.goal_disc(goal),
                               stop_when=lambda: ex.find(t.cls, t.avoid_placed) is not None)
        if ex.find(t.cls, t.avoid_placed) is None and not ex.memory.turned_near(
                ex.world.pose[:2], ex.config.turned_here):
            ex.memory.turned_at = tuple(ex.world.pose[:2])
            yield from ex.look_around()


class InViewOrMapped:
    """After mapping and exploring: found when the class is in view and in reach now; the
    search stops when an instance is still mapped (it is out of reach, not hidden, and
    nothing below would bring it closer)."""

    def run(self, ex, t: Target) -> Iterator[dict]:
        yield from ()  # no action: a generator only, as every strategy
        if ex.visible(t.cls, t.avoid_placed):
            return Outcome.FOUND
        if ex.find(t.cls, t.avoid_placed) is not None:
            return Outcome.STOP
        return Outcome.NEXT


class WeakInstances:
    """When nothing is mapped surely enough: walk up to the instances the map holds as
    only weakly the class (``weak_instance_prob`` up to ``min_instance_prob``: seen small
    or far, where grounding is least sure), up to ``max_weak``, and look again up close.
    Those that are not the class up close are given up."""

    def run(self, ex, t: Target) -> Iterator[dict]:
        for _ in range(ex.config.max_weak):
            inst = ex.find(t.cls, t.avoid_placed, min_prob=ex.config.weak_instance_prob)
            if inst is None:
                return Outcome.NEXT
            yield from ex.approach(inst, close=True)
            if ex.visible(t.cls, t.avoid_placed):
                return Outcome.FOUND
            ex.memory.give_up(inst["centroid"][:3])
        return Outcome.NEXT


class LookInside:
    """When nothing is mapped at all: visit the mapped closed receptacles the class may be
    kept in and open each door or drawer there until it shows. Most likely first: a
    receptacle class's probability (the world's container prior) spread over its mapped
    stretches, so a lone fridge comes before one of seven cabinets; nearest first among
    equals. Stops for the episode after ``max_look_inside`` opens, ``search_failures``
    failed opens or ``max_inside_visits`` stretches (perception that does not recognise
    a receptacle up close would visit its drifting centroid again and again)."""

    def run(self, ex, t: Target) -> Iterator[dict]:
        while ex.memory.may_look_inside():
            nxt = next_to_search(ex, t.cls)
            if nxt is None:
                return Outcome.NEXT
            recep, inst = nxt
            ex.memory.mark_searched(inst["centroid"][:3])
            ex.world.event("look_inside", target=t.cls, receptacle=recep)
            yield from ex.approach(inst, close=is_low(inst, ex.config.tall), head_on=True)
            found = yield from open_each(ex, inst, recep, t.cls, t.avoid_placed)
            if found:
                ex.memory.unmark_searched()  # a second object may wait in there too
                return Outcome.FOUND
        return Outcome.NEXT


def next_to_search(ex, cls: str) -> tuple[str, dict] | None:
    """The (receptacle class, stretch) most likely to hold ``cls`` not yet searched."""
    x, y = ex.world.pose[:2]
    best, best_key = None, None
    for rank, (recep, weight) in enumerate(ex.world.containers(cls).items()):
        stretches = ex.stretches(recep)
        for inst in stretches:
            if ex.memory.was_searched(inst["centroid"][:3]):
                continue
            key = (-weight / len(stretches), rank,
                   math.hypot(inst["centroid"][0] - x, inst["centroid"][1] - y))
            if best_key is None or key < best_key:
                best, best_key = (recep, inst), key
    return best


def open_each(ex, inst: dict, recep: str, cls: str, avoid_placed: bool) -> Iterator[dict]:
    """Open the unopened ``recep`` parts in reach one by one (a chest's drawers are one
    mapped instance), closing each that does not hold ``cls``; the one that does stays
    open until the pickup. Gives up after ``max_failed_opens`` failed opens here. Returns
    found."""
    m, cfg = ex.memory, ex.config
    stand = ex.world.pose[:2]  # where the approach brought it: in front
    failed = 0
    for _ in range(cfg.max_parts):
        if not m.may_open():
            return False
        # back to the same view each time (a second view may have moved the agent):
        # the parts seen compare with those opened before
        back = yield from ex.navigate(ex.goal_disc(stand, radius=0.1))
        if back:
            yield from ex.face(inst["centroid"])
        else:
            yield from ex.approach(inst, close=is_low(inst, cfg.tall), head_on=True)
        fresh = [(k, xyz) for k, xyz in ex.parts_in_view(recep) if not m.was_opened(xyz)]
        if not fresh:
            return False
        k, xyz = fresh[0]
        m.mark_opened(xyz)
        yield act("OpenObject", ex.world.percept.masks[k], recep)
        if not ex.world.last_success:
            failed += 1  # each failed action counts toward the episode's limit
            m.fail_open()
            if failed >= cfg.max_failed_opens or m.search_failures >= cfg.search_failures:
                return False
            continue
        found = yield from ex.seek_in_view(cls, avoid_placed, around=inst)
        if found:
            m.unmark_opened(xyz)  # a second object may wait in there too
            m.left_open.append((recep, xyz))
            return True
        yield from ex.close_opened(recep, near=xyz)
    return False


class LookOn:
    """Last, for objects only (a fixture is not put on anything): walk up to the mapped
    open receptacles the class may lie on (counters, tables, shelves, basins: the
    catalog's affordances), nearest first, in stretches of ``surface_stretch`` m, up to
    ``max_look_on`` per search, and look over each from up close. A small object seen
    only from afar is a few pixels that grounding misses; up close it fills a proposal of
    its own."""

    def run(self, ex, t: Target) -> Iterator[dict]:
        if not CATALOG[t.cls].pickupable:
            return Outcome.NEXT
        for _ in range(ex.config.max_look_on):
            nxt = next_surface(ex, t.cls)
            if nxt is None:
                return Outcome.NEXT
            recep, inst = nxt
            ex.memory.mark_surveyed(t.cls, inst["centroid"][:3])
            ex.world.event("look_on", target=t.cls, receptacle=recep)
            yield from ex.approach(inst, close=True)
            if (yield from ex.seek_in_view(t.cls, t.avoid_placed)):
                return Outcome.FOUND
        return Outcome.NEXT


def next_surface(ex, cls: str) -> tuple[str, dict] | None:
    """The nearest (receptacle class, stretch) of the mapped open receptacles that accept
    ``cls`` and were not looked over for it yet."""
    x, y = ex.world.pose[:2]
    best, best_d = None, math.inf
    for recep in SURFACES:
        if cls not in CATALOG[recep].accepts:
            continue
        for part in ex.stretches(recep, ex.config.surface_stretch):
            if ex.memory.was_surveyed(cls, part["centroid"][:3]):
                continue
            d = math.hypot(part["centroid"][0] - x, part["centroid"][1] - y)
            if d < best_d:
                best, best_d = (recep, part), d
    return best


# The search, in its order.
STRATEGIES = (MapAndExplore(), InViewOrMapped(), WeakInstances(), LookInside(), LookOn())


def goto(ex, cls: str, avoid_placed: bool = False, close: bool = False,
         head_on: bool = False) -> Iterator[dict]:
    """Run :data:`STRATEGIES` in order for ``cls`` (approached ``head_on`` when it opens,
    to see into it once open); returns whether it is in view and in reach."""
    t = Target(cls, avoid_placed, close, head_on or CATALOG[cls].openable)
    for strategy in STRATEGIES:
        outcome = yield from strategy.run(ex, t)
        if outcome is not Outcome.NEXT:
            return outcome is Outcome.FOUND
    return False
