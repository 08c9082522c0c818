"""Pose tracking: odometry integration against the simulator's true pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ecl_agent.pose import PoseTracker, compose, relative_pose, start_to_world
from ecl_agent.semantic_map import SemanticMap
from ecl_sim.camera import camera_to_world
from ecl_sim.env import HouseholdEnv


def test_compose_rotates_translation_by_previous_yaw():
    pose = (0.0, 0.0, 0.0, 30.0)
    pose = compose(pose, [0.25, 0, 0, 0])
    pose = compose(pose, [0, 0, math.pi / 2, math.radians(15)])
    pose = compose(pose, [0.25, 0, 0, 0])
    assert pose == pytest.approx((0.25, 0.25, 90.0, 45.0))
    pose = compose(pose, [0, 0.25, 0, 0])  # 0.25 m to the left while facing +y -> -x
    assert pose[:2] == pytest.approx((0.0, 0.25))


def test_yaw_wraps():
    t = PoseTracker()
    t.update([0, 0, -math.pi / 2, 0])
    assert t.pose[2] == pytest.approx(270.0)
    for _ in range(4):
        t.update([0, 0, math.pi / 2, 0])
    assert t.pose[2] == pytest.approx(270.0) and t.steps == 5


@pytest.mark.parametrize("bad", [[0.25, 0, 0], [np.nan, 0, 0, 0], "fwd"])
def test_bad_odometry_is_named(bad):
    with pytest.raises(ValueError, match="odometry"):
        PoseTracker().update(bad)


def test_camera_pose_and_cell():
    t = PoseTracker(horizon_deg=45.0)
    t.update([0.5, -0.25, 0, 0])
    cp = t.camera_pose()
    assert (cp.x, cp.y, cp.yaw, cp.horizon, cp.height) == pytest.approx((0.5, -0.25, 0, 45, 1.5))
    np.testing.assert_allclose(camera_to_world(cp)[:3, 3], [0.5, -0.25, 1.5])
    m = SemanticMap(num_classes=2)
    i, j = t.cell(m)
    assert m.cell_to_world(i, j) == pytest.approx((0.525, -0.225))


def test_relative_and_world_frames_invert():
    start = {"x": 2.0, "y": 1.0, "yaw": 90.0, "horizon": 30.0}
    rel = relative_pose(start, {"x": 2.0, "y": 2.0, "yaw": 180.0, "horizon": 15.0})
    assert rel == pytest.approx((1.0, 0.0, 90.0, 15.0))
    np.testing.assert_allclose(start_to_world(start, [[1.0, 0.0]]), [[2.0, 2.0]])


def test_integrated_odometry_equals_true_pose():
    env = HouseholdEnv(scene="kitchen_0001_p0", width=64, height=64)
    try:
        _, info = env.reset(seed=0)
        start = dict(info["privileged"]["agent"])
        tracker = PoseTracker(horizon_deg=start["horizon"])
        rng = np.random.default_rng(0)
        actions = ["MoveAhead"] * 4 + ["RotateLeft", "RotateRight", "LookUp", "LookDown"]
        failures = 0
        for _ in range(60):
            obs, _, _, _, info = env.step(str(rng.choice(actions)))
            failures += not info["success"]
            tracker.update(obs["odometry"])
            truth = relative_pose(start, info["privileged"]["agent"])
            x, y, yaw, horizon = tracker.pose
            assert (x, y, horizon) == pytest.approx(truth[:2] + (truth[3],), abs=1e-4)
            assert (yaw - truth[2] + 180) % 360 - 180 == pytest.approx(0, abs=1e-3)
        assert failures > 0  # the walk met walls or horizon limits (zero odometry)
        assert math.hypot(x, y) > 0.2  # and it did move
    finally:
        env.close()
