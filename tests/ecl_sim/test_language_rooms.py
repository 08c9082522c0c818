"""Room-aware language: names, landmarks and attributes fit the room (ecl_sim.language_rooms
and its use in ecl_sim.language)."""

from __future__ import annotations

import re
from functools import lru_cache

import numpy as np
import pytest

from ecl_sim import language as L
from ecl_sim import language_templates as templates
from ecl_sim.catalog import CATALOG, ROOM_TYPES
from ecl_sim.language_rooms import Room, infer_room_type, room_from, scene_summary
from ecl_sim.programs import build_program
from ecl_sim.splits import list_scenes, load_scene
from ecl_sim.tasks import feasible_tasks

# What only another room has, by this test's own knowledge (not the module's tables):
# the other room's name, and the kitchen's free-standing island.
_ROOM_ONLY = {"kitchen": {"bathroom", "vanity"}, "bathroom": {"kitchen", "island"}}
_ATTRIBUTES = set(L.OBJECT_ATTRIBUTES) | set(L.PLACE_ATTRIBUTES)


def _forms(phrases):
    return {f for p in phrases for f in (p, L.plural(p)) if f}


def _possible(room_type):
    return [c for c, v in CATALOG.items() if room_type in v.room_types]


@lru_cache(maxsize=None)
def impossible_words(room_type: str) -> frozenset[str]:
    """Words that only name things a ``room_type`` cannot hold: every word of the phrases
    of classes impossible there that no phrase of a possible class uses, no attribute
    either, plus the other room's own words."""
    ok = {w for c in _possible(room_type) for p in _forms(L.VOCABULARY[c]) for w in p.split()}
    bad = {w for c, v in CATALOG.items() if room_type not in v.room_types
           for p in _forms(L.VOCABULARY[c]) for w in p.split()}
    return frozenset((bad - ok - _ATTRIBUTES) | _ROOM_ONLY[room_type])


@lru_cache(maxsize=None)
def impossible_phrases(room_type: str) -> frozenset[str]:
    """Whole phrases naming things a ``room_type`` cannot hold ("kettle", "toilet
    paper"), less those inside a phrase of a possible class ("soap" in "soap bottle"),
    plus the other room's words. Safe to look for in running text ("head to the sink"
    is no lettuce head)."""
    ok = " \n ".join(_forms(p for c in _possible(room_type) for p in L.VOCABULARY[c]))
    bad = _forms(p for c, v in CATALOG.items() if room_type not in v.room_types
                 for p in L.VOCABULARY[c])
    return frozenset({p for p in bad if not re.search(rf"\b{re.escape(p)}\b", ok)}
                     | _ROOM_ONLY[room_type])


def _pattern(terms) -> re.Pattern:
    return re.compile("|".join(rf"\b{re.escape(t)}\b" for t in sorted(terms, key=len,
                                                                           reverse=True)))


def full_room(room_type: str) -> dict:
    """A summary of a room holding everything its type may hold (a kitchen with an island)."""
    return {"room_type": room_type, "classes": _possible(room_type),
            "island": room_type == "kitchen"}


def test_the_derived_impossible_words_are_what_a_person_would_expect():
    assert {"kitchen", "island", "stove", "fridge", "mug", "kettle"} <= impossible_words("bathroom")
    assert {"bathroom", "vanity", "toilet", "bathtub", "plunger"} <= impossible_words("kitchen")
    assert not {"counter", "sink", "cabinet", "soap"} & impossible_words("bathroom")
    assert "head" not in impossible_phrases("bathroom")  # "head to the sink" is fine
    assert "soap" not in impossible_phrases("kitchen")  # a soap bottle is in every room
    assert "toilet paper" in impossible_phrases("kitchen")


# --- the tables, swept against every room type ------------------------------------------

