"""Checkpoints: written atomically, read back safely (tensors and plain data only).

A checkpoint is one file holding ``{"model": state_dict, "optimizer": state_dict,
"step": int, "config": dict, ...}``. It is saved with ``torch.save`` to a temporary
file that is then renamed over the target, so a kill never leaves a half-written
checkpoint; it is loaded with ``torch.load(weights_only=True)``, which refuses
pickled code. Errors name the file.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch


class CheckpointError(RuntimeError):
    def __init__(self, path: Path, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)


def save(path: str | Path, payload: dict) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def load(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, "no such checkpoint")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncated, not a torch file, or holds code
        raise CheckpointError(path, f"not a readable checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(payload, dict) or "model" not in payload:
        raise CheckpointError(path, "checkpoint lacks a 'model' entry")
    return payload


def latest(run_dir: str | Path, name: str) -> dict | None:
    """The checkpoint ``run_dir/name.pt`` if it exists (for resuming), else None."""
    path = Path(run_dir) / f"{name}.pt"
    return load(path) if path.exists() else None
