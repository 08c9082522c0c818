"""Tests for the grammar-vs-human coverage measurement (ecl_sim.language_coverage)."""

from __future__ import annotations

import json

import pytest

from ecl_sim.language_coverage import (SHAPES, SkipTask, classify_shape, format_report,
                                       human_set_path, measure, parse_human_task, tokenize)


def entry(task_type, actions, sentences, refined="", paraphrases=()):
    seq = ", ".join(f"{i + 1}. {a}" for i, a in enumerate(actions)) + f", {len(actions) + 1}. Done."
    return {"task_id": "t", "task_type": task_type, "action_sequence": seq,
            "human_instructions": list(sentences), "refined": refined,
            "paraphrases": list(paraphrases)}


@pytest.mark.parametrize("sentence, shape", [
    ("Put the kettle on the stove.", "imperative"),
    ("grab a sponge and drop it in the bin", "sequence"),
    ("Rinse the pot, then set it on the counter", "sequence"),
    ("Could you set the vase on the shelf?", "polite"),
    ("please chill the egg", "polite"),
    ("I need a hot potato on the plate", "i_want"),
    ("The kettle should end up on the stove.", "goal_first"),
    ("warm bread on counter", "terse"),
    ("clean fork in drawer", "terse"),
    ("Cooling an egg for later", "gerund"),
    ("To move the candle onto the toilet.", "gerund"),
    ("Bring the fork to the sink.", "imperative"),
])
def test_classify_shape(sentence, shape):
    assert classify_shape(sentence) == shape
    assert shape in SHAPES


def test_tokenize_drops_stop_words_and_punctuation():
    assert tokenize("Put the RED mug's handle into a sink, then...") == [
        "put", "red", "mug", "handle", "sink"]


def test_parse_simple_sliced_and_movable_tasks():
    task, plan = parse_human_task(entry("pick_heat_then_place_in_recep", [
        "GotoLocation(countertop)", "PickupObject(knife)", "GotoLocation(tomato)",
        "SliceObject(tomato)", "PutObject(knife,countertop)", "PickupObject(tomato)",
        "GotoLocation(microwave)", "HeatObject()", "GotoLocation(fridge)",
        "PutObject(tomato,fridge)"], []))
    assert task == {"task_type": "pick_heat_then_place_in_recep", "object_target": "Tomato",
                    "parent_target": "Fridge", "mrecep_target": None, "toggle_target": None,
                    "object_sliced": True}
    assert plan[7] == {"action": "HeatObject", "target": "TomatoSliced"}
    assert plan[-1] == {"action": "PutObject", "target": "TomatoSliced", "receptacle": "Fridge"}
    # The receptacle placed first, the object put into it afterwards.
    task, _ = parse_human_task(entry("pick_and_place_with_movable_recep", [
        "PickupObject(cup)", "PutObject(cup,sinkbasin)", "PickupObject(fork)",
        "PutObject(fork,cup)"], []))
    assert (task["object_target"], task["mrecep_target"], task["parent_target"]) == \
        ("Fork", "Cup", "SinkBasin")


def test_parse_drops_unknown_locations_and_skips_unknown_targets():
    task, plan = parse_human_task(entry("look_at_obj_in_light", [
        "GotoLocation(sidetable)", "PickupObject(vase)", "GotoLocation(floorlamp)",
        "ToggleObject(floorlamp)"], []))
    assert task["toggle_target"] == "FloorLamp" and len(plan) == 3
    with pytest.raises(SkipTask, match="parent_target 'sofa' not in catalog"):
        parse_human_task(entry("pick_and_place_simple", [
            "PickupObject(apple)", "PutObject(apple,sofa)"], []))


