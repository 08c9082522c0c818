"""The E.T.-style policy: a small CNN per frame, one causal transformer over the
instruction's tokens, the frames and the past actions, and two heads (the next action;
for an interaction, a pointer over a grid of cells of the current frame).

Sequence layout, per episode: ``L`` instruction tokens, then one token per time step
``t`` = the frame seen at ``t`` + the action taken before it (a start symbol at ``t = 0``)
+ a learned time position. Instruction tokens attend to one another only; time step ``t``
attends to every instruction token and to time steps ``0..t`` (causal). The output at
``t`` predicts the action taken from frame ``t``.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from ecl_baselines.bc.config import BCConfig
from ecl_baselines.bc.language import TOKEN_DIM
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


class ETPolicy(nn.Module):
    """See the module docstring. ``forward`` gives the transformer's output per time
    step; :meth:`action_logits` and :meth:`pointer_logits` read it."""

    def __init__(self, cfg: BCConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.frames = FrameEncoder(cfg)
        self.lang_proj = nn.Linear(TOKEN_DIM, d)
        self.lang_pos = nn.Embedding(cfg.max_tokens, d)
        self.act_emb = nn.Embedding(N_ACTIONS + 1, d)
        self.time_pos = nn.Embedding(cfg.max_frames, d)
        self.kind = nn.Embedding(2, d)  # 0: instruction token, 1: time step
        layer = nn.TransformerEncoderLayer(d, cfg.heads, cfg.ff_dim, cfg.dropout,
                                           batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)
        self.out_norm = nn.LayerNorm(d)
        self.action_head = nn.Linear(d, N_ACTIONS)
        self.query = nn.Linear(d, cfg.pointer_dim)

    @staticmethod
    def attention_mask(n_lang: int, n_time: int) -> torch.Tensor:
        """bool [L + T, L + T], True where attention is blocked."""
        n = n_lang + n_time
        blocked = torch.zeros(n, n, dtype=torch.bool)
        blocked[:n_lang, n_lang:] = True
        blocked[n_lang:, n_lang:] = torch.triu(torch.ones(n_time, n_time, dtype=torch.bool), 1)
        return blocked

    def forward(self, lang: torch.Tensor, lang_pad: torch.Tensor, frame_vecs: torch.Tensor,
                prev_actions: torch.Tensor, time_pad: torch.Tensor) -> torch.Tensor:
        """lang [B, L, 384], lang_pad [B, L] (True: padding), frame_vecs [B, T, d],
        prev_actions [B, T] (indices, START first), time_pad [B, T] -> [B, T, d]."""
        b, n_lang, _ = lang.shape
        n_time = frame_vecs.shape[1]
        if n_lang > self.cfg.max_tokens or n_time > self.cfg.max_frames:
            raise ValueError(f"sequence of {n_lang} tokens and {n_time} frames exceeds "
                             f"max_tokens {self.cfg.max_tokens} / max_frames "
                             f"{self.cfg.max_frames}")
        dev = lang.device
        words = (self.lang_proj(lang) + self.lang_pos(torch.arange(n_lang, device=dev))
                 + self.kind.weight[0])
        steps = (frame_vecs + self.act_emb(prev_actions)
                 + self.time_pos(torch.arange(n_time, device=dev)) + self.kind.weight[1])
        x = torch.cat([words, steps], 1)
        pad = torch.cat([lang_pad, time_pad], 1)
        y = self.transformer(x, mask=self.attention_mask(n_lang, n_time).to(dev),
                             src_key_padding_mask=pad)
        return self.out_norm(y[:, n_lang:])

    def action_logits(self, hidden: torch.Tensor) -> torch.Tensor:
        return self.action_head(hidden)

    def pointer_logits(self, hidden: torch.Tensor, pointer_feats: torch.Tensor) -> torch.Tensor:
        """hidden [K, d], pointer_feats [K, p, G, G] -> logits [K, G * G] over cells."""
        q = self.query(hidden)
        return torch.einsum("kp,kpn->kn", q, pointer_feats.flatten(2)) / q.shape[-1] ** 0.5


ARCHITECTURES = {"et": ETPolicy}


def build_policy(cfg: BCConfig) -> nn.Module:
    if cfg.arch not in ARCHITECTURES:
        raise ValueError(f"unknown architecture {cfg.arch!r}; expected one of "
                         f"{', '.join(ARCHITECTURES)}")
    return ARCHITECTURES[cfg.arch](cfg)
