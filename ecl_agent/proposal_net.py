"""The class-agnostic proposal network: architecture, training targets and losses.

A small fully-convolutional encoder-decoder looks at the RGB frame resized to S x S
(S = the input size, a setting stored with each trained network; ``INPUT_SIZE`` = 128
by default) and predicts, on a grid of G x G cells (G = S / 2, :func:`grid_of`; stride 2
of the network input):

    fg       [B, 1, G, G]  logit: the cell belongs to an object (not the room shell)
    center   [B, 1, G, G]  logit: the cell is an object's centre (a heatmap peak)
    offset   [B, 2, G, G]  (dx, dy) from the cell to its object's centre, as a fraction
                           of the image width / height (x right, y down)

Instances are grouped at inference (:mod:`ecl_agent.proposals`) by assigning each
foreground pixel to the nearest heatmap peak after adding its offset vote (the
"centre + offset" scheme). Training uses instance masks only: the dataset's instance
ids, 0 = room shell = background, never object classes.

The encoder's multi-scale maps (``feats``) are returned as well; proposal features are
pooled from them.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

INPUT_SIZE = 128            # the default input side (networks trained before it was a setting)
GRID = 64                   # the default grid: grid_of(INPUT_SIZE)
SIZE_MULTIPLE = 16          # 4 stride-2 stages: the input side must divide into them
MIN_INPUT_SIZE = 32
ENCODER_WIDTHS = (16, 32, 64, 128)
DECODER_WIDTHS = (64, 32, 16)
CENTER_SIGMA = 1.5          # Gaussian radius of a centre peak, grid cells
LOSS_WEIGHTS = {"fg": 1.0, "center": 1.0, "offset": 10.0}
FEATURE_DIM = 1024
HIST_BINS = 4               # per RGB channel: a 4 x 4 x 4 joint colour histogram
GEOMETRY_DIM = 9
RGB_MEAN = (0.485, 0.456, 0.406)
RGB_STD = (0.229, 0.224, 0.225)


def grid_of(input_size: int) -> int:
    """The output grid side of a network that sees ``input_size`` x ``input_size``."""
    return check_input_size(input_size) // 2


def check_input_size(input_size) -> int:
    """``input_size`` if the network can take it (an int >= 32, a multiple of 16), else
    a ``ValueError`` naming it."""
    if isinstance(input_size, bool) or not isinstance(input_size, int) \
            or input_size < MIN_INPUT_SIZE or input_size % SIZE_MULTIPLE:
        raise ValueError(f"input_size: expected an int >= {MIN_INPUT_SIZE} and a multiple "
                         f"of {SIZE_MULTIPLE}, got {input_size!r}")
    return input_size


def conv_bn(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False),
                         nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class ProposalNet(nn.Module):
    """Encoder (4 stride-2 stages) + FPN-style decoder back to stride 2 + 4-channel head."""

    def __init__(self, widths=ENCODER_WIDTHS, dec=DECODER_WIDTHS):
        super().__init__()
        stages, cin = [], 3
        for w in widths:
            stages.append(nn.Sequential(conv_bn(cin, w, 2), conv_bn(w, w)))
            cin = w
        self.stages = nn.ModuleList(stages)
        self.up3 = conv_bn(widths[3] + widths[2], dec[0])
        self.up2 = conv_bn(dec[0] + widths[1], dec[1])
        self.up1 = conv_bn(dec[1] + widths[0], dec[2])
        self.head = nn.Sequential(conv_bn(dec[2], dec[2]), nn.Conv2d(dec[2], 4, 1))
        nn.init.constant_(self.head[1].bias, 0.0)
        with torch.no_grad():
            self.head[1].bias[1] = -4.0      # centre peaks are rare: start near p = 0.02
        self.register_buffer("mean", torch.tensor(RGB_MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(RGB_STD).view(1, 3, 1, 1))
        self.register_buffer("lift", orthonormal_lift(descriptor_dim(self.feature_widths),
                                                      FEATURE_DIM))

    @property
    def feature_widths(self) -> tuple[int, ...]:
        """Channels of ``feats`` in order (encoder stages, then the decoder's last map)."""
        return tuple(s[1][0].out_channels for s in self.stages) + (self.up1[0].out_channels,)

    def forward(self, rgb: torch.Tensor) -> dict:
        """``rgb`` float [B, 3, S, S] in [0, 1] (S: any multiple of 16; the heads come
        out at S / 2) -> heads and ``feats``."""
        x = (rgb - self.mean) / self.std
        enc = []
        for stage in self.stages:
            x = stage(x)
            enc.append(x)
        e1, e2, e3, e4 = enc
        d = self.up3(torch.cat([F.interpolate(e4, size=e3.shape[-2:], mode="nearest"), e3], 1))
        d = self.up2(torch.cat([F.interpolate(d, size=e2.shape[-2:], mode="nearest"), e2], 1))
        d = self.up1(torch.cat([F.interpolate(d, size=e1.shape[-2:], mode="nearest"), e1], 1))
        h = self.head(d)
        return {"fg": h[:, 0:1], "center": h[:, 1:2], "offset": h[:, 2:4],
                "feats": enc + [d]}


def build_net() -> ProposalNet:
    return ProposalNet()


def downsample_instance(instance: np.ndarray, size: int = GRID) -> np.ndarray:
    """Nearest-neighbour resize of an int instance map [H, W] to [size, size]."""
    h, w = instance.shape
    rows = ((np.arange(size) + 0.5) * h / size).astype(np.int64)
    cols = ((np.arange(size) + 0.5) * w / size).astype(np.int64)
    return instance[rows[:, None], cols[None, :]]


def make_targets(instance: np.ndarray) -> dict:
    """Training targets on the grid from one instance map [G, G] (0 = background).

    Returns float32 arrays: ``fg`` [G, G] in {0, 1}; ``center`` [G, G] Gaussian peaks
    (1 at each instance's centre cell: the instance cell nearest its centroid, so the
    centre lies on the object even for L-shaped counters); ``offset`` [2, G, G]
    (fraction of the image); ``weight`` [G, G] per-cell offset weight, 1/sqrt(area)
    normalised to mean 1 over foreground so small objects count.
    """
    if instance.ndim != 2 or instance.shape[0] != instance.shape[1]:
        raise ValueError(f"instance: expected a square [G, G] map, got shape {instance.shape}")
    g = instance.shape[0]
    ys, xs = np.mgrid[0:g, 0:g].astype(np.float32)
    fg = (instance > 0).astype(np.float32)
    center = np.zeros((g, g), np.float32)
    offset = np.zeros((2, g, g), np.float32)
    weight = np.zeros((g, g), np.float32)
    for k in np.unique(instance):
        if k == 0:
            continue
        m = instance == k
        px, py = xs[m], ys[m]
        j = int(np.argmin((px - px.mean()) ** 2 + (py - py.mean()) ** 2))
        cx, cy = px[j], py[j]
        center = np.maximum(center, np.exp(-((xs - cx) ** 2 + (ys - cy) ** 2)
                                           / (2 * CENTER_SIGMA ** 2)))
        offset[0][m] = (cx - px) / g
        offset[1][m] = (cy - py) / g
        weight[m] = 1.0 / np.sqrt(m.sum())
    if fg.sum() > 0:
        weight *= fg.sum() / weight.sum()
    return {"fg": fg, "center": center, "offset": offset, "weight": weight}


def focal_center_loss(logit: torch.Tensor, target: torch.Tensor, alpha: float = 2.0,
                      beta: float = 4.0) -> torch.Tensor:
    """CenterNet's penalty-reduced focal loss; ``target`` 1 exactly at peak cells."""
    p = torch.sigmoid(logit).clamp(1e-4, 1 - 1e-4)
    pos = target.ge(0.999).float()
    pos_loss = -torch.log(p) * (1 - p) ** alpha * pos
    neg_loss = -torch.log(1 - p) * p ** alpha * (1 - target) ** beta * (1 - pos)
    return (pos_loss.sum() + neg_loss.sum()) / pos.sum().clamp_min(1.0)


def losses(out: dict, tgt: dict) -> dict:
    """Named losses of one batch; ``tgt`` tensors as :func:`make_targets` stacked on dim 0."""
    fg = F.binary_cross_entropy_with_logits(out["fg"][:, 0], tgt["fg"])
    center = focal_center_loss(out["center"][:, 0], tgt["center"])
    w = tgt["weight"].unsqueeze(1)
    offset = (w * (out["offset"] - tgt["offset"]).abs()).sum() / w.sum().clamp_min(1.0) / 2
    return {"fg": fg, "center": center, "offset": offset}


def total_loss(parts: dict) -> torch.Tensor:
    return sum(LOSS_WEIGHTS[k] * v for k, v in parts.items())


def descriptor_dim(feature_widths) -> int:
    return sum(feature_widths) + 6 + HIST_BINS ** 3 + GEOMETRY_DIM


def orthonormal_lift(d_in: int, d_out: int, seed: int = 0) -> torch.Tensor:
    """Fixed [d_in, d_out] matrix with orthonormal rows (norm-preserving, injective)."""
    if d_in > d_out:
        raise ValueError(f"descriptor width {d_in} exceeds the feature width {d_out}")
    g = torch.Generator().manual_seed(seed)
    q, _ = torch.linalg.qr(torch.randn(d_out, d_in, generator=g))
    return q.T.contiguous()


def label_geometry(labels: torch.Tensor, n: int) -> torch.Tensor:
    """[n, 9] label-free shape cues of the regions 1..n of a label map [H, W] (0 = none):
    area fraction, log area / 10, bbox (x0, y0, x1, y1) and centroid (x, y) as image
    fractions, bbox fill ratio."""
    h, w = labels.shape
    flat = labels.flatten()
    ys, xs = torch.meshgrid(torch.arange(h, dtype=torch.float32),
                            torch.arange(w, dtype=torch.float32), indexing="ij")
    xs, ys = xs.flatten(), ys.flatten()
    area = torch.bincount(flat, minlength=n + 1)[1:].float().clamp_min(1.0)
    cx = torch.bincount(flat, xs, minlength=n + 1)[1:] / area
    cy = torch.bincount(flat, ys, minlength=n + 1)[1:] / area

    def extreme(v, reduce, init):
        out = torch.full((n + 1,), init)
        return out.scatter_reduce(0, flat, v, reduce=reduce, include_self=True)[1:]
    x0, x1 = extreme(xs, "amin", float(w)) / w, (extreme(xs, "amax", -1.0) + 1) / w
    y0, y1 = extreme(ys, "amin", float(h)) / h, (extreme(ys, "amax", -1.0) + 1) / h
    frac = area / (h * w)
    fill = frac / ((x1 - x0) * (y1 - y0)).clamp_min(1e-6)
    return torch.stack([frac, torch.log(frac) / 10, x0, y0, x1, y1, cx / w, cy / h, fill], 1)


def cell_fractions(labels: torch.Tensor, n: int, grid: int = GRID) -> torch.Tensor:
    """[n, grid, grid]: the fraction of each grid cell covered by region k (1..n) of a
    label map [H, W], by counting pixels (exact area resampling, O(H W))."""
    h, w = labels.shape
    rows = (torch.arange(h) * grid // h).view(h, 1)
    cols = (torch.arange(w) * grid // w).view(1, w)
    cell = (rows * grid + cols).flatten()
    counts = torch.bincount(labels.flatten() * grid * grid + cell,
                            minlength=(n + 1) * grid * grid).view(n + 1, grid * grid).float()
    per_cell = counts.sum(0).clamp_min(1.0)
    return (counts[1:] / per_cell).view(n, grid, grid)


def pool_descriptors(feats: list, labels: torch.Tensor, n: int,
                     rgb_grid: torch.Tensor) -> torch.Tensor:
    """Label-free descriptors [n, descriptor_dim] of the regions 1..n of a label map.

    ``feats``: the network's maps for this frame (each [C, h, w], h = G / 2^j, G the
    grid of the network's input size);
    ``labels`` long [H, W] at any resolution (0 = not a proposal); ``rgb_grid`` float
    [3, G, G] in [0, 1] (the frame area-resized to the grid). Groups: masked average of
    each feature map (each L2-normalised), colour mean and std, the square root of the
    joint colour histogram (unit norm), :func:`label_geometry`.
    """
    if n == 0:
        return torch.zeros(0, descriptor_dim([f.shape[0] for f in feats]))
    m = cell_fractions(labels, n, rgb_grid.shape[-1])
    pyramid = {m.shape[-1]: m}
    while min(pyramid) > min(f.shape[-1] for f in feats):
        low = pyramid[min(pyramid)]
        pyramid[low.shape[-1] // 2] = F.avg_pool2d(low[:, None], 2)[:, 0]
    groups = []
    for f in feats:
        ms = pyramid[f.shape[-1]].flatten(1)
        pooled = ms @ f.flatten(1).T / ms.sum(1, keepdim=True).clamp_min(1e-6)
        groups.append(F.normalize(pooled, dim=1))
    flat = m.flatten(1)
    wsum = flat.sum(1, keepdim=True).clamp_min(1e-6)
    pix = rgb_grid.flatten(1).T                                                   # [GG, 3]
    mean = flat @ pix / wsum
    std = (flat @ pix ** 2 / wsum - mean ** 2).clamp_min(0).sqrt()
    q = (pix * HIST_BINS).long().clamp(0, HIST_BINS - 1)
    bins = (q[:, 0] * HIST_BINS + q[:, 1]) * HIST_BINS + q[:, 2]
    onehot = F.one_hot(bins, HIST_BINS ** 3).float()
    hist = (flat @ onehot / wsum).sqrt()
    groups += [mean, std, hist, label_geometry(labels, n)]
    return torch.cat(groups, 1)


_LIFT: dict = {}


def feature_lift() -> torch.Tensor:
    """The [descriptor_dim, FEATURE_DIM] lift of the shipped network's descriptors
    (computed once)."""
    if "m" not in _LIFT:
        widths = ENCODER_WIDTHS + (DECODER_WIDTHS[-1],)
        _LIFT["m"] = orthonormal_lift(descriptor_dim(widths), FEATURE_DIM)
    return _LIFT["m"]


def feature_geometry(features: torch.Tensor) -> torch.Tensor:
    """[N, 9] label-free mask geometry (:func:`label_geometry`) read back from proposal
    features [N, 1024]: a feature is the orthonormal lift of its descriptor, whose last 9
    entries are the geometry, so ``features @ lift.T`` recovers it (up to float16
    rounding; an object encoder's embedding is added in directions the lift leaves
    free, so it reads back the same)."""
    desc = features.float() @ feature_lift().T
    return desc[..., -GEOMETRY_DIM:]
