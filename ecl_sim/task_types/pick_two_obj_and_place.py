"""ALFRED's ``pick_two_obj_and_place``: put two objects of one class in one receptacle."""

from __future__ import annotations

from collections import Counter

from ecl_sim.task_types import subgoals as sg
from ecl_sim.task_types.base import GoalLanguage, TaskType
from ecl_sim.task_types.place_wording import PLACE_TEMPLATES, place_clauses
from ecl_sim.task_types.snapshot import live, parent_is


def count(task, goal, objects, state):
    """Pick two objects of one class and place both in the same receptacle.

    **Task Description:**
    Put two objects of class ``object_target`` (two slices, if sliced) in or on one
    instance of ``parent_target``.

    **Success Conditions (2):**
    1.-2. ``min(n, 2)`` where ``n`` is the largest number of target objects whose
    direct parent is one and the same ``parent_target`` instance (ALFRED's max over
    receptacles: objects split over two instances count only the larger share).
    """
    parent = task["parent_target"]
    per_instance = Counter(objects[o]["parent"] for o in live(objects, goal)
                           if parent_is(objects, o, parent))
    return min(max(per_instance.values(), default=0), 2), 2


def program(task, goal, knife):
    """The pick-and-place pair twice; the executor must pick an object not yet placed and
    put both into the same parent instance (the goal counts one instance)."""
    parent = task["parent_target"]
    return [*sg.acquire(task, goal, knife), *sg.place(goal, parent), *sg.pick(goal),
            *sg.place(goal, parent)]


TASK_TYPE = TaskType(
    name="pick_two_obj_and_place", label="two objects", rank=20, required_params=("parent_target",),
    count=count, program=program,
    language=GoalLanguage("place", PLACE_TEMPLATES, place_clauses, receptacle_verbs=True),
    objects=2, free_needed=2)
