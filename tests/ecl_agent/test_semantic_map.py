"""The map constructor: voxels from depth, fusion, BEV maps, instances, and a GT check."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_agent.semantic_map import MapConfig, SemanticMap
from ecl_sim.camera import CameraPose, camera_to_world, intrinsics

SIZE = 128  # the agent's images are 160; a little smaller keeps tests fast


def render(pose: CameraPose, boxes, size: int = SIZE):
    """Ray-cast a floor (z = 0) and axis-aligned boxes ((lo xyz, hi xyz)): z-depth [H, W]
    and the index of the box hit per pixel (-1 = floor / nothing)."""
    K = intrinsics(size, size)
    v, u = np.mgrid[0:size, 0:size]
    rays = np.stack([(u + 0.5 - K[0, 2]) / K[0, 0], (v + 0.5 - K[1, 2]) / K[1, 1],
                     np.ones((size, size))], axis=-1)
    T = camera_to_world(pose)
    d = rays @ T[:3, :3].T  # world direction per unit z-depth
    o = T[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(d[..., 2] < 0, -o[2] / d[..., 2], np.inf)
        hit = np.full((size, size), -1)
        for k, (lo, hi) in enumerate(boxes):
            t1, t2 = (np.asarray(lo) - o) / d, (np.asarray(hi) - o) / d
            near = np.nanmax(np.minimum(t1, t2), axis=-1)
            far = np.nanmin(np.maximum(t1, t2), axis=-1)
            front = (near <= far) & (near > 0) & (near < depth)
            depth, hit = np.where(front, near, depth), np.where(front, k, hit)
    return np.where(np.isfinite(depth), depth, 0.0).astype(np.float32), hit


BOX = ((2.0, -0.3, 0.0), (2.4, 0.3, 0.8))
POSE = CameraPose(0.0, 0.0, 0.0, 30.0)


def one_hot(classes, C: int = 3, p: float = 1.0):
    probs = np.full((len(classes), C), (1 - p) / (C - 1))
    probs[np.arange(len(classes)), classes] = p
    return probs


def test_floor_is_explored_and_free():
    m = SemanticMap(num_classes=3)
    depth, _ = render(POSE, [])
    assert m.update(POSE, depth) > 0
    assert m.explored().sum() > 100 and not m.obstacle().any()
    v = m.voxels()
    assert np.all(np.abs(v["centre"][:, 2]) < 0.05)  # all on the floor
    assert np.all(v["p"].argmax(axis=1) == m.none_index)


def test_box_is_obstacle_with_its_class_at_its_place():
    m = SemanticMap(num_classes=3)
    depth, hit = render(POSE, [BOX])
    m.update(POSE, depth, hit, one_hot([1]))
    obstacle = m.obstacle()
    assert obstacle[m.world_to_cell(2.01, 0.0)] and not obstacle[m.world_to_cell(1.0, 0.0)]
    assert m.class_prob(1)[m.world_to_cell(2.01, 0.0)] > 0.99
    assert m.class_prob(1)[m.world_to_cell(1.0, 0.0)] == 0.0
    (inst,) = m.instances(1)
    x, y, z = inst["centroid"]
    assert 1.95 < x < 2.45 and abs(y) < 0.1 and 0 < z < 0.85
    x0, y0, z0, _x1, y1, z1 = inst["bbox"]
    tol = 0.05 + 1e-6  # one voxel: faces on a voxel boundary may fall either side
    assert x0 >= 2.0 - tol and y0 >= -0.3 - tol and y1 <= 0.3 + tol and z1 <= 0.8 + tol
    assert z0 >= -tol
    assert inst["score"] > 0.99 and len(inst["cells"]) > 5


def test_two_separate_objects_count_as_two_instances():
    boxes = [((2.0, -1.0, 0.0), (2.3, -0.6, 0.5)), ((2.0, 0.6, 0.0), (2.3, 1.0, 0.5))]
    m = SemanticMap(num_classes=3)
    depth, hit = render(POSE, boxes)
    m.update(POSE, depth, hit, one_hot([2, 2]))
    found = m.instances(2)
    assert len(found) == 2
    assert sorted(np.sign(d["centroid"][1]) for d in found) == [-1, 1]


def test_a_label_spilled_onto_the_floor_makes_no_instance():
    """A proposal that covers the box and the floor in front of it (as a learned one can):
    the floor's voxels take the label too, but only the box above the floor is an
    instance."""
    m = SemanticMap(num_classes=3)
    depth, hit = render(POSE, [BOX])
    spill = np.where(hit < 0, 0, hit)              # every floor pixel read as the box
    m.update(POSE, depth, spill, one_hot([1]))
    floor = m.world_to_cell(1.0, 0.0)
    assert m.class_prob(1)[floor] > 0.99          # the voxels keep what was seen
    (inst,) = m.instances(1)
    assert inst["bbox"][0] >= 2.0 - 0.05 - 1e-6 and inst["bbox"][2] >= 0.05 - 1e-6
    depth, _ = render(POSE, [])
    alone = SemanticMap(num_classes=3)
    alone.update(POSE, depth, np.zeros_like(hit), one_hot([1]))   # a floor read as class 1
    assert alone.instances(1) == []


def test_stacked_objects_stay_apart_in_3d():
    lower, upper = ((2.0, -0.3, 0.0), (2.3, 0.3, 0.7)), ((2.0, -0.3, 1.3), (2.3, 0.3, 1.8))
    pose = CameraPose(0.0, 0.0, 0.0, 10.0)
    m = SemanticMap(num_classes=3)
    depth, hit = render(pose, [lower, upper])
    m.update(pose, depth, hit, one_hot([1, 1]))
    found = sorted(m.instances(1), key=lambda d: d["centroid"][2])
    assert len(found) == 2
    assert found[0]["bbox"][5] < 0.8 and found[1]["bbox"][2] > 1.2
    found[0]["score"] = -1.0  # callers get copies: the cached result is unchanged
    assert min(d["score"] for d in m.instances(1)) > 0.99


def test_same_object_from_another_pose_lands_in_the_same_place():
    m = SemanticMap(num_classes=3)
    depth, hit = render(POSE, [BOX])
    m.update(POSE, depth, hit, one_hot([1]))
    before = m.instances(1)[0]["centroid"]
    other = CameraPose(1.0, 1.0, -45.0, 30.0)  # moved and turned toward the box
    depth, hit = render(other, [BOX])
    m.update(other, depth, hit, one_hot([1]))
    after = m.instances(1)
    assert len(after) == 1
    assert np.hypot(*(np.subtract(after[0]["centroid"], before)[:2])) < 0.15


def test_later_evidence_overturns_a_wrong_label_only_with_bayes():
    depth, hit = render(POSE, [BOX])
    winners = {}
    for rule in ("bayes", "max"):
        m = SemanticMap(num_classes=3, config=MapConfig(fusion=rule))
        m.update(POSE, depth, hit, one_hot([0], p=0.9))
        for _ in range(4):
            m.update(POSE, depth, hit, one_hot([2], p=0.6))
        cell = m.world_to_cell(2.01, 0.0)
        winners[rule] = int(np.argmax([m.class_prob(c)[cell] for c in range(3)]))
    assert winners == {"bayes": 2, "max": 0}


def test_repeated_frames_add_no_voxels_and_shrink_sigma():
    m = SemanticMap(num_classes=3)
    depth, hit = render(POSE, [BOX])
    m.update(POSE, depth, hit, one_hot([1]))
    n, sigma = m.n_voxels, m.voxels()["sigma"].copy()
    m.update(POSE, depth, hit, one_hot([1]))
    assert m.n_voxels == n
    assert np.all(m.voxels()["sigma"] < sigma)
    np.testing.assert_allclose(m.voxels()["p"].sum(axis=1), 1.0, atol=1e-5)


def test_depth_sigma_filters_and_stride_subsamples():
    depth, _ = render(POSE, [])
    dense = SemanticMap(num_classes=3, config=MapConfig(stride=1))
    sparse = SemanticMap(num_classes=3, config=MapConfig(stride=4))
    dense.update(POSE, depth)
    sparse.update(POSE, depth)
    assert 0 < sparse.n_voxels < dense.n_voxels
    unsure = SemanticMap(num_classes=3, config=MapConfig(max_sigma=0.1))
    assert unsure.update(POSE, depth, sigma=np.full_like(depth, 0.5)) == 0


def test_storage_is_sparse_and_bounded():
    m = SemanticMap(num_classes=60)
    depth, hit = render(POSE, [BOX], size=160)
    m.update(POSE, depth, hit, one_hot([1], C=60))
    window_voxels = m.grid.shape[0] * m.grid.shape[1] * 64
    assert m.n_voxels < window_voxels / 1000
    assert m.nbytes < 8 * 2**20


def test_mark_blocked_marks_the_cell_ahead():
    m = SemanticMap(num_classes=3)
    m.mark_blocked((1.0, 0.0, 90.0, 30.0))
    obstacle = m.obstacle()
    assert obstacle[m.world_to_cell(1.0, 0.25)] and obstacle.sum() < 10
    assert not obstacle[m.world_to_cell(1.0, 0.0)]


def test_snapshot_is_plain_arrays():
    m = SemanticMap(num_classes=3)
    depth, hit = render(POSE, [BOX])
    m.update(POSE, depth, hit, one_hot([1]))
    snap = m.snapshot()
    assert snap["obstacle"].dtype == np.uint8 and snap["obstacle"].shape == m.grid.shape
    assert snap["semantic"].dtype == np.int16 and set(np.unique(snap["semantic"])) == {-1, 1}
    assert snap["explored"].sum() >= snap["obstacle"].sum()


def test_class_names_and_bad_input():
    m = SemanticMap()  # default: ecl_sim.catalog classes
    assert m.class_index("Apple") == 0 and m.K == 61
    depth, hit = render(POSE, [BOX])
    with pytest.raises(ValueError, match="segments"):
        m.update(POSE, depth, hit + 1, one_hot([1], C=60))  # index 1 but one row
    with pytest.raises(ValueError, match="probs"):
        m.update(POSE, depth, hit, one_hot([1], C=5))
    with pytest.raises(ValueError, match="depth"):
        m.update(POSE, depth[None], hit, one_hot([1], C=60))
    with pytest.raises(ValueError, match="sigma"):
        m.update(POSE, depth, hit, one_hot([1], C=60), sigma=depth[:3])
    with pytest.raises(TypeError, match="pose"):
        m.update("here", depth)
    with pytest.raises(ValueError, match="Sponge"):
        m.class_prob("Sponge")
    with pytest.raises(ValueError, match="fusion"):
        MapConfig(fusion="mean")


def test_ground_truth_map_agrees_with_the_simulator():
    """GT depth + GT segments along a short walk: BEV obstacles vs the navigable lattice
    and the class map vs the objects' true boxes (privileged, test only)."""
    from tools.bench_map import bench_map
    out = bench_map(frames=24, size=96, naive_frames=0)
    assert out["navgrid"]["nodes"] > 50
    assert out["navgrid"]["agreement"] >= 0.9
    assert out["classes"]["precision"] >= 0.9
    assert out["classes"]["objects_seen"] >= 5 and out["classes"]["recall"] >= 0.8


