"""A compact encoder-decoder for monocular depth with a per-pixel uncertainty head.

Input: RGB float [B, 3, h, w] in [0, 1], h and w multiples of 32 (the network's
working resolution, 128 x 128 by default; :class:`ecl_agent.depth.DepthModel` resizes
any image to it and back). Encoder: five stride-2 stages (two 3x3 convs each,
channels 16, 24, 48, 96, 128). Decoder: nearest upsampling, skip concatenation, 3x3
convs. At each of the ``scales`` finest decoder levels (1/2, 1/4, 1/8 of the input by
default; up to 1/16) a 3x3 head gives two maps:

* ``disp``: sigmoid mapped to disparity in ``[1 / max_depth, 1 / min_depth]`` (1/m);
  depth = 1 / disp lies in ``[min_depth, max_depth]`` metres (0.1 .. 12 by default);
* ``log_sigma`` (smoothly >= ``log_sigma_min``): the log of a per-pixel scale (the
  photometric residual scale when trained self-supervised, the Laplace scale of the
  log-depth error when supervised).

Output dict: ``{"disp": [finest .. coarsest], "log_sigma": [same]}``, each entry
[B, 1, h / 2^(k+1), w / 2^(k+1)].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

IMAGE_MEAN = 0.45
IMAGE_STD = 0.225


@dataclass(frozen=True)
class NetConfig:
    encoder: tuple[int, ...] = (16, 24, 48, 96, 128)
    """Channels of the five stride-2 encoder stages."""
    decoder: tuple[int, ...] = (64, 48, 24, 16)
    """Channels of the decoder levels, coarse to fine (1/16 .. 1/2 resolution)."""
    norm: bool = True
    """Conv + BatchNorm + ReLU (zero padding) blocks; False: conv + ELU (reflect padding),
    which on 6 frames fits 10x slower (log-depth L1 0.29 vs 0.02 after 40 Adam steps)."""
    scales: int = 3
    """Output scales, finest first (1 .. len(decoder))."""
    min_depth: float = 0.1
    max_depth: float = 12.0
    init_depth: float = 2.5
    """Depth (m) the untrained network predicts: starting inside the working range keeps
    early warps valid (starting near min_depth lets points fall behind the source)."""
    log_sigma_bias: float = -3.0
    """Initial log sigma (photometric residuals start around e^-3 = 0.05)."""
    log_sigma_min: float = -6.0
    """Smooth lower bound of log sigma: the NLL r e^-s + s is unbounded below as r -> 0
    (textureless, exactly matched pixels), so s = min + softplus(raw - min)."""

    def __post_init__(self):
        if len(self.decoder) != len(self.encoder) - 1:
            raise ValueError(f"decoder: expected {len(self.encoder) - 1} levels for "
                             f"{len(self.encoder)} encoder stages, got {len(self.decoder)}")
        if not 1 <= self.scales <= len(self.decoder):
            raise ValueError(f"scales: expected 1..{len(self.decoder)}, got {self.scales}")
        if not 0 < self.min_depth < self.init_depth < self.max_depth:
            raise ValueError(f"depth range: need 0 < min_depth < init_depth < max_depth, got "
                             f"{self.min_depth}, {self.init_depth}, {self.max_depth}")


def conv(cin: int, cout: int, stride: int = 1, norm: bool = True) -> nn.Sequential:
    if norm:
        return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False),
                             nn.BatchNorm2d(cout), nn.ReLU(inplace=True))
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, padding_mode="reflect"),
                         nn.ELU(inplace=True))


class DepthNet(nn.Module):
    def __init__(self, cfg: NetConfig = NetConfig()):
        super().__init__()
        self.cfg = cfg
        enc, cin = [], 3
        for c in cfg.encoder:
            enc.append(nn.Sequential(conv(cin, c, 2, cfg.norm), conv(c, c, 1, cfg.norm)))
            cin = c
        self.encoder = nn.ModuleList(enc)
        skips = list(cfg.encoder[:-1])[::-1]  # 1/16 .. 1/2 resolution
        dec, up = [], []
        for c, skip in zip(cfg.decoder, skips):
            up.append(conv(cin, c, 1, cfg.norm))
            dec.append(conv(c + skip, c, 1, cfg.norm))
            cin = c
        self.up, self.decoder = nn.ModuleList(up), nn.ModuleList(dec)
        n = len(cfg.decoder)
        self.heads = nn.ModuleList(nn.Conv2d(cfg.decoder[n - 1 - k], 2, 3, 1, 1)
                                   for k in range(cfg.scales))
        lo, hi = 1.0 / cfg.max_depth, 1.0 / cfg.min_depth
        frac = (1.0 / cfg.init_depth - lo) / (hi - lo)
        for h in self.heads:  # default (Kaiming-uniform) weights, biases set
            h.bias.data[0] = math.log(frac / (1 - frac))
            h.bias.data[1] = cfg.log_sigma_bias

    def forward(self, rgb: torch.Tensor) -> dict:
        """``rgb`` [B, 3, h, w] in [0, 1] -> ``{"disp": [...], "log_sigma": [...]}``."""
        if rgb.ndim != 4 or rgb.shape[1] != 3:
            raise ValueError(f"rgb: expected [B, 3, h, w], got {tuple(rgb.shape)}")
        if rgb.shape[2] % 32 or rgb.shape[3] % 32:
            raise ValueError(f"rgb: h and w must be multiples of 32, got {tuple(rgb.shape[2:])}")
        x = (rgb - IMAGE_MEAN) / IMAGE_STD
        feats = []
        for stage in self.encoder:
            x = stage(x)
            feats.append(x)
        skips = feats[:-1][::-1]
        levels = []
        for up, dec, skip in zip(self.up, self.decoder, skips):
            x = F.interpolate(up(x), scale_factor=2.0, mode="nearest")
            x = dec(torch.cat([x, skip], 1))
            levels.append(x)
        levels = levels[::-1]  # finest first
        lo, hi = 1.0 / self.cfg.max_depth, 1.0 / self.cfg.min_depth
        disp, log_sigma = [], []
        for k, head in enumerate(self.heads):
            out = head(levels[k])
            disp.append(lo + (hi - lo) * torch.sigmoid(out[:, :1]))
            m = self.cfg.log_sigma_min
            log_sigma.append(m + F.softplus(out[:, 1:] - m))
        return {"disp": disp, "log_sigma": log_sigma}


def disp_to_depth(disp: torch.Tensor) -> torch.Tensor:
    """Disparity (1/m) -> z-depth (m)."""
    return 1.0 / disp
