"""Tests for ecl_sim.programs: the per-type templates and the program text form.

Every expected program is written out by hand.
"""

import pytest

from ecl_sim.programs import build_program, parse_program_text, program_to_text
from ecl_sim.tasks import TaskError


def task(task_type, obj, parent=None, mrecep=None, toggle=None, sliced=False):
    return {"task_type": task_type, "object_target": obj, "parent_target": parent,
            "mrecep_target": mrecep, "toggle_target": toggle, "object_sliced": sliced}


CASES = {
    "simple": (task("pick_and_place_simple", "Apple", "Fridge"), [
        {"action": "GotoLocation", "target": "Apple"},
        {"action": "PickupObject", "target": "Apple"},
        {"action": "GotoLocation", "target": "Fridge"},
        {"action": "OpenObject", "target": "Fridge"},
        {"action": "PutObject", "target": "Apple", "receptacle": "Fridge"},
        {"action": "CloseObject", "target": "Fridge"},
    ]),
    "simple sliced": (task("pick_and_place_simple", "Tomato", "DiningTable", sliced=True), [
        {"action": "GotoLocation", "target": "Knife"},
        {"action": "PickupObject", "target": "Knife"},
        {"action": "GotoLocation", "target": "Tomato"},
        {"action": "SliceObject", "target": "Tomato"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "Knife", "receptacle": "CounterTop"},
        {"action": "GotoLocation", "target": "TomatoSliced"},
        {"action": "PickupObject", "target": "TomatoSliced"},
        {"action": "GotoLocation", "target": "DiningTable"},
        {"action": "PutObject", "target": "TomatoSliced", "receptacle": "DiningTable"},
    ]),
    "two_obj": (task("pick_two_obj_and_place", "Mug", "Cabinet"), [
        {"action": "GotoLocation", "target": "Mug"},
        {"action": "PickupObject", "target": "Mug"},
        {"action": "GotoLocation", "target": "Cabinet"},
        {"action": "OpenObject", "target": "Cabinet"},
        {"action": "PutObject", "target": "Mug", "receptacle": "Cabinet"},
        {"action": "CloseObject", "target": "Cabinet"},
        {"action": "GotoLocation", "target": "Mug"},
        {"action": "PickupObject", "target": "Mug"},
        {"action": "GotoLocation", "target": "Cabinet"},
        {"action": "OpenObject", "target": "Cabinet"},
        {"action": "PutObject", "target": "Mug", "receptacle": "Cabinet"},
        {"action": "CloseObject", "target": "Cabinet"},
    ]),
    "two_obj sliced": (task("pick_two_obj_and_place", "Potato", "CounterTop", sliced=True), [
        {"action": "GotoLocation", "target": "Knife"},
        {"action": "PickupObject", "target": "Knife"},
        {"action": "GotoLocation", "target": "Potato"},
        {"action": "SliceObject", "target": "Potato"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "Knife", "receptacle": "CounterTop"},
        {"action": "GotoLocation", "target": "PotatoSliced"},
        {"action": "PickupObject", "target": "PotatoSliced"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "PotatoSliced", "receptacle": "CounterTop"},
        {"action": "GotoLocation", "target": "PotatoSliced"},
        {"action": "PickupObject", "target": "PotatoSliced"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "PotatoSliced", "receptacle": "CounterTop"},
    ]),
    "look_at": (task("look_at_obj_in_light", "Mug", toggle="DeskLamp"), [
        {"action": "GotoLocation", "target": "Mug"},
        {"action": "PickupObject", "target": "Mug"},
        {"action": "GotoLocation", "target": "DeskLamp"},
        {"action": "ToggleObject", "target": "DeskLamp"},
    ]),
    "look_at sliced": (task("look_at_obj_in_light", "Bread", toggle="FloorLamp", sliced=True), [
        {"action": "GotoLocation", "target": "Knife"},
        {"action": "PickupObject", "target": "Knife"},
        {"action": "GotoLocation", "target": "Bread"},
        {"action": "SliceObject", "target": "Bread"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "Knife", "receptacle": "CounterTop"},
        {"action": "GotoLocation", "target": "BreadSliced"},
        {"action": "PickupObject", "target": "BreadSliced"},
        {"action": "GotoLocation", "target": "FloorLamp"},
        {"action": "ToggleObject", "target": "FloorLamp"},
    ]),
    "clean": (task("pick_clean_then_place_in_recep", "Mug", "CounterTop"), [
        {"action": "GotoLocation", "target": "Mug"},
        {"action": "PickupObject", "target": "Mug"},
        {"action": "GotoLocation", "target": "SinkBasin"},
        {"action": "CleanObject", "target": "Mug"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "Mug", "receptacle": "CounterTop"},
    ]),
    "clean sliced": (task("pick_clean_then_place_in_recep", "Lettuce", "DiningTable",
                          sliced=True), [
        {"action": "GotoLocation", "target": "Knife"},
        {"action": "PickupObject", "target": "Knife"},
        {"action": "GotoLocation", "target": "Lettuce"},
        {"action": "SliceObject", "target": "Lettuce"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "Knife", "receptacle": "CounterTop"},
        {"action": "GotoLocation", "target": "LettuceSliced"},
        {"action": "PickupObject", "target": "LettuceSliced"},
        {"action": "GotoLocation", "target": "SinkBasin"},
        {"action": "CleanObject", "target": "LettuceSliced"},
        {"action": "GotoLocation", "target": "DiningTable"},
        {"action": "PutObject", "target": "LettuceSliced", "receptacle": "DiningTable"},
    ]),
    "heat": (task("pick_heat_then_place_in_recep", "Potato", "CounterTop"), [
        {"action": "GotoLocation", "target": "Potato"},
        {"action": "PickupObject", "target": "Potato"},
        {"action": "GotoLocation", "target": "Microwave"},
        {"action": "HeatObject", "target": "Potato"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "Potato", "receptacle": "CounterTop"},
    ]),
    "heat sliced": (task("pick_heat_then_place_in_recep", "Apple", "Fridge", sliced=True), [
        {"action": "GotoLocation", "target": "Knife"},
        {"action": "PickupObject", "target": "Knife"},
        {"action": "GotoLocation", "target": "Apple"},
        {"action": "SliceObject", "target": "Apple"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "Knife", "receptacle": "CounterTop"},
        {"action": "GotoLocation", "target": "AppleSliced"},
        {"action": "PickupObject", "target": "AppleSliced"},
        {"action": "GotoLocation", "target": "Microwave"},
        {"action": "HeatObject", "target": "AppleSliced"},
        {"action": "GotoLocation", "target": "Fridge"},
        {"action": "OpenObject", "target": "Fridge"},
        {"action": "PutObject", "target": "AppleSliced", "receptacle": "Fridge"},
        {"action": "CloseObject", "target": "Fridge"},
    ]),
    "cool": (task("pick_cool_then_place_in_recep", "Tomato", "DiningTable"), [
        {"action": "GotoLocation", "target": "Tomato"},
        {"action": "PickupObject", "target": "Tomato"},
        {"action": "GotoLocation", "target": "Fridge"},
        {"action": "CoolObject", "target": "Tomato"},
        {"action": "GotoLocation", "target": "DiningTable"},
        {"action": "PutObject", "target": "Tomato", "receptacle": "DiningTable"},
    ]),
    "cool sliced": (task("pick_cool_then_place_in_recep", "Bread", "Microwave", sliced=True), [
        {"action": "GotoLocation", "target": "Knife"},
        {"action": "PickupObject", "target": "Knife"},
        {"action": "GotoLocation", "target": "Bread"},
        {"action": "SliceObject", "target": "Bread"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "Knife", "receptacle": "CounterTop"},
        {"action": "GotoLocation", "target": "BreadSliced"},
        {"action": "PickupObject", "target": "BreadSliced"},
        {"action": "GotoLocation", "target": "Fridge"},
        {"action": "CoolObject", "target": "BreadSliced"},
        {"action": "GotoLocation", "target": "Microwave"},
        {"action": "OpenObject", "target": "Microwave"},
        {"action": "PutObject", "target": "BreadSliced", "receptacle": "Microwave"},
        {"action": "CloseObject", "target": "Microwave"},
    ]),
    "movable": (task("pick_and_place_with_movable_recep", "Apple", "DiningTable", mrecep="Plate"), [
        {"action": "GotoLocation", "target": "Apple"},
        {"action": "PickupObject", "target": "Apple"},
        {"action": "GotoLocation", "target": "Plate"},
        {"action": "PutObject", "target": "Apple", "receptacle": "Plate"},
        {"action": "PickupObject", "target": "Plate"},
        {"action": "GotoLocation", "target": "DiningTable"},
        {"action": "PutObject", "target": "Plate", "receptacle": "DiningTable"},
    ]),
    "movable sliced": (task("pick_and_place_with_movable_recep", "Tomato", "Fridge", mrecep="Bowl",
                            sliced=True), [
        {"action": "GotoLocation", "target": "Knife"},
        {"action": "PickupObject", "target": "Knife"},
        {"action": "GotoLocation", "target": "Tomato"},
        {"action": "SliceObject", "target": "Tomato"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "Knife", "receptacle": "CounterTop"},
        {"action": "GotoLocation", "target": "TomatoSliced"},
        {"action": "PickupObject", "target": "TomatoSliced"},
        {"action": "GotoLocation", "target": "Bowl"},
        {"action": "PutObject", "target": "TomatoSliced", "receptacle": "Bowl"},
        {"action": "PickupObject", "target": "Bowl"},
        {"action": "GotoLocation", "target": "Fridge"},
        {"action": "OpenObject", "target": "Fridge"},
        {"action": "PutObject", "target": "Bowl", "receptacle": "Fridge"},
        {"action": "CloseObject", "target": "Fridge"},
    ]),
}


