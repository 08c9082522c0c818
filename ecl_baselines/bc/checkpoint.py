"""The policy's checkpoint: one file, ``<dir>/policy.pt``, written atomically and read
with ``torch.load(weights_only=True)``.

Contents: ``format`` (:data:`FORMAT`), ``version`` (:data:`VERSION`), ``arch``,
``config`` (:class:`~ecl_baselines.bc.config.BCConfig` as a dict), ``model`` (state
dict), ``optimizer`` (state dict), ``step`` (optimisation steps done), ``losses``
(recent means) and ``data`` (the demonstrations' identity). Anything else on load is
refused by :class:`CheckpointError`, which names the file and the problem.
"""

from __future__ import annotations

from pathlib import Path

from ecl_baselines.bc.config import ARCHS, BCConfig
from ecl_baselines.checkpoint_io import CheckpointError, read_payload, save_atomic

FORMAT = "ecl-bc-policy"
VERSION = 1
FILE = "policy.pt"


def checkpoint_path(model_dir: str | Path) -> Path:
    return Path(model_dir) / FILE


def save(model_dir: str | Path, payload: dict) -> Path:
    """Write ``payload`` (format and version added) to ``model_dir/policy.pt`` atomically."""
    return save_atomic(checkpoint_path(model_dir),
                       {**payload, "format": FORMAT, "version": VERSION})


def load(model_dir: str | Path) -> tuple[dict, BCConfig]:
    """The checkpoint in ``model_dir`` and its config; :class:`CheckpointError` if it is
    missing, unreadable, of another format or version, or of an unknown architecture."""
    path = checkpoint_path(model_dir)
    payload = read_payload(path, FORMAT, VERSION, "behaviour-cloning policy",
                           "`ecl train bc --data DATA --out MODELS`")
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
