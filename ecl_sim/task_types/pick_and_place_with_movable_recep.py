"""ALFRED's ``pick_and_place_with_movable_recep``: an object in a movable receptacle, and
that receptacle in or on a fixture."""

from __future__ import annotations

from ecl_sim.task_types import subgoals as sg
from ecl_sim.task_types.base import GoalLanguage, TaskType
from ecl_sim.task_types.snapshot import live, parent_is


def count(task, goal, objects, state):
    """Place an object in a movable receptacle, and that receptacle in a fixture.

    **Task Description:**
    Put an object of class ``object_target`` (a slice, if sliced) in an
    ``mrecep_target`` instance (Bowl, Plate, Pan, Pot, Mug, Cup), and put that
    receptacle in or on a ``parent_target`` instance.

    **Success Conditions (3):**
    1. some target object's direct parent is an ``mrecep_target`` instance;
    2. some ``mrecep_target`` instance's direct parent is a ``parent_target`` instance;
    3. some target object's direct parent is an ``mrecep_target`` instance whose direct
       parent is a ``parent_target`` instance.
    """
    mrecep, parent = task["mrecep_target"], task["parent_target"]
    in_mrecep = [o for o in live(objects, goal) if parent_is(objects, o, mrecep)]
    mrecep_placed = any(parent_is(objects, m, parent) for m in live(objects, mrecep))
    chained = any(parent_is(objects, objects[o]["parent"], parent) for o in in_mrecep)
    return int(bool(in_mrecep)) + int(mrecep_placed) + int(chained), 3


def program(task, goal, knife):
    """The receptacle is picked up right after the object goes in (the agent is there)."""
    mrecep = task["mrecep_target"]
    return [*sg.acquire(task, goal, knife), sg.subgoal("GotoLocation", mrecep),
            *sg.put(goal, mrecep), sg.subgoal("PickupObject", mrecep),
            *sg.place(mrecep, task["parent_target"])]


TEMPLATES: dict[str, tuple[str, ...]] = {
    "imperative": (
        "{put} {a_mrecep} {with_obj} {prep} {the_recep}",
        "{move} {a_mrecep} {with_obj} to {the_recep}",
        "{put} {a_obj} {mprep} {a_mrecep} {prep} {the_recep}",
        "{move} {the_obj} {mprep} {the_mrecep} to {the_recep}",
        "{put} {the_obj} and {the_mrecep} {prep} {the_recep}",
        "{put} {the_mrecep} and {the_obj} {prep} {the_recep}",
    ),
    "terse": ("{obj} {mprep} {mrecep} {at} {recep}", "{mrecep} with {obj} to {recep}",
              "{mrecep} of {objs} {at} {the_recep}", "{a_mrecep} {with_obj} {at} {the_recep}"),
    "goal_first": ("{the_mrecep} with {the_obj} {in_it_m} should end up {at} {the_recep}",
                   "{a_mrecep} {with_obj} go{es_m} {at} {the_recep}",
                   "{the_obj} should go in {a_mrecep} {at} {the_recep}"),
    "i_want": ("I need {a_mrecep} {with_obj} {at} {the_recep}",
               "I want {a_mrecep} {with_obj} {at} {the_recep}",
               "I'd like {a_mrecep} {with_obj} {at} {the_recep}"),
    "sequence": ("{put} {the_mrecep} {prep} {the_recep} after {put_ing} {a_obj} {mprep} it",
                 "{put} {a_obj} {mprep} {the_mrecep} before {move_ing} it to {the_recep}"),
    "unseen_goal_first": ("{the_mrecep} with {the_obj} {in_it_m} is supposed to end up "
                          "{at} {the_recep}",),
}


def clauses(rng) -> list[str]:
    """A composed goal: the object into the receptacle, the receptacle to the fixture."""
    return ["mput", "mmove"]


TASK_TYPE = TaskType(
    name="pick_and_place_with_movable_recep", label="movable recep.",
    rank=70,
    required_params=("parent_target", "mrecep_target"), count=count, program=program,
    language=GoalLanguage("movable", TEMPLATES, clauses))
