"""Metric cues of a proposal: how big it is and how high it stands, from depth.

A proposal's 1024-d feature (:mod:`ecl_agent.proposals`) describes what its pixels look
like; nothing in it tells a soap bar 0.8 m away from a microwave 3 m away. The depth the
agent has anyway does: back-projecting a mask's pixels with the camera tilt (known from
odometry) gives its extent in metres and its height above the floor. No labels are read.

:func:`mask_cues` computes ``CUE_DIM`` numbers per mask; :func:`with_cues` writes them
into the feature along ``CUE_DIM`` fixed directions orthogonal to everything the proposal
descriptor uses, so a feature keeps its width and its descriptor (mask geometry included)
is still read back exactly. A concept model trained with cues says so in its config
(``"metric_cues": true``); perception and evaluation add cues only for such a model.

Example:
    >>> cues = mask_cues(props.masks, depth, horizon_deg=30.0)      # doctest: +SKIP
    >>> feats = with_cues(props.features, cues)                      # doctest: +SKIP
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import torch

from ecl_sim.camera import CAMERA_HEIGHT, CameraPose, camera_to_world, pixel_rays

CUE_DIM = 6
VERSION = 2               # of the cue computation: feature caches are keyed by it
MAX_POINTS = 400          # pixels per mask sampled for the cues
MIN_POINTS = 3            # masks with fewer valid depth pixels get all-zero cues
WORK_SIZE = 100           # bigger frames are sampled on a lattice about this fine
SIZE_FLOOR = 0.02         # metres added before the log of an extent
# (name, offset, scale): cue = (raw - offset) / scale, about unit range
CUES = (("z_low", 1.0, 1.0), ("z_high", 1.0, 1.0), ("log_width", -1.5, 1.5),
        ("log_height", -1.5, 1.5), ("log_depth_extent", -1.5, 1.5), ("log_range", 0.5, 1.0))


def _lattice_pixels(masks: np.ndarray, stride: int) -> tuple[np.ndarray, ...]:
    """(mask index, row, column) of the masks' pixels on a ``stride`` lattice, sorted by
    mask; a mask the lattice barely hits contributes all its pixels instead."""
    k, ys, xs = np.nonzero(masks[:, ::stride, ::stride])
    ys, xs = ys * stride, xs * stride
    if stride > 1:
        sparse = np.flatnonzero(np.bincount(k, minlength=len(masks)) < 4 * MIN_POINTS)
        if len(sparse):
            keep = ~np.isin(k, sparse)
            fk, fy, fx = np.nonzero(masks[sparse])
            k = np.concatenate([k[keep], sparse[fk]])
            ys, xs = np.concatenate([ys[keep], fy]), np.concatenate([xs[keep], fx])
            order = np.argsort(k, kind="stable")
            k, ys, xs = k[order], ys[order], xs[order]
    return k, ys, xs


def _cues_of(p: np.ndarray, camera_z: float) -> list[float]:
    """The raw cues of one mask's gravity-aligned points [M, 3] (camera at the origin)."""
    if len(p) > MAX_POINTS:
        p = p[::-(-len(p) // MAX_POINTS)]
    ranked = np.sort(np.column_stack([p, np.linalg.norm(p, axis=1)]), axis=0)
    lo, mid, hi = ranked[np.round(np.array([0.1, 0.5, 0.9]) * (len(p) - 1)).astype(int)]
    return [lo[2] + camera_z, hi[2] + camera_z,
            np.log(hi[1] - lo[1] + SIZE_FLOOR), np.log(hi[2] - lo[2] + SIZE_FLOOR),
            np.log(hi[0] - lo[0] + SIZE_FLOOR), np.log(mid[3])]


def mask_cues(masks: np.ndarray, depth: np.ndarray, horizon_deg: float) -> np.ndarray:
    """float32 [N, CUE_DIM]: per mask (bool [N, H, W]) and a depth map (float [H, W] m,
    0 or non-finite = no reading) seen at camera tilt ``horizon_deg``: the 10th and
    90th percentile heights above the floor, the logs of the 10th-90th percentile spans
    across, up and along the view (width, height, depth extent; m) and of the median
    range, each scaled to about unit range (:data:`CUES`); nearest-rank percentiles of
    at most ``MAX_POINTS`` evenly taken pixels. Masks with fewer than ``MIN_POINTS``
    depth readings get zeros. Deterministic."""
    masks = np.asarray(masks, dtype=bool)
    depth = np.asarray(depth, dtype=np.float32)
    if masks.ndim != 3 or masks.shape[1:] != depth.shape:
        raise ValueError(f"masks: expected [N, {depth.shape[0]}, {depth.shape[1]}] like depth, "
                         f"got {masks.shape}")
    T = camera_to_world(CameraPose(0.0, 0.0, 0.0, float(horizon_deg), CAMERA_HEIGHT))
    k, ys, xs = _lattice_pixels(masks, max(1, min(depth.shape) // WORK_SIZE))
    d = depth[ys, xs]
    ok = np.isfinite(d) & (d > 0)
    k, ys, xs, d = k[ok], ys[ok], xs[ok], d[ok]
    points = (_rays(*depth.shape)[ys, xs] * d[:, None]) @ T[:3, :3].T.astype(np.float32)
    bounds = np.searchsorted(k, np.arange(len(masks) + 1))
    offset = np.array([c[1] for c in CUES], np.float32)
    scale = np.array([c[2] for c in CUES], np.float32)
    out = np.zeros((len(masks), CUE_DIM), np.float32)
    for m in range(len(masks)):
        p = points[bounds[m]:bounds[m + 1]]
        if len(p) >= MIN_POINTS:
            out[m] = (np.asarray(_cues_of(p, T[2, 3]), np.float32) - offset) / scale
    return out


@lru_cache(maxsize=4)
def _rays(h: int, w: int) -> np.ndarray:
    return pixel_rays(w, h).astype(np.float32)


@lru_cache(maxsize=1)
def cue_basis() -> np.ndarray:
    """float32 [CUE_DIM, 1024]: orthonormal directions orthogonal to the rows of the
    proposal descriptor's lift (fixed: seeded; built once)."""
    from ecl_agent import proposal_net as pn
    widths = pn.ENCODER_WIDTHS + (pn.DECODER_WIDTHS[-1],)
    lift = pn.orthonormal_lift(pn.descriptor_dim(widths), pn.FEATURE_DIM).double()
    g = torch.Generator().manual_seed(1)
    r = torch.randn(CUE_DIM, pn.FEATURE_DIM, generator=g, dtype=torch.float64)
    r = r - (r @ lift.T) @ lift
    q, _ = torch.linalg.qr(r.T)
    return q.T.float().numpy()


def with_cues(features: np.ndarray, cues: np.ndarray) -> np.ndarray:
    """Features [N, 1024] with ``cues`` [N, CUE_DIM] written along :func:`cue_basis`
    (any earlier cues replaced); same dtype as ``features``."""
    features = np.asarray(features)
    cues = np.asarray(cues, np.float32)
    if cues.shape != (len(features), CUE_DIM):
        raise ValueError(f"cues: expected [{len(features)}, {CUE_DIM}], got {cues.shape}")
    b = cue_basis()
    f = features.astype(np.float32)
    f = f - (f @ b.T) @ b + cues @ b
    return f.astype(features.dtype)


def add_cues(features: np.ndarray, masks: np.ndarray, depth: np.ndarray,
             horizon_deg: float) -> np.ndarray:
    """``features`` [N, 1024] of the proposals ``masks`` with their :func:`mask_cues`
    written in (:func:`with_cues`)."""
    return with_cues(features, mask_cues(masks, depth, horizon_deg))


def read_cues(features: np.ndarray) -> np.ndarray:
    """The cues [N, CUE_DIM] held by features [N, 1024] (zeros for features without)."""
    return np.asarray(features, np.float32) @ cue_basis().T
