"""Tests for ecl_sim.tasks: validation, ALFRED goal counting, feasibility, sampling."""

import numpy as np
import pytest

from ecl_sim import meshes
from ecl_sim.fit import room_for

from ecl_sim.spec import AgentStart, FixtureSpec, ObjectSpec, Pose, SceneSpec
from ecl_sim.states import Region
from ecl_sim.tasks import (TASK_TYPES, TaskError, feasible_tasks, goal_class, goal_conditions,
                           initial_state, knife_class, sample_task, strict_success, success,
                           task_id, validate_task)

# --- helpers -----------------------------------------------------------------------------


def task(task_type, obj, parent=None, mrecep=None, toggle=None, sliced=False):
    return {"task_type": task_type, "object_target": obj, "parent_target": parent,
            "mrecep_target": mrecep, "toggle_target": toggle, "object_sliced": sliced}


def thing(cls, parent=None, **flags):
    return {"cls": cls, "parent": parent, "held": False, "sliced": False, "slice_of": None,
            "hot": False, "cold": False, "clean": False, **flags}


FIXTURES = {"ct": thing("CounterTop"), "dt": thing("DiningTable"),
            "fr": thing("Fridge", open=False), "mw": thing("Microwave", open=False, on=False),
            "sb": thing("SinkBasin"), "cab1": thing("Cabinet", open=False),
            "cab2": thing("Cabinet", open=False), "lamp": thing("DeskLamp", on=False)}


def state(held=None, **objects):
    """A snapshot: the shared fixtures plus ``objects`` (fixture overrides allowed)."""
    return {"objects": {**FIXTURES, **objects}, "held": held}


SIMPLE = task("pick_and_place_simple", "Apple", "Fridge")
SIMPLE_SLICED = task("pick_and_place_simple", "Apple", "Fridge", sliced=True)
TWO = task("pick_two_obj_and_place", "Mug", "Cabinet")
TWO_SLICED = task("pick_two_obj_and_place", "Apple", "Fridge", sliced=True)
LOOK = task("look_at_obj_in_light", "Apple", toggle="DeskLamp")
LOOK_SLICED = task("look_at_obj_in_light", "Apple", toggle="DeskLamp", sliced=True)
HEAT = task("pick_heat_then_place_in_recep", "Apple", "CounterTop")
HEAT_SLICED = task("pick_heat_then_place_in_recep", "Apple", "CounterTop", sliced=True)
COOL = task("pick_cool_then_place_in_recep", "Apple", "CounterTop")
CLEAN = task("pick_clean_then_place_in_recep", "Mug", "DiningTable")
MOVE = task("pick_and_place_with_movable_recep", "Apple", "DiningTable", mrecep="Plate")
MOVE_SLICED = task("pick_and_place_with_movable_recep", "Apple", "DiningTable", mrecep="Plate",
                   sliced=True)

# Slices after slicing apple "a" on the counter: the apple is gone.
GONE = thing("Apple", "ct", sliced=True)


def slice_(parent, **flags):
    return thing("AppleSliced", parent, slice_of="a", **flags)


# --- goal counting -----------------------------------------------------------------------

