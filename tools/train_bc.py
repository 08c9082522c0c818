"""``ecl train bc``: the behaviour-cloning baselines (``--arch et``: E.T.-style;
``--arch seq2seq``: ALFRED's Seq2Seq) on demonstrations. Every flag but ``--data``,
``--out``, ``--limit``, ``--threads`` and ``--no-progress`` is a field of
:class:`ecl_baselines.bc.config.BCConfig`, with its default stated there once.

    ecl train bc --data runs/data --out runs/models [--arch et|seq2seq] [--steps 3000]

The policy goes to ``OUT/bc_<arch>/policy.pt`` (rerunning resumes from it), where
``ecl evaluate --agent bc-<arch> --models OUT`` finds it.
"""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

from ecl_baselines.bc.config import BCConfig
from tools.config_flags import add_config_flags


def model_dir(models: str | Path, arch: str) -> Path:
    """Where the policy of ``arch`` lives in a models directory."""
    return Path(models) / f"bc_{arch}"


def add_arguments(p) -> None:
    p.add_argument("--data", required=True, help="dataset root (holds the train split)")
    p.add_argument("--out", required=True,
                   help="models directory (the policy goes to OUT/bc_<arch>; resumes)")
    add_config_flags(p, BCConfig)
    p.add_argument("--limit", type=int, default=None,
                   help="train on the first N demonstrations only")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    # where `ecl train`'s provenance record goes: the policy's own directory
    p.set_defaults(module_dir=lambda a: model_dir(a.out, a.arch))


def config_of(args) -> BCConfig:
    return BCConfig.from_dict({f.name: getattr(args, f.name) for f in fields(BCConfig)})


def run(args) -> dict:
    import torch
    from ecl_baselines.bc.train import train_bc
    torch.set_num_threads(max(1, args.threads))
    return train_bc(args.data, model_dir(args.out, args.arch), config_of(args),
                    progress=not args.no_progress, limit=args.limit)