@pytest.mark.parametrize("rule", ["bayes", "max"])
def test_forget_lets_the_next_frame_relabel_a_changed_object(rule):
    """A tomato mapped many times is sliced: after ``forget`` around it, one frame of
    slices is enough, under either fusion rule; its geometry stays an obstacle."""
    depth, hit = render(POSE, [BOX])
    m = SemanticMap(num_classes=3, config=MapConfig(fusion=rule))
    for _ in range(5):
        m.update(POSE, depth, hit, one_hot([0], p=0.9))
    blocked = m.obstacle().copy()
    cell = m.world_to_cell(2.01, 0.0)
    assert m.forget((2.0, 0.0, 0.4), radius=1.0) > 0
    assert (m.obstacle() == blocked).all()
    m.update(POSE, depth, hit, one_hot([2], p=0.6))
    assert int(np.argmax([m.class_prob(c)[cell] for c in range(3)])) == 2
    m.update(POSE, depth, hit, one_hot([0], p=0.9))  # forgotten once, not for good
    assert int(np.argmax([m.class_prob(c)[cell] for c in range(3)])) == 0


def test_without_forget_one_frame_does_not_relabel():
    depth, hit = render(POSE, [BOX])
    m = SemanticMap(num_classes=3)
    for _ in range(5):
        m.update(POSE, depth, hit, one_hot([0], p=0.9))
    m.update(POSE, depth, hit, one_hot([2], p=0.6))
    cell = m.world_to_cell(2.01, 0.0)
    assert int(np.argmax([m.class_prob(c)[cell] for c in range(3)])) == 0
