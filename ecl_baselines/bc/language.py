"""The instruction as the policy reads it: the goal, then the step-by-step instructions,
through the bundled MiniLM (:mod:`ecl_agent.language_model`), frozen. The policy attends
over the last hidden state of every token (not a pooled sentence vector)."""

from __future__ import annotations

import numpy as np
import torch

TOKEN_DIM = 384  # all-MiniLM-L6-v2's hidden size


def instruction_text(goal: str, steps) -> str:
    """One string: the goal, then each step instruction, space separated."""
    parts = [str(goal).strip()] + [str(s).strip() for s in steps]
    return " ".join(p for p in parts if p)


class InstructionTokens:
    """Frozen MiniLM token states of instructions (loaded once, sha256-checked)."""

    def __init__(self, max_tokens: int, name: str | None = None):
        from ecl_agent.language_model import DEFAULT_MODEL, load_encoder
        self.encoder = load_encoder(name or DEFAULT_MODEL)
        self.max_tokens = int(max_tokens)
        if self.encoder.width != TOKEN_DIM:
            raise ValueError(f"language model {self.encoder.name}: hidden size "
                             f"{self.encoder.width}, the policy expects {TOKEN_DIM}")

    @torch.no_grad()
    def states(self, texts: list[str], batch: int = 16) -> list[np.ndarray]:
        """float32 [tokens, 384] per text (its real tokens, padding removed)."""
        out = []
        for k in range(0, len(texts), batch):
            enc = self.encoder.tokenize(texts[k:k + batch], max_length=self.max_tokens)
            hidden = self.encoder.model(input_ids=enc["input_ids"],
                                        attention_mask=enc["attention_mask"]).last_hidden_state
            for h, m in zip(hidden, enc["attention_mask"]):
                out.append(h[m.bool()].float().numpy().copy())
        return out
