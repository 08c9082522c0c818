"""Depth training pairs: sources only at a real baseline, facing the same way, with no
interaction in between; their relative poses and intrinsics match the renderer."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_agent.depth_pairs import FramePairs, source_candidates
from ecl_sim import dataset as ds
from ecl_sim.generate import SyntheticProducer, generate
from ecl_sim.splits import SCENES_DIR, list_scenes, scene_path

REAL_SIZE = 64


@pytest.fixture
def synth(tmp_path):
    s = generate("train", 3, tmp_path, workers=0, producer=SyntheticProducer(steps=8),
                 progress=False)
    assert s["accepted"] == 3
    return tmp_path, ds.trajectory_dirs(tmp_path, "train")


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    """One expert demonstration in a shipped scene, rendered at REAL_SIZE."""
    scene = list_scenes("train")[0]
    if not scene_path("train", scene).exists():
        pytest.skip(f"the benchmark scene {scene} is not in {SCENES_DIR}")
    out = tmp_path_factory.mktemp("depth_pairs")
    s = generate("train", 1, out, workers=0, width=REAL_SIZE, height=REAL_SIZE,
                 scenes=[scene], progress=False)
    assert s["accepted"] == 1, s
    return out


def test_frame_pairs_only_with_baseline(synth):
    root, dirs = synth
    pairs = FramePairs(root, "train", num_sources=1)
    data = ds.load_trajectory(dirs[0], verify=False)
    names = [a["api_action"]["action"] for a in data["plan"]["low_actions"]]
    moves = sum(n == "MoveAhead" for n in names)
    assert len(pairs) == 3 * 2 * moves  # each MoveAhead gives a pair in both directions
    for k in range(len(pairs)):
        it = pairs[k]
        i, s = int(it["frame"]), int(it["source_frames"][0])
        step = min(i, s)
        assert names[step] == "MoveAhead"
        assert float(it["baseline"][0]) == pytest.approx(0.25)
        T = it["T_source_target"][0].numpy()
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-5)
        assert np.linalg.norm(T[:3, 3]) == pytest.approx(0.25, abs=1e-5)
    both = FramePairs(root, "train", num_sources=2)
    assert all(len(both[k]["source_frames"]) == 2 for k in range(len(both)))
    # frame 1 follows MoveAhead and precedes MoveAhead (synthetic plan): a 2-source target
    assert any(int(both[k]["frame"]) == 1 for k in range(len(both)))


def _walk_then_interact():
    """Poses and actions of: 3 MoveAhead, LookDown, LookDown, PickupObject, LookUp,
    RotateLeft, MoveAhead (frame k is before action k; the last frame has none)."""
    from ecl_sim.actions import ACTION_INDEX
    names = ["MoveAhead"] * 3 + ["LookDown", "LookDown", "PickupObject", "LookUp",
                                 "RotateLeft", "MoveAhead"]
    pose = [(0.0, 0.0, 0.0, 0.0)]
    for n in names:
        x, y, yaw, hor = pose[-1]
        if n == "MoveAhead":
            x += 0.25 * np.cos(np.radians(yaw)); y += 0.25 * np.sin(np.radians(yaw))
        hor += {"LookDown": 15.0, "LookUp": -15.0}.get(n, 0.0)
        yaw += {"RotateLeft": 90.0}.get(n, 0.0)
        pose.append((x, y, yaw, hor))
    actions = [ACTION_INDEX[n] for n in names] + [-1]
    return np.array(pose, np.float32), np.array(actions)


def test_source_candidates_reach_the_close_range_frames():
    pose, actions = _walk_then_interact()
    # frame 5: arrived (frame 3) and looked down twice; sources are the approach frames
    assert source_candidates(pose, actions, 5, 8, 0.1, 30.0) == ([2, 1, 0], [])
    assert source_candidates(pose, actions, 5, 1, 0.1, 30.0) == ([], [])  # old recipe: none
    # tilt limit: 30 degrees down vs level is allowed, not at max_tilt 20
    assert source_candidates(pose, actions, 5, 8, 0.1, 20.0) == ([], [])
    # frame 6 follows the pickup: nothing before it (the scene changed), nothing after
    # it faces the same way from another spot
    assert source_candidates(pose, actions, 6, 8, 0.1, 30.0) == ([], [])
    # mid-walk frame 1: both neighbours, nearest first, up to the window
    assert source_candidates(pose, actions, 1, 8, 0.1, 30.0) == ([0], [2, 3, 4, 5])
    assert source_candidates(pose, actions, 1, 2, 0.1, 30.0) == ([0], [2, 3])


def test_frame_pairs_window_takes_one_sided_sources(synth):
    root, _ = synth
    narrow = FramePairs(root, "train", num_sources=2, window=1)
    wide = FramePairs(root, "train", num_sources=2, window=8)
    assert set(narrow.pairs) <= set(wide.pairs)  # mid-walk targets keep [t-1, t+1]
    assert len(wide) > len(narrow)  # and targets with sources on one side only join
    for t, i, srcs in wide.pairs:
        assert len(srcs) == 2 and i not in srcs and len(set(srcs)) == 2
    with pytest.raises(ValueError, match="window"):
        FramePairs(root, "train", window=0)




def _reprojection_error(depth, src_depth, K, T):
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    ok = depth > 0
    z = depth[ok]
    pts = np.stack([(u[ok] + 0.5 - K[0, 2]) * z / K[0, 0],
                    (v[ok] + 0.5 - K[1, 2]) * z / K[1, 1], z, np.ones_like(z)])
    src = (T @ pts)[:3]
    src = src[:, src[2] > 0.1]
    us = K[0, 0] * src[0] / src[2] + K[0, 2] - 0.5
    vs = K[1, 1] * src[1] / src[2] + K[1, 2] - 0.5
    inside = (us >= 0) & (us <= w - 1) & (vs >= 0) & (vs <= h - 1)
    got = src_depth[np.rint(vs[inside]).astype(int), np.rint(us[inside]).astype(int)]
    return float(np.median(np.abs(got - src[2, inside]))), float(inside.mean())


def test_frame_pairs_geometry_on_real_frames(real):
    """Target depth, back-projected with K and moved by T_source_target, lands on the
    source frame's depth: the relative poses and intrinsics match the renderer."""
    pairs = FramePairs(real, "train", num_sources=1, rgb="float_chw")
    assert len(pairs) > 0
    true_err, null_err = [], []
    for k in range(0, len(pairs), max(1, len(pairs) // 8)):
        it = pairs[k]
        depth = it["target_depth"].numpy().astype(np.float64)
        src_depth = it["source_depth"][0].numpy().astype(np.float64)
        K = it["K"].numpy().astype(np.float64)
        T = it["T_source_target"][0].numpy().astype(np.float64)
        e, shared = _reprojection_error(depth, src_depth, K, T)
        assert shared > 0.3  # most of the view is shared after a 0.25 m step
        true_err.append(e)
        null_err.append(_reprojection_error(depth, src_depth, K, np.eye(4))[0])
    assert float(np.median(true_err)) < 0.03, true_err
    # Without the motion the views disagree (on average: a view of the bare floor looks
    # the same in depth after a step along it, so single pairs may not).
    assert float(np.mean(null_err)) > 3 * float(np.mean(true_err)) + 0.02, null_err
