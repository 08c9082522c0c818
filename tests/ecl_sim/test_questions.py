"""The concept-reasoning questions: frozen per split, balanced, answered from ground truth."""

from __future__ import annotations

from collections import Counter

import pytest

from ecl_sim import questions as Q
from ecl_sim.splits import list_scenes, load_scene


@pytest.fixture(scope="module")
def seen():
    return Q.split_questions("valid_seen")


@pytest.fixture(scope="module")
def unseen():
    return Q.split_questions("valid_unseen")


def test_questions_are_the_same_every_time_and_prefixes_agree(seen):
    assert Q.split_questions("valid_seen") == seen
    assert Q.first_questions("valid_seen", 10) == seen[:10]
    assert len({q.qid for q in seen}) == len(seen)


def test_exist_questions_are_balanced_yes_no(seen, unseen):
    for qs in (seen, unseen):
        answers = Counter(q.answer for q in qs if q.kind == "exist")
        assert answers["yes"] == answers["no"] == len(list_scenes(qs[0].split))


def test_count_bins_are_balanced_as_far_as_scenes_allow(seen, unseen):
    for qs in (seen, unseen):
        bins = Counter(q.answer for q in qs if q.kind == "count")
        assert set(bins) == set(Q.COUNT_ANSWERS)
        # 3+ is rare in the rooms (11 class-scene pairs in valid_seen); the rest are even
        assert max(bins.values()) - min(bins.values()) <= 3
        assert max(bins[b] for b in ("0", "1", "2")) - min(bins[b] for b in ("0", "1", "2")) <= 1


def test_answers_come_from_the_scene_and_no_is_a_class_the_room_type_holds(seen):
    for q in seen:
        spec = load_scene(q.scene_id)
        visible, hidden = Q.room_counts(spec)
        assert q.cls in Q.askable(spec.room_type)
        assert q.count == visible[q.cls]
        if q.kind == "exist" and q.answer == "no":
            assert q.cls not in {o.cls for o in spec.objects}  # absent, not just hidden
        if q.kind == "exist" and q.answer == "yes":
            assert visible[q.cls] >= 1
        if q.kind == "count":
            assert hidden[q.cls] == 0 and q.answer == Q.count_bin(visible[q.cls])


def test_objects_in_closed_receptacles_are_hidden():
    from ecl_sim.catalog import CATALOG
    spec = load_scene(list_scenes("valid_seen")[0])
    holders = {f.id: f.cls for f in spec.fixtures}
    inside = [o for o in spec.objects
              if o.receptacle in holders and CATALOG[holders[o.receptacle]].openable]
    assert inside, "the scene should hold something in a cabinet, drawer or fridge"
    _, hidden = Q.room_counts(spec)
    assert sum(hidden.values()) >= len(inside)


def _template_of(text: str, templates) -> bool:
    t = text.lower()
    return any(t.startswith(x.split("{")[0].lower()) and t.endswith(x.split("}")[1].lower())
               for x in templates)


def test_unseen_splits_use_held_out_templates_and_seen_splits_never_do(seen, unseen):
    held_out = Q.EXIST_UNSEEN + Q.COUNT_UNSEEN
    assert not any(_template_of(q.text, held_out) for q in seen)
    assert any(_template_of(q.text, held_out) for q in unseen)


def test_a_phrase_never_names_two_classes():
    from ecl_sim.catalog import CATALOG
    from ecl_sim.language_lexicon import VOCABULARY
    for cls in Q.askable("kitchen") + Q.askable("bathroom"):
        for p in Q._own_phrases(cls, "valid_unseen"):
            assert [c for c in CATALOG if p in VOCABULARY[c]] == [cls]


def test_training_questions_cover_every_class_with_both_kinds():
    spec = load_scene(list_scenes("train")[0])
    qs = Q.training_questions(spec, variants=1)
    kinds = Counter(q.kind for q in qs)
    assert kinds["exist"] >= 5 and kinds["count"] >= 5
    assert {q.answer for q in qs if q.kind == "exist"} == {"yes", "no"}


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="split"):
        Q.scene_questions(load_scene(list_scenes("train")[0]), "nowhere")
    with pytest.raises(ValueError, match="questions"):
        Q.first_questions("valid_seen", 0)
    with pytest.raises(ValueError, match="count"):
        Q.count_bin(-1)
