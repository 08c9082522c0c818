"""Pinhole geometry for view synthesis: backprojection, projection, inverse warping.

Conventions (those of :mod:`ecl_sim.camera`):

* camera frame: OpenCV, x right, y down, z forward, metres;
* pixel coordinates are continuous with pixel ``(row i, col j)`` covering
  ``[j, j + 1) x [i, i + 1)``, so its centre is ``(u, v) = (j + 0.5, i + 0.5)``; the
  intrinsics ``K`` of :func:`ecl_sim.camera.intrinsics` put the principal point at
  ``(W / 2, H / 2)`` in these coordinates;
* ``T_source_target`` (4x4) maps target-camera points into the source camera, as
  served by :class:`ecl_agent.depth_pairs.FramePairs`.

:func:`inverse_warp` resamples a source image at the pixels where the target's points
land in the source view (``torch.nn.functional.grid_sample``, ``align_corners=False``,
which uses the same pixel-centre convention), so it is differentiable in the target
depth and in the pose.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def _check(name: str, t: torch.Tensor, ndim: int, tail: tuple | None = None) -> None:
    if not isinstance(t, torch.Tensor):
        raise TypeError(f"{name}: expected a torch.Tensor, got {type(t).__name__}")
    if t.ndim != ndim or (tail is not None and tuple(t.shape[-len(tail):]) != tail):
        want = f"{ndim}-D" + (f" ending in {tail}" if tail else "")
        raise ValueError(f"{name}: expected a {want} tensor, got shape {tuple(t.shape)}")


def scale_intrinsics(K: torch.Tensor, sx: float, sy: float) -> torch.Tensor:
    """Intrinsics [..., 3, 3] of the same camera after resizing the image by (sx, sy)."""
    K = K.clone()
    K[..., 0, :] = K[..., 0, :] * sx
    K[..., 1, :] = K[..., 1, :] * sy
    return K


def pixel_grid(height: int, width: int, dtype=torch.float32, device=None) -> torch.Tensor:
    """Homogeneous pixel centres [3, H*W]: rows (u, v, 1), row-major over the image."""
    v, u = torch.meshgrid(torch.arange(height, dtype=dtype, device=device) + 0.5,
                          torch.arange(width, dtype=dtype, device=device) + 0.5, indexing="ij")
    return torch.stack([u.reshape(-1), v.reshape(-1), torch.ones_like(u).reshape(-1)])


def backproject(depth: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Camera-frame points [B, 3, H*W] (metres) of every pixel of ``depth`` [B, 1, H, W].

    ``depth`` is z-depth (along the optical axis), ``K`` [B, 3, 3] the intrinsics of
    that image size.
    """
    _check("depth", depth, 4)
    _check("K", K, 3, (3, 3))
    b, _, h, w = depth.shape
    rays = torch.linalg.inv(K) @ pixel_grid(h, w, depth.dtype, depth.device)  # [B, 3, HW]
    return rays * depth.reshape(b, 1, h * w)


def project(points: torch.Tensor, K: torch.Tensor, T: torch.Tensor, eps: float = 1e-3):
    """Move points [B, 3, N] by ``T`` [B, 4, 4] and project them with ``K`` [B, 3, 3].

    Returns ``(uv [B, 2, N] continuous pixel coordinates, z [B, 1, N] metres)``; ``z`` is
    the depth in the new camera, clamped at ``eps`` before the division.
    """
    _check("points", points, 3)
    _check("T", T, 3, (4, 4))
    cam = T[:, :3, :3] @ points + T[:, :3, 3:]
    pix = K @ cam
    z = cam[:, 2:3]
    return pix[:, :2] / z.clamp(min=eps), z


def inverse_warp(source: torch.Tensor, depth: torch.Tensor, T_source_target: torch.Tensor,
                 K: torch.Tensor, padding_mode: str = "border"):
    """Synthesise the target view from ``source`` [B, C, H, W].

    ``depth`` [B, 1, H, W]: target z-depth in metres; ``T_source_target`` [B, 4, 4];
    ``K`` [B, 3, 3] for this H x W. Returns ``(warped [B, C, H, W], valid [B, 1, H, W]
    bool)``: ``valid`` marks target pixels whose point lies in front of the source
    camera and projects inside the source image.
    """
    _check("source", source, 4)
    b, _, h, w = source.shape
    if depth.shape[0] != b or depth.shape[-2:] != (h, w):
        raise ValueError(f"depth: expected [{b}, 1, {h}, {w}], got {tuple(depth.shape)}")
    uv, z = project(backproject(depth, K), K, T_source_target)
    gx = uv[:, 0] * (2.0 / w) - 1.0
    gy = uv[:, 1] * (2.0 / h) - 1.0
    grid = torch.stack([gx, gy], dim=-1).reshape(b, h, w, 2)
    warped = F.grid_sample(source, grid, mode="bilinear", padding_mode=padding_mode,
                           align_corners=False)
    valid = (z[:, 0] > 1e-3) & (gx.abs() <= 1.0) & (gy.abs() <= 1.0)
    return warped, valid.reshape(b, 1, h, w)
