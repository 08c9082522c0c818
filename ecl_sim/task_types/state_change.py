"""What clean, heat and cool have in common: change the object's state, then place it.

:func:`state_change_type` builds such a type from its :class:`StateChange`; each of
ALFRED's three lives in its own module.
"""

from __future__ import annotations

from ecl_sim.task_types import subgoals as sg
from ecl_sim.task_types.base import GoalLanguage, StateChange, TaskType
from ecl_sim.task_types.place_wording import GOAL_FIRST, I_WANT, IMPERATIVE, TERSE
from ecl_sim.task_types.snapshot import live, parent_is

TEMPLATES: dict[str, tuple[str, ...]] = {
    "imperative": IMPERATIVE,
    "terse": TERSE,
    "goal_first": GOAL_FIRST + (
        "{the_obj} should end up {st_adj} {at} {the_recep}",
        "{the_obj} need{s} to be {st_verb_pp} and then {put_pp} {prep} {the_recep}",
        "{the_obj} should be {st_adj} and {at} {the_recep}",
    ),
    "i_want": I_WANT + ("I want {the_obj} {st_verb_pp} and {put_pp} {prep} {the_recep}",),
    "sequence": (
        "{put} {the_obj} {prep} {the_recep} after {st_verb_ing} {it}",
        "{put} {the_obj} {prep} {the_recep}, but {st_verb} {it} first",
        "{st_verb} {the_obj} {st_where} before {put_ing} {it} {prep} {the_recep}",
        "{put} {the_obj} {prep} {the_recep} once {it} {is} {st_adj}",
    ),
    "unseen_goal_first": ("{the_obj} {is} supposed to end up {st_adj} {at} {the_recep}",),
}


def clauses(rng) -> list[str]:
    """A composed goal: (sometimes) pick up, change the state, put."""
    return (["pick"] if rng.random() < 0.3 else []) + ["state", "put"]


def _counter(flag: str):
    def count(task, goal, objects, state):
        """Clean / heat / cool an object, then place it in a receptacle.

        **Task Description:**
        Wash an object of class ``object_target`` (a slice, if sliced) in a SinkBasin under
        a running Faucet / heat it in a running Microwave / cool it in the Fridge, then put
        it in or on a ``parent_target`` instance.

        **Success Conditions (3):**
        1. some target object is clean / hot / cold (the event flag);
        2. some target object's direct parent is a ``parent_target`` instance;
        3. some target object meets both 1 and 2.
        """
        targets = live(objects, goal)
        changed = {o for o in targets if objects[o].get(flag)}
        placed = {o for o in targets if parent_is(objects, o, task["parent_target"])}
        return int(bool(changed)) + int(bool(placed)) + int(bool(changed & placed)), 3
    return count


def _program(change: StateChange):
    def program(task, goal, knife):
        """Go to the appliance, one macro subgoal (it opens, uses and closes the appliance
        itself), then place the object."""
        return [*sg.acquire(task, goal, knife), sg.subgoal("GotoLocation", change.appliance),
                sg.subgoal(change.action, goal), *sg.place(goal, task["parent_target"])]
    return program


def state_change_type(name: str, label: str, rank: int, change: StateChange) -> TaskType:
    """The type that applies ``change`` to the object, then puts it in ``parent_target``."""
    return TaskType(name=name, label=label, rank=rank, required_params=("parent_target",),
                    count=_counter(change.flag), program=_program(change),
                    language=GoalLanguage("state", TEMPLATES, clauses, receptacle_verbs=True),
                    state_change=change)