@pytest.mark.parametrize("room_type", ROOM_TYPES)
def test_every_phrase_table_fits_every_room_type(room_type):
    """Object phrases (seen and unseen pools), place attributes and landmarks of a room
    never name a thing the room type cannot hold, and every class it can hold keeps a
    name there."""
    bad = impossible_words(room_type)
    for scene in (full_room(room_type), {"room_type": room_type}):
        for cls in _possible(room_type):
            for split in ("train", "valid_unseen"):
                phrases = L.object_phrases(cls, split, scene=scene)
                assert phrases, (room_type, cls, split)
                for p in phrases:
                    assert not set(p.split()) & bad, (room_type, cls, p)
        room = room_from(scene, [])
        assert not {a for a in L.PLACE_ATTRIBUTES if room.fits(a)} & bad
        assert all(c in _possible(room_type) for c in templates.LANDMARKS if room.has(c))
    # the same tables without a room keep every phrase (the vocabulary a parser reads)
    assert set(L.object_phrases("CounterTop", "train")) >= {"kitchen island", "vanity"}


def test_unknown_room_uses_only_phrases_that_fit_every_room():
    room = Room()
    for cls in _possible("kitchen"):
        if set(CATALOG[cls].room_types) == set(ROOM_TYPES):
            fitting = [p for p in L.VOCABULARY[cls] if room.fits(p)]
            assert fitting, cls
            for p in fitting:
                for r in ROOM_TYPES:
                    assert not set(p.split()) & impossible_words(r), (cls, p)


def _scene_ids():
    """One kitchen and one bathroom of a seen and an unseen split, and a kitchen with an
    island."""
    out = []
    for split in ("valid_seen", "valid_unseen"):
        ids = list_scenes(split)
        out += [next(s for s in ids if s.startswith(r)) for r in ROOM_TYPES]
    return out + ["kitchen_0000_p0"]


@pytest.mark.parametrize("conventions", [False, True])
@pytest.mark.parametrize("scene_id", _scene_ids())
def test_generated_text_in_real_scenes_fits_the_room(scene_id, conventions):
    """Every feasible task of a real scene, described (with invented referring details)
    in its own split's pool, with and without the human conventions
    (:mod:`ecl_sim.language_conventions`: "the sink" for a bathroom counter, "under the
    sink"): nothing the room type cannot hold, no landmark the scene lacks, no island
    where there is none, no sink where there is none."""
    spec = load_scene(scene_id)
    summary = scene_summary(spec)
    bad = _pattern(impossible_phrases(spec.room_type))
    absent = [c for c in templates.LANDMARKS if c in _possible(spec.room_type)
              and c not in summary["classes"]]
    relation = "|".join(re.escape(r) for r in templates.LANDMARK_RELATIONS)
    missing = _pattern(p for c in absent for p in L.VOCABULARY[c]) if absent else None
    split = "valid_unseen" if scene_id in list_scenes("valid_unseen") else "valid_seen"
    rng = np.random.default_rng(0)
    tasks = feasible_tasks(spec)
    assert tasks
    for task in tasks:
        plan = build_program(task, knife="Knife")
        for _ in range(6):
            details = L.referring_details(task, rng, location="CounterTop", rate=1.0,
                                          scene=spec)
            out = L.describe(task, plan, rng, split, details=details, scene=spec,
                             conventions=conventions)
            text = " \n ".join([out["task_desc"], *out["high_descs"]]).lower()
            if "SinkBasin" not in summary["classes"]:
                assert not re.search(r"\bsink\b", text), (scene_id, text)
            assert not bad.search(text), (scene_id, bad.search(text)[0], text)
            if missing is not None:
                for m in re.finditer(rf"\b({relation}) the (\w+ )?([\w ]+)", text):
                    assert not missing.match(m[3]), (scene_id, m[0])
            if not summary["island"]:
                assert "island" not in text, (scene_id, text)


def test_the_reported_bathroom_counter_is_never_a_kitchen_island():
    """valid_seen bathroom_0006_p1: "Returning some spotless soap to the kitchen island"."""
    spec = load_scene("bathroom_0006_p1")
    task = {"task_type": "pick_clean_then_place_in_recep", "object_target": "SoapBar",
            "parent_target": "CounterTop", "mrecep_target": None, "toggle_target": None,
            "object_sliced": False}
    plan = build_program(task, knife="Knife")
    rng = np.random.default_rng(3)
    for scene in (spec, scene_summary(spec), None):  # a soap bar alone says "bathroom"
        texts = [" ".join([o["task_desc"], *o["high_descs"]]).lower()
                 for o in (L.describe(task, plan, rng, "valid_seen", scene=scene)
                           for _ in range(400))]
        assert not any(re.search(r"\b(kitchen|island)\b", t) for t in texts)
        assert any(re.search(r"\b(vanity|bathroom counter)\b", t) for t in texts)


