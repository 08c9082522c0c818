"""Exist / count answers from the semantic map, on scripted maps."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_agent import reasoning as R
from ecl_agent.semantic_map import SemanticMap
from ecl_sim.camera import CameraPose

CLASSES = ("Apple", "Mug")
H = W = 64


def scripted_map(patches, prob=0.9) -> SemanticMap:
    """A wall 2 m ahead of a level camera, with Apple proposals on the given column
    ranges (each a separate object)."""
    m = SemanticMap(len(CLASSES), class_names=CLASSES)
    seg = np.full((H, W), -1)
    for k, (a, b) in enumerate(patches):
        seg[24:40, a:b] = k
    probs = np.tile([prob, 1 - prob], (len(patches), 1))
    m.update(CameraPose(0, 0, 0, 0), np.full((H, W), 2.0, np.float32), seg, probs)
    return m


def test_two_separated_objects_count_two_and_one_counts_one():
    two = R.evidence(scripted_map([(4, 12), (50, 58)]), "Apple")
    one = R.evidence(scripted_map([(4, 12)]), "Apple")
    th = R.Thresholds(count=0.5, merge=0.15)
    assert R.answer("count", two, th) == "2"
    assert R.answer("count", one, th) == "1"
    assert R.answer("exist", one, R.Thresholds(exist=0.8)) == "yes"


def test_an_absent_class_is_no_and_zero():
    ev = R.evidence(scripted_map([(4, 12)]), "Mug")
    assert ev["exist_score"] < 0.2
    assert R.answer("exist", ev, R.Thresholds(exist=0.5)) == "no"
    assert R.answer("count", ev) == "0"


def test_close_objects_merge_at_a_large_radius_only():
    ev = R.evidence(scripted_map([(4, 12), (16, 24)]), "Apple")  # ~0.14 m apart at 2 m
    assert ev["counts"]["0.5@0.15"] == 2
    assert ev["counts"]["0.5@0.5"] == 1


def test_low_confidence_objects_are_not_counted_at_a_high_threshold():
    ev = R.evidence(scripted_map([(4, 12), (50, 58)], prob=0.6), "Apple")
    assert R.answer("count", ev, R.Thresholds(count=0.5)) == "2"
    assert R.answer("count", ev, R.Thresholds(count=0.9)) == "0"


def test_calibration_picks_the_thresholds_that_answer_best():
    recs = [{"kind": "exist", "answer": "yes", "evidence": {"exist_score": 0.75, "counts": {}}},
            {"kind": "exist", "answer": "no", "evidence": {"exist_score": 0.65, "counts": {}}}]
    counts = {f"{t}@{r}": (2 if t < 0.6 else 1) for t in R.COUNT_GRID for r in R.MERGE_GRID}
    recs.append({"kind": "count", "answer": "1", "evidence": {"exist_score": 1, "counts": counts}})
    chosen, grid = R.calibrate(recs, source="test")
    assert chosen.exist == 0.7 and chosen.count == 0.6 and chosen.merge == 0.15
    assert grid["exist"]["0.7"] == 1.0 and chosen.source == "test"


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match="count threshold"):
        R.Thresholds(count=0.55)
    with pytest.raises(ValueError, match="merge"):
        R.Thresholds(merge=1.0)
    with pytest.raises(ValueError, match="kind"):
        R.answer("colour", {"exist_score": 0, "counts": {}})
