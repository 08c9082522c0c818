import numpy as np
import pytest

from ecl_agent import grounding_eval as ge


def masks_of(instance, ids):
    return np.stack([instance == i for i in ids])


def scene():
    inst = np.zeros((20, 20), np.int32)
    inst[0:10, 0:10] = 1        # Apple, 25 % of the frame
    inst[10:20, 0:20] = 2       # Fridge, 50 %
    inst[0, 19] = 3             # Mug, one pixel: below the minimum area
    return inst, {1: "Apple", 2: "Fridge", 3: "Mug"}


def test_iou_matrix():
    a = np.zeros((1, 4, 4), bool)
    a[0, :2] = True
    b = np.zeros((2, 4, 4), bool)
    b[0, :1] = True
    b[1, 2:] = True
    assert ge.iou_matrix(a, b) == pytest.approx(np.array([[0.5, 0.0]]))
    with pytest.raises(ValueError, match="sizes"):
        ge.iou_matrix(a, np.zeros((1, 3, 3), bool))


def test_visible_instances_apply_the_minimum_area():
    inst, table = scene()
    masks, classes = ge.visible_instances(inst, table, min_area=0.01)
    assert classes == ["Apple", "Fridge"] and masks.shape == (2, 20, 20)
    with pytest.raises(ValueError, match="instance table"):
        ge.visible_instances(inst, {1: "Apple"}, min_area=0.01)


def test_scoring_counts_recall_and_accuracy_small_and_large():
    inst, table = scene()
    gt, classes = ge.visible_instances(inst, table, min_area=0.01)
    tally = ge.Tally()
    shrunk = inst == 1
    shrunk[:, 4:] = False                                         # IoU 0.4 with the apple
    # frame 1: apple grounded right, fridge wrong; frame 2: apple missed, fridge right
    ge.score_frame(tally, gt, classes, masks_of(inst, [1, 2]), ["Apple", "Cabinet"])
    ge.score_frame(tally, gt, classes, np.stack([shrunk, inst == 2]), ["Apple", "Fridge"])
    s = ge.summarize(tally)
    assert s["frames"] == 2 and s["trials"] == 4
    assert s["grounding_acc"] == 0.5 and s["proposal_recall"] == 0.75
    assert s["grounding_acc_small"] == 0.5 and s["grounding_acc_large"] == 0.5
    assert s["per_class"]["Apple"]["recall"] == 0.5 and s["per_class"]["Fridge"]["size"] == "large"
    m, rows, cols = ge.confusion_array(tally)
    assert rows == ["Apple", "Fridge"] and cols[-1] == ge.MISSED
    assert m[rows.index("Fridge"), cols.index("Cabinet")] == 1
    assert m[rows.index("Apple"), cols.index(ge.MISSED)] == 1
    md = ge.markdown_tables(s)
    assert "### small objects" in md and "| Fridge | 2 |" in md


def test_frame_without_proposals_misses_everything():
    inst, table = scene()
    gt, classes = ge.visible_instances(inst, table, min_area=0.01)
    tally = ge.Tally()
    ge.score_frame(tally, gt, classes, np.zeros((0, 20, 20), bool), [])
    assert ge.summarize(tally)["proposal_recall"] == 0.0


def test_confusion_plot_is_a_png(tmp_path):
    tally = ge.Tally()
    tally.add("Apple", "Apple")
    tally.add("Fridge", None)
    path = ge.plot_confusion(tally, tmp_path / "c.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_pick_frames_spreads_evenly():
    assert ge.pick_frames([3, 2], None) == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1)]
    picks = ge.pick_frames([50, 50], 10)
    assert len(picks) == 10 and picks[0] == (0, 0) and picks[-1] == (1, 49)


