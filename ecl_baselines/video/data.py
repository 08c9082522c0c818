"""What the video model reads: a clip of an exploration's frames and the questions'
sentence embeddings, the same way for training and answering.

Example:
    >>> import numpy as np
    >>> clip_indices(121, 4).tolist()
    [0, 40, 80, 120]
    >>> clip(np.zeros((10, 32, 32, 3), np.uint8), frames=3, size=16).shape
    torch.Size([3, 3, 16, 16])
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from ecl_sim.questions import COUNT_ANSWERS, EXIST_ANSWERS

KIND_INDEX = {"exist": 0, "count": 1}


def clip_indices(total: int, frames: int) -> np.ndarray:
    """``frames`` evenly spaced frame indices of ``total`` (first and last included)."""
    if total < 1:
        raise ValueError(f"an exploration needs frames, got {total}")
    return np.round(np.linspace(0, total - 1, int(frames))).astype(np.int64)


def clip(rgb: np.ndarray, frames: int, size: int) -> torch.Tensor:
    """uint8 [frames, 3, size, size]: the clip of RGB frames [T, H, W, 3], area-resized."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 4 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb: expected uint8 [T, H, W, 3], got {rgb.dtype} {rgb.shape}")
    x = torch.from_numpy(rgb[clip_indices(len(rgb), frames)]).permute(0, 3, 1, 2).float()
    x = F.interpolate(x, size=(int(size), int(size)), mode="area")
    return x.round().clamp(0, 255).to(torch.uint8)


def label(kind: str, answer: str) -> int:
    """The head's class index of an answer (exist: no / yes; count: 0 / 1 / 2 / 3+)."""
    table = EXIST_ANSWERS if kind == "exist" else COUNT_ANSWERS
    if kind not in KIND_INDEX or answer not in table:
        raise ValueError(f"answer {answer!r} is not one of a {kind!r} question's {table}")
    return table.index(answer)


def decode(kind: str, index: int) -> str:
    return (EXIST_ANSWERS if kind == "exist" else COUNT_ANSWERS)[int(index)]


class QuestionEmbedder:
    """Frozen MiniLM sentence embeddings (mean-pooled, normalised), memoised by text."""

    def __init__(self, encoder=None):
        from ecl_agent.language_model import load_encoder
        self.encoder = encoder or load_encoder()
        self._memo: dict[str, torch.Tensor] = {}

    @property
    def name(self) -> str:
        return self.encoder.name

    @property
    def width(self) -> int:
        return self.encoder.width

    def __call__(self, texts: list[str]) -> torch.Tensor:
        new = [t for t in dict.fromkeys(texts) if t not in self._memo]
        for i in range(0, len(new), 64):
            chunk = new[i:i + 64]
            for t, v in zip(chunk, self.encoder.embed(chunk)):
                self._memo[t] = v
        if not texts:
            return torch.zeros(0, self.width)
        return torch.stack([self._memo[t] for t in texts])