GOAL_CASES = [
    # pick_and_place_simple
    ("simple not met", SIMPLE, state(a=thing("Apple", "ct")), (0, 1)),
    ("simple held", SIMPLE, state(held="a", a=thing("Apple", held=True)), (0, 1)),
    ("simple met", SIMPLE, state(a=thing("Apple", "fr")), (1, 1)),
    ("simple other apple met", SIMPLE, state(a=thing("Apple", "ct"), b=thing("Apple", "fr")), (1, 1)),
    ("simple wrong class", SIMPLE, state(t=thing("Tomato", "fr")), (0, 1)),
    ("simple gone object", task("pick_and_place_simple", "Apple", "CounterTop"), state(a=GONE), (0, 1)),
    ("simple sliced unsliced", SIMPLE_SLICED, state(a=thing("Apple", "fr")), (0, 2)),
    ("simple sliced sliced only", SIMPLE_SLICED, state(a=GONE, s1=slice_("ct")), (1, 2)),
    ("simple sliced met", SIMPLE_SLICED, state(a=GONE, s1=slice_("ct"), s2=slice_("fr")), (2, 2)),
    # pick_two_obj_and_place: max over one parent instance, capped at 2
    ("two none", TWO, state(m1=thing("Mug", "ct"), m2=thing("Mug", "ct")), (0, 2)),
    ("two one", TWO, state(m1=thing("Mug", "cab1"), m2=thing("Mug", "ct")), (1, 2)),
    ("two split over instances", TWO, state(m1=thing("Mug", "cab1"), m2=thing("Mug", "cab2")), (1, 2)),
    ("two met", TWO, state(m1=thing("Mug", "cab1"), m2=thing("Mug", "cab1")), (2, 2)),
    ("two capped", TWO, state(m1=thing("Mug", "cab1"), m2=thing("Mug", "cab1"),
                              m3=thing("Mug", "cab1")), (2, 2)),
    ("two sliced none", TWO_SLICED, state(a=thing("Apple", "ct")), (0, 4)),
    ("two sliced one slice", TWO_SLICED, state(a=GONE, s1=slice_("ct")), (1, 4)),
    ("two sliced sliced", TWO_SLICED, state(a=GONE, s1=slice_("ct"), s2=slice_("ct"),
                                            s3=slice_("ct")), (2, 4)),
    ("two sliced one placed", TWO_SLICED, state(a=GONE, s1=slice_("fr"), s2=slice_("ct")), (3, 4)),
    ("two sliced met", TWO_SLICED, state(a=GONE, s1=slice_("fr"), s2=slice_("fr"),
                                         s3=slice_("ct")), (4, 4)),
    # look_at_obj_in_light
    ("look nothing", LOOK, state(a=thing("Apple", "ct")), (0, 2)),
    ("look held lamp off", LOOK, state(held="a", a=thing("Apple", held=True)), (1, 2)),
    ("look lamp on", LOOK, state(a=thing("Apple", "ct"), lamp=thing("DeskLamp", on=True)), (1, 2)),
    ("look wrong object held", LOOK, state(held="m", m=thing("Mug", held=True),
                                           lamp=thing("DeskLamp", on=True)), (1, 2)),
    ("look met", LOOK, state(held="a", a=thing("Apple", held=True),
                             lamp=thing("DeskLamp", on=True)), (2, 2)),
    ("look lamp not visible", LOOK, state(held="a", a=thing("Apple", held=True),
                                          lamp=thing("DeskLamp", on=True, visible=False)), (1, 2)),
    ("look other lamp class", LOOK, state(held="a", a=thing("Apple", held=True),
                                          fl=thing("FloorLamp", on=True)), (1, 2)),
    ("look sliced whole held", LOOK_SLICED, state(held="a", a=thing("Apple", held=True),
                                                  lamp=thing("DeskLamp", on=True)), (1, 3)),
    ("look sliced met", LOOK_SLICED, state(held="s1", a=GONE, s1=slice_(None, held=True),
                                           lamp=thing("DeskLamp", on=True)), (3, 3)),
    # clean / heat / cool
    ("heat nothing", HEAT, state(a=thing("Apple", "fr")), (0, 3)),
    ("heat placed only", HEAT, state(a=thing("Apple", "ct")), (1, 3)),
    ("heat hot only", HEAT, state(held="a", a=thing("Apple", held=True, hot=True)), (1, 3)),
    ("heat split", HEAT, state(held="a", a=thing("Apple", held=True, hot=True),
                               b=thing("Apple", "ct")), (2, 3)),
    ("heat met", HEAT, state(a=thing("Apple", "ct", hot=True)), (3, 3)),
    ("heat cold does not count", HEAT, state(a=thing("Apple", "ct", cold=True)), (1, 3)),
    ("cool met", COOL, state(a=thing("Apple", "ct", cold=True)), (3, 3)),
    ("cool hot does not count", COOL, state(a=thing("Apple", "ct", hot=True)), (1, 3)),
    ("clean cleaned, held", CLEAN, state(held="m", m=thing("Mug", held=True, clean=True)), (1, 3)),
    ("clean met", CLEAN, state(m=thing("Mug", "dt", clean=True)), (3, 3)),
    ("heat sliced unsliced", HEAT_SLICED, state(a=thing("Apple", "ct", hot=True)), (0, 4)),
    ("heat sliced split", HEAT_SLICED, state(held="s1", a=GONE, s1=slice_(None, held=True, hot=True),
                                             s2=slice_("ct")), (3, 4)),
    ("heat sliced met", HEAT_SLICED, state(a=GONE, s1=slice_("ct", hot=True)), (4, 4)),
    # pick_and_place_with_movable_recep
    ("move nothing", MOVE, state(a=thing("Apple", "ct"), p=thing("Plate", "ct")), (0, 3)),
    ("move in plate only", MOVE, state(a=thing("Apple", "p"), p=thing("Plate", "ct")), (1, 3)),
    ("move plate placed only", MOVE, state(a=thing("Apple", "ct"), p=thing("Plate", "dt")), (1, 3)),
    ("move two plates", MOVE, state(a=thing("Apple", "p1"), p1=thing("Plate", "ct"),
                                    p2=thing("Plate", "dt")), (2, 3)),
    ("move apple on table", MOVE, state(a=thing("Apple", "dt"), p=thing("Plate", "dt")), (1, 3)),
    ("move met", MOVE, state(a=thing("Apple", "p"), p=thing("Plate", "dt")), (3, 3)),
    ("move sliced met", MOVE_SLICED, state(a=GONE, s1=slice_("p"), p=thing("Plate", "dt")), (4, 4)),
    ("move sliced not sliced", MOVE_SLICED, state(a=thing("Apple", "p"), p=thing("Plate", "dt")), (1, 4)),
]


