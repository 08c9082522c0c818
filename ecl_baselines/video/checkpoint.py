"""The video model's checkpoint: one file, ``<dir>/video.pt``, written atomically and
read with ``torch.load(weights_only=True)``.

Contents: ``format`` (:data:`FORMAT`), ``version`` (:data:`VERSION`), ``arch``,
``config`` (:class:`~ecl_baselines.video.config.VideoConfig` as a dict), ``question_dim``,
``encoder`` (the sentence encoder's name), ``model`` and ``optimizer`` (state dicts),
``step`` and ``losses``. Anything else on load is refused by :class:`CheckpointError`,
which names the file and the problem.
"""

from __future__ import annotations

from pathlib import Path

from ecl_baselines.checkpoint_io import CheckpointError, read_payload, save_atomic
from ecl_baselines.video.config import VideoConfig
from ecl_baselines.video.model import ARCH

FORMAT = "ecl-video-qa"
VERSION = 1
FILE = "video.pt"
REQUIRED = ("config", "model", "step", "question_dim", "encoder")


def checkpoint_path(model_dir: str | Path) -> Path:
    return Path(model_dir) / FILE


def save(model_dir: str | Path, payload: dict) -> Path:
    """Write ``payload`` (format, version and arch added) to ``model_dir/video.pt``
    atomically."""
    return save_atomic(checkpoint_path(model_dir),
                       {**payload, "format": FORMAT, "version": VERSION, "arch": ARCH})


def load(model_dir: str | Path) -> tuple[dict, VideoConfig]:
    """The checkpoint in ``model_dir`` and its config; :class:`CheckpointError` if it is
    missing, unreadable, of another format, version or architecture, or incomplete."""
    path = checkpoint_path(model_dir)
    payload = read_payload(path, FORMAT, VERSION, "video QA model",
                           "`ecl train video --out MODELS`")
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
