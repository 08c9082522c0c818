"""Parser examples: generated from the grammar (deterministic, cached) and the human set."""

import json
from collections import Counter

import pytest

from ecl_agent import parser_data
from ecl_agent.parser_data import (
    cached_examples,
    check_examples,
    generate_examples,
    human_task,
    load_human_set,
    negative_texts,
    task_key,
)
from ecl_sim.language import UNSEEN_ONLY_TERMS, VOCABULARY
from ecl_sim.tasks import validate_task

SPLIT = "test_unseen"


@pytest.fixture(scope="module", autouse=True)
def few_scenes():
    """Three test_unseen scenes that together make all seven types feasible (feasibility is the slow
    part of generating; the split has 20)."""
    from ecl_sim import splits
    scenes = ["kitchen_2006_p0", "bathroom_2006_p0", "kitchen_2007_p0"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(splits, "list_scenes", lambda split, root=splits.SCENES_DIR: scenes)
        parser_data._scene_tasks.cache_clear()
        yield scenes
    parser_data._scene_tasks.cache_clear()


@pytest.fixture(scope="module")
def examples(few_scenes):
    return generate_examples(SPLIT, 12, seed=3)


def test_generated_examples_are_valid_tasks_with_text(examples, few_scenes):
    assert len(examples) == 12
    for e in examples:
        assert validate_task(e["task"]) == e["task"]
        assert e["text"].strip() and e["source"] == SPLIT and e["scene_id"] in few_scenes
    assert len({e["task"]["task_type"] for e in examples}) >= 4


def test_example_i_does_not_depend_on_how_many_are_generated(examples):
    again = generate_examples(SPLIT, 5, seed=3)
    assert again == examples[:5]
    other = generate_examples(SPLIT, 5, seed=4)
    assert [e["text"] for e in other] != [e["text"] for e in again]


def test_seen_phrasing_never_uses_the_unseen_only_pool():
    seen = generate_examples(SPLIT, 40, seed=0, language_split="train")
    for e in seen:
        low = e["text"].lower()
        assert not any(f" {t} " in f" {low} " for t in UNSEEN_ONLY_TERMS if " " in t), low
    assert all(e["source"] == "train" for e in seen)


def test_cache_is_reused_and_keyed_by_grammar(tmp_path, monkeypatch):
    first = cached_examples(tmp_path, SPLIT, 3, seed=1)
    files = list(tmp_path.glob("*.json"))
    assert len(files) == 1 and parser_data.grammar_fingerprint() in files[0].name

    def fail(*a, **k):
        raise AssertionError("regenerated although cached")
    monkeypatch.setattr(parser_data, "generate_examples", fail)
    assert cached_examples(tmp_path, SPLIT, 3, seed=1) == first
    monkeypatch.setattr(parser_data, "grammar_fingerprint", lambda: "changed")
    with pytest.raises(AssertionError, match="regenerated"):
        cached_examples(tmp_path, SPLIT, 3, seed=1)


def test_the_cache_key_covers_every_module_the_grammar_reads():
    """An edit to the lexicon, the templates, the room rules or a task type's wording
    changes generated text, so it must change the key."""
    import sys

    import ecl_sim.language  # noqa: F401 (loads what the grammar imports)
    names = {p.name for p in parser_data.grammar_sources()}
    grammar = {m.rsplit(".", 1)[-1] + ".py" for m in sys.modules
               if m.startswith("ecl_sim.language") and m != "ecl_sim.language_coverage"}
    assert grammar <= names and "language_rooms.py" in names
    assert {"pick_and_place_simple.py", "place_wording.py", "registry.py"} <= names


def test_scene_examples_are_phrased_for_their_room(few_scenes, monkeypatch):
    """Each scene example is described with its scene's summary (what the room holds), as
    the benchmark's instructions are; catalog examples have no scene."""
    from ecl_sim import language
    from ecl_sim.language_rooms import scene_summary
    from ecl_sim.splits import load_scene
    seen = []
    real = language.describe

    def spy(*args, **kwargs):
        seen.append(kwargs.get("scene"))
        return real(*args, **kwargs)
    monkeypatch.setattr(language, "describe", spy)
    examples = generate_examples(SPLIT, 6, seed=5, catalog_share=0.5)
    assert len(seen) == len(examples) == 6
    for e, scene in zip(examples, seen):
        assert scene == (None if e["scene_id"] is None else scene_summary(load_scene(e["scene_id"])))
    assert any(s is None for s in seen) and any(s is not None for s in seen)


def test_generate_rejects_bad_arguments():
    with pytest.raises(ValueError, match="split"):
        generate_examples("nope", 3)
    with pytest.raises(ValueError, match="n:"):
        generate_examples(SPLIT, -1)


def test_negative_texts_are_deterministic_and_out_of_domain(examples):
    neg = negative_texts(examples, 30, seed=2)
    assert neg == negative_texts(examples, 30, seed=2) and len(neg) == 30
    swapped = neg[0::3]
    foreign = set(parser_data._FOREIGN_OBJECTS)
    assert all(any(w in t.lower() for w in foreign) for t in swapped)
    phrases = {p for ps in VOCABULARY.values() for p in ps}
    assert all(t.strip() for t in neg)
    assert not any(t.lower() in phrases for t in neg)


# --- the human set: hand-written entries in its format ------------------------------------

HEAT = {"task_type": "pick_heat_then_place_in_recep",
        "action_sequence": "1. GotoLocation(diningtable), 2. PickupObject(egg), "
                           "3. GotoLocation(microwave), 4. HeatObject(egg), "
                           "5. GotoLocation(fridge), 6. PutObject(egg,fridge), 7. Done.",
        "human_instructions": ["warm an egg and keep it cold", " "],
        "refined": "Heat an egg then put it in the fridge.", "paraphrases": ["egg warmed, fridge"]}
SLICED_MOVABLE = {
    "task_type": "pick_and_place_with_movable_recep",
    "action_sequence": "1. GotoLocation(countertop), 2. PickupObject(knife), "
                       "3. SliceObject(tomato), 4. GotoLocation(countertop), "
                       "5. PutObject(knife,countertop), 6. PickupObject(tomato), "
                       "7. GotoLocation(bowl), 8. PutObject(tomato,bowl), "
                       "9. PickupObject(bowl), 10. GotoLocation(diningtable), "
                       "11. PutObject(bowl,diningtable), 12. Done.",
    "human_instructions": ["tomato pieces in a bowl on the table"], "refined": "",
    "paraphrases": []}
UNKNOWN = {"task_type": "pick_and_place_simple",
           "action_sequence": "1. GotoLocation(sofa), 2. PickupObject(remotecontrol), "
                              "3. GotoLocation(armchair), 4. PutObject(remotecontrol,armchair)",
           "human_instructions": ["remote to the chair"], "refined": "x", "paraphrases": []}


def test_human_task_maps_alfred_names_to_catalog_classes():
    assert human_task(HEAT) == {"task_type": "pick_heat_then_place_in_recep",
                                "object_target": "Egg", "parent_target": "Fridge",
                                "mrecep_target": None, "toggle_target": None,
                                "object_sliced": False}
    assert human_task(SLICED_MOVABLE) == {
        "task_type": "pick_and_place_with_movable_recep", "object_target": "Tomato",
        "parent_target": "DiningTable", "mrecep_target": "Bowl", "toggle_target": None,
        "object_sliced": True}
    with pytest.raises(ValueError, match="remotecontrol"):
        human_task(UNKNOWN)
    with pytest.raises(ValueError, match="entry"):
        human_task({"task_type": "x"})


def test_load_human_set_counts_skips_and_sources(tmp_path):
    path = tmp_path / "human.json"
    path.write_text(json.dumps([HEAT, UNKNOWN, SLICED_MOVABLE]))
    examples, skipped = load_human_set(path)
    assert sum(skipped.values()) == 1 and "remotecontrol" in next(iter(skipped))
    assert Counter(e["source"] for e in examples) == {"human": 2, "refined": 1,
                                                      "paraphrase": 1}
    assert {e["entry"] for e in examples} == {0, 2}
    assert task_key(examples[0]["task"])[1] == "Egg"
    with pytest.raises(FileNotFoundError):
        load_human_set(tmp_path / "missing.json")


def test_check_examples_names_the_bad_one(examples):
    assert check_examples(examples) is examples
    bad = examples[:2] + [{"text": "", "task": examples[0]["task"]}]
    with pytest.raises(ValueError, match=r"examples\[2\]"):
        check_examples(bad)
    wrong = [{"text": "put it", "task": {**examples[0]["task"], "object_target": "Laptop"}}]
    with pytest.raises(ValueError, match=r"examples\[0\].task.object_target"):
        check_examples(wrong)


# --- catalog tasks and referring detail in training text -----------------------------------

def test_catalog_tasks_cover_what_no_scene_makes_feasible():
    tasks = parser_data.catalog_tasks()
    assert set(tasks) == set(parser_data.TASK_TYPES)
    for tt, ts in tasks.items():
        assert ts and all(validate_task(t) == t and t["task_type"] == tt for t in ts)
    movable = tasks["pick_and_place_with_movable_recep"]
    assert {t["mrecep_target"] for t in movable} >= {"Mug", "Cup", "Bowl", "Plate", "Pan", "Pot"}
    assert any(t["parent_target"] == "ToiletPaperHanger"
               for t in tasks["pick_and_place_simple"])


def test_catalog_share_mixes_catalog_tasks_into_training_only(few_scenes):
    plain = generate_examples(SPLIT, 10, seed=3)
    assert all(e["scene_id"] in few_scenes for e in plain)
    mixed = generate_examples(SPLIT, 10, seed=3, catalog_share=0.5)
    catalog = [e for e in mixed if e["scene_id"] is None]
    assert 0 < len(catalog) < 10
    assert all(e["source"] == f"{SPLIT}-catalog" and validate_task(e["task"]) == e["task"]
               for e in catalog)
    # an index keeps its scene example whatever the share, and its catalog one likewise
    assert [e for e in mixed if e["scene_id"] is not None] == \
        [p for p, m in zip(plain, mixed) if m["scene_id"] is not None]
    assert generate_examples(SPLIT, 10, seed=3, catalog_share=0.5) == mixed
    with pytest.raises(ValueError, match="catalog_share"):
        generate_examples(SPLIT, 3, catalog_share=1.5)


def test_cache_is_keyed_by_catalog_share(tmp_path):
    cached_examples(tmp_path, SPLIT, 2, seed=1)
    cached_examples(tmp_path, SPLIT, 2, seed=1, catalog_share=0.5)
    names = sorted(p.name for p in tmp_path.glob("*.json"))
    assert len(names) == 2 and any("-c0.5-" in n for n in names)


def test_training_text_names_start_locations_and_attributes(few_scenes):
    from ecl_sim.language import OBJECT_ATTRIBUTES, PLACE_ATTRIBUTES
    texts = [e["text"].lower() for e in generate_examples(SPLIT, 60, seed=0, catalog_share=0.3)]
    words = set(OBJECT_ATTRIBUTES) | set(PLACE_ATTRIBUTES)
    assert sum(any(f" {w} " in f" {t} " for w in words) for t in texts) >= 10
    assert sum(" from the " in t or " from " in t for t in texts) >= 3


def test_catalog_examples_spread_over_destinations():
    """Catalog tasks are drawn destination first, so a holder that takes one class (the
    toilet paper holder) is as common as the counter."""
    groups = parser_data._catalog_groups("pick_and_place_simple")
    keys = [(g[0]["parent_target"], g[0]["mrecep_target"], g[0]["toggle_target"]) for g in groups]
    assert len(keys) == len(set(keys)) and ("ToiletPaperHanger", None, None) in keys
    assert all(t["parent_target"] == g[0]["parent_target"] for g in groups for t in g)
    made = generate_examples("train", 400, seed=2, catalog_share=1.0)
    parents = Counter(e["task"]["parent_target"] for e in made)
    assert parents["ToiletPaperHanger"] >= 3


def test_training_text_takes_the_conventions_and_held_out_text_does_not(tmp_path):
    """Held-out sets are phrased as the benchmark's episodes (no conventions: the same
    examples as before they existed); training text may take them, cached apart."""
    plain = generate_examples(SPLIT, 40, seed=5)
    assert generate_examples(SPLIT, 40, seed=5, conventions=False) == plain
    conv = generate_examples(SPLIT, 40, seed=5, conventions=True)
    assert [e["task"] for e in conv] == [e["task"] for e in plain]  # same tasks, other words
    assert sum(a["text"] != b["text"] for a, b in zip(plain, conv)) >= 3
    cached_examples(tmp_path, SPLIT, 2, seed=1)
    cached_examples(tmp_path, SPLIT, 2, seed=1, conventions=True)
    names = sorted(p.name for p in tmp_path.glob("*.json"))
    assert len(names) == 2 and sum("-conv-" in n for n in names) == 1
    assert parser_data.TRAIN_CONVENTIONS is True