@pytest.mark.parametrize("conventions", [False, True])
def test_a_kitchen_without_sink_stove_or_island_is_never_said_to_have_them(conventions):
    scene = {"room_type": "kitchen", "classes": ["CounterTop", "Cabinet", "Drawer", "Fridge",
                                                 "DiningTable", "GarbageCan", "Apple"],
             "island": False}
    rng = np.random.default_rng(4)
    for obj, parent in (("Mug", "Cabinet"), ("Fork", "Drawer"), ("Apple", "DiningTable")):
        task = {"task_type": "pick_and_place_simple", "object_target": obj,
                "parent_target": parent, "mrecep_target": None, "toggle_target": None,
                "object_sliced": False}
        plan = build_program(task, knife="Knife")
        texts = [L.describe(task, plan, rng, scene=scene,
                            conventions=conventions)["task_desc"].lower()
                 for _ in range(500)]
        joined = "\n".join(texts)
        assert not re.search(r"\b(sink|basin|stove|burner|stovetop|microwave|toaster|"
                             r"coffee machine|coffee maker|island)\b", joined), parent
        assert re.search(r"\b(next to|by|beside|near|across from|opposite) the "
                         r"(fridge|counter|countertop|counter top|kitchen counter|table|"
                         r"dining table|kitchen table|garbage can|trash can|bin|trash|garbage|"
                         r"trash bin|garbage bin|cabinet|cupboard|storage cabinet|"
                         r"kitchen cabinet)\b", joined), parent  # landmarks it has remain


def test_without_a_scene_the_room_is_read_off_the_task():
    assert infer_room_type(["SoapBar", "CounterTop"]) == "bathroom"
    assert infer_room_type(["Apple", "CounterTop"]) == "kitchen"
    assert infer_room_type(["Candle", "CounterTop"]) is None
    task = {"task_type": "pick_and_place_simple", "object_target": "Candle",
            "parent_target": "CounterTop", "mrecep_target": None, "toggle_target": None,
            "object_sliced": False}
    plan = build_program(task, knife="Knife")
    rng = np.random.default_rng(5)
    texts = "\n".join(L.describe(task, plan, rng)["task_desc"].lower() for _ in range(400))
    assert not re.search(r"\b(kitchen|bathroom|island|vanity)\b", texts)
    kitchen = "\n".join(L.describe(task, plan, rng, scene={"room_type": "kitchen"})
                        ["task_desc"].lower() for _ in range(400))
    assert re.search(r"\b(kitchen counter|island|kitchen island)\b", kitchen)
    assert not re.search(r"\b(bathroom|vanity)\b", kitchen)


def test_scene_summary_of_real_scenes():
    kitchen = scene_summary(load_scene("kitchen_0000_p0"))
    assert kitchen["room_type"] == "kitchen" and kitchen["island"] is True
    assert {"CounterTop", "StoveBurner", "SinkBasin"} <= set(kitchen["classes"])
    bath = scene_summary(load_scene("bathroom_0006_p1"))
    assert bath["island"] is False and "Toilet" in bath["classes"]
    assert "StoveBurner" not in bath["classes"] and bath["classes"] == sorted(bath["classes"])


def test_the_unseen_pool_stays_out_of_seen_splits_in_every_room():
    pattern = _pattern(L.UNSEEN_ONLY_TERMS)
    rng = np.random.default_rng(6)
    found = set()
    for room_type in ROOM_TYPES:
        scene = full_room(room_type)
        tasks = [{"task_type": "pick_and_place_simple", "object_target": c,
                  "parent_target": f, "mrecep_target": None, "toggle_target": None,
                  "object_sliced": False}
                 for c in _possible(room_type) if CATALOG[c].kind == "small"
                 for f in _possible(room_type)
                 if CATALOG[f].kind == "fixture" and c in CATALOG[f].accepts][::3]
        for task in tasks:
            plan = build_program(task, knife="Knife")
            for split in ("train", "valid_seen", "test_seen", "valid_unseen"):
                out = L.describe(task, plan, rng, split, scene=scene)
                hits = pattern.findall(" \n ".join([out["task_desc"], *out["high_descs"]])
                                       .lower())
                if split.endswith("unseen"):
                    found.update(hits)
                else:
                    assert not hits, (split, hits)
    assert len(found) > 10


