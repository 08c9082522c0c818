"""The fixed exploration: deterministic, perception-free, cached and checked on load."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_sim import exploration as ex
from ecl_sim.splits import list_scenes

STEPS = 12
SIZE = 32


@pytest.fixture(scope="module")
def cached(tmp_path_factory):
    root = tmp_path_factory.mktemp("frames")
    scene = list_scenes("valid_seen")[1]
    [path] = ex.ensure(root, "valid_seen", [scene], steps=STEPS, size=SIZE)
    return root, scene, path


def test_viewpoints_go_to_the_farthest_free_cell_first():
    free = np.ones((5, 3), bool)
    free[2, 1] = False
    order = ex.viewpoint_order(free, (0, 0), n=3)
    assert order[0] == (0, 0) and order[1] == (4, 2)
    assert all(free[v] for v in order)


def test_the_trajectory_starts_with_a_full_turn_and_records_every_frame(cached):
    root, scene, path = cached
    e = ex.load(path, oracle=True)
    assert e.frames == STEPS + 1 and len(e.actions) == STEPS
    assert e.actions[:ex.TURNS] == ["RotateLeft"] * ex.TURNS
    assert "MoveAhead" in e.actions
    assert e.rgb.shape == (STEPS + 1, SIZE, SIZE, 3) and e.rgb.dtype == np.uint8
    assert e.depth.shape == (STEPS + 1, SIZE, SIZE) and e.instance.shape == e.depth.shape
    assert np.all(e.odometry[0] == 0) and e.success.all()
    assert set(np.unique(e.instance)) - {0} <= set(e.instance_classes)


def test_the_same_scene_gives_the_same_frames(cached, tmp_path):
    root, scene, path = cached
    [again] = ex.ensure(tmp_path, "valid_seen", [scene], steps=STEPS, size=SIZE)
    a, b = ex.load(path), ex.load(again)
    assert a.actions == b.actions
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.odometry, b.odometry)


def test_sensors_views_hold_no_ground_truth(cached):
    _, _, path = cached
    e = ex.load(path)
    assert set(e.view(0)) == {"rgb", "odometry", "last_action_success"}
    with pytest.raises(ex.ExplorationError, match="oracle=True"):
        e.view(0, oracle=True)
    oracle = ex.load(path, oracle=True).view(0, oracle=True)
    assert {"depth", "instance", "instance_classes"} <= set(oracle)


def test_a_cache_is_reused_and_a_bad_one_is_named(cached, tmp_path):
    root, scene, path = cached
    stamp = path.stat().st_mtime_ns
    ex.ensure(root, "valid_seen", [scene], steps=STEPS, size=SIZE)
    assert path.stat().st_mtime_ns == stamp
    with pytest.raises(ex.ExplorationError, match="steps"):
        ex.load(path, steps=STEPS + 1)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ex.ExplorationError, match="bad.npz"):
        ex.load(bad)
