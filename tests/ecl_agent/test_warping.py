"""Warping with ground-truth depth and pose reproduces a real rendered view."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ecl_agent.depth_pairs import relative_pose
from ecl_agent.warping import backproject, inverse_warp, pixel_grid, project, scale_intrinsics
from ecl_sim.camera import intrinsics

SIZE = 96


def _pose(agent: dict) -> list[float]:
    return [agent["x"], agent["y"], agent["yaw"], agent["horizon"]]


@pytest.fixture(scope="module")
def views():
    """Two renders one successful MoveAhead apart: (source = before, target = after)."""
    from ecl_sim.env import HouseholdEnv
    env = HouseholdEnv(scene="kitchen_0001_p0", width=SIZE, height=SIZE)
    try:
        obs0, info0 = env.reset(seed=0)
        for _ in range(4):
            obs1, _, _, _, info1 = env.step("MoveAhead")
            if info1["success"]:
                break
            obs0, _, _, _, info0 = env.step("RotateLeft")
        else:
            pytest.fail("no MoveAhead succeeded from the start of kitchen_0001_p0")
    finally:
        env.close()
    T = relative_pose(_pose(info1["privileged"]["agent"]), _pose(info0["privileged"]["agent"]))
    return obs0, obs1, T


def _t(img: np.ndarray) -> torch.Tensor:
    t = torch.from_numpy(np.ascontiguousarray(img)).float()
    return (t.permute(2, 0, 1) / 255.0)[None] if t.ndim == 3 else t[None, None]


def warp_error(views, T: np.ndarray) -> tuple[float, float]:
    """Mean |warped - target| over pixels seen unoccluded by the source, and their share."""
    src, tgt, _ = views
    depth = _t(tgt["depth"])
    K = torch.from_numpy(intrinsics(SIZE, SIZE).astype(np.float32))[None]
    Tt = torch.from_numpy(T.astype(np.float32))[None]
    warped, valid = inverse_warp(_t(src["rgb"]), depth, Tt, K)
    _, z = project(backproject(depth, K), K, Tt)
    z = z.reshape(1, 1, SIZE, SIZE)
    src_depth, _ = inverse_warp(_t(src["depth"]), depth, Tt, K)
    seen = valid & ((z - src_depth).abs() < 0.02 + 0.03 * z)  # occlusion test
    err = (warped - _t(tgt["rgb"])).abs().mean(1, keepdim=True)
    return float(err[seen].mean()), float(seen.float().mean())


def test_ground_truth_warp_reproduces_target(views):
    err, seen = warp_error(views, views[2])
    assert seen > 0.9  # moving forward, the source (behind) sees nearly all of the target
    assert err < 0.022  # residual = texture resampling only


@pytest.mark.parametrize("wrong", ["identity", "reversed", "scaled_1.2", "scaled_0.8"])
def test_wrong_pose_warps_worse(views, wrong):
    good, _ = warp_error(views, views[2])
    T = views[2].copy()
    if wrong == "identity":
        T = np.eye(4, dtype=np.float32)
    elif wrong == "reversed":
        T[:3, 3] *= -1
    else:
        T[:3, 3] *= float(wrong.split("_")[1])
    bad, _ = warp_error(views, T)
    assert bad > 1.5 * good


def test_backproject_project_round_trip():
    K = torch.from_numpy(intrinsics(40, 30).astype(np.float32))[None]
    depth = torch.rand(1, 1, 30, 40) * 5 + 0.5
    uv, z = project(backproject(depth, K), K, torch.eye(4)[None])
    assert torch.allclose(uv, pixel_grid(30, 40)[:2][None], atol=1e-3)
    assert torch.allclose(z.reshape(1, 1, 30, 40), depth, atol=1e-5)


def test_identity_warp_is_identity_and_out_of_view_is_invalid():
    K = torch.from_numpy(intrinsics(32, 32).astype(np.float32))[None]
    img = torch.rand(1, 3, 32, 32)
    depth = torch.full((1, 1, 32, 32), 2.0)
    warped, valid = inverse_warp(img, depth, torch.eye(4)[None], K)
    assert torch.allclose(warped, img, atol=1e-5) and valid.all()
    shift = torch.eye(4)[None]
    shift[0, 0, 3] = 1.0  # source camera 1 m to the left: target points land 14 px further
    _, valid = inverse_warp(img, depth, shift, K)  # right, so the right strip leaves the view
    assert valid[..., :, :5].all() and not valid[..., :, -5:].any()


def test_scale_intrinsics_matches_resized_camera():
    K = torch.from_numpy(intrinsics(160, 160).astype(np.float32))
    assert torch.allclose(scale_intrinsics(K, 0.8, 0.8),
                          torch.from_numpy(intrinsics(128, 128).astype(np.float32)), atol=1e-4)


def test_bad_shapes_are_named():
    with pytest.raises(ValueError, match="depth"):
        backproject(torch.ones(1, 8, 8), torch.eye(3)[None])
    with pytest.raises(ValueError, match="depth"):
        inverse_warp(torch.ones(1, 3, 8, 8), torch.ones(1, 1, 4, 4), torch.eye(4)[None],
                     torch.eye(3)[None])
