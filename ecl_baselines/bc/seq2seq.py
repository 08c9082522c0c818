"""ALFRED's Seq2Seq baseline (Shridhar et al., CVPR 2020), in small: the instruction's
frozen MiniLM token states through a bidirectional LSTM; an LSTM decoder stepping over
time whose input at step ``t`` is the frame vector (the shared :class:`FrameEncoder`,
trained from scratch), the embedding of the action taken before ``t`` (``START`` at
``t = 0``) and an attention read of the encoded instruction with the previous hidden
state as the query. Heads: the next action, the pointer over the frame's cells (as E.T.'s)
and ALFRED's progress monitor (``t / T``, sigmoid, trained by MSE).

Simplified relative to ALFRED's model: frames are 64-px images through a small CNN
trained from scratch, not frozen ResNet-18 conv features; the instruction is MiniLM's
token states (frozen), not word embeddings learned with the model; there is no subgoal
monitor (only the progress monitor), no mask decoder (the pointer picks a cell, and the
agent's mask is its colour region) and the action head is one linear layer, not the
model's separate decoders. Training runs the decoder over windows of at most
``max_frames`` steps; the agent steps it once per frame over the whole episode, as
ALFRED's evaluation does (:meth:`Seq2SeqPolicy.step`, constant cost per step).
"""

from __future__ import annotations

import torch
from torch import nn

from ecl_baselines.bc.config import BCConfig
from ecl_baselines.bc.frame_encoder import N_ACTIONS, FrameEncoder
from ecl_baselines.bc.language import TOKEN_DIM


class Seq2SeqPolicy(nn.Module):
    """See the module docstring; same interface as :class:`~ecl_baselines.bc.model.ETPolicy`
    plus :meth:`progress`."""

    def __init__(self, cfg: BCConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.d_model
        self.frames = FrameEncoder(cfg)
        self.lang_proj = nn.Linear(TOKEN_DIM, d)
        self.encoder = nn.LSTM(d, d // 2, batch_first=True, bidirectional=True)
        self.init_h = nn.Linear(d, d)
        self.act_emb = nn.Embedding(N_ACTIONS + 1, d)
        self.attn_query = nn.Linear(d, d)
        self.decoder = nn.LSTMCell(3 * d, d)
        self.drop = nn.Dropout(cfg.dropout)
        self.out = nn.Sequential(nn.Linear(4 * d, d), nn.LayerNorm(d))
        self.action_head = nn.Linear(d, N_ACTIONS)
        self.query = nn.Linear(d, cfg.pointer_dim)
        self.progress_head = nn.Linear(d, 1)

    def encode(self, lang: torch.Tensor, lang_pad: torch.Tensor) -> torch.Tensor:
        """[B, L, 384] token states (right-padded) -> [B, L, d] BiLSTM states."""
        x = self.drop(self.lang_proj(lang))
        lengths = (~lang_pad).sum(1).clamp(min=1).cpu()
        packed = nn.utils.rnn.pack_padded_sequence(x, lengths, batch_first=True,
                                                   enforce_sorted=False)
        y, _ = self.encoder(packed)
        y, _ = nn.utils.rnn.pad_packed_sequence(y, batch_first=True, total_length=x.shape[1])
        return y

    def attend(self, h: torch.Tensor, enc: torch.Tensor, lang_pad: torch.Tensor) -> torch.Tensor:
        """Attention read of ``enc`` [B, L, d] with query ``h`` [B, d] -> [B, d]."""
        scores = torch.einsum("bd,bld->bl", self.attn_query(h), enc) / enc.shape[-1] ** 0.5
        weights = scores.masked_fill(lang_pad, float("-inf")).softmax(-1)
        return torch.einsum("bl,bld->bd", weights, enc)

    def forward(self, lang: torch.Tensor, lang_pad: torch.Tensor, frame_vecs: torch.Tensor,
                prev_actions: torch.Tensor, time_pad: torch.Tensor) -> torch.Tensor:
        """lang [B, L, 384], lang_pad [B, L] (True: padding), frame_vecs [B, T, d],
        prev_actions [B, T] (indices, START first), time_pad [B, T] (right padding)
        -> [B, T, d]. Padded steps come after the real ones, so they change nothing."""
        n_lang, n_time = lang.shape[1], frame_vecs.shape[1]
        if n_lang > self.cfg.max_tokens or n_time > self.cfg.max_frames:
            raise ValueError(f"sequence of {n_lang} tokens and {n_time} frames exceeds "
                             f"max_tokens {self.cfg.max_tokens} / max_frames "
                             f"{self.cfg.max_frames}")
        state = self.start(lang, lang_pad)
        outs = []
        for t in range(n_time):
            out, state = self.step(state, frame_vecs[:, t], prev_actions[:, t])
            outs.append(out)
        return torch.stack(outs, 1)

    def start(self, lang: torch.Tensor, lang_pad: torch.Tensor) -> dict:
        """The decoder's state before the first step: the encoded instruction, the hidden
        state from its mean (through a tanh layer), a zero cell state."""
        enc = self.encode(lang, lang_pad)
        real = (~lang_pad).unsqueeze(-1).float()
        pooled = (enc * real).sum(1) / real.sum(1).clamp(min=1)
        h = torch.tanh(self.init_h(pooled))
        return {"enc": enc, "lang_pad": lang_pad, "h": h, "c": torch.zeros_like(h)}

    def step(self, state: dict, frame_vec: torch.Tensor,
             prev_action: torch.Tensor) -> tuple[torch.Tensor, dict]:
        """One decoder step: frame_vec [B, d], prev_action [B] -> (output [B, d], the next
        state). ``forward`` is :meth:`start` then this at every step; the agent calls it
        once per frame."""
        x = self.drop(torch.cat([frame_vec, self.act_emb(prev_action)], -1))
        ctx = self.attend(state["h"], state["enc"], state["lang_pad"])
        h, c = self.decoder(torch.cat([x, ctx], -1), (state["h"], state["c"]))
        out = self.out(torch.cat([self.drop(h), ctx, x], -1))
        return out, {**state, "h": h, "c": c}

    def action_logits(self, hidden: torch.Tensor) -> torch.Tensor:
        return self.action_head(hidden)

    def pointer_logits(self, hidden: torch.Tensor, pointer_feats: torch.Tensor) -> torch.Tensor:
        """hidden [K, d], pointer_feats [K, p, G, G] -> logits [K, G * G] over cells."""
        q = self.query(hidden)
        return torch.einsum("kp,kpn->kn", q, pointer_feats.flatten(2)) / q.shape[-1] ** 0.5

    def progress(self, hidden: torch.Tensor) -> torch.Tensor:
        """The progress monitor: the predicted share of the episode done, [..., d] -> [...]."""
        return torch.sigmoid(self.progress_head(hidden)).squeeze(-1)