def test_drawers_have_no_door_and_counters_no_vertical_landmark(monkeypatch):
    monkeypatch.setattr(L, "LANDMARK_RATE", 1.0)
    rng = np.random.default_rng(7)
    fork = {"task_type": "pick_and_place_simple", "object_target": "Fork",
            "parent_target": "Drawer", "mrecep_target": None, "toggle_target": None,
            "object_sliced": False}
    plan = build_program(fork, knife="Knife")
    outs = [L.describe(fork, plan, rng) for _ in range(200)]
    assert not any("door" in s.lower() for o in outs for s in o["high_descs"])
    assert any(re.search(r"drawer (under|below) the", o["task_desc"].lower()) for o in outs)
    soap = {**fork, "object_target": "SoapBar", "parent_target": "CounterTop"}
    goals = [L.describe(soap, build_program(soap), rng)["task_desc"].lower()
             for _ in range(300)]
    assert not any(re.search(r"\b(counter|countertop|counter top|vanity|bathroom counter) "
                             r"(under|below|above) the", g) for g in goals)


@pytest.mark.parametrize("scene, field", [
    ({"room_type": "garage"}, r"scene\.room_type"),
    ({"room_type": "kitchen", "classes": ["Fridge", "Sofa"]}, r"scene\.classes\[1\]"),
    ({"room_type": "kitchen", "classes": "Fridge"}, r"scene\.classes"),
    ({"room_type": "kitchen", "island": "yes"}, r"scene\.island"),
    ({"room_type": "kitchen", "lights": 2}, r"scene\.lights"),
    ({"room_type": "bathroom"}, r"scene\.room_type"),  # a bathroom holds no apple
])
def test_bad_scene_raises_value_error_naming_the_field(scene, field):
    task = {"task_type": "pick_and_place_simple", "object_target": "Apple",
            "parent_target": "Fridge", "mrecep_target": None, "toggle_target": None,
            "object_sliced": False}
    with pytest.raises(ValueError, match=rf"^{field}:"):
        L.describe(task, build_program(task), np.random.default_rng(0), scene=scene)


def test_a_spec_and_its_summary_give_the_same_text_and_other_types_are_refused():
    spec = load_scene("kitchen_0000_p0")
    task = feasible_tasks(spec)[0]
    plan = build_program(task)
    outs = [L.describe(task, plan, np.random.default_rng(9), scene=s)
            for s in (spec, scene_summary(spec))]
    assert outs[0] == outs[1]
    with pytest.raises(ValueError, match=r"^scene: expected a SceneSpec"):
        L.describe(task, plan, np.random.default_rng(9), scene="kitchen")


def test_scene_classes_add_the_task_classes():
    room = room_from({"room_type": "kitchen", "classes": ["CounterTop"]},
                     ["Apple", "AppleSliced", "Fridge"])
    assert room.has("Fridge") and room.has("CounterTop") and not room.has("StoveBurner")
    assert room.classes == frozenset({"CounterTop", "Apple", "Fridge"})


def test_phrases_naming_the_room_are_the_exception(monkeypatch):
    """People seldom say which room they are in: "the counter" far more than "the
    kitchen counter" or "the island"."""
    task = {"task_type": "pick_and_place_simple", "object_target": "Apple",
            "parent_target": "CounterTop", "mrecep_target": None, "toggle_target": None,
            "object_sliced": False}
    plan = build_program(task)

    def share(seed):
        rng = np.random.default_rng(seed)
        goals = [L.describe(task, plan, rng)["task_desc"].lower() for _ in range(600)]
        return sum(bool(re.search(r"\b(kitchen|island)\b", g)) for g in goals) / len(goals)

    usual = share(8)
    assert 0.05 < usual < 0.3
    monkeypatch.setattr(L, "ROOM_WORD_KEEP", 1.0)
    assert share(8) > 1.5 * usual
