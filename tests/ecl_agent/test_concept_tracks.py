"""The geometric tracker of the propagated recipe: views linked by 3-D point and size,
words carried along tracks, and (with perfect proposals and depth) the same anchors as
the instance-id tracker."""

import numpy as np
import pytest
import torch

from ecl_agent import concept_propagation as cp
from ecl_agent import concept_tracks as ct
from ecl_agent.concept_model import FEATURE_DIM
from ecl_agent.concept_recipe_propagated import PropagatedConfig
from ecl_agent.proposals import Proposals
from ecl_sim.camera import intrinsics, pixel_rays


def test_tracker_links_near_views_and_separates_far_ones():
    tr = ct.Tracker(radius=0.25, size_ratio=2.0)
    a = tr.assign(np.array([[1.0, 0, 0.9], [3.0, 0, 0.9]]), np.array([0.1, 0.5]))
    b = tr.assign(np.array([[1.1, 0, 0.9], [3.05, 0, 0.9], [2.0, 2, 0.9]]),
                  np.array([0.12, 0.45, 0.2]))
    assert b[:2] == a and len(set(a)) == 2 and b[2] not in a


def test_tracker_gives_one_frame_two_tracks_and_checks_size():
    tr = ct.Tracker(radius=0.25, size_ratio=2.0)
    first = tr.assign(np.array([[1.0, 0, 0.9]]), np.array([0.1]))
    # two views near the same track in one frame: the larger takes it, the other is new
    ids = tr.assign(np.array([[1.05, 0, 0.9], [1.0, 0.05, 0.9]]), np.array([0.08, 0.12]))
    assert ids[1] == first[0] and ids[0] not in first
    # a view at the same place but five times the size is another object (the counter
    # under the apple)
    assert tr.assign(np.array([[1.0, 0, 0.9]]), np.array([0.5]))[0] not in ids
    # no depth reading: always a track of its own, never joined
    n = len(tr)
    assert tr.assign(np.array([[np.nan] * 3]), np.array([np.nan])) == [n]
    assert tr.assign(np.array([[np.nan] * 3]), np.array([np.nan])) == [n + 1]


def test_view_points_back_project_with_the_pose():
    h = w = 32
    rays, focal = pixel_rays(w, h), float(intrinsics(w, h)[0, 0])
    masks = np.zeros((1, h, w), bool)
    masks[0, 14:18, 14:18] = True                       # the image centre
    depth = np.full((h, w), 2.0, np.float32)
    pts, sizes = ct.view_points(masks, depth, (1.0, 2.0, 90.0, 0.0), rays, focal)
    from ecl_agent.depth_pairs import camera_pose
    pose = camera_pose((1.0, 2.0, 90.0, 0.0))
    expect = pose.position + 2.0 * pose.forward()
    assert np.allclose(pts[0], expect, atol=0.05)
    assert sizes[0] == pytest.approx(4 * 2.0 / focal)
    empty = np.zeros((1, h, w), bool)
    assert np.isnan(ct.view_points(empty, depth, (0, 0, 0, 0), rays, focal)[0]).all()


def test_best_proposal_needs_the_iou():
    masks = np.zeros((2, 8, 8), bool)
    masks[0, :4, :4], masks[1, 4:, 4:] = True, True
    m = np.zeros((8, 8), bool)
    m[4:, 4:7] = True
    assert ct.best_proposal(masks, m, 0.5) == 1
    assert ct.best_proposal(masks, m, 0.9) is None
    assert ct.best_proposal(masks[:0], m, 0.5) is None


def test_majority_drops_ties():
    assert ct.majority({0: {"Apple": 2, "Bowl": 1}, 1: {"Fridge": 1, "Cabinet": 1}}) == \
        {0: "Apple"}


def test_association_is_checked_by_name():
    with pytest.raises(ValueError, match="association"):
        PropagatedConfig(association="hungarian")


class _PerfectProposals:
    """Proposal-model double for a real demonstration: its ground-truth masks (looked up
    by the frame's pixels), features from the pixels. Lets the test compare the geometric
    tracker with the instance-id one on the same objects."""

    def __init__(self, frames):
        self.by_rgb = {np.asarray(f["rgb"]).tobytes(): f for f in frames}

    def __call__(self, rgb):
        f = self.by_rgb[np.asarray(rgb).tobytes()]
        inst = np.asarray(f["instance"])
        ids = [i for i in np.unique(inst) if i > 0]
        masks = np.stack([inst == i for i in ids]) if ids else np.zeros((0,) + inst.shape, bool)
        feats = np.zeros((len(ids), FEATURE_DIM), np.float32)
        return Proposals(masks, np.ones(len(ids), np.float32), feats)


class _PerfectDepth:
    def __init__(self, frames):
        self.by_rgb = {np.asarray(f["rgb"]).tobytes(): f for f in frames}

    def predict(self, rgb):
        d = np.asarray(self.by_rgb[np.asarray(rgb).tobytes()]["depth"], np.float32)
        return d, np.zeros_like(d)


@pytest.fixture(scope="module")
def one_demo(tmp_path_factory):
    from ecl_sim.generate import generate
    root = tmp_path_factory.mktemp("tracks_one_demo")
    generate("train", 1, root, workers=0, width=64, height=64, progress=False)
    return root


def test_perfect_inputs_anchor_the_instances_the_id_tracker_anchors(one_demo):
    from ecl_sim import dataset as ds
    traj = ds.trajectory_dirs(one_demo, "train")[0]
    td = ds.load_trajectory(traj, verify=False)
    frames = [ds.load_frame(traj, i) for i in range(td["frames"])]
    rows = ct.track_trajectory(traj, 0, _PerfectProposals(frames), _PerfectDepth(frames),
                               stride=1)
    by_id = cp.anchor_instances(traj, td)
    # the same words (a big receptacle whose door swings open may split into two tracks)
    assert by_id and set(rows["anchors"].values()) == set(by_id.values())
    # each anchored track holds views of one instance, the one the id tracker anchored
    inst_of_view = []
    for i in range(td["frames"]):
        ids = [int(k) for k in np.unique(np.asarray(frames[i]["instance"])) if k > 0]
        inst_of_view += ids
    inst_of_view = torch.tensor(inst_of_view)
    assert torch.equal(rows["frame"].unique(), torch.arange(td["frames"]))
    word_to_inst = {w: i for i, w in by_id.items()}
    for track, word in rows["anchors"].items():
        members = inst_of_view[rows["instance"] == track]
        purity = (members == word_to_inst[word]).float().mean()
        assert purity >= 0.9, (word, members.tolist())
    assert rows["tracks"] < len(inst_of_view)            # views were linked at all


def test_held_object_views_take_the_pickup_word_unless_something_is_in_it(one_demo):
    from ecl_sim import dataset as ds
    traj = ds.trajectory_dirs(one_demo, "train")[0]
    td = ds.load_trajectory(traj, verify=False)
    held = ct.held_intervals(td)
    low = [a["api_action"]["action"] for a in td["plan"]["low_actions"]]
    first = low.index("PickupObject")
    assert first + 1 in held and first not in held
    pickup, word = held[first + 1]
    assert pickup == first and word == next(iter(cp.mine_anchors(td)[first]))
    put = low.index("PutObject", first)                  # still held when put
    assert held[put][0] == first and held.get(put + 1, (None,))[0] != first
    frames = [ds.load_frame(traj, i) for i in range(td["frames"])]
    rows = ct.track_trajectory(traj, 0, _PerfectProposals(frames), _PerfectDepth(frames), 1)
    assert rows["anchors"].get(ct.HELD_TRACK + first) == word
