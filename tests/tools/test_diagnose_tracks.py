"""`ecl diagnose tracks` on a real demonstration: with perfect proposals and depth the
geometric tracker's labels are all right; shifting the depth breaks the tracks."""

import json

import numpy as np

from tests.ecl_agent.test_concept_tracks import _PerfectDepth, _PerfectProposals
from tests.ecl_agent.test_concept_tracks import one_demo as demo  # noqa: F401 (a fixture)
from tools.cli import build_parser


def _frames(root):
    from ecl_sim import dataset as ds
    traj = ds.trajectory_dirs(root, "train")[0]
    return [ds.load_frame(traj, i)
            for i in range(ds.load_trajectory(traj, verify=False)["frames"])]


def _run(root, tmp_path, capsys, monkeypatch, depth_cls):
    from ecl_agent import depth as dp
    from ecl_agent import proposals as pr
    frames = _frames(root)
    monkeypatch.setattr(pr.ProposalModel, "load",
                        lambda d, encoder_dir=None: _PerfectProposals(frames))
    monkeypatch.setattr(dp.DepthModel, "load", lambda d: depth_cls(frames))
    args = build_parser().parse_args(["diagnose", "tracks", "--data", str(root), "--models",
                                      str(tmp_path), "--trajectories", "1", "--json"])
    args.func(args)
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_perfect_inputs_give_right_labels(demo, tmp_path, capsys, monkeypatch):
    out = _run(demo, tmp_path, capsys, monkeypatch, _PerfectDepth)
    assert out["trajectories"] == 1 and out["labelled"] > 0
    # perfect masks and depth: every label is right; objects carried about (the tomato
    # in the bowl) are views no position links, so the recall stays well below 1
    assert out["precision"] >= 0.95 and out["recall"] >= 0.15
    assert out["views_per_track"] > 1


class _NoisyDepth(_PerfectDepth):
    """Depth off by a random factor per frame: the same object lands metres apart."""

    def predict(self, rgb):
        d, s = super().predict(rgb)
        rng = np.random.default_rng(int(np.asarray(rgb, np.int64).sum()) % 2**32)
        return d * rng.uniform(0.3, 3.0), s


def test_depth_that_does_not_place_objects_links_fewer_views(demo, tmp_path, capsys,
                                                             monkeypatch):
    good = _run(demo, tmp_path, capsys, monkeypatch, _PerfectDepth)
    bad = _run(demo, tmp_path, capsys, monkeypatch, _NoisyDepth)
    assert bad["views_per_track"] < good["views_per_track"]
    assert bad["labelled"] < good["labelled"]
