"""The video model's checkpoint: one file, ``<dir>/video.pt``, written atomically and
read with ``torch.load(weights_only=True)``.

Contents: ``format`` (:data:`FORMAT`), ``version`` (:data:`VERSION`), ``arch``,
``config`` (:class:`~ecl_baselines.video.config.VideoConfig` as a dict), ``question_dim``,
``encoder`` (the sentence encoder's name), ``model`` and ``optimizer`` (state dicts),
``step`` and ``losses``. Anything else on load is refused by :class:`CheckpointError`,
which names the file and the problem.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from ecl_baselines.video.config import VideoConfig
from ecl_baselines.video.model import ARCH

FORMAT = "ecl-video-qa"
VERSION = 1
FILE = "video.pt"
REQUIRED = ("config", "model", "step", "question_dim", "encoder")


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable or not one this code can load."""

    def __init__(self, path: Path, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)


def checkpoint_path(model_dir: str | Path) -> Path:
    return Path(model_dir) / FILE


def save(model_dir: str | Path, payload: dict) -> Path:
    """Write ``payload`` (format, version and arch added) to ``model_dir/video.pt``
    atomically."""
    path = checkpoint_path(model_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    torch.save({**payload, "format": FORMAT, "version": VERSION, "arch": ARCH}, tmp)
    os.replace(tmp, path)
    return path


def load(model_dir: str | Path) -> tuple[dict, VideoConfig]:
    """The checkpoint in ``model_dir`` and its config; :class:`CheckpointError` if it is
    missing, unreadable, of another format, version or architecture, or incomplete."""
    path = checkpoint_path(model_dir)
    if not path.is_file():
        raise CheckpointError(path, "no such checkpoint; train one with "
                                    "`ecl train video --out MODELS`")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncated, not a torch file, or pickled code
        raise CheckpointError(path, f"not a readable checkpoint ({type(e).__name__}: "
                                    f"{str(e).splitlines()[0][:200] if str(e) else ''})"
                              ) from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        got = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(path, f"not a video QA model (format {got!r}, expected "
                                    f"{FORMAT!r})")
    if payload.get("version") != VERSION:
        raise CheckpointError(path, f"format version {payload.get('version')!r}; this code "
                                    f"reads version {VERSION}; retrain it")
    if payload.get("arch") != ARCH:
        raise CheckpointError(path, f"architecture {payload.get('arch')!r}; this code "
                                    f"builds {ARCH!r}")
    missing = [k for k in REQUIRED if k not in payload]
    if missing:
        raise CheckpointError(path, f"checkpoint lacks {', '.join(map(repr, missing))}")
    try:
        cfg = VideoConfig.from_dict(dict(payload["config"]))
    except (TypeError, ValueError) as e:
        raise CheckpointError(path, f"bad config ({e})") from None
    return payload, cfg
