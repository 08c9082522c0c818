"""What the baselines' checkpoints share: :class:`CheckpointError`, the atomic write, and
reading a payload back with its format and version checked (each baseline then checks
its own architecture and contents)."""

from __future__ import annotations

import os
from pathlib import Path

import torch


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable or not one this code can load."""

    def __init__(self, path: Path, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)


def save_atomic(path: Path, payload: dict) -> Path:
    """Write ``payload`` to ``path`` through a temporary file, synced, then renamed: a
    kill never leaves a half-written checkpoint."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    torch.save(payload, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def read_payload(path: Path, fmt: str, version: int, what: str, train_hint: str) -> dict:
    """The payload at ``path``; :class:`CheckpointError` when the file is missing (with
    ``train_hint``, how to make one), unreadable, not of format ``fmt`` (``what`` names
    the kind expected) or of another ``version``."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(path, f"no such checkpoint; train one with {train_hint}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncated, not a torch file, or pickled code
        first = str(e).splitlines()[0][:200] if str(e) else ""
        raise CheckpointError(path, f"not a readable checkpoint ({type(e).__name__}: "
                                    f"{first})") from None
    if not isinstance(payload, dict) or payload.get("format") != fmt:
        got = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(path, f"not a {what} (format {got!r}, expected {fmt!r})")
    if payload.get("version") != version:
        raise CheckpointError(path, f"format version {payload.get('version')!r}; this code "
                                    f"reads version {version}; retrain it")
    return payload
