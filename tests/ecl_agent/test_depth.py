"""Depth training (losses, resume, determinism), inference wrapper and metrics."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
import torch

from ecl_agent.checkpoint import CheckpointError
from ecl_agent.depth import (DepthConfig, DepthModel, self_supervised_loss, supervised_loss,
                             train_depth)
from ecl_agent.depth_eval import depth_metrics, evaluate_depth
from ecl_agent.depth_net import DepthNet, NetConfig

TINY_NET = NetConfig(encoder=(8, 8, 16, 16, 16), decoder=(16, 16, 8, 8))
TINY = DepthConfig(height=64, width=64, net=TINY_NET, steps=4, batch_size=2, checkpoint_every=2)


@pytest.fixture(scope="module")
def synthetic_root(tmp_path_factory):
    """Two synthetic trajectories in the real on-disk format (noise frames, real poses)."""
    from ecl_sim.generate import SyntheticProducer, generate
    root = tmp_path_factory.mktemp("d64")
    generate("train", 2, root, workers=0, progress=False,
             producer=SyntheticProducer(width=64, height=64, steps=6))
    return root


@pytest.fixture(scope="module")
def rendered_batch():
    """Three real renders along two MoveAheads: target = middle, sources = [prev, next]."""
    from ecl_sim.camera import intrinsics
    from ecl_sim.env import HouseholdEnv
    from ecl_agent.depth_pairs import relative_pose
    env = HouseholdEnv(scene="kitchen_0001_p0", width=64, height=64)
    try:
        obs, info = env.reset(seed=0)
        views = [(obs, info["privileged"]["agent"])]
        while len(views) < 3:
            obs, _, _, _, info = env.step("MoveAhead")
            assert info["success"], "MoveAhead failed in kitchen_0001_p0"
            views.append((obs, info["privileged"]["agent"]))
    finally:
        env.close()
    pose = [[a["x"], a["y"], a["yaw"], a["horizon"]] for _, a in views]
    rgb = [torch.from_numpy(o["rgb"]).permute(2, 0, 1).float() / 255 for o, _ in views]
    T = np.stack([relative_pose(pose[1], pose[0]), relative_pose(pose[1], pose[2])])
    return {"target": rgb[1][None], "sources": torch.stack([rgb[0], rgb[2]])[None],
            "T": torch.from_numpy(T)[None], "depth": torch.from_numpy(views[1][0]["depth"])[None, None],
            "K": torch.from_numpy(intrinsics(64, 64).astype(np.float32))[None]}


def _fit(loss_fn, batch, key, steps=25):
    torch.manual_seed(0)
    net = DepthNet(TINY_NET)
    opt = torch.optim.Adam(net.parameters(), lr=2e-3)
    values = []
    for _ in range(steps):
        losses = loss_fn(net(batch["target"]), batch, TINY)
        values.append(float(losses[key].detach()))
        opt.zero_grad()
        losses["loss"].backward()
        opt.step()
    return values


@pytest.mark.parametrize("key", ["loss", "photometric"])
def test_self_supervised_loss_decreases(rendered_batch, key):
    v = _fit(self_supervised_loss, rendered_batch, key)
    assert np.mean(v[-3:]) < v[0] - 0.1 * abs(v[0])


@pytest.mark.parametrize("key", ["loss", "log_depth_l1"])
def test_supervised_loss_decreases(rendered_batch, key):
    v = _fit(supervised_loss, rendered_batch, key)
    assert np.mean(v[-3:]) < 0.8 * v[0] if v[0] > 0 else np.mean(v[-3:]) < v[0] - 0.1


def _weights(out):
    return DepthModel.load(out).net.state_dict()


def test_resume_continues_step_count_and_matches_uninterrupted(synthetic_root, tmp_path):
    full = train_depth(synthetic_root, tmp_path / "full", steps=4, progress=False, config=TINY)
    half = train_depth(synthetic_root, tmp_path / "resumed", steps=4, stop_at=2, progress=False,
                       config=TINY)  # as if killed after the step-2 checkpoint
    assert half["step"] == 2 and torch.load(tmp_path / "resumed" / "depth.pt",
                                            weights_only=True)["step"] == 2
    rest = train_depth(synthetic_root, tmp_path / "resumed", steps=4, progress=False, config=TINY)
    assert rest["step"] == 4 and full["step"] == 4
    a, b = _weights(tmp_path / "full"), _weights(tmp_path / "resumed")
    assert all(torch.equal(a[k], b[k]) for k in a)
    again = train_depth(synthetic_root, tmp_path / "resumed", steps=4, progress=False, config=TINY)
    assert again["step"] == 4 and again["items"] == 0  # nothing left to do


def test_resume_refuses_other_settings(synthetic_root, tmp_path):
    train_depth(synthetic_root, tmp_path, steps=1, progress=False, config=TINY)
    with pytest.raises(ValueError, match="supervised"):
        train_depth(synthetic_root, tmp_path, steps=2, supervised=True, progress=False, config=TINY)


def test_resume_refuses_another_pair_window_but_not_for_supervised_runs(synthetic_root,
                                                                       tmp_path):
    train_depth(synthetic_root, tmp_path / "self", steps=1, progress=False, config=TINY,
                pair_window=1)
    with pytest.raises(ValueError, match="pair_window"):
        train_depth(synthetic_root, tmp_path / "self", steps=2, progress=False, config=TINY,
                    pair_window=8)
    # a supervised run reads no pairs: a checkpoint from before the setting still resumes
    train_depth(synthetic_root, tmp_path / "sup", steps=1, supervised=True, progress=False,
                config=TINY, pair_window=1)
    r = train_depth(synthetic_root, tmp_path / "sup", steps=2, supervised=True,
                    progress=False, config=TINY)
    assert r["step"] == 2


def test_supervised_training_runs(synthetic_root, tmp_path):
    r = train_depth(synthetic_root, tmp_path, steps=2, supervised=True, progress=False, config=TINY)
    assert r["step"] == 2 and np.isfinite(r["loss"])
    assert DepthModel.load(tmp_path).cfg.supervised


def test_load_refuses_corrupt_checkpoint(tmp_path):
    (tmp_path / "depth.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="depth.pt"):
        DepthModel.load(tmp_path)
    torch.save({"model": {}, "config": {"height": 64}}, tmp_path / "depth.pt")
    with pytest.raises(CheckpointError, match="depth.pt"):
        DepthModel.load(tmp_path)
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        DepthModel.load(tmp_path / "missing")


def test_predict_any_size_in_range():
    torch.manual_seed(0)
    model = DepthModel(DepthNet(TINY_NET), TINY)
    rng = np.random.default_rng(0)
    for h, w in [(300, 300), (50, 70), (64, 64)]:
        rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        depth, sigma = model.predict(rgb)
        assert depth.shape == sigma.shape == (h, w)
        assert depth.dtype == sigma.dtype == np.float32
        assert depth.min() >= 0.1 - 1e-4 and depth.max() <= 12 + 1e-3 and (sigma > 0).all()
    batch = rng.integers(0, 256, (3, 40, 48, 3), dtype=np.uint8)
    d, s = model.predict_batch(batch)
    d1, s1 = model.predict(batch[1])
    assert d.shape == (3, 40, 48) and np.allclose(d[1], d1, atol=1e-5) and np.allclose(s[1], s1, atol=1e-5)
    with pytest.raises(ValueError, match="rgb"):
        model.predict(batch.astype(np.float32))


def test_depth_metrics_known_values():
    gt = np.array([[1.0, 2.0], [4.0, 0.0]])  # 0 = no reading
    m = depth_metrics(gt, gt)
    assert m["depth_absrel"] == 0 and m["depth_rmse"] == 0 and m["depth_delta1"] == 1 and m["pixels"] == 3
    pred = np.array([[1.1, 3.0], [4.0, 7.0]])
    m = depth_metrics(pred, gt, sigma=np.abs(pred - gt))
    assert m["depth_absrel"] == pytest.approx((0.1 + 0.5 + 0) / 3)
    assert m["depth_rmse"] == pytest.approx(np.sqrt((0.01 + 1.0) / 3))
    assert m["depth_delta1"] == pytest.approx(2 / 3)
    assert m["sigma_error_spearman"] == pytest.approx(1.0)
    far = np.array([[1.0, 11.0]])
    assert depth_metrics(np.array([[1.0, 1.0]]), far)["pixels"] == 1  # beyond 10 m left out
    with pytest.raises(ValueError, match="shape"):
        depth_metrics(pred, gt[:1])
    with pytest.raises(ValueError, match="no valid pixels"):
        depth_metrics(np.ones((2, 2)), np.zeros((2, 2)))


def test_evaluate_depth_and_cli(synthetic_root, tmp_path):
    from tools import train_depth as cli
    p = argparse.ArgumentParser()
    cli.add_arguments(p)
    args = p.parse_args(["--data", str(synthetic_root), "--out", str(tmp_path), "--steps", "1",
                         "--batch-size", "2", "--no-progress", "--eval-split", "train",
                         "--eval-frames", "5", "--bench-repeats", "2"])
    result = cli.run(args)
    assert result["train"]["step"] == 1 and (tmp_path / "eval.json").is_file()
    ev = result["eval"]
    assert ev["frames"] == 5 and 0 <= ev["depth_delta1"] <= 1 and ev["depth_rmse"] > 0
    assert result["inference"]["size"] == [300, 300]
    direct = evaluate_depth(DepthModel.load(tmp_path), synthetic_root, "train", max_frames=5)
    assert direct["depth_absrel"] == pytest.approx(ev["depth_absrel"])
    assert direct["sigma_source"] == "scales"
    by = direct["sigma_error_spearman_by_source"]
    assert set(by) == {"scales", "head"} and by["scales"] == pytest.approx(direct["sigma_error_spearman"])


def test_photometric_sigma_grows_with_depth_and_shrinks_with_texture():
    from ecl_agent.depth import photometric_to_depth_sigma
    rgb = torch.zeros(1, 3, 32, 64)
    rgb[..., 32:] = torch.rand(1, 3, 32, 32, generator=torch.Generator().manual_seed(0))
    log_sigma = torch.full((1, 1, 32, 64), -3.0)
    near = photometric_to_depth_sigma(torch.full((1, 1, 32, 64), 1.0), log_sigma, rgb)
    far = photometric_to_depth_sigma(torch.full((1, 1, 32, 64), 2.0), log_sigma, rgb)
    assert torch.allclose(far, 4 * near)  # d^2
    assert near[..., 4:-4, 4:28].mean() > 3 * near[..., 4:-4, 36:60].mean()  # flat vs textured
    assert torch.allclose(photometric_to_depth_sigma(torch.ones(1, 1, 32, 64), log_sigma + 1, rgb),
                          near * np.e)


def test_scale_disagreement_is_the_floor_where_heads_agree_and_grows_where_they_do_not():
    from ecl_agent.depth import SIGMA_FLOOR, scale_disagreement
    fine = torch.full((1, 1, 16, 16), 0.5)           # disparity 0.5 /m: depth 2 m
    coarse = torch.full((1, 1, 8, 8), 0.5)
    agree = scale_disagreement([fine, coarse, coarse[..., ::2, ::2]], (16, 16))
    assert agree.shape == (1, 1, 16, 16)
    assert torch.allclose(agree, torch.full_like(agree, SIGMA_FLOOR * 2.0))
    off = coarse.clone()
    off[..., :, 4:] = 0.25                             # the right half: 4 m at the coarse head
    spread = scale_disagreement([fine, off], (16, 16))
    assert spread[..., :, :6].max() == pytest.approx(SIGMA_FLOOR * 2.0)
    assert spread[..., :, 10:].min() == pytest.approx(2.0 + SIGMA_FLOOR * 2.0)
    with pytest.raises(ValueError, match="two scales"):
        scale_disagreement([fine], (16, 16))


def test_sigma_source_defaults_and_override():
    torch.manual_seed(0)
    net = DepthNet(TINY_NET)
    ssl = DepthModel(net, TINY)
    sup = DepthModel(net, DepthConfig(height=64, width=64, net=TINY_NET, supervised=True))
    assert ssl.sigma == "scales" and sup.sigma == "head"
    rgb = np.random.default_rng(0).integers(0, 256, (2, 64, 64, 3), dtype=np.uint8)
    d_scales, s_scales = ssl.predict_batch(rgb)
    d_head, s_head = ssl.predict_batch(rgb, sigma="head")
    assert np.array_equal(d_scales, d_head) and not np.allclose(s_scales, s_head)
    assert np.allclose(DepthModel(net, TINY, sigma="head").predict_batch(rgb)[1], s_head)
    d_both, both = ssl.predict_sources(rgb)  # one inference for every source
    assert set(both) == {"scales", "head"} and np.allclose(d_both, d_scales)
    assert np.allclose(both["scales"], s_scales) and np.allclose(both["head"], s_head)
    with pytest.raises(ValueError, match="unknown source 'photo'"):
        ssl.predict_batch(rgb, sigma="photo")
    with pytest.raises(ValueError, match="unknown source"):
        DepthModel(net, TINY, sigma="")
