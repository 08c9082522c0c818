"""Losses of self-supervised depth (Monodepth2-style) and the uncertainty NLL.

All images are float tensors [B, C, H, W] in [0, 1]; error maps are [B, 1, H, W].

* :func:`dssim` -- structural dissimilarity (1 - SSIM) / 2 over 3x3 windows;
* :func:`photometric_error` -- ``alpha * dssim + (1 - alpha) * L1``, alpha = 0.85;
* :func:`reprojection_errors` -- that error for S (warped or unwarped) sources;
* :func:`min_reprojection` -- per-pixel minimum over sources, with auto-masking of
  pixels that the *unwarped* sources already explain better (static camera, objects
  moving with it, textureless regions);
* :func:`uncertainty_nll` -- ``r * exp(-s) + s`` with ``s = log sigma`` per pixel: the
  Laplace negative log-likelihood (up to a constant) of a non-negative residual ``r``,
  minimised at ``sigma = r``;
* :func:`edge_aware_smoothness` -- first-order disparity gradients, mean-normalised,
  down-weighted at image edges.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

SSIM_C1 = 0.01 ** 2
SSIM_C2 = 0.03 ** 2
INVALID_PENALTY = 10.0  # ranks a source that does not see a pixel after every one that does


def _check_images(a: torch.Tensor, b: torch.Tensor) -> None:
    if a.ndim != 4 or a.shape != b.shape:
        raise ValueError(f"expected two [B, C, H, W] tensors of one shape, got "
                         f"{tuple(a.shape)} and {tuple(b.shape)}")


def box3(x: torch.Tensor) -> torch.Tensor:
    """3x3 mean of every channel, 'valid' (output 2 pixels smaller); a depthwise
    convolution, several times faster than ``avg_pool2d`` on CPU."""
    c = x.shape[1]
    return F.conv2d(x, x.new_full((c, 1, 3, 3), 1.0 / 9.0), groups=c)


def dssim(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """(1 - SSIM(x, y)) / 2 per pixel and channel [B, C, H, W], in [0, 1]."""
    _check_images(x, y)
    x = F.pad(x, (1, 1, 1, 1), mode="reflect")
    y = F.pad(y, (1, 1, 1, 1), mode="reflect")
    mu_x, mu_y, xx, yy, xy = box3(torch.cat([x, y, x * x, y * y, x * y], 1)).chunk(5, 1)
    var_x, var_y, cov = xx - mu_x ** 2, yy - mu_y ** 2, xy - mu_x * mu_y
    num = (2 * mu_x * mu_y + SSIM_C1) * (2 * cov + SSIM_C2)
    den = (mu_x ** 2 + mu_y ** 2 + SSIM_C1) * (var_x + var_y + SSIM_C2)
    return ((1 - num / den) / 2).clamp(0, 1)


def photometric_error(pred: torch.Tensor, target: torch.Tensor, alpha: float = 0.85) -> torch.Tensor:
    """``alpha * dssim + (1 - alpha) * |pred - target|``, channel mean [B, 1, H, W]."""
    _check_images(pred, target)
    l1 = (pred - target).abs().mean(1, keepdim=True)
    return alpha * dssim(pred, target).mean(1, keepdim=True) + (1 - alpha) * l1


def reprojection_errors(images: torch.Tensor, target: torch.Tensor,
                        alpha: float = 0.85) -> torch.Tensor:
    """:func:`photometric_error` of each of S images [B, S, C, H, W] against the target
    [B, C, H, W] -> [B, S, 1, H, W] (the S images are scored in one batched call)."""
    if images.ndim != 5 or images.shape[0] != target.shape[0] or images.shape[2:] != target.shape[1:]:
        raise ValueError(f"images: expected [B, S, C, H, W] matching target {tuple(target.shape)}, "
                         f"got {tuple(images.shape)}")
    b, s = images.shape[:2]
    tgt = target.unsqueeze(1).expand_as(images).flatten(0, 1)
    return photometric_error(images.flatten(0, 1), tgt, alpha).unflatten(0, (b, s))


def min_reprojection(errors: torch.Tensor, valid: torch.Tensor,
                     identity: torch.Tensor | None = None):
    """Per-pixel minimum reprojection error over S sources, and the pixels to learn from.

    ``errors`` [B, S, 1, H, W]: :func:`reprojection_errors` of the warped sources;
    ``valid`` [B, S, 1, H, W] bool (from :func:`ecl_agent.warping.inverse_warp`);
    ``identity`` [B, S, 1, H, W]: errors of the *unwarped* sources (auto-masking; None
    = off). The minimum prefers sources that see the pixel (``valid``); a pixel no
    source sees keeps its (border-padded) error rather than being dropped, so that
    pushing points out of view never lowers the loss. Returns ``(error [B, 1, H, W],
    mask [B, 1, H, W] bool)``: with ``identity``, the mask keeps the pixels where the
    best warp beats the best identity reprojection; without, all pixels.
    """
    if errors.ndim != 5 or errors.shape != valid.shape:
        raise ValueError(f"errors / valid: expected [B, S, 1, H, W] of one shape, got "
                         f"{tuple(errors.shape)} and {tuple(valid.shape)}")
    rank = torch.where(valid, errors, errors + INVALID_PENALTY)
    best = rank.argmin(1, keepdim=True)
    error = errors.gather(1, best).squeeze(1)
    if identity is None:
        return error, torch.ones_like(error, dtype=torch.bool)
    return error, error < identity.min(1)[0]


def uncertainty_nll(residual: torch.Tensor, log_sigma: torch.Tensor,
                    mask: torch.Tensor | None = None, beta: float = 0.0) -> torch.Tensor:
    """Mean of ``(residual * exp(-log_sigma) + log_sigma) * sg(sigma) ** beta`` over
    ``mask`` (scalar; ``sg`` = stop-gradient).

    ``residual`` >= 0 (photometric error, or |depth error|); for a fixed residual the
    minimum is at ``log_sigma = log(residual)``, i.e. sigma = the residual, whatever
    ``beta``. ``beta`` (0 .. 1) is the beta-NLL weighting (Seitzer et al., 2022): with 0
    the residual's gradient is divided by sigma (pixels that look unexplainable are
    down-weighted, and learning stalls once sigma has grown to match a large early
    error); with 1 it is the plain residual's gradient and only sigma learns from the NLL.
    """
    if residual.shape != log_sigma.shape:
        raise ValueError(f"residual {tuple(residual.shape)} and log_sigma "
                         f"{tuple(log_sigma.shape)} differ in shape")
    nll = residual * torch.exp(-log_sigma) + log_sigma
    if beta:
        nll = nll * torch.exp(beta * log_sigma.detach())
    if mask is None:
        return nll.mean()
    m = mask.to(nll.dtype)
    return (nll * m).sum() / m.sum().clamp(min=1.0)


def edge_aware_smoothness(disp: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Mean |grad disp / mean disp| * exp(-|grad image|) (scalar).

    ``disp`` [B, 1, H, W] and ``image`` [B, C, H, W] at the same resolution; the
    disparity is divided by its per-image mean so the term does not favour shrinking it.
    """
    if disp.ndim != 4 or disp.shape[-2:] != image.shape[-2:]:
        raise ValueError(f"disp {tuple(disp.shape)} and image {tuple(image.shape)} must be "
                         "[B, *, H, W] at one resolution")
    d = disp / (disp.mean((2, 3), keepdim=True) + 1e-7)
    dx = (d[..., :, 1:] - d[..., :, :-1]).abs()
    dy = (d[..., 1:, :] - d[..., :-1, :]).abs()
    ix = (image[..., :, 1:] - image[..., :, :-1]).abs().mean(1, keepdim=True)
    iy = (image[..., 1:, :] - image[..., :-1, :]).abs().mean(1, keepdim=True)
    return (dx * torch.exp(-ix)).mean() + (dy * torch.exp(-iy)).mean()
