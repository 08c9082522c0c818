"""Subtask programs: one template per ALFRED task type (ECL, Ding et al. 2022, Sec. 3.1).

Each registered task type (:mod:`ecl_sim.task_types`) holds its template; this module
states the rules they follow, builds programs and reads and writes their text form.

ECL's parser predicts the task type and its arguments; a fixed template per type then
expands them into a program of high-level subgoals, which the executor carries out::

    {"action": "GotoLocation", "target": cls}
    {"action": "PickupObject", "target": cls}
    {"action": "PutObject", "target": cls, "receptacle": cls}
    {"action": "OpenObject" | "CloseObject" | "ToggleObject" | "SliceObject"
               | "HeatObject" | "CoolObject" | "CleanObject", "target": cls}

Targets are classes; the executor picks the instance. Template rules:

* Getting the goal object: ``GotoLocation(obj), PickupObject(obj)``. Sliced: go to and
  pick up the knife, go to the object, slice it, ``GotoLocation(CounterTop)``,
  ``PutObject(knife, CounterTop)``, ``GotoLocation(slice)``, ``PickupObject(slice)``.
  The two extra GotoLocations are always emitted: a template cannot know whether the
  object lies on a CounterTop, and a GotoLocation to where the agent already stands
  costs the executor nothing, so the program stays one fixed shape per type. The
  knife class defaults to ``Knife``; pass ``knife="ButterKnife"`` for scenes that only
  have one (:func:`ecl_sim.tasks.knife_class`).
* Every PickupObject follows a GotoLocation to its class, except picking up the
  movable receptacle right after putting the object in it (the agent is there).
* ``PutObject`` into an openable receptacle (catalog ``openable``: Fridge, Cabinet,
  Drawer, Microwave) is wrapped in ``OpenObject`` before and ``CloseObject`` after.
  Opening a closed receptacle to *pick up* from it is the executor's business, as in
  ALFRED's PickupObject subgoal; a template does not know where the object starts.
* ``HeatObject`` / ``CoolObject`` / ``CleanObject`` are single macro subgoals (they
  open, use and close the appliance themselves), after ``GotoLocation`` of the
  Microwave / Fridge / SinkBasin.
* two_obj repeats the pick-and-place pair; the executor must pick an object not
  already placed and put both into the same parent instance (the goal counts one
  instance).

Text form (:func:`program_to_text` / :func:`parse_program_text`)::

    1. GotoLocation(Knife), 2. PickupObject(Knife), 3. PutObject(Knife, CounterTop)
"""

from __future__ import annotations

import re
from collections.abc import Mapping

from ecl_sim.catalog import CATALOG, KNIVES
from ecl_sim.task_types import FieldView, task_type
from ecl_sim.tasks import goal_class, validate_task

ACTIONS: tuple[str, ...] = ("GotoLocation", "PickupObject", "PutObject", "OpenObject",
                            "CloseObject", "ToggleObject", "SliceObject", "HeatObject",
                            "CoolObject", "CleanObject")

# The macro subgoal each state-change type uses (a live view of the task-type registry).
STATE_CHANGE_ACTIONS: Mapping[str, str] = FieldView(
    lambda t: t.state_change.action, keep=lambda t: t.state_change is not None)


def build_program(task: dict, knife: str = "Knife") -> list[dict]:
    """The subgoal program for ``task`` (validated first); ``knife`` is used when sliced.

    The template is the ``program`` of the task's registered type
    (:mod:`ecl_sim.task_types`), built from :mod:`ecl_sim.task_types.subgoals`.
    """
    task = validate_task(task)
    if knife not in KNIVES:
        raise ValueError(f"knife: expected one of {', '.join(KNIVES)}, got {knife!r}")
    return task_type(task["task_type"]).program(task, goal_class(task), knife)


# --- text form --------------------------------------------------------------------------

def _check_subgoal(sg: object, where: str) -> list[str]:
    """Validate one subgoal dict; return its arguments in text order."""
    if not isinstance(sg, dict) or sg.get("action") not in ACTIONS:
        action = sg.get("action") if isinstance(sg, dict) else sg
        raise ValueError(f"{where}: unknown action {action!r}")
    keys = ("target", "receptacle") if sg["action"] == "PutObject" else ("target",)
    if set(sg) != {"action", *keys}:
        raise ValueError(f"{where}: {sg['action']} takes exactly the keys "
                         f"{', '.join(('action',) + keys)}, got {', '.join(sorted(sg))}")
    for k in keys:
        if sg[k] not in CATALOG:
            raise ValueError(f"{where}.{k}: unknown object class {sg[k]!r}")
    return [sg[k] for k in keys]


def program_to_text(program: list[dict]) -> str:
    """``"1. GotoLocation(Knife), 2. PickupObject(Knife), ..."``; ``""`` for no subgoals."""
    items = []
    for i, sg in enumerate(program):
        args = _check_subgoal(sg, f"program[{i}]")
        items.append(f"{i + 1}. {sg['action']}({', '.join(args)})")
    return ", ".join(items)


_ITEM = re.compile(r"\s*(\d+)\.\s*(\w+)\(([^()]*)\)\s*")
_SEP = re.compile(r",")


def _parse_item(text: str, pos: int, expect: int) -> tuple[dict, int]:
    m = _ITEM.match(text, pos)
    if m is None:
        raise ValueError(f"program text item {expect}: expected 'N. Action(Class[, Class])' "
                         f"at character {pos}: {text[pos:pos + 40]!r}")
    number, action, args = int(m.group(1)), m.group(2), [a.strip() for a in m.group(3).split(",")]
    if number != expect:
        raise ValueError(f"program text item {expect}: numbered {number}")
    keys = ("target", "receptacle") if action == "PutObject" else ("target",)
    if len(args) != len(keys):
        raise ValueError(f"program text item {expect}: {action} takes {len(keys)} "
                         f"argument(s), got {len(args)}")
    sg = {"action": action, **dict(zip(keys, args))}
    _check_subgoal(sg, f"program text item {expect}")
    return sg, m.end()


def parse_program_text(s: str) -> list[dict]:
    """Inverse of :func:`program_to_text`; raises ValueError naming the bad item."""
    if not isinstance(s, str):
        raise ValueError(f"program text: expected a string, got {type(s).__name__}")
    program: list[dict] = []
    pos = 0
    while s[pos:].strip():
        if program:
            sep = _SEP.match(s, pos)
            if sep is None:
                raise ValueError(f"program text item {len(program) + 1}: expected ',' at "
                                 f"character {pos}: {s[pos:pos + 40]!r}")
            pos = sep.end()
        sg, pos = _parse_item(s, pos, len(program) + 1)
        program.append(sg)
    return program