@pytest.mark.parametrize("t,s,expected", [c[1:] for c in GOAL_CASES], ids=[c[0] for c in GOAL_CASES])
def test_goal_conditions(t, s, expected):
    assert goal_conditions(t, s) == expected
    assert success(t, s) == (expected[0] == expected[1])


def test_goal_class():
    assert goal_class(SIMPLE) == "Apple"
    assert goal_class(SIMPLE_SLICED) == "AppleSliced"


@pytest.mark.parametrize("bad,msg", [
    ({"objects": {"a": thing("Apple", "nowhere")}, "held": None}, "state.objects['a'].parent"),
    ({"objects": {"a": thing("Nope")}, "held": None}, "state.objects['a'].cls"),
    ({"objects": {}, "held": "a"}, "state.held"),
    ({"held": None}, "state"),
])
def test_goal_conditions_rejects_bad_state(bad, msg):
    with pytest.raises(ValueError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        goal_conditions(SIMPLE, bad)


CLOSED = state(a=thing("Apple", "ct"))
IN_OPEN_FRIDGE = state(a=thing("Apple", "fr"), fr=thing("Fridge", open=True))
IN_CLOSED_FRIDGE = state(a=thing("Apple", "fr"))
CABINET_LEFT_OPEN = state(a=thing("Apple", "fr"), cab2=thing("Cabinet", open=True))


@pytest.mark.parametrize("start,end,plain,strict", [
    (CLOSED, IN_CLOSED_FRIDGE, True, True),
    (CLOSED, IN_OPEN_FRIDGE, True, False),
    (CLOSED, CABINET_LEFT_OPEN, True, False),
    (state(a=thing("Apple", "ct"), fr=thing("Fridge", open=True)), IN_OPEN_FRIDGE, True, True),
    (CLOSED, CLOSED, False, False),
])
def test_strict_success(start, end, plain, strict):
    assert success(SIMPLE, end) is plain
    assert strict_success(SIMPLE, start, end) is strict


# --- validation --------------------------------------------------------------------------

BAD_TASKS = [
    ("not a dict", ["Apple"], "task"),
    ("unknown field", {**SIMPLE, "scene": "k"}, "scene"),
    ("unknown type", {**SIMPLE, "task_type": "pick_and_eat"}, "task_type"),
    ("missing type", {k: v for k, v in SIMPLE.items() if k != "task_type"}, "task_type"),
    ("missing object", {**SIMPLE, "object_target": None}, "object_target"),
    ("unknown object", {**SIMPLE, "object_target": "Aple"}, "object_target"),
    ("slice class as object", {**SIMPLE, "object_target": "AppleSliced"}, "object_target"),
    ("fixture as object", {**SIMPLE, "object_target": "Fridge"}, "object_target"),
    ("sliced not bool", {**SIMPLE, "object_sliced": "yes"}, "object_sliced"),
    ("egg not sliceable", task("pick_and_place_simple", "Egg", "Fridge", sliced=True), "object_sliced"),
    ("missing parent", task("pick_and_place_simple", "Apple"), "parent_target"),
    ("unknown parent", task("pick_and_place_simple", "Apple", "Fridgee"), "parent_target"),
    ("mrecep not allowed", {**SIMPLE, "mrecep_target": "Plate"}, "mrecep_target"),
    ("toggle not allowed", {**SIMPLE, "toggle_target": "DeskLamp"}, "toggle_target"),
    ("parent not allowed look_at", {**LOOK, "parent_target": "CounterTop"}, "parent_target"),
    ("missing toggle", task("look_at_obj_in_light", "Apple"), "toggle_target"),
    ("toggle not a lamp", task("look_at_obj_in_light", "Apple", toggle="Faucet"), "toggle_target"),
    ("parent not a fixture", task("pick_and_place_simple", "Apple", "Plate"), "parent_target"),
    ("parent not a receptacle", task("pick_and_place_simple", "Apple", "Faucet"), "parent_target"),
    ("holder does not fit", task("pick_and_place_simple", "SoapBar", "TowelHolder"), "parent_target"),
    ("parent refuses slice", task("pick_and_place_simple", "Apple", "Cabinet", sliced=True),
     "parent_target"),
    ("heat in microwave", task("pick_heat_then_place_in_recep", "Apple", "Microwave"), "parent_target"),
    ("cool in fridge", task("pick_cool_then_place_in_recep", "Apple", "Fridge"), "parent_target"),
    ("clean in sink", task("pick_clean_then_place_in_recep", "Mug", "SinkBasin"), "parent_target"),
    ("not heatable", task("pick_heat_then_place_in_recep", "Lettuce", "CounterTop"), "object_target"),
    ("not cleanable", task("pick_clean_then_place_in_recep", "Bread", "CounterTop"), "object_target"),
    ("missing mrecep", task("pick_and_place_with_movable_recep", "Apple", "DiningTable"),
     "mrecep_target"),
    ("mrecep not a receptacle", {**MOVE, "mrecep_target": "Kettle"}, "mrecep_target"),
    ("mrecep refuses object", {**MOVE, "mrecep_target": "Mug"}, "mrecep_target"),
    ("parent refuses mrecep", {**MOVE, "parent_target": "Drawer"}, "parent_target"),
]


@pytest.mark.parametrize("bad,field", [c[1:] for c in BAD_TASKS], ids=[c[0] for c in BAD_TASKS])
def test_validate_task_names_field(bad, field):
    with pytest.raises(TaskError) as err:
        validate_task(bad)
    assert isinstance(err.value, ValueError)
    assert str(err.value).startswith(f"{field}:" if field == "task" else f"task.{field}:")


def test_validate_task_normalises():
    got = validate_task({"task_type": "look_at_obj_in_light", "object_target": "Mug",
                         "toggle_target": "FloorLamp"})
    assert got == task("look_at_obj_in_light", "Mug", toggle="FloorLamp")
    assert list(got) == ["task_type", "object_target", "parent_target", "mrecep_target",
                         "toggle_target", "object_sliced"]


@pytest.mark.parametrize("t,expected", [
    (HEAT, "pick_heat_then_place_in_recep-Apple-None-CounterTop-kitchen_0003-s17"),
    (HEAT_SLICED, "pick_heat_then_place_in_recep-AppleSliced-None-CounterTop-kitchen_0003-s17"),
    (LOOK, "look_at_obj_in_light-Apple-None-DeskLamp-kitchen_0003-s17"),
    (MOVE, "pick_and_place_with_movable_recep-Apple-Plate-DiningTable-kitchen_0003-s17"),
])
def test_task_id(t, expected):
    assert task_id(t, "kitchen_0003", 17) == expected


@pytest.mark.parametrize("scene,seed,field", [("", 1, "scene_id"), ("k 1", 1, "scene_id"),
                                              ("k", -1, "seed"), ("k", True, "seed")])
def test_task_id_rejects(scene, seed, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        task_id(HEAT, scene, seed)


# --- feasibility -------------------------------------------------------------------------

P = Pose(0.0, 0.0, 0.0, 0.0)


def make_spec(fixtures, objects, room_type="kitchen"):
    """A SceneSpec from ``[(id, cls)]`` fixtures and ``[(id, cls, receptacle)]`` objects."""
    # Fixtures stand apart with catalog sizes, so the room-to-put check sees free space.
    rng = np.random.default_rng(0)
    spec = SceneSpec(
        scene_id=f"{room_type}_test", layout_id="l0", room_type=room_type, layout_seed=0,
        placement_seed=0, footprint=[[0, 0], [16, 0], [16, 4], [0, 4]], wall_height=2.5,
        materials={}, fixtures=[FixtureSpec(i, c, Pose(1.0 + 1.5 * k, 2.0, 0.0, 0.0),
                                            meshes.sample_size(c, rng))
                                for k, (i, c) in enumerate(fixtures)],
        objects=[ObjectSpec(i, c, Pose(0.5 + 0.4 * k, 0.4, 0.0, 0.0), meshes.sample_size(c, rng),
                            receptacle=r) for k, (i, c, r) in enumerate(objects)],
        agent_start=AgentStart(1.0, 1.0, 0.0))
    return SceneSpec.from_dict(spec.to_dict())  # checks ids and accepts


KITCHEN_FIXTURES = [("ct", "CounterTop"), ("dt", "DiningTable"), ("fr", "Fridge"),
                    ("mw", "Microwave"), ("sb", "SinkBasin"), ("fa", "Faucet"),
                    ("cab", "Cabinet"), ("dl", "DeskLamp")]
KITCHEN_OBJECTS = [("a1", "Apple", "ct"), ("m1", "Mug", "cab"), ("k", "Knife", "ct"),
                   ("p", "Plate", "ct"), ("e", "Egg", "dt")]


@pytest.fixture(scope="module")
def kitchen():
    return make_spec(KITCHEN_FIXTURES, KITCHEN_OBJECTS)


@pytest.fixture(scope="module")
def kitchen_tasks(kitchen):
    return feasible_tasks(kitchen)


def _without(fixtures=(), objects=()):
    """The kitchen less some classes; objects on a removed fixture become loose."""
    kept = [f for f in KITCHEN_FIXTURES if f[1] not in fixtures]
    ids = {i for i, _ in kept}
    return make_spec(kept, [(i, c, r if r in ids else None)
                            for i, c, r in KITCHEN_OBJECTS if c not in objects])


def test_feasible_tasks_are_valid_present_and_unmet(kitchen, kitchen_tasks):
    start = initial_state(kitchen)
    fixtures = {f.cls for f in kitchen.fixtures}
    objects = {o.cls for o in kitchen.objects}
    assert {t["task_type"] for t in kitchen_tasks} == set(TASK_TYPES)
    for t in kitchen_tasks:
        assert validate_task(t) == t
        assert not success(t, start)
        assert t["object_target"] in objects
        assert t["parent_target"] in fixtures | {None}
        assert t["toggle_target"] in fixtures | {None}
        assert t["mrecep_target"] in objects | {None}
    assert len({task_id(t, "k", 0) for t in kitchen_tasks}) == len(kitchen_tasks)


@pytest.mark.parametrize("t,included", [
    (task("pick_and_place_simple", "Apple", "Fridge"), True),
    (task("pick_and_place_simple", "Apple", "CounterTop"), False),  # already there
    (task("pick_and_place_simple", "Tomato", "Fridge"), False),  # no tomato
    (task("pick_and_place_simple", "Apple", "Shelf"), False),  # no shelf
    (task("pick_and_place_simple", "Apple", "CounterTop", sliced=True), False),  # slices land there
    (task("pick_and_place_simple", "Apple", "Fridge", sliced=True), True),
    (task("pick_two_obj_and_place", "Mug", "CounterTop"), False),  # one mug only
    (task("pick_two_obj_and_place", "Apple", "DiningTable", sliced=True), True),  # slices
    (task("look_at_obj_in_light", "Mug", toggle="DeskLamp"), True),
    (task("look_at_obj_in_light", "Mug", toggle="FloorLamp"), False),
    (task("pick_heat_then_place_in_recep", "Egg", "CounterTop"), True),
    # already on it: its "placed" condition would count at the start (benchmark v2)
    (task("pick_heat_then_place_in_recep", "Apple", "CounterTop"), False),
    (task("pick_cool_then_place_in_recep", "Knife", "CounterTop"), False),  # not validated
    (task("pick_clean_then_place_in_recep", "Knife", "DiningTable"), True),
    # the plate already sits on the counter: a condition met at the start (benchmark v2)
    (task("pick_and_place_with_movable_recep", "Apple", "CounterTop", mrecep="Plate"), False),
    (task("pick_and_place_with_movable_recep", "Apple", "DiningTable", mrecep="Plate"), True),
    (task("pick_and_place_with_movable_recep", "Apple", "CounterTop", mrecep="Bowl"), False),
])
def test_feasible_membership(kitchen_tasks, t, included):
    assert (t in kitchen_tasks) is included


def test_feasible_excludes_degenerate_parents(kitchen_tasks):
    appliance = {"pick_heat_then_place_in_recep": "Microwave",
                 "pick_cool_then_place_in_recep": "Fridge",
                 "pick_clean_then_place_in_recep": "SinkBasin"}
    for t in kitchen_tasks:
        assert t["parent_target"] != appliance.get(t["task_type"], "-")
        if t["task_type"] == "look_at_obj_in_light":
            assert t["parent_target"] is None and t["toggle_target"] == "DeskLamp"
        else:
            assert t["toggle_target"] is None
        if t["task_type"] != "pick_and_place_with_movable_recep":
            assert t["mrecep_target"] is None


@pytest.mark.parametrize("removed,kind,missing_type", [
    ({"fixtures": ("Faucet",)}, "fixtures", "pick_clean_then_place_in_recep"),
    ({"fixtures": ("SinkBasin",)}, "fixtures", "pick_clean_then_place_in_recep"),
    ({"fixtures": ("Microwave",)}, "fixtures", "pick_heat_then_place_in_recep"),
    ({"fixtures": ("Fridge",)}, "fixtures", "pick_cool_then_place_in_recep"),
    ({"fixtures": ("DeskLamp",)}, "fixtures", "look_at_obj_in_light"),
    ({"objects": ("Plate", "Mug")}, "objects", "pick_and_place_with_movable_recep"),
])
def test_missing_resource_removes_type(removed, kind, missing_type):
    assert feasible_tasks(_without(**removed), missing_type) == []


@pytest.mark.parametrize("removed", [{"objects": ("Knife",)}, {"fixtures": ("CounterTop",)}])
def test_sliced_needs_knife_and_countertop(removed):
    spec = _without(**removed)
    assert feasible_tasks(spec)  # other tasks remain
    assert not any(t["object_sliced"] for t in feasible_tasks(spec))


def test_butter_knife_is_enough():
    spec = make_spec(KITCHEN_FIXTURES, [("a1", "Apple", "ct"), ("bk", "ButterKnife", "ct")])
    assert any(t["object_sliced"] for t in feasible_tasks(spec))
    assert knife_class(spec) == "ButterKnife"
    assert knife_class(make_spec(KITCHEN_FIXTURES, KITCHEN_OBJECTS)) == "Knife"
    assert knife_class(make_spec(KITCHEN_FIXTURES, [("a1", "Apple", "ct")])) is None


def test_two_obj_needs_two_unplaced_instances():
    spec = make_spec(KITCHEN_FIXTURES, [("a1", "Apple", "ct"), ("a2", "Apple", "fr")])
    two = feasible_tasks(spec, "pick_two_obj_and_place")
    plain = [t for t in two if not t["object_sliced"]]
    assert task("pick_two_obj_and_place", "Apple", "DiningTable") in plain
    assert task("pick_two_obj_and_place", "Apple", "Fridge") not in plain  # one already there
    assert task("pick_two_obj_and_place", "Apple", "CounterTop") not in plain
    simple = feasible_tasks(spec, "pick_and_place_simple")
    assert task("pick_and_place_simple", "Apple", "Fridge") not in simple  # already met


def test_sliced_needs_an_instance_not_already_in_the_parent():
    """Slicing the only tomato where it sits, in the goal fridge, would put its slices
    there at once: no sliced task into that fridge."""
    spec = make_spec(KITCHEN_FIXTURES, [("t1", "Tomato", "fr"), ("kn", "Knife", "ct")])
    tasks = feasible_tasks(spec)
    sliced_into = {(t["task_type"], t["parent_target"]) for t in tasks
                   if t["object_sliced"] and t["object_target"] == "Tomato"}
    assert ("pick_two_obj_and_place", "Fridge") not in sliced_into
    assert ("pick_and_place_simple", "Fridge") not in sliced_into
    assert ("pick_and_place_simple", "DiningTable") in sliced_into


def test_holders_take_only_what_fits():
    spec = make_spec([("tb", "BathtubBasin"), ("th", "TowelHolder"), ("fl", "FloorLamp")],
                     [("tw", "Towel", None), ("sb", "SoapBar", "tb")], room_type="bathroom")
    simple = feasible_tasks(spec, "pick_and_place_simple")
    assert simple == [task("pick_and_place_simple", "Towel", "TowelHolder")]  # no SoapBar
    assert [t["toggle_target"] for t in feasible_tasks(spec, "look_at_obj_in_light")] == [
        "FloorLamp", "FloorLamp"]


def test_feasible_order_is_independent_of_listing(kitchen_tasks):
    shuffled = make_spec(KITCHEN_FIXTURES[::-1], KITCHEN_OBJECTS[::-1])
    assert feasible_tasks(shuffled) == kitchen_tasks


def test_feasible_rejects_unknown_type(kitchen):
    with pytest.raises(ValueError, match="task_type"):
        feasible_tasks(kitchen, "pick_and_eat")


# --- sampling ----------------------------------------------------------------------------

def test_sample_task_deterministic(kitchen, kitchen_tasks):
    a = [sample_task(kitchen, np.random.default_rng(7)) for _ in range(3)]
    assert a[0] == a[1] == a[2] and a[0] in kitchen_tasks
    rng1, rng2 = np.random.default_rng(11), np.random.default_rng(11)
    assert [sample_task(kitchen, rng1) for _ in range(5)] == [sample_task(kitchen, rng2)
                                                              for _ in range(5)]


def test_sample_task_uniform_over_types_then_combos(kitchen, kitchen_tasks):
    rng, ref = np.random.default_rng(3), np.random.default_rng(3)
    for _ in range(5):
        ttype = TASK_TYPES[int(ref.integers(len(TASK_TYPES)))]  # all 7 are feasible here
        combos = [t for t in kitchen_tasks if t["task_type"] == ttype]
        assert sample_task(kitchen, rng) == combos[int(ref.integers(len(combos)))]


def test_sample_task_of_type_and_none(kitchen):
    t = sample_task(kitchen, np.random.default_rng(0), "pick_cool_then_place_in_recep")
    assert t["task_type"] == "pick_cool_then_place_in_recep"
    empty = make_spec([("ct", "CounterTop")], [])
    assert sample_task(empty, np.random.default_rng(0)) is None
    assert sample_task(_without(fixtures=("Fridge",)), np.random.default_rng(0),
                       "pick_cool_then_place_in_recep") is None
    with pytest.raises(TypeError, match="rng"):
        sample_task(kitchen, 0)


def test_initial_state(kitchen):
    s = initial_state(kitchen)
    assert s["held"] is None
    assert s["objects"]["a1"] == thing("Apple", "ct")
    assert s["objects"]["fr"] == thing("Fridge", open=False)
    assert s["objects"]["mw"] == thing("Microwave", open=False, on=False)


# --- room for two objects at once ----------------------------------------------------------

def _shelf(z: float = 0.0) -> Region:
    return Region(holder="r", center=(0.0, 0.0, z), yaw=0.0, half=(0.2, 0.1), height=0.5)


def test_room_for_two_means_both_at_once():
    small, big = [0.15, 0.15, 0.1], [0.25, 0.15, 0.1]
    assert room_for([_shelf()], [small, small])  # side by side
    assert room_for([_shelf()], [big]) and room_for([_shelf()], [small])
    assert not room_for([_shelf()], [big, small])  # each fits, not both
    assert room_for([_shelf(0.0), _shelf(0.6)], [big, small])  # one on each shelf
    lid = ((-0.2, -0.1, 0.2, 0.1), 0.65, 0.7)  # something fills the upper shelf
    assert not room_for([_shelf(0.0), _shelf(0.6)], [big, small], [lid])


def test_two_obj_needs_room_for_both_objects_together():
    """Each candle fits in the bin and two small ones would, but the two the scene has do
    not fit side by side: the sampler used to ask only whether *some* size fits twice."""
    spec = make_spec([("gc", "GarbageCan")], [("c1", "Candle", None), ("c2", "Candle", None)],
                     room_type="bathroom")
    spec.get("c1").size, spec.get("c2").size = [0.05, 0.05, 0.08], [0.12, 0.12, 0.1]
    two = task("pick_two_obj_and_place", "Candle", "GarbageCan")
    assert task("pick_and_place_simple", "Candle", "GarbageCan") in feasible_tasks(spec)
    assert two not in feasible_tasks(spec, "pick_two_obj_and_place")
    spec.get("c2").size = [0.06, 0.06, 0.1]
    assert two in feasible_tasks(spec, "pick_two_obj_and_place")


def test_one_and_the_same_object_must_fit_every_put():
    """A tall mug fits in the microwave but not under the coffee machine, a wide one the
    other way round: no mug can be heated and then put there. The sampler used to check
    each put with whichever instance fitted it."""
    spec = make_spec([("mw", "Microwave"), ("cm", "CoffeeMachine")],
                     [("tall", "Mug", None), ("wide", "Mug", None)])
    heat = task("pick_heat_then_place_in_recep", "Mug", "CoffeeMachine")
    spec.get("tall").size, spec.get("wide").size = [0.1, 0.1, 0.23], [0.4, 0.4, 0.1]
    assert heat not in feasible_tasks(spec, "pick_heat_then_place_in_recep")
    spec.get("wide").size = [0.1, 0.1, 0.1]
    assert heat in feasible_tasks(spec, "pick_heat_then_place_in_recep")