@pytest.mark.parametrize("name", list(CASES))
def test_build_program(name):
    t, expected = CASES[name]
    assert build_program(t) == expected


def test_butter_knife():
    t = task("pick_and_place_simple", "Apple", "CounterTop", sliced=True)
    assert build_program(t, knife="ButterKnife")[:6] == [
        {"action": "GotoLocation", "target": "ButterKnife"},
        {"action": "PickupObject", "target": "ButterKnife"},
        {"action": "GotoLocation", "target": "Apple"},
        {"action": "SliceObject", "target": "Apple"},
        {"action": "GotoLocation", "target": "CounterTop"},
        {"action": "PutObject", "target": "ButterKnife", "receptacle": "CounterTop"},
    ]
    with pytest.raises(ValueError, match="knife"):
        build_program(t, knife="Fork")


def test_build_program_validates_task():
    with pytest.raises(TaskError, match="task.parent_target"):
        build_program(task("pick_heat_then_place_in_recep", "Apple", "Microwave"))


# --- text form ---------------------------------------------------------------------------

def test_program_to_text_literal():
    program = CASES["movable"][1]
    assert program_to_text(program) == (
        "1. GotoLocation(Apple), 2. PickupObject(Apple), 3. GotoLocation(Plate), "
        "4. PutObject(Apple, Plate), 5. PickupObject(Plate), 6. GotoLocation(DiningTable), "
        "7. PutObject(Plate, DiningTable)")


