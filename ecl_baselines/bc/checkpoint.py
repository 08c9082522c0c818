"""The policy's checkpoint: one file, ``<dir>/policy.pt``, written atomically and read
with ``torch.load(weights_only=True)``.

Contents: ``format`` (:data:`FORMAT`), ``version`` (:data:`VERSION`), ``arch``,
``config`` (:class:`~ecl_baselines.bc.config.BCConfig` as a dict), ``model`` (state
dict), ``optimizer`` (state dict), ``step`` (optimisation steps done), ``losses``
(recent means) and ``data`` (the demonstrations' identity). Anything else on load is
refused by :class:`CheckpointError`, which names the file and the problem.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from ecl_baselines.bc.config import ARCHS, BCConfig

FORMAT = "ecl-bc-policy"
VERSION = 1
FILE = "policy.pt"


class CheckpointError(ValueError):
    """A checkpoint that is missing, unreadable or not one this code can load."""

    def __init__(self, path: Path, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)


def checkpoint_path(model_dir: str | Path) -> Path:
    return Path(model_dir) / FILE


def save(model_dir: str | Path, payload: dict) -> Path:
    """Write ``payload`` (format and version added) to ``model_dir/policy.pt`` atomically."""
    path = checkpoint_path(model_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    torch.save({**payload, "format": FORMAT, "version": VERSION}, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def load(model_dir: str | Path) -> tuple[dict, BCConfig]:
    """The checkpoint in ``model_dir`` and its config; :class:`CheckpointError` if it is
    missing, unreadable, of another format or version, or of an unknown architecture."""
    path = checkpoint_path(model_dir)
    if not path.is_file():
        raise CheckpointError(path, "no such checkpoint; train one with "
                                    "`ecl train bc --data DATA --out MODELS`")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncated, not a torch file, or pickled code
        raise CheckpointError(path, f"not a readable checkpoint ({type(e).__name__}: "
                                    f"{str(e).splitlines()[0][:200]})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        got = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(path, f"not a behaviour-cloning policy (format {got!r}, "
                                    f"expected {FORMAT!r})")
    if payload.get("version") != VERSION:
        raise CheckpointError(path, f"format version {payload.get('version')!r}; this code "
                                    f"reads version {VERSION}; retrain it")
    arch = payload.get("arch")
    if arch not in ARCHS:
        raise CheckpointError(path, f"unknown architecture {arch!r}; this code knows "
                                    f"{', '.join(ARCHS)}")
    for key in ("config", "model", "step"):
        if key not in payload:
            raise CheckpointError(path, f"checkpoint lacks {key!r}")
    try:
        cfg = BCConfig.from_dict(dict(payload["config"]))
    except (TypeError, ValueError) as e:
        raise CheckpointError(path, f"bad config ({e})") from None
    if cfg.arch != arch:
        raise CheckpointError(path, f"arch {arch!r} but its config says {cfg.arch!r}")
    return payload, cfg


def load_policy(model_dir: str | Path):
    """``(policy in eval mode, config, step)`` from ``model_dir``."""
    from ecl_baselines.bc.model import build_policy
    payload, cfg = load(model_dir)
    model = build_policy(cfg)
    try:
        model.load_state_dict(payload["model"])
    except (RuntimeError, KeyError, TypeError) as e:
        raise CheckpointError(checkpoint_path(model_dir),
                              f"weights do not fit the {cfg.arch} architecture "
                              f"({str(e).splitlines()[0][:200]})") from None
    model.eval()
    return model, cfg, int(payload["step"])
