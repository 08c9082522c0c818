"""ALFRED's seven task types: parameters, goal conditions, and a feasible-task sampler.

A *task* is a plain dict holding ALFRED's PDDL parameters (Shridhar et al. 2020)::

    {"task_type": "pick_heat_then_place_in_recep", "object_target": "Apple",
     "parent_target": "CounterTop", "mrecep_target": None, "toggle_target": None,
     "object_sliced": False}

Class names are catalog names (:mod:`ecl_sim.catalog`). ``object_target`` is always the
*whole* object's class; with ``object_sliced`` true the goal concerns a slice of it
(class ``slices_into``, e.g. ``AppleSliced``), exactly as ALFRED's ``get_targets``
swaps ``Apple`` for ``AppleSliced``. :func:`goal_class` gives that class.

World state
-----------
Goal checks read a plain snapshot the simulator provides::

    {"objects": {thing_id: {"cls", "parent", "held", "sliced", "slice_of",
                            "hot", "cold", "clean", "on", "open"}},
     "held": thing_id | None}

``objects`` holds *every* thing with an id, fixtures included (a parent id or a lamp
must be looked up there); a parent id that is not in ``objects`` is an error.
``parent`` is the *direct* receptacle. An object with ``sliced`` true is gone (its
slices replaced it) and counts for nothing. ``hot``/``cold``/``clean`` are ALFRED's
events (heated in a running microwave / put in the fridge / washed under a running
faucet). Missing boolean flags read as false. :func:`initial_state` builds the t = 0
snapshot of a :class:`~ecl_sim.spec.SceneSpec`.

Goal conditions are counted as ALFRED's ``alfred/env/tasks.py`` counts them; the
counting function of each type is the ``count`` of its registered
:class:`~ecl_sim.task_types.base.TaskType` (one module per type in
:mod:`ecl_sim.task_types`), whose docstring gives the conditions. Where ALFRED's code
and a plain-words summary differ, the code wins:

* ``pick_two_obj_and_place`` counts the target objects in the *single* parent
  instance holding the most of them (ALFRED's ``max`` over receptacles), capped at 2:
  two mugs in two different cabinets meet 1 of 2 conditions, not 2.
* Sliced variants add one condition, met when at least one slice object (class
  ``slices_into``) exists; ``pick_two_obj_and_place`` adds two, met by
  ``min(#slice objects, 2)``. Slicing one object makes several slices, so one slicing
  meets both (ALFRED does the same).
* ``look_at_obj_in_light``: ALFRED also requires the lamp to be *visible*. The
  snapshot has no visibility, so an "on" lamp is enough; a lamp that carries a
  ``"visible"`` flag must also have it true.

Feasibility (:func:`feasible_tasks`) is decided on the scene spec: the rules are in the
docstring of :func:`feasible_tasks`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from itertools import product

import numpy as np

from ecl_sim.catalog import CATALOG, KNIVES, LAMPS, get_class
from ecl_sim.spec import SceneSpec
from ecl_sim.task_types import CLASS_PARAMS, FieldView, NameView, task_type
from ecl_sim.task_types.snapshot import live as _live
from ecl_sim.task_types.snapshot import parent_is as _parent_is
from ecl_sim.task_types.subgoals import KNIFE_PUTDOWN  # noqa: F401 (public)

# --- the task types and their parameters ------------------------------------------------
# Each type is a registered TaskType (ecl_sim.task_types); these tables are live views of
# the registry, kept for their importers.

TASK_TYPES: Sequence[str] = NameView()

TASK_KEYS: tuple[str, ...] = ("task_type", "object_target", "parent_target",
                              "mrecep_target", "toggle_target", "object_sliced")

# Which of the optional class parameters each type takes (the rest must be None).
REQUIRED_PARAMS: Mapping[str, tuple[str, ...]] = FieldView(lambda t: t.required_params)
_CLASS_PARAMS = CLASS_PARAMS

# State-change types: (event flag in the snapshot, catalog property, appliance fixture,
# other fixtures the change needs). The appliance may not be the parent_target.
STATE_CHANGES: Mapping[str, tuple[str, str, str, tuple[str, ...]]] = FieldView(
    lambda t: t.state_change.as_row(), keep=lambda t: t.state_change is not None)


class TaskError(ValueError):
    """A task dict is malformed; the message starts with ``task.<field>:``."""


# --- validation -------------------------------------------------------------------------

def _fail(field: str, msg: str) -> TaskError:
    return TaskError(f"task.{field}: {msg}")


def _known_class(task: dict, field: str) -> str:
    name = task[field]
    if not isinstance(name, str) or name not in CATALOG:
        raise _fail(field, f"unknown object class {name!r}")
    return name


def _check_shape(task: object) -> dict:
    if not isinstance(task, dict):
        raise TaskError(f"task: expected a dict, got {type(task).__name__}")
    extra = sorted(set(task) - set(TASK_KEYS))
    if extra:
        raise _fail(extra[0], f"unknown field (allowed: {', '.join(TASK_KEYS)})")
    for key in ("task_type", "object_target"):
        if task.get(key) is None:
            raise _fail(key, "missing")
    if task["task_type"] not in TASK_TYPES:
        raise _fail("task_type", f"unknown task type {task['task_type']!r} "
                                 f"(expected one of {', '.join(TASK_TYPES)})")
    out = {k: task.get(k) for k in TASK_KEYS}
    out["object_sliced"] = task.get("object_sliced", False)
    if not isinstance(out["object_sliced"], (bool, np.bool_)):
        raise _fail("object_sliced", f"expected true or false, got {out['object_sliced']!r}")
    out["object_sliced"] = bool(out["object_sliced"])
    return out


def _check_object(task: dict) -> str:
    """Check object_target/object_sliced; return the goal class."""
    obj = get_class(_known_class(task, "object_target"))
    if not obj.pickupable or obj.kind != "small":
        hint = " (name the whole object and set object_sliced)" if obj.kind == "slice" else ""
        raise _fail("object_target", f"{obj.name} is not a pickupable object{hint}")
    if task["object_sliced"] and not obj.sliceable:
        raise _fail("object_sliced", f"object_target {obj.name} is not sliceable")
    return obj.slices_into if task["object_sliced"] else obj.name


def _check_presence(task: dict) -> None:
    ttype = task["task_type"]
    for field in _CLASS_PARAMS:
        needed = field in REQUIRED_PARAMS[ttype]
        if needed and task[field] is None:
            raise _fail(field, f"required for {ttype}")
        if not needed and task[field] is not None:
            raise _fail(field, f"not allowed for {ttype} (must be None), got {task[field]!r}")
        if needed:
            _known_class(task, field)


def _check_parent(task: dict, goal: str) -> None:
    parent = task["parent_target"]
    if parent is None:
        return
    p = get_class(parent)
    if p.kind != "fixture" or not p.receptacle:
        raise _fail("parent_target", f"{parent} is not a receptacle fixture")
    placed = task["mrecep_target"] or goal
    if placed not in p.accepts:
        raise _fail("parent_target", f"{parent} does not accept {placed}")
    change = task_type(task["task_type"]).state_change
    if change and parent == change.appliance:
        raise _fail("parent_target", f"{parent} is where {task['task_type']} changes the "
                                     f"object's state; it cannot also be the goal receptacle")


def _check_mrecep(task: dict, goal: str) -> None:
    mrecep = task["mrecep_target"]
    if mrecep is None:
        return
    m = get_class(mrecep)
    if not m.movable_receptacle:
        raise _fail("mrecep_target", f"{mrecep} is not a movable (pickupable) receptacle")
    if goal not in m.accepts:
        raise _fail("mrecep_target", f"{mrecep} does not accept {goal}")


def _check_toggle(task: dict) -> None:
    lamp = task["toggle_target"]
    if lamp is not None and lamp not in LAMPS:
        raise _fail("toggle_target", f"{lamp} is not a lamp (expected one of {', '.join(LAMPS)})")


def _check_state_change(task: dict, goal: str) -> None:
    change = task_type(task["task_type"]).state_change
    if change is None:
        return
    prop, appliance = change.prop, change.appliance
    field = "object_sliced" if task["object_sliced"] else "object_target"
    if not getattr(get_class(goal), prop):
        raise _fail(field, f"{goal} is not {prop}")
    if goal not in get_class(appliance).accepts:
        raise _fail(field, f"{appliance} does not accept {goal}")


def validate_task(task: dict) -> dict:
    """Check a task dict; return a normalised copy with all six keys in canonical order.

    ``task_type`` and ``object_target`` are required; absent optional keys read as
    None (``object_sliced``: False). Raises :class:`TaskError` (a ``ValueError``) whose
    message starts with ``task.<field>:`` for the first bad field: unknown field, type
    or class; a parameter the type requires that is missing, or one it does not take;
    a non-sliceable object with ``object_sliced``; a parent, movable receptacle or lamp
    of the wrong kind or that does not accept the object; an object the type's state
    change does not apply to; a state-change appliance used as the parent.
    """
    task = _check_shape(task)
    goal = _check_object(task)
    _check_presence(task)
    _check_parent(task, goal)
    _check_mrecep(task, goal)
    _check_toggle(task)
    _check_state_change(task, goal)
    return task


def goal_class(task: dict) -> str:
    """The class the goal is about: ``object_target``, or its slice class when sliced."""
    task = validate_task(task)
    obj = task["object_target"]
    return get_class(obj).slices_into if task["object_sliced"] else obj


def task_id(task: dict, scene_id: str, seed: int) -> str:
    """ALFRED-style id ``{type}-{object}-{mrecep}-{parent}-{scene}-s{seed}``.

    The object is the goal class (``AppleSliced`` when sliced) and look_at's lamp
    fills the parent slot, both as ALFRED names its trials, e.g.
    ``pick_heat_then_place_in_recep-Apple-None-CounterTop-kitchen_0003-s17``.
    """
    task = validate_task(task)
    if not isinstance(scene_id, str) or not scene_id or any(c.isspace() for c in scene_id):
        raise ValueError(f"scene_id: expected a non-empty string without spaces, got {scene_id!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
    place = task["parent_target"] or task["toggle_target"]
    parts = (task["task_type"], goal_class(task), task["mrecep_target"], place)
    return "-".join(str(p) for p in parts) + f"-{scene_id}-s{int(seed)}"


# --- world-state helpers ----------------------------------------------------------------

def _check_state(state: object) -> dict:
    if not isinstance(state, dict) or not isinstance(state.get("objects"), dict):
        raise ValueError("state: expected a dict with an 'objects' dict")
    objects = state["objects"]
    for oid, o in objects.items():
        if not isinstance(o, dict) or o.get("cls") not in CATALOG:
            raise ValueError(f"state.objects[{oid!r}].cls: missing or unknown class")
        parent = o.get("parent")
        if parent is not None and parent not in objects:
            raise ValueError(f"state.objects[{oid!r}].parent: {parent!r} "
                             f"is not in state['objects']")
    held = state.get("held")
    if held is not None and held not in objects:
        raise ValueError(f"state.held: {held!r} is not in state['objects']")
    return objects


# --- goal conditions: each type counts its own (ecl_sim.task_types) ------------------

def goal_conditions(task: dict, state: dict) -> tuple[int, int]:
    """``(met, total)`` goal conditions of ``task`` in ``state``, counted as ALFRED does.

    Sliced variants: total +1 (two_obj: +2); met += ``min(#slice objects, k)`` with
    ``k`` that number, and every other condition concerns the slice class.
    """
    task = validate_task(task)
    objects = _check_state(state)
    goal = goal_class(task)
    ttype = task_type(task["task_type"])
    met, total = ttype.count(task, goal, objects, state)
    if task["object_sliced"]:
        k = ttype.slice_conditions
        met, total = met + min(len(_live(objects, goal)), k), total + k
    return met, total


def success(task: dict, state: dict) -> bool:
    """ALFRED's success: every goal condition is met."""
    met, total = goal_conditions(task, state)
    return met == total


def _closed_openables(objects: dict) -> list[str]:
    return sorted(i for i, o in objects.items()
                  if get_class(o["cls"]).openable and not o.get("open", False))


def strict_success(task: dict, start_state: dict, end_state: dict) -> bool:
    """:func:`success`, and every openable closed at the start is closed at the end.

    ALFRED's own check leaves doors open; this stricter one does not. An openable
    missing from ``end_state`` counts as left open.
    """
    if not success(task, end_state):
        return False
    start, end = _check_state(start_state), end_state["objects"]
    return all(i in end and not end[i].get("open", False) for i in _closed_openables(start))


# --- the t = 0 snapshot of a scene spec --------------------------------------------------

def _thing_state(cls: str, parent: str | None, states: dict) -> dict:
    c = get_class(cls)
    d = {"cls": cls, "parent": parent, "held": False, "sliced": False, "slice_of": None,
         "hot": False, "cold": False, "clean": False}
    if c.toggleable:
        d["on"] = bool(states.get("on", False))
    if c.openable:
        d["open"] = bool(states.get("open", False))
    return d


def initial_state(spec: SceneSpec) -> dict:
    """The world-state snapshot of ``spec`` at t = 0, as this module reads it.

    Objects sit in their spec receptacle, fixtures on their mounting parent; nothing is
    held, sliced, hot, cold or clean (those are events); lamps and appliances are off and
    doors closed unless an object's ``states`` says ``on``/``open``.
    """
    objects = {f.id: _thing_state(f.cls, f.parent, {}) for f in spec.fixtures}
    objects.update({o.id: _thing_state(o.cls, o.receptacle, o.states) for o in spec.objects})
    return {"objects": objects, "held": None}


# --- feasibility -------------------------------------------------------------------------

def _scene_facts(spec: SceneSpec) -> dict:
    return {"fixtures": {f.cls for f in spec.fixtures},
            "objects": Counter(o.cls for o in spec.objects),
            "state": initial_state(spec), "spec": spec, "fit_cache": {}}


def _sizes(spec: SceneSpec, cls: str, sliced: bool) -> list[list[float]]:
    """Footprints of the instances of ``cls`` (of one of their slices when sliced)."""
    from ecl_sim import meshes
    out = []
    for o in spec.objects:
        if o.cls == cls:
            out.append(meshes.slice_layout(cls, o.size)[0]["size"] if sliced else list(o.size))
    return out


# Slack added to an object's width and depth when the sampler checks that it fits in a
# receptacle that already holds something. The spec's boxes are exact, but the live
# world's free-spot search (what PutObject uses) sees PyBullet's AABBs of the things
# already there, a few millimetres larger, after they settled: a gap the spec leaves
# with 0.05 mm to spare is no room at all in the simulator. An empty receptacle has no
# such obstacles, so it gets none.
FIT_SLACK = 0.01


def _with_slack(size) -> list[float]:
    return [float(size[0]) + FIT_SLACK, float(size[1]) + FIT_SLACK, float(size[2])]


def _holder_fits(spec: SceneSpec, sizes, holder_id: str) -> bool:
    from ecl_sim.fit import fits_in_spec
    occupied = any(o.receptacle == holder_id for o in spec.objects)
    return fits_in_spec(spec, [_with_slack(s) if occupied else list(s) for s in sizes], holder_id)


def _class_fits(facts: dict, sizes: list, recep_cls: str) -> bool:
    """Objects of ``sizes`` (one, or two put there together) fit in free space of one
    ``recep_cls`` instance (with :data:`FIT_SLACK` where it already holds something;
    cached per call)."""
    spec = facts["spec"]
    key = (tuple(map(tuple, sizes)), recep_cls)
    if key not in facts["fit_cache"]:
        holders = [t.id for t in spec.things() if t.cls == recep_cls]
        facts["fit_cache"][key] = any(_holder_fits(spec, sizes, h) for h in holders)
    return facts["fit_cache"][key]


def _two_obj_sizes(task: dict, facts: dict) -> list[list[list[float]]]:
    """The pairs of sizes a two_obj task may put in its parent together: two slices of
    one object, or two of the instances not already in a parent_target instance."""
    spec = facts["spec"]
    if task["object_sliced"]:
        return [[s, s] for s in _sizes(spec, task["object_target"], True)]
    objects = facts["state"]["objects"]
    free = [o for o in spec.objects if o.cls == task["object_target"]
            and not _parent_is(objects, o.id, task["parent_target"])]
    return [[list(a.size), list(b.size)] for k, a in enumerate(free) for b in free[k + 1:]]


def _physically_fits(task: dict, facts: dict) -> bool:
    """Each put the task needs has room for one and the same object: in the appliance
    (clean / heat / cool), in the mrecep or else the parent; for movable_recep some
    mrecep also fits in the parent. two_obj: some two target objects (two slices, if
    sliced) fit in one parent instance *together* (:func:`ecl_sim.fit.room_for`)."""
    spec = facts["spec"]
    parent, mrecep = task["parent_target"], task["mrecep_target"]
    ttype = task_type(task["task_type"])
    if ttype.objects == 2:
        return any(_class_fits(facts, pair, parent) for pair in _two_obj_sizes(task, facts))
    change = ttype.state_change
    dests = [c for c in (change and change.appliance, mrecep or parent) if c]

    def fits_all(size) -> bool:
        return all(_class_fits(facts, [size], d) for d in dests)
    if not any(fits_all(s) for s in _sizes(spec, task["object_target"], task["object_sliced"])):
        return False
    return not mrecep or any(_class_fits(facts, [m], parent) for m in _sizes(spec, mrecep, False))


def _candidates(task_type: str, facts: dict):
    """Every parameter combination built from classes present in the scene."""
    objs = sorted(c for c in facts["objects"] if get_class(c).kind == "small")
    parents = sorted(c for c in facts["fixtures"] if get_class(c).receptacle)
    mreceps = sorted(c for c in facts["objects"] if get_class(c).movable_receptacle)
    lamps = sorted(c for c in facts["fixtures"] if c in LAMPS)
    need = REQUIRED_PARAMS[task_type]
    options = {"parent_target": parents, "mrecep_target": mreceps, "toggle_target": lamps}
    choices = [options[f] if f in need else [None] for f in _CLASS_PARAMS]
    for obj, sliced, (parent, mrecep, lamp) in product(objs, (False, True), product(*choices)):
        yield {"task_type": task_type, "object_target": obj, "parent_target": parent,
               "mrecep_target": mrecep, "toggle_target": lamp, "object_sliced": sliced}


def _free_instances(task: dict, facts: dict) -> int:
    """Target objects not already in a parent_target instance at the start."""
    objects = facts["state"]["objects"]
    return sum(1 for o in _live(objects, task["object_target"])
               if not _parent_is(objects, o, task["parent_target"]))


def _scene_allows(task: dict, facts: dict) -> bool:
    fixtures = facts["fixtures"]
    ttype = task_type(task["task_type"])
    if task["object_sliced"]:
        if not any(k in facts["objects"] for k in KNIVES) or KNIFE_PUTDOWN not in fixtures:
            return False
        # slicing a tomato that sits in the goal fridge would put slices there at once
        if ttype.free_needed and _free_instances(task, facts) < 1:
            return False
    elif _free_instances(task, facts) < ttype.free_needed:
        return False
    change = ttype.state_change
    if change and not {change.appliance, *change.needs} <= fixtures:
        return False
    if goal_conditions(task, facts["state"])[0] > 0:  # nothing done may already count
        return False
    return _physically_fits(task, facts)


def _is_valid(task: dict) -> bool:
    try:
        validate_task(task)
    except TaskError:
        return False
    return True


def _check_type_arg(task_type: str | None) -> tuple[str, ...]:
    if task_type is None:
        return TASK_TYPES
    if task_type not in TASK_TYPES:
        raise ValueError(f"task_type: unknown task type {task_type!r} "
                         f"(expected one of {', '.join(TASK_TYPES)})")
    return (task_type,)


def feasible_tasks(spec: SceneSpec, task_type: str | None = None) -> list[dict]:
    """Every feasible task for ``spec`` (of one type, or all), in a fixed order.

    Order: by :data:`TASK_TYPES`, then by (object_target, object_sliced, parent_target,
    mrecep_target, toggle_target) -- independent of the spec's listing order.

    A combination is feasible when it passes :func:`validate_task` (the catalog rules:
    parent is a receptacle fixture accepting the object -- the slice class if sliced,
    the movable receptacle for movable_recep; mrecep is a pickupable receptacle
    accepting the object; lamp for look_at; the object is cleanable/heatable/coolable
    and the SinkBasin/Microwave/Fridge accepts it; that appliance is not the parent) and
    the scene supports it:

    * every class it names is present: object_target and mrecep_target among
      ``spec.objects``; parent_target and toggle_target among ``spec.fixtures``
      (ALFRED's parents are fixtures, never movable objects);
    * clean needs SinkBasin and Faucet, heat a Microwave, cool a Fridge;
    * sliced: a Knife or ButterKnife object and a CounterTop (where the program puts
      the knife down) exist; one sliceable instance suffices, even for two_obj,
      because slicing makes several slices;
    * unsliced simple / two_obj: at least 1 / 2 target instances that do not already
      sit in a parent_target instance; sliced: at least 1;
    * no goal condition is already met in :func:`initial_state` (an agent that does
      nothing scores GC = 0; benchmark version 2 -- version 1 rejected only tasks whose
      every condition was met, so a target already in its receptacle earned points);
    * every put has room (:mod:`ecl_sim.fit`): some instance of the object (or of its
      slice) fits in free space of some parent instance and of the appliance for
      clean / heat / cool; for movable_recep it fits in the mrecep and some mrecep in
      the parent; for two_obj some two target objects fit in one parent *together*.
    """
    facts = _scene_facts(spec)
    out = []
    for ttype in _check_type_arg(task_type):
        found = [t for t in _candidates(ttype, facts) if _is_valid(t) and _scene_allows(t, facts)]
        found.sort(key=lambda t: (t["object_target"], t["object_sliced"], t["parent_target"] or "",
                                  t["mrecep_target"] or "", t["toggle_target"] or ""))
        out.extend(found)
    return out


def sample_task(spec: SceneSpec, rng: np.random.Generator,
                task_type: str | None = None) -> dict | None:
    """A feasible task: uniform over the feasible types, then over that type's combos.

    Deterministic given ``rng``'s state; None when the scene has no feasible task (of
    ``task_type``, if given).
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    by_type = {t: feasible_tasks(spec, t) for t in _check_type_arg(task_type)}
    types = [t for t, combos in by_type.items() if combos]
    if not types:
        return None
    combos = by_type[types[int(rng.integers(len(types)))]]
    return dict(combos[int(rng.integers(len(combos)))])


def knife_class(spec: SceneSpec) -> str | None:
    """The knife class a sliced task's program should use in ``spec``: Knife if the scene
    has one, else ButterKnife, else None."""
    present = {o.cls for o in spec.objects}
    return next((k for k in KNIVES if k in present), None)
