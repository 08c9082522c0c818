"""Human conventions (ecl_sim.language_conventions): in training text and demonstrations,
never in the benchmark's episodes, whose instructions stay byte for byte as benchmark v2
froze them."""
import hashlib
import json
import re

import numpy as np
import pytest

from ecl_sim import language as L
from ecl_sim import language_conventions as C
from ecl_sim.episodes import EVALUATION, episode_seed, generation_rule, prepare
from ecl_sim.programs import build_program
from ecl_sim.splits import load_scene

# (split, index, attempt that made the episode, scene, instruction, sha256[:16] of the
# step instructions as JSON), recorded before the conventions existed.
PINNED = [
    ("valid_seen", 0, 0, "kitchen_0000_p1",
     "Take a dinner plate with the tomato to the couter.", "5c816664bfab367a"),
    ("valid_seen", 1, 0, None,
     "Take 2 candles and put both candles down on thhe counter top.", "0fa3189ac9adf908"),
    ("valid_seen", 2, 0, None,
     "Taking the scrubbed section of tomato to the fridge.", "e35f20a617730d47"),
    ("valid_unseen", 0, 0, None,
     "Take the piece of bread, deposit the piece of bread in the sink and take it out again, "
     "and then lay the piece of bread on the kitchen counter.", "e406444c06c7aa64"),
    ("valid_unseen", 1, 0, None,
     "Putting the box of tissues inside the garbage can.", "f99ac1e5708f52f1"),
    ("valid_unseen", 2, 0, None,
     "Observe the coffee cup with the standing lamp on.", "e27a7da6b67b0358"),
    ("test_unseen", 0, 0, None,
     "Cool the sliced apple before putting it in the basin.", "b07dd01ad2b5d22b"),
    ("test_unseen", 1, 0, None,
     "Retrieve two boxes of tissues and then put the two boxes of tissues down inside the "
     "bath near the trash", "ef6aece7412d83ff"),
    ("test_unseen", 2, 1, None, "Move the mug to the oven.", "820d22f815c6d37e"),
]


@pytest.mark.parametrize("split, index, attempt, scene_id, instruction, steps_hash", PINNED)
def test_benchmark_instructions_are_the_ones_benchmark_v2_froze(split, index, attempt,
                                                                scene_id, instruction,
                                                                steps_hash):
    from ecl_sim.episodes import scene_for
    spec = load_scene(scene_for(split, index))
    assert scene_id is None or spec.scene_id == scene_id
    language = prepare(spec, split, episode_seed(split, index, attempt), EVALUATION).language
    assert language["task_desc"] == instruction
    digest = hashlib.sha256(json.dumps(language["high_descs"]).encode()).hexdigest()[:16]
    assert digest == steps_hash


def test_demonstrations_take_the_conventions_and_the_benchmark_does_not():
    assert generation_rule(0).conventions and not EVALUATION.conventions


def _task(obj, parent, tt="pick_and_place_simple", mrecep=None):
    return {"task_type": tt, "object_target": obj, "parent_target": parent,
            "mrecep_target": mrecep, "toggle_target": None, "object_sliced": False}


KITCHEN = {"room_type": "kitchen", "classes": ["CounterTop", "Cabinet", "Drawer", "SinkBasin",
                                               "Spoon", "Ladle", "Cup", "Mug", "Fridge"],
           "island": False}
BATHROOM = {"room_type": "bathroom", "classes": ["CounterTop", "SinkBasin", "Cabinet",
                                                 "SoapBottle", "Toilet"], "island": False}


def _goals(task, scene, conventions, n=400, seed=0):
    rng = np.random.default_rng(seed)
    plan = build_program(task, knife="Knife")
    return [L.describe(task, plan, rng, "train", scene=scene,
                       conventions=conventions)["task_desc"].lower() for _ in range(n)]


def _has(texts, pattern):
    return sum(bool(re.search(pattern, t)) for t in texts)


