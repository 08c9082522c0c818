"""Proposal recall by the instance's share of the image (``proposal_recall_by_area``)."""

import json

import numpy as np
import pytest
import torch

from ecl_agent import grounding_eval as ge
from tests.tools.test_evaluate_perception import tiny_models, write_split  # noqa: F401
from tools import evaluate_perception

torch.set_num_threads(1)


def test_recall_by_area_counts_every_instance_proposed_at_iou_half():
    inst = np.zeros((40, 40), np.int32)             # 1600 pixels
    inst[0:2, 0:3] = 1                              # Mug, 6 px: below 0.5 %
    inst[30:32, 30:33] = 5                          # Egg, 6 px: below 0.5 %
    inst[10:14, 10:18] = 2                          # Apple, 32 px = 2 %: the middle bin
    inst[20:40, 0:20] = 3                           # Fridge, 25 %
    table = {1: "Mug", 2: "Apple", 3: "Fridge", 5: "Egg"}
    everything, classes = ge.visible_instances(inst, table, 0.0)
    mug = inst == 1                                 # exact: IoU 1
    egg = np.zeros_like(mug)
    egg[30:32, 30:32] = True                        # 4 of its 6 px: IoU 0.67
    apple = np.zeros_like(mug)
    apple[10:14, 10:13] = True                      # 12 of 32 px: IoU 0.375, missed
    fridge = np.zeros_like(mug)
    fridge[20:40, 0:21] = True                      # a column over: IoU 400/420
    tally = ge.Tally()
    # the egg is proposed but grounded wrong; recall does not care about the class
    ge.score_areas(tally, everything, classes, np.stack([mug, egg, apple, fridge]),
                   ["Mug", "Apple", "Apple", "Fridge"])
    s = ge.summarize(tally)
    assert s["proposal_recall_by_area"] == {"<0.5%": {"recall": 1.0, "n": 2},
                                            "0.5-2%": {"recall": 0.0, "n": 1},
                                            ">2%": {"recall": 1.0, "n": 1}}
    assert s["grounding_acc_by_area"]["<0.5%"] == {"acc": 0.5, "n": 2}
    empty = ge.Tally()
    ge.score_areas(empty, everything, classes, np.zeros((0, 40, 40), bool), [])
    assert ge.recall_by_area(empty)["<0.5%"] == {"recall": 0.0, "n": 2}
    assert ge.recall_by_area(ge.Tally())[">2%"] == {"recall": None, "n": 0}
    assert ge.area_text(s["proposal_recall_by_area"], "recall").startswith("<0.5%: 100.0 % of 2")


def test_recall_by_area_in_the_json(tmp_path, tiny_models, capsys):  # noqa: F811
    write_split(tmp_path / "data", n_traj=1, n_frames=2)
    args = ["--models", str(tiny_models), "--data", str(tmp_path / "data"),
            "--out", str(tmp_path / "e")]
    assert evaluate_perception.main(args + ["--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    recall, acc = result["proposal_recall_by_area"], result["grounding_acc_by_area"]
    assert list(recall) == list(acc) == list(ge.AREA_BINS)
    for b in recall:
        assert recall[b]["n"] == acc[b]["n"]
        if recall[b]["n"]:
            assert recall[b]["recall"] >= acc[b]["acc"] - 1e-9    # grounded => proposed
    assert evaluate_perception.main(args) == 0
    assert "proposal_recall_by_area: <0.5%: " in capsys.readouterr().out


@pytest.mark.parametrize("share,name", [(0.001, "<0.5%"), (0.01, "0.5-2%"), (0.3, ">2%")])
def test_area_bins_are_those_of_grounding(share, name):
    assert ge.area_bin(share) == name
