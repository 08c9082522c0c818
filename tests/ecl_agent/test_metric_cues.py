import numpy as np
import pytest

from ecl_agent import metric_cues as mc
from ecl_agent import proposal_net as pn
from ecl_agent.perception import LearnedPerception
from ecl_sim.camera import CAMERA_HEIGHT, CameraPose, camera_to_world, pixel_rays

SIZE = 96


def raw(cues: np.ndarray) -> np.ndarray:
    """Undo the cues' scaling: metres and log-metres."""
    scale = np.array([c[2] for c in mc.CUES])
    offset = np.array([c[1] for c in mc.CUES])
    return cues * scale + offset


def box_scene(horizon: float, distance: float, width: float, z0: float, z1: float,
              size: int = SIZE):
    """Depth [H, W] of a floor with an upright board ``width`` m wide from height z0 to
    z1, ``distance`` m ahead, seen at tilt ``horizon``; its mask and the floor's."""
    T = camera_to_world(CameraPose(0.0, 0.0, 0.0, horizon))
    rays = pixel_rays(size, size) @ T[:3, :3].T                  # world directions, z_cam = 1
    depth = np.zeros((size, size), np.float32)
    board = np.zeros((size, size), bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(rays[..., 2] < 0, -CAMERA_HEIGHT / rays[..., 2], np.inf)
        t_board = np.where(rays[..., 0] > 0, distance / rays[..., 0], np.inf)
    yb = t_board * rays[..., 1]
    zb = CAMERA_HEIGHT + t_board * rays[..., 2]
    hit_board = (np.abs(yb) <= width / 2) & (zb >= z0) & (zb <= z1) & (t_board < t_floor)
    depth[hit_board] = t_board[hit_board]
    board[hit_board] = True
    floor = ~hit_board & np.isfinite(t_floor)
    depth[floor] = t_floor[floor]
    return depth, board, floor


def test_cues_measure_a_board_in_metres_at_any_tilt():
    for horizon in (0.0, 30.0):
        depth, board, floor = box_scene(horizon, distance=2.0, width=0.4, z0=0.7, z1=1.2)
        cues = raw(mc.mask_cues(np.stack([board, floor]), depth, horizon))
        z_lo, z_hi, log_w, log_h, log_d, log_r = cues[0]
        assert 0.7 <= z_lo <= 0.8 and 1.1 <= z_hi <= 1.2             # 10th / 90th percentile
        assert np.exp(log_w) - mc.SIZE_FLOOR == pytest.approx(0.32, abs=0.04)  # 80 % span
        assert np.exp(log_h) - mc.SIZE_FLOOR == pytest.approx(0.4, abs=0.05)
        assert np.exp(log_d) - mc.SIZE_FLOOR < 0.02                 # a flat board
        assert np.exp(log_r) == pytest.approx(np.hypot(2.0, 0.55), abs=0.15)
        assert abs(cues[1, 0]) < 0.02 and abs(cues[1, 1]) < 0.02   # the floor: height 0


def test_a_small_object_and_a_big_one_differ_in_size_not_in_pixels():
    near, m_near, _ = box_scene(30.0, distance=1.0, width=0.1, z0=0.9, z1=1.0)
    far, m_far, _ = box_scene(30.0, distance=4.0, width=0.4, z0=0.9, z1=1.3)
    c_near = raw(mc.mask_cues(m_near[None], near, 30.0))[0]
    c_far = raw(mc.mask_cues(m_far[None], far, 30.0))[0]
    assert np.exp(c_far[2]) > 2.5 * np.exp(c_near[2])


def test_masks_without_depth_get_zeros_and_bad_shapes_are_named():
    depth = np.zeros((8, 8), np.float32)
    masks = np.ones((2, 8, 8), bool)
    assert not mc.mask_cues(masks, depth, 30.0).any()
    # at 300 x 300 the masks are read on a coarser lattice; one it misses is read whole
    big, tiny, _ = box_scene(30.0, distance=3.0, width=0.03, z0=0.9, z1=0.93, size=300)
    assert 0 < tiny[::3, ::3].sum() < 4 * mc.MIN_POINTS
    assert raw(mc.mask_cues(tiny[None], big, 30.0))[0, 0] == pytest.approx(0.9, abs=0.03)
    with pytest.raises(ValueError, match="masks"):
        mc.mask_cues(np.ones((2, 4, 4), bool), depth, 30.0)
    with pytest.raises(ValueError, match="cues"):
        mc.with_cues(np.zeros((2, pn.FEATURE_DIM), np.float32), np.zeros((3, mc.CUE_DIM)))


def test_cues_ride_orthogonal_to_the_descriptor_and_read_back():
    widths = pn.ENCODER_WIDTHS + (pn.DECODER_WIDTHS[-1],)
    lift = pn.orthonormal_lift(pn.descriptor_dim(widths), pn.FEATURE_DIM).numpy()
    rng = np.random.default_rng(0)
    desc = rng.normal(size=(5, lift.shape[0])).astype(np.float32)
    feats = desc @ lift
    cues = rng.normal(size=(5, mc.CUE_DIM)).astype(np.float32)
    with_c = mc.with_cues(feats, cues)
    assert with_c.shape == feats.shape and with_c.dtype == feats.dtype
    np.testing.assert_allclose(with_c @ lift.T, desc, atol=1e-4)   # descriptor untouched
    np.testing.assert_allclose(mc.read_cues(with_c), cues, atol=1e-4)
    np.testing.assert_allclose(mc.read_cues(feats), 0, atol=1e-4)
    again = mc.with_cues(with_c, 2 * cues)                          # replaced, not added
    np.testing.assert_allclose(mc.read_cues(again), 2 * cues, atol=1e-4)


class _Fixed:
    """Depth, proposals and a concept model stand-in for LearnedPerception."""

    metric_cues = True
    classes = ["Apple"]

    def __init__(self):
        self.seen = None

    def predict(self, rgb):
        d = np.full(rgb.shape[:2], 1.5, np.float32)
        return d, 0.1 * d

    def propose(self, rgb):
        from ecl_agent.proposals import Proposals
        m = np.zeros((1,) + rgb.shape[:2], bool)
        m[0, 2:6, 2:6] = True
        return Proposals(m, np.ones(1, np.float32), np.zeros((1, pn.FEATURE_DIM), np.float32))

    def probabilities(self, feats):
        self.seen = feats
        return np.ones((len(feats), 1), np.float32)


def test_perception_feeds_a_cue_model_its_cues_and_needs_the_tilt():
    f = _Fixed()
    perception = LearnedPerception(f, f, f)
    obs = {"rgb": np.zeros((8, 8, 3), np.uint8)}
    with pytest.raises(ValueError, match="horizon"):
        perception.perceive(obs)
    perception.perceive(obs, horizon=30.0)
    assert np.abs(mc.read_cues(f.seen)).sum() > 0.1