def test_measure_on_a_small_set(tmp_path):
    path = tmp_path / "human.json"
    path.write_text(json.dumps([
        entry("pick_and_place_simple", ["GotoLocation(countertop)", "PickupObject(apple)",
                                        "GotoLocation(fridge)", "PutObject(apple,fridge)"],
              ["Put the apple in the fridge.", "move an apple to the fridge zebra"],
              refined="Place the apple in the fridge."),
        entry("pick_and_place_simple", ["PickupObject(remotecontrol)",
                                        "PutObject(remotecontrol,sofa)"], ["Put the remote away."]),
    ]))
    r = measure(path, samples_per_task=30, seed=1)
    assert (r["tasks_used"], r["tasks_skipped"]) == (1, 1)
    assert r["skip_reasons"] == {"object_target 'remotecontrol' not in catalog": 1}
    # 7 content tokens (put apple fridge move apple fridge zebra); only "zebra" is missing.
    assert r["human_tokens"] == 7
    assert r["token_coverage"] == pytest.approx(6 / 7, abs=1e-4)
    assert r["missing_words"] == [["zebra", 1]]
    assert r["by_source"]["refined"]["token_coverage"] == 1.0
    assert r["shape_distribution_human"]["imperative"] == 1.0
    assert r["object_phrase_coverage"]["covered"] == 4  # apple and fridge, twice
    assert r["object_phrase_coverage"]["missing"] == []


def test_measure_on_the_human_set():
    path = human_set_path()
    if not path.exists():
        pytest.skip(f"human set not present at {path}")
    r = measure(path, samples_per_task=4, seed=0)
    assert r["tasks_used"] + r["tasks_skipped"] == r["tasks_total"] == 251
    assert r["tasks_used"] > 150
    for key in ("token_coverage", "type_coverage", "goal_token_coverage"):
        assert 0.0 <= r[key] <= 1.0
    assert r["token_coverage"] >= 0.8
    assert 0.0 <= r["object_phrase_coverage"]["rate"] <= 1.0
    for dist in (r["shape_distribution_human"], r["shape_distribution_grammar"]):
        assert set(dist) == set(SHAPES)
        assert sum(dist.values()) == pytest.approx(1.0, abs=1e-3)
    counts = [n for _, n in r["missing_words"]]
    assert len(counts) <= 50 and counts == sorted(counts, reverse=True)
    json.dumps(r)
    report = format_report(r)
    assert "| token coverage |" in report and "| sentence shape | human | grammar |" in report


def test_referring_details_count_as_produced_words(tmp_path):
    path = tmp_path / "human.json"
    path.write_text(json.dumps([
        entry("pick_and_place_simple", ["GotoLocation(countertop)", "PickupObject(apple)",
                                        "GotoLocation(fridge)", "PutObject(apple,fridge)"],
              ["Put the yellow apple in the fridge."])]))
    bare = measure(path, samples_per_task=40, seed=1, details=False)
    assert bare["missing_words"] == [["yellow", 1]] and bare["referring_details"] is False
    rich = measure(path, samples_per_task=400, seed=1)  # "yellow" is 1 of 25 attributes
    assert rich["missing_words"] == [] and rich["token_coverage"] == 1.0


def test_unsaid_steps_and_loose_names_are_measured(tmp_path):
    path = tmp_path / "human.json"
    cool = ["GotoLocation(countertop)", "PickupObject(knife)", "SliceObject(apple)",
            "PutObject(knife,countertop)", "PickupObject(apple)", "GotoLocation(fridge)",
            "CoolObject()", "GotoLocation(diningtable)", "PutObject(apple,diningtable)"]
    path.write_text(json.dumps([
        entry("pick_cool_then_place_in_recep", cool,
              ["Put an apple on the table.", "Put a chilled slice of apple on the table.",
               "Chill the apple and put it on the table.", "Cut an apple, cool it, table."]),
        entry("pick_and_place_simple", ["GotoLocation(drawer)", "PickupObject(ladle)",
                                        "GotoLocation(countertop)",
                                        "PutObject(ladle,countertop)"],
              ["Put the spoon on the counter."]),
    ]))
    r = measure(path, samples_per_task=200, seed=2)
    # one of four crowd goals says no cooling; two of four say no slicing
    assert r["unsaid_human"] == {"state": 0.25, "slice": 0.5}
    assert 0 < r["unsaid_grammar"]["state"] < 0.2 and 0 < r["unsaid_grammar"]["slice"] < 0.3
    assert r["object_phrase_coverage"]["missing"] == []  # "spoon" is a ladle's loose name
    assert "| goals leaving the state unsaid, human / grammar | 0.250 /" in format_report(r)
