"""Tests for ecl_sim.task_types: the registry, its errors, its views, and a toy type that
registers from this file alone and is picked up everywhere."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_sim import language, programs, tasks
from ecl_sim.splits import list_scenes, load_scene
from ecl_sim.task_types import (TASK_TYPE_REGISTRY, GoalLanguage, TaskType, UnknownTaskType,
                                register, task_type, unregister)
from ecl_sim.task_types import subgoals as sg
from ecl_sim.task_types.base import GOAL_SHAPES
from ecl_sim.task_types.snapshot import live, parent_is

ALFRED_ORDER = ("pick_and_place_simple", "pick_two_obj_and_place", "look_at_obj_in_light",
                "pick_clean_then_place_in_recep", "pick_heat_then_place_in_recep",
                "pick_cool_then_place_in_recep", "pick_and_place_with_movable_recep")

# --- a toy type, defined here and nowhere else --------------------------------------------

TOY = "pick_and_deliver_to_recep"


def _toy_count(task, goal, objects, state):
    """1 condition: some target object sits in a parent_target instance."""
    return int(any(parent_is(objects, o, task["parent_target"]) for o in live(objects, goal))), 1


def _toy_program(task, goal, knife):
    return [*sg.acquire(task, goal, knife), *sg.place(goal, task["parent_target"])]


_TOY_TEMPLATES = {shape: ("deliver {the_obj} {prep} {the_recep}",) for shape in GOAL_SHAPES}


def _toy_type(**overrides) -> TaskType:
    fields = dict(name=TOY, label="deliver", rank=990, required_params=("parent_target",),
                  count=_toy_count, program=_toy_program,
                  language=GoalLanguage("deliver", _TOY_TEMPLATES, lambda rng: ["pick", "put"]),
                  free_needed=1)
    return TaskType(**{**fields, **overrides})


@pytest.fixture
def toy():
    register(_toy_type())
    try:
        yield task_type(TOY)
    finally:
        unregister(TOY)


def _task(task_type_name, obj, parent=None, **rest):
    return {"task_type": task_type_name, "object_target": obj, "parent_target": parent,
            "mrecep_target": None, "toggle_target": None, "object_sliced": False, **rest}


# --- the seven ALFRED types ---------------------------------------------------------------

def test_the_seven_types_in_the_benchmark_order():
    assert tuple(tasks.TASK_TYPES) == ALFRED_ORDER
    assert tasks.TASK_TYPES == ALFRED_ORDER and tasks.TASK_TYPES[2] == "look_at_obj_in_light"
    assert tuple(TASK_TYPE_REGISTRY) == ALFRED_ORDER


def test_views_hold_the_tables_they_replaced():
    assert dict(tasks.REQUIRED_PARAMS) == {
        **{t: ("parent_target",) for t in ALFRED_ORDER},
        "look_at_obj_in_light": ("toggle_target",),
        "pick_and_place_with_movable_recep": ("parent_target", "mrecep_target")}
    assert dict(tasks.STATE_CHANGES) == {
        "pick_clean_then_place_in_recep": ("clean", "cleanable", "SinkBasin", ("Faucet",)),
        "pick_heat_then_place_in_recep": ("hot", "heatable", "Microwave", ()),
        "pick_cool_then_place_in_recep": ("cold", "coolable", "Fridge", ())}
    assert dict(programs.STATE_CHANGE_ACTIONS) == {
        "pick_clean_then_place_in_recep": "CleanObject",
        "pick_heat_then_place_in_recep": "HeatObject",
        "pick_cool_then_place_in_recep": "CoolObject"}
    assert "pick_and_place_simple" not in tasks.STATE_CHANGES
    assert tasks.STATE_CHANGES.get("pick_and_place_simple") is None
    with pytest.raises(KeyError):
        tasks.REQUIRED_PARAMS["no_such_type"]


def test_slice_conditions_and_free_objects_per_type():
    assert {t: task_type(t).slice_conditions for t in ALFRED_ORDER} == {
        **{t: 1 for t in ALFRED_ORDER}, "pick_two_obj_and_place": 2}
    assert {t: task_type(t).free_needed for t in ALFRED_ORDER if task_type(t).free_needed} == {
        "pick_and_place_simple": 1, "pick_two_obj_and_place": 2}


def test_labels_are_the_ones_reports_use():
    from ecl_sim.report import TASK_LABELS
    assert {t: task_type(t).label for t in ALFRED_ORDER} == TASK_LABELS


@pytest.mark.parametrize("name", ALFRED_ORDER)
def test_each_counter_states_its_conditions(name):
    assert "Success Conditions" in task_type(name).count.__doc__


# --- registry errors ----------------------------------------------------------------------

def test_unknown_type_names_it_and_lists_the_known_ones():
    with pytest.raises(UnknownTaskType) as err:
        task_type("pick_and_juggle")
    assert isinstance(err.value, ValueError)
    msg = str(err.value)
    assert "'pick_and_juggle'" in msg and all(t in msg for t in ALFRED_ORDER)
    with pytest.raises(UnknownTaskType, match="None"):
        task_type(None)
    with pytest.raises(UnknownTaskType, match="pick_and_juggle"):
        unregister("pick_and_juggle")


@pytest.mark.parametrize("overrides, match", [
    ({"name": "pick_and_place_simple"}, "already registered"),
    ({"rank": 10}, "rank 10 .*pick_and_place_simple has it"),
    ({"rank": True}, "rank"),
    ({"label": ""}, "label"),
    ({"name": "two words"}, "name"),
    ({"required_params": ("lamp",)}, "required_params .*parent_target"),
    ({"required_params": ["parent_target"]}, "required_params"),
    ({"count": None}, "count must be callable"),
    ({"program": "template"}, "program must be callable"),
    ({"language": GoalLanguage("x", {"imperative": ("{put}",)}, lambda rng: [])},
     "missing: terse"),
    ({"objects": 0}, "objects"),
])
def test_register_refuses_a_bad_type_naming_the_culprit(overrides, match):
    with pytest.raises(ValueError, match=match):
        register(_toy_type(**overrides))
    assert TOY not in tasks.TASK_TYPES  # nothing half-registered


def test_register_refuses_what_is_not_a_task_type():
    with pytest.raises(TypeError, match="TaskType"):
        register({"name": TOY})


# --- a toy type, registered from this file alone -----------------------------------------

def test_toy_type_shows_up_in_every_table(toy):
    assert tuple(tasks.TASK_TYPES) == ALFRED_ORDER + (TOY,)
    assert tasks.REQUIRED_PARAMS[TOY] == ("parent_target",)
    assert TOY not in tasks.STATE_CHANGES and TOY not in programs.STATE_CHANGE_ACTIONS
    assert TASK_TYPE_REGISTRY[TOY] is toy


def test_toy_type_validates_counts_and_builds_its_program(toy):
    t = _task(TOY, "Apple", "Fridge")
    assert tasks.validate_task(t) == t
    with pytest.raises(tasks.TaskError, match="task.toggle_target: not allowed"):
        tasks.validate_task({**t, "toggle_target": "DeskLamp"})
    objects = {"fr": {"cls": "Fridge", "parent": None}, "a": {"cls": "Apple", "parent": "fr"}}
    assert tasks.goal_conditions(t, {"objects": objects, "held": None}) == (1, 1)
    objects["s"] = {"cls": "AppleSliced", "parent": "fr"}
    sliced = {**t, "object_sliced": True}
    assert tasks.goal_conditions(sliced, {"objects": objects, "held": None}) == (2, 2)
    assert programs.build_program(t)[-1] == {"action": "CloseObject", "target": "Fridge"}


def test_toy_type_is_sampled_and_described(toy):
    spec = load_scene(list_scenes("train")[0])
    feasible = tasks.feasible_tasks(spec, TOY)
    assert feasible and all(t["task_type"] == TOY for t in feasible)
    picked = tasks.sample_task(spec, np.random.default_rng(0), TOY)
    assert picked in feasible
    plan = programs.build_program(picked, tasks.knife_class(spec) or "Knife")
    goals = [language.describe(picked, plan, np.random.default_rng(i))["task_desc"].lower()
             for i in range(20)]
    assert sum("deliver" in g for g in goals) >= 12  # its own templates (typos aside)


def test_toy_type_is_feasible_where_the_type_it_copies_is(toy):
    """Same parameters, counter and free-object rule as pick_and_place_simple: the
    feasibility code, reading only the registry, finds the same combinations."""
    spec = load_scene(list_scenes("train")[1])
    simple = tasks.feasible_tasks(spec, "pick_and_place_simple")
    assert simple
    assert tasks.feasible_tasks(spec, TOY) == [{**t, "task_type": TOY} for t in simple]


def test_unregistered_toy_is_gone_again(toy):
    unregister(TOY)
    try:
        assert tuple(tasks.TASK_TYPES) == ALFRED_ORDER
        with pytest.raises(tasks.TaskError, match="task.task_type: unknown task type"):
            tasks.validate_task(_task(TOY, "Apple", "Fridge"))
    finally:
        register(_toy_type())  # the fixture unregisters it