@pytest.mark.parametrize("name", list(CASES))
def test_text_round_trip(name):
    program = CASES[name][1]
    text = program_to_text(program)
    assert parse_program_text(text) == program
    assert program_to_text(parse_program_text(text)) == text


def test_parse_tolerates_whitespace_and_empty():
    assert parse_program_text("") == []
    assert program_to_text([]) == ""
    assert parse_program_text("  1.GotoLocation( Apple ) ,2. PutObject(Apple,Fridge)  ") == [
        {"action": "GotoLocation", "target": "Apple"},
        {"action": "PutObject", "target": "Apple", "receptacle": "Fridge"}]


@pytest.mark.parametrize("text,msg", [
    ("1. GotoLocation(Apple), 3. PickupObject(Apple)", "item 2: numbered 3"),
    ("1. FlyTo(Apple)", "item 1: unknown action 'FlyTo'"),
    ("1. PutObject(Apple)", "item 1: PutObject takes 2"),
    ("1. PickupObject(Apple, Fridge)", "item 1: PickupObject takes 1"),
    ("1. GotoLocation(Aple)", "item 1.target: unknown object class 'Aple'"),
    ("1. GotoLocation(Apple) 2. PickupObject(Apple)", "item 2: expected ','"),
    ("1. GotoLocation(Apple),", "item 2: expected 'N. Action"),
    ("GotoLocation(Apple)", "item 1: expected 'N. Action"),
])
def test_parse_errors(text, msg):
    with pytest.raises(ValueError) as err:
        parse_program_text(text)
    assert msg in str(err.value)


@pytest.mark.parametrize("program,msg", [
    ([{"action": "Jump", "target": "Apple"}], "program[0]: unknown action"),
    ([{"action": "PutObject", "target": "Apple"}], "program[0]: PutObject takes exactly"),
    ([{"action": "GotoLocation", "target": "Nowhere"}], "program[0].target: unknown object class"),
])
def test_program_to_text_rejects(program, msg):
    with pytest.raises(ValueError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        program_to_text(program)
