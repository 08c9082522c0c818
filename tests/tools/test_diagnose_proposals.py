"""`ecl diagnose proposals`: the fate of a small instance, on scripted label maps."""

from argparse import Namespace

import numpy as np

from tools.diagnose_proposals import instance_fate, summarise

H = W = 16
G = 8


def _obj():
    m = np.zeros((H, W), bool)
    m[4:6, 4:6] = True                                   # 4 pixels, grid cell (2, 2)
    return m


def _fg(value):
    return np.full((G, G), value, np.float32)


def test_an_instance_with_its_own_proposal_is_recalled():
    m = _obj()
    labels = np.where(m, 1, 0).astype(np.int32)
    peaks = np.array([[2, 2]])                           # (x, y) cell inside the object
    r = instance_fate(m, _fg(0.9), peaks, labels, [1])
    assert r == {"foreground": True, "peak": True, "fate": "recalled", "spill": 1.0}


def test_an_instance_inside_a_big_proposal_is_swallowed():
    m = _obj()
    labels = np.zeros((H, W), np.int32)
    labels[2:10, 2:10] = 1                               # the counter under it: 64 pixels
    r = instance_fate(m, _fg(0.9), np.array([[2, 2]]), labels, [1])
    assert r["fate"] == "swallowed" and r["peak"] and r["spill"] == 16.0


def test_fragments_missing_proposals_and_background():
    m = _obj()
    labels = np.zeros((H, W), np.int32)
    labels[4, 4] = 1                                     # a quarter of it
    r = instance_fate(m, _fg(0.1), np.zeros((0, 2), int), labels, [])
    assert r == {"foreground": False, "peak": False, "fate": "fragment", "spill": None}
    none = instance_fate(m, _fg(0.9), np.zeros((0, 2), int), np.zeros((H, W), np.int32), [])
    assert none["fate"] == "no_proposal"


def test_summary_shares_add_up():
    rows = [{"foreground": True, "peak": True, "fate": "recalled", "spill": 1.0},
            {"foreground": True, "peak": False, "fate": "swallowed", "spill": None},
            {"foreground": False, "peak": True, "fate": "swallowed", "spill": 3.0}]
    out = summarise(rows, 2, Namespace(split="valid_unseen", max_area=0.005))
    assert out["small_instances"] == 3 and out["swallowed"] == round(2 / 3, 4)
    assert out["foreground"] == round(2 / 3, 4) and out["spill"] == 2.0
    shares = ("recalled", "swallowed", "fragment", "no_proposal", "other")
    assert abs(sum(out[k] for k in shares) - 1.0) < 1e-3


def test_the_command_parses_with_its_defaults():
    from tools.cli import build_parser
    args = build_parser().parse_args(["diagnose", "proposals", "--data", "D", "--models", "M"])
    assert (args.split, args.trajectories, args.stride, args.max_area) == \
        ("valid_unseen", 10, 3, 0.005)
    assert args.func.__name__ == "run_proposals"
