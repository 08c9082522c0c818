"""The pieces task-type program templates are built from (rules in :mod:`ecl_sim.programs`).

A subgoal is ``{"action": ..., "target": cls}`` (``PutObject`` adds ``"receptacle"``).
"""

from __future__ import annotations

from ecl_sim.catalog import get_class

# Where the knife is put down after slicing; sliced tasks need one in the scene.
KNIFE_PUTDOWN = "CounterTop"


def subgoal(action: str, target: str) -> dict:
    return {"action": action, "target": target}


def put(obj: str, recep: str) -> list[dict]:
    """PutObject, wrapped in Open/Close for an openable receptacle."""
    step = {"action": "PutObject", "target": obj, "receptacle": recep}
    if get_class(recep).openable:
        return [subgoal("OpenObject", recep), step, subgoal("CloseObject", recep)]
    return [step]


def place(obj: str, recep: str) -> list[dict]:
    """Go to ``recep`` and put ``obj`` there."""
    return [subgoal("GotoLocation", recep), *put(obj, recep)]


def pick(obj: str) -> list[dict]:
    """Go to ``obj`` and pick it up."""
    return [subgoal("GotoLocation", obj), subgoal("PickupObject", obj)]


def acquire(task: dict, goal: str, knife: str) -> list[dict]:
    """Subgoals that end with the goal object (``goal``: a slice of it, if sliced) in hand."""
    obj = task["object_target"]
    if not task["object_sliced"]:
        return pick(obj)
    return [*pick(knife), subgoal("GotoLocation", obj), subgoal("SliceObject", obj),
            *place(knife, KNIFE_PUTDOWN), *pick(goal)]
