"""ALFRED's ``pick_and_place_simple``: put one object in or on a receptacle."""

from __future__ import annotations

from ecl_sim.task_types import subgoals as sg
from ecl_sim.task_types.base import GoalLanguage, TaskType
from ecl_sim.task_types.place_wording import PLACE_TEMPLATES, place_clauses
from ecl_sim.task_types.snapshot import live, parent_is


def count(task, goal, objects, state):
    """Pick an object and place it in a receptacle.

    **Task Description:**
    Pick up an object of class ``object_target`` (a slice of one, if sliced) and put it
    in or on an instance of ``parent_target``.

    **Success Conditions (1):**
    1. some target object's direct parent is a ``parent_target`` instance.
    """
    placed = any(parent_is(objects, o, task["parent_target"]) for o in live(objects, goal))
    return int(placed), 1


def program(task, goal, knife):
    return [*sg.acquire(task, goal, knife), *sg.place(goal, task["parent_target"])]


TASK_TYPE = TaskType(
    name="pick_and_place_simple", label="pick & place", rank=10, required_params=("parent_target",),
    count=count, program=program,
    language=GoalLanguage("place", PLACE_TEMPLATES, place_clauses, receptacle_verbs=True),
    free_needed=1)
