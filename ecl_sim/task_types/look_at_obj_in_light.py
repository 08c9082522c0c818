"""ALFRED's ``look_at_obj_in_light``: hold an object and switch on a lamp."""

from __future__ import annotations

from ecl_sim.task_types import subgoals as sg
from ecl_sim.task_types.base import GoalLanguage, TaskType
from ecl_sim.task_types.snapshot import live


def count(task, goal, objects, state):
    """Examine an object under a lamp.

    **Task Description:**
    Hold an object of class ``object_target`` (a slice, if sliced) and switch on a
    ``toggle_target`` lamp.

    **Success Conditions (2):**
    1. the held object (``state["held"]``) is a target object;
    2. some ``toggle_target`` instance is on (and visible, where the snapshot says).
    """
    held = state.get("held")
    holding = held is not None and held in live(objects, goal)
    lit = any(o.get("on") and o.get("visible", True) for o in
              (objects[i] for i in live(objects, task["toggle_target"])))
    return int(holding) + int(lit), 2


def program(task, goal, knife):
    lamp = task["toggle_target"]
    return [*sg.acquire(task, goal, knife), sg.subgoal("GotoLocation", lamp),
            sg.subgoal("ToggleObject", lamp)]


TEMPLATES: dict[str, tuple[str, ...]] = {
    "imperative": (
        "{look} {the_obj} {light}", "{look} {a_obj} {light}",
        "{hold} {the_obj} {light}", "hold {the_obj} up to {the_lamp}",
        "{look} {the_obj} with {the_lamp} on", "use {the_lamp} to {look} {the_obj}",
    ),
    "terse": ("{obj} {light}", "{obj} under {lamp}", "{lamp} on, {obj} in hand",
              "{a_obj} {light}"),
    "goal_first": ("{the_obj} should be {look_pp} {light}",
                   "{the_obj} need{s} to be {look_pp} {light}",
                   "{the_lamp} should be on while {the_obj} {is} {look_pp}"),
    "i_want": ("I want to {look} {the_obj} {light}", "I'd like a look at {the_obj} {light}",
               "I need to see {the_obj} {light}"),
    "sequence": ("{turn_on} {the_lamp} while {hold_ing} {the_obj}",
                 "{turn_on} {the_lamp} to {look} {the_obj}",
                 "{look} {the_obj} after {turn_on_ing} {the_lamp}",
                 "{hold} {the_obj} and {turn_on} {the_lamp}"),
    "unseen_goal_first": ("{the_obj} {is} supposed to be {look_pp} {light}",),
}


def clauses(rng) -> list[str]:
    """A composed goal: pick up and switch on, or switch on and look."""
    return ["pick", "lamp"] if rng.random() < 0.6 else ["lamp", "look"]


TASK_TYPE = TaskType(
    name="look_at_obj_in_light", label="look in light", rank=30, required_params=("toggle_target",),
    count=count, program=program, language=GoalLanguage("look", TEMPLATES, clauses))