def test_a_ladle_is_the_spoon_and_a_mug_the_cup_by_habit_only_with_conventions():
    # the room has spoons and cups, so the room-aware loose names never fire
    ladle = _task("Ladle", "Drawer")
    assert _has(_goals(ladle, KITCHEN, False), r"\bspoons?\b") == 0
    assert _has(_goals(ladle, KITCHEN, True), r"\bspoons?\b") > 40
    mug = _task("Mug", "Cabinet")
    assert _has(_goals(mug, KITCHEN, False), r"\bcups?\b") == 0
    assert _has(_goals(mug, KITCHEN, True), r"\bcups?\b") > 40
    # never where the task itself has the class the name belongs to
    assert C.habitual_names("Ladle", {"Ladle", "Plate"}) == ("spoon",)
    assert C.habitual_names("Ladle", {"Ladle", "Spoon"}) == ()
    assert C.habitual_names("Fork", {"Fork"}) == ()


def test_the_cabinet_under_the_sink_goes_by_its_place_and_a_cabinet_goal_may_say_away():
    texts = _goals(_task("Plate", "Cabinet"), KITCHEN, True, n=600)
    assert _has(texts, r"\b(in|into|inside) the \w* ?(cabinet|cupboard) (under|below) the sink")
    clipped = [t for t in texts if "under the sink" in t and not re.search(
        r"(cabinet|cupboard) under the sink", t)]
    assert clipped and all("plate" in t for t in clipped)
    unsaid = [t for t in texts if not re.search(r"\b(cabinet|cupboard|sink)\b", t)]
    said_away = [t for t in unsaid if re.search(r"\baway\b|back in its place", t)]
    assert len(unsaid) > 20 and len(said_away) >= 0.9 * len(unsaid)  # the rest: typos
    plain = _goals(_task("Plate", "Cabinet"), KITCHEN, False, n=600)
    # the base grammar always says where (but for a typo in the word: "cabinte")
    assert _has(plain, r"\b(cabinet|cupboard)\b") >= 0.97 * len(plain)
    assert _has(plain, r"\baway\b|back in its place") <= 0.03 * len(plain)
    assert not any("under the sink" in t and not re.search(
        r"(cabinet|cupboard) (under|below) the sink", t) for t in plain)


def test_with_conventions_a_relational_name_gets_no_second_sink():
    """The base grammar may say "the cupboard below the sink under the sink basin" (kept:
    the benchmark's text is frozen); with conventions the landmark is never the fixture
    the name already places the receptacle by."""
    task = _task("Plate", "Cabinet")
    twice = r"\bsink\b(?! basin).*\b(sink|basin)\b"
    assert _has(["the cupboard below the sink under the sink basin"], twice)
    assert not _has(_goals(task, KITCHEN, True, n=800), twice)


def test_a_bathroom_counter_may_be_the_sink_but_never_in_a_room_without_one():
    task = _task("SoapBottle", "CounterTop")
    texts = _goals(task, BATHROOM, True)
    on_sink = r"(?<!next )\b(on|onto|on top of|to) the sink\b"  # not "next to the sink"
    assert _has(texts, on_sink) > 10
    assert not any(re.search(r"sink (next to|by|beside|near) the sink", t) for t in texts)
    assert _has(_goals(task, BATHROOM, False), on_sink) == 0
    dry = {**BATHROOM, "classes": ["CounterTop", "Cabinet", "SoapBottle", "Toilet"]}
    assert _has(_goals(task, dry, True), r"\bsink\b") == 0
    kitchen = _goals(_task("Apple", "CounterTop"), KITCHEN, True)
    assert _has(kitchen, on_sink) == 0  # bathrooms only


def test_conventions_must_be_a_boolean():
    task = _task("Apple", "CounterTop")
    with pytest.raises(ValueError, match="conventions"):
        L.describe(task, build_program(task, knife="Knife"), np.random.default_rng(0),
                   conventions="yes")


def test_the_conventions_bring_no_unseen_only_term():
    """Their templates are in the seen text the import-time pool check reads."""
    seen = L._seen_text()
    assert all(t.lower() in seen for t in C.PUT_AWAY)
    names = " ".join(n for ns in C.HABITUAL_NAMES.values() for n in ns) + " sink"
    for term in L.UNSEEN_ONLY_TERMS:
        assert not re.search(rf"\b{re.escape(term)}\b", " | ".join((*C.PUT_AWAY, names)))
