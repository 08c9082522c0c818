"""Photometric loss pieces: SSIM, min reprojection + auto-mask, uncertainty NLL, smoothness."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ecl_agent.photometric import (dssim, edge_aware_smoothness,
                                   min_reprojection, photometric_error, reprojection_errors,
                                   uncertainty_nll)


def test_dssim_zero_for_equal_and_positive_for_different():
    g = torch.Generator().manual_seed(0)
    x = torch.rand(2, 3, 16, 16, generator=g)
    y = torch.rand(2, 3, 16, 16, generator=g)
    assert dssim(x, x).abs().max() < 1e-4
    d = dssim(x, y)
    assert d.shape == x.shape and 0.2 < d.mean() <= 1.0


def test_dssim_matches_direct_window_formula():
    g = torch.Generator().manual_seed(1)
    x, y = torch.rand(1, 1, 5, 5, generator=g), torch.rand(1, 1, 5, 5, generator=g)
    wx, wy = x[0, 0, 1:4, 1:4], y[0, 0, 1:4, 1:4]  # the window around the centre pixel
    mx, my = wx.mean(), wy.mean()
    vx, vy = (wx * wx).mean() - mx ** 2, (wy * wy).mean() - my ** 2
    c = (wx * wy).mean() - mx * my
    ssim = ((2 * mx * my + 1e-4) * (2 * c + 9e-4)) / ((mx ** 2 + my ** 2 + 1e-4) * (vx + vy + 9e-4))
    assert torch.isclose(dssim(x, y)[0, 0, 2, 2], (1 - ssim) / 2, atol=1e-5)


def test_photometric_error_mixes_ssim_and_l1():
    x = torch.full((1, 3, 8, 8), 0.2)
    y = torch.full((1, 3, 8, 8), 0.6)
    e = photometric_error(x, y, alpha=0.0)
    assert e.shape == (1, 1, 8, 8) and torch.allclose(e, torch.full_like(e, 0.4))
    with pytest.raises(ValueError, match="shape"):
        photometric_error(x, y[..., :4])


def test_min_reprojection_takes_per_pixel_minimum_and_skips_invalid():
    errors = torch.tensor([0.1, 0.5, 0.3, 0.2]).reshape(1, 2, 1, 1, 2)  # 2 sources x 2 pixels
    valid = torch.tensor([True, False, True, True]).reshape(1, 2, 1, 1, 2)
    err, mask = min_reprojection(errors, valid)
    assert torch.allclose(err.flatten(), torch.tensor([0.1, 0.2]))  # pixel 1: source 0 invalid
    assert mask.all()
    err, mask = min_reprojection(errors, torch.zeros_like(valid))  # no source sees them:
    assert torch.allclose(err.flatten(), torch.tensor([0.1, 0.2])) and mask.all()  # kept


def test_automask_drops_pixels_the_unwarped_source_explains_better():
    errors = torch.tensor([0.1, 0.3]).reshape(1, 1, 1, 1, 2)
    identity = torch.tensor([0.2, 0.05]).reshape(1, 1, 1, 1, 2)
    _, mask = min_reprojection(errors, torch.ones_like(errors, dtype=torch.bool), identity)
    assert mask.flatten().tolist() == [True, False]


def test_reprojection_errors_batches_sources():
    g = torch.Generator().manual_seed(2)
    tgt = torch.rand(2, 3, 8, 8, generator=g)
    imgs = torch.rand(2, 3, 3, 8, 8, generator=g)
    e = reprojection_errors(imgs, tgt)
    assert e.shape == (2, 3, 1, 8, 8)
    assert torch.allclose(e[1, 2], photometric_error(imgs[1, 2:3], tgt[1:2])[0])


@pytest.mark.parametrize("r", [0.01, 0.1, 2.0])
def test_uncertainty_nll_is_minimised_at_sigma_equal_residual(r):
    residual = torch.full((1, 1, 1, 1), r)
    grid = torch.linspace(-8, 3, 441)  # steps of 0.025 in log sigma
    nll = torch.stack([uncertainty_nll(residual, torch.full_like(residual, s)) for s in grid])
    assert abs(float(torch.exp(grid[nll.argmin()])) - r) < 0.013 * r
    s = torch.zeros(1, 1, 1, 1, requires_grad=True)  # and gradient descent finds it
    opt = torch.optim.Adam([s], lr=0.1)
    for _ in range(200):
        opt.zero_grad()
        uncertainty_nll(residual, s).backward()
        opt.step()
    assert abs(float(s.detach().exp()) - r) < 0.05 * r


@pytest.mark.parametrize("beta", [0.5, 1.0])
def test_beta_nll_keeps_the_minimum_and_beta_one_gives_plain_residual_gradient(beta):
    r = torch.tensor([0.3]).reshape(1, 1, 1, 1)
    s = torch.zeros(1, 1, 1, 1, requires_grad=True)
    opt = torch.optim.Adam([s], lr=0.1)
    for _ in range(200):
        opt.zero_grad()
        uncertainty_nll(r, s, beta=beta).backward()
        opt.step()
    assert abs(float(s.detach().exp()) - 0.3) < 0.02
    res = torch.tensor([0.3]).reshape(1, 1, 1, 1).requires_grad_(True)
    uncertainty_nll(res, torch.full_like(res, -2.0), beta=beta).backward()
    expected = np.exp(2.0) * np.exp(-2.0 * beta)  # d/dr of r e^-s times sg(sigma)^beta
    assert float(res.grad) == pytest.approx(expected, rel=1e-5)


def test_uncertainty_nll_mask_and_shape_check():
    r = torch.tensor([1.0, 100.0]).reshape(1, 1, 1, 2)
    s = torch.zeros_like(r)
    assert float(uncertainty_nll(r, s, r < 10)) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="shape"):
        uncertainty_nll(r, s[..., :1])


def test_smoothness_zero_for_constant_and_scale_invariant():
    img = torch.rand(1, 3, 16, 16)
    assert float(edge_aware_smoothness(torch.full((1, 1, 16, 16), 0.3), img)) < 1e-6
    disp = torch.rand(1, 1, 16, 16) + 0.1
    assert float(edge_aware_smoothness(disp, img)) == pytest.approx(
        float(edge_aware_smoothness(3 * disp, img)), rel=1e-4)


def test_smoothness_forgives_disparity_edges_at_image_edges():
    disp = torch.ones(1, 1, 16, 16)
    disp[..., 8:] = 2.0  # a disparity step between columns 7 and 8
    aligned = torch.zeros(1, 3, 16, 16)
    aligned[..., 8:] = 1.0  # image edge at the same place
    flat = torch.zeros(1, 3, 16, 16)
    assert edge_aware_smoothness(disp, aligned) < 0.5 * edge_aware_smoothness(disp, flat)


def test_smoothness_decreases_under_optimisation():
    g = torch.Generator().manual_seed(3)
    logit = torch.randn(1, 1, 16, 16, generator=g, requires_grad=True)
    img = torch.rand(1, 3, 16, 16, generator=g)
    opt = torch.optim.Adam([logit], lr=0.05)
    first = None
    for _ in range(20):
        loss = edge_aware_smoothness(torch.sigmoid(logit) + 0.1, img)
        first = float(loss.detach()) if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert float(loss.detach()) < 0.7 * first
