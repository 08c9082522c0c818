"""Whole scenes, validated (:mod:`ecl_sim.validate`): the first valid layout of a
seed (:func:`sample_layout`), then placements with the agent's start until one passes
every check (:func:`sample_scene`); objects that fail a physical check are dropped and
counted, and every rejected attempt's reason is counted."""

from __future__ import annotations

from collections import Counter

import numpy as np

from ecl_sim.layout import (GenerationError, Layout, MAX_ATTEMPTS, WALL_HEIGHT, AttemptRejected,
                            generate_layout)
from ecl_sim.placement import place_objects
from ecl_sim.spec import AgentStart, ObjectSpec, SceneSpec


def _agent_start(rng, cells) -> AgentStart:
    x, y = cells[int(rng.integers(len(cells)))]
    return AgentStart(x=float(x), y=float(y), yaw=float(rng.choice([0.0, 90.0, 180.0, 270.0])),
                      horizon=30.0)


def assemble(layout: Layout, objects: list[ObjectSpec], placement_seed: int,
             agent: AgentStart) -> SceneSpec:
    return SceneSpec(
        scene_id=f"{layout.layout_id}_p{placement_seed}", layout_id=layout.layout_id,
        room_type=layout.room_type, layout_seed=layout.layout_seed,
        placement_seed=placement_seed, footprint=layout.footprint, wall_height=WALL_HEIGHT,
        materials=layout.materials, fixtures=layout.fixtures, objects=objects,
        agent_start=agent)


def sample_layout(room_type: str, layout_seed: int, reasons: Counter | None = None) -> Layout:
    """The first valid layout attempt for a seed (fixtures reachable, floor connected)."""
    from ecl_sim import validate  # validate builds worlds; keep the import local

    reasons = reasons if reasons is not None else Counter()
    for attempt in range(MAX_ATTEMPTS):
        try:
            layout = generate_layout(room_type, layout_seed, attempt)
            validate.check_layout(layout)
            return layout
        except (AttemptRejected, validate.ValidationError) as e:
            reasons[f"layout: {_reason_key(e)}"] += 1
    raise GenerationError(f"no valid {room_type} layout for seed {layout_seed}", reasons)


def sample_scene(room_type: str, layout_seed: int, placement_seed: int,
                 reasons: Counter | None = None, layout: Layout | None = None) -> SceneSpec:
    """A validated scene: the seed's layout plus a validated object placement.

    Objects that fail a physical check (moved while settling, interpenetrating,
    not visible) are dropped and counted in ``reasons`` as ``object: <reason>``;
    the remaining scene must then pass every check, else the next attempt runs.
    """
    from ecl_sim import validate

    reasons = reasons if reasons is not None else Counter()
    layout = layout or sample_layout(room_type, layout_seed, reasons)
    cells = validate.reachable_cells_of_layout(layout)
    reach = validate.reach_test(layout, cells)
    for attempt in range(MAX_ATTEMPTS):
        objects = place_objects(layout, placement_seed, attempt, reachable=reach)
        rng = np.random.default_rng([layout_seed, placement_seed, attempt, 11])
        spec = assemble(layout, objects, placement_seed, _agent_start(rng, cells))
        try:
            for _ in range(3):
                bad = validate.failing_objects(spec)
                if not bad:
                    break
                for why in bad.values():
                    reasons[f"object: {why}"] += 1
                spec = assemble(layout, drop_objects(objects, set(bad)), placement_seed,
                                spec.agent_start)
                objects = spec.objects
            validate.check_scene(spec)
            return spec
        except validate.ValidationError as e:
            reasons[f"placement: {_reason_key(e)}"] += 1
    raise GenerationError(f"no valid placement for {layout.layout_id} p{placement_seed}", reasons)


def drop_objects(objects: list[ObjectSpec], bad: set[str]) -> list[ObjectSpec]:
    """Remove ``bad`` objects (and what they hold), then renumber ids per class."""
    gone = set(bad)
    changed = True
    while changed:
        changed = False
        for o in objects:
            if o.id not in gone and o.receptacle in gone:
                gone.add(o.id)
                changed = True
    kept = [o for o in objects if o.id not in gone]
    counts: Counter = Counter()
    rename = {}
    for o in kept:
        rename[o.id] = f"{o.cls}_{counts[o.cls]}"
        counts[o.cls] += 1
    return [ObjectSpec(id=rename[o.id], cls=o.cls, pose=o.pose, size=o.size, style=o.style,
                       receptacle=rename.get(o.receptacle, o.receptacle), states=o.states)
            for o in kept]


def _reason_key(e: Exception) -> str:
    return getattr(e, "reason", None) or str(e).split(":")[0]
