"""The policies: a small CNN per frame (:class:`FrameEncoder`, shared by both) and either
the E.T.-style causal transformer (:class:`ETPolicy`, ``et``) or ALFRED's Seq2Seq
(:class:`Seq2SeqPolicy`, ``seq2seq``, in :mod:`.seq2seq`); two heads each (the next
action; for an interaction, a pointer over a grid of cells of the current frame).

Every policy has one interface, which training, the agent and the checkpoint share:
``forward(lang, lang_pad, frame_vecs, prev_actions, time_pad) -> [B, T, d]``,
``action_logits(hidden)``, ``pointer_logits(hidden, pointer_feats)`` and ``.frames``
(its :class:`FrameEncoder`); a policy with a progress monitor also has
``progress(hidden) -> [B, T]`` in (0, 1).

E.T.'s sequence layout, per episode: ``L`` instruction tokens, then one token per time step
``t`` = the frame seen at ``t`` + the action taken before it (a start symbol at ``t = 0``)
+ a learned time position. Instruction tokens attend to one another only; time step ``t``
attends to every instruction token and to time steps ``0..t`` (causal). The output at
``t`` predicts the action taken from frame ``t``.
"""

from __future__ import annotations

import torch
from torch import nn

from ecl_baselines.bc.config import BCConfig
from ecl_baselines.bc.frame_encoder import N_ACTIONS, START, FrameEncoder
from ecl_baselines.bc.language import TOKEN_DIM
from ecl_baselines.bc.seq2seq import Seq2SeqPolicy

__all__ = ["ARCHITECTURES", "ETPolicy", "FrameEncoder", "N_ACTIONS", "START",
           "Seq2SeqPolicy", "build_policy"]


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


ARCHITECTURES = {"et": ETPolicy, "seq2seq": Seq2SeqPolicy}


def build_policy(cfg: BCConfig) -> nn.Module:
    if cfg.arch not in ARCHITECTURES:
        raise ValueError(f"unknown architecture {cfg.arch!r}; expected one of "
                         f"{', '.join(ARCHITECTURES)}")
    return ARCHITECTURES[cfg.arch](cfg)