def test_calibration_and_learnable_accuracy():
    cal = ge.calibration([(0.9, True), (0.9, False), (0.15, False), (0.15, False)], bins=10)
    assert cal["n"] == 4 and cal["mean_max_prob"] == pytest.approx(0.525)
    # bin 0.9: confidence 0.9, accuracy 0.5; bin 0.1: confidence 0.15, accuracy 0
    assert cal["ece"] == pytest.approx(0.5 * 0.4 + 0.5 * 0.15)
    assert [r["n"] for r in cal["reliability"]] == [2, 2]
    assert ge.calibration([])["ece"] is None
    inst, table = scene()
    gt, classes = ge.visible_instances(inst, table, min_area=0.01)
    tally = ge.Tally()
    ge.score_frame(tally, gt, classes, masks_of(inst, [1, 2]), ["Apple", "Cabinet"], [0.8, 0.6])
    s = ge.summarize(tally, learnable={"Apple"})
    assert s["grounding_acc_learnable"] == 1.0 and s["trials_learnable"] == 1
    assert s["unlearnable_classes"] == ["Fridge"] and s["calibration"]["n"] == 2
    assert s["per_class"]["Fridge"]["learnable"] is False
    assert "unlearnable" in ge.markdown_tables(s)
    assert "grounding_acc_learnable" not in ge.summarize(tally)


def test_precision_of_grounded_classes_with_an_unknown_threshold():
    inst, table = scene()
    gt, classes = ge.visible_instances(inst, table, min_area=0.01)
    tally = ge.Tally()
    props = masks_of(inst, [1, 2, 3])
    # Apple right (0.9), Fridge called Apple (0.4), the tiny Mug covers no counted instance
    ge.score_frame(tally, gt, classes, props, ["Apple", "Apple", "Mug"],
                   np.array([0.9, 0.4, 0.95], np.float32), min_area=0.0)
    pr = ge.precision(tally.groundings, thresholds=(0.0, 0.5))
    assert pr["per_class"]["Apple"]["0"] == {"n": 2, "precision": 0.5}
    assert pr["per_class"]["Apple"]["0.5"] == {"n": 1, "precision": 1.0}
    assert pr["per_class"]["Mug"]["0"] == {"n": 1, "precision": 0.0}
    assert pr["micro"]["0.5"]["kept"] == pytest.approx(2 / 3)
    only = ge.precision(tally.groundings, classes={"Mug"}, thresholds=(0.0,))
    assert list(only["per_class"]) == ["Mug"]
    assert "precision" in ge.summarize(tally)
    skip = ge.Tally()                       # by default proposals below MIN_AREA are not scored
    ge.score_frame(skip, gt, classes, props, ["Apple", "Apple", "Mug"])
    assert [g[0] for g in skip.groundings] == ["Apple", "Apple"]


def test_every_instance_is_scored_by_its_share_of_the_image():
    """Area bins take every visible instance, the ones below the minimum area included;
    with the default minimum area the two upper bins pool to the headline figure."""
    inst = np.zeros((40, 40), np.int32)             # 1600 pixels
    inst[0:2, 0:3] = 1                              # Mug, 6 px = 0.375 %: below 0.5 %
    inst[10:14, 10:18] = 2                          # Apple, 32 px = 2 %: the middle bin
    inst[20:40, 0:40] = 3                           # Fridge, 50 %
    inst[5, 30:38] = 4                              # Egg, 8 px = exactly 0.5 %: middle bin
    table = {1: "Mug", 2: "Apple", 3: "Fridge", 4: "Egg"}
    assert [ge.area_bin(s) for s in (0.00499, 0.005, 0.02, 0.0201)] == \
        ["<0.5%", "0.5-2%", "0.5-2%", ">2%"]
    everything, classes = ge.visible_instances(inst, table, 0.0)
    counted, counted_classes = ge.visible_instances(inst, table)
    tally = ge.Tally()
    # the mug and the fridge are grounded right, the apple wrong, the egg is missed
    props, names = masks_of(inst, [1, 2, 3]), ["Mug", "Tomato", "Fridge"]
    ge.score_frame(tally, counted, counted_classes, props, names)
    ge.score_areas(tally, everything, classes, props, names)
    s = ge.summarize(tally)
    assert s["grounding_acc_by_area"] == {"<0.5%": {"acc": 1.0, "n": 1},
                                          "0.5-2%": {"acc": 0.0, "n": 2},
                                          ">2%": {"acc": 1.0, "n": 1}}
    assert s["trials"] == 3 and s["grounding_acc"] == pytest.approx(1 / 3)
    assert "<0.5%: 100.0 % of 1" in ge.markdown_tables(s)
    empty = ge.Tally()
    ge.score_areas(empty, everything, classes, np.zeros((0, 40, 40), bool), [])
    assert ge.accuracy_by_area(empty)["<0.5%"] == {"acc": 0.0, "n": 1}
    assert ge.accuracy_by_area(ge.Tally())[">2%"] == {"acc": None, "n": 0}
