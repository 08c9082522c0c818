"""What every policy shares: the action indices (``START``, the "previous action" of the
first time step) and :class:`FrameEncoder`, the small CNN trained from scratch that turns
a frame into one vector and the spatial features the pointer head reads."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from ecl_baselines.bc.config import BCConfig
from ecl_sim.actions import ACTIONS

N_ACTIONS = len(ACTIONS)
START = N_ACTIONS  # the "previous action" of the first time step


def _conv(cin: int, cout: int, k: int, stride: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, k, stride, k // 2), nn.GroupNorm(8, cout),
                         nn.ReLU(inplace=True))


class FrameEncoder(nn.Module):
    """[N, 3, S, S] in [-1, 1] -> a vector per frame [N, d] and the skip features the
    pointer head reads (the input and strides 2, 4, 8)."""

    def __init__(self, cfg: BCConfig):
        super().__init__()
        w1, w2, w3, w4 = cfg.widths
        self.c1 = _conv(3, w1, 3, 2)
        self.c2 = _conv(w1, w2, 3, 2)
        self.c3 = _conv(w2, w3, 3, 2)
        self.c4 = _conv(w3, w4, 3, 2)
        side = cfg.image_size // 16
        self.embed = nn.Sequential(nn.Flatten(), nn.Linear(w4 * side * side, cfg.d_model),
                                   nn.LayerNorm(cfg.d_model))
        p = cfg.pointer_dim
        self.p0 = nn.Conv2d(3, p, 3, 1, 1)
        self.p1, self.p2, self.p3 = nn.Conv2d(w1, p, 1), nn.Conv2d(w2, p, 1), nn.Conv2d(w3, p, 1)
        self.p_out = nn.Conv2d(p, p, 1)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, tuple]:
        f1 = self.c1(x)
        f2 = self.c2(f1)
        f3 = self.c3(f2)
        vec = self.embed(self.c4(f3))
        return vec, (x, f1, f2, f3)

    def pointer_features(self, skips: tuple) -> torch.Tensor:
        """[K, pointer_dim, S, S] (one cell per input pixel) from the skips of K frames."""
        x, f1, f2, f3 = skips
        up = lambda t, like: F.interpolate(t, size=like.shape[-2:], mode="nearest")
        f = self.p2(f2) + up(self.p3(f3), f2)
        f = self.p1(f1) + up(f, f1)
        return self.p_out(F.relu(self.p0(x) + up(f, x)))
