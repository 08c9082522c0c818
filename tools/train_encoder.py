"""``ecl train encoder``: the object encoder (crops of instance views, contrast between
views of one instance; no class labels). Every flag is a field of
:class:`ecl_agent.object_encoder.EncoderConfig`, with its default stated there once.

    ecl train encoder --data runs/data --out runs/models/encoder [--steps 1500]
"""

from __future__ import annotations

from dataclasses import fields

from ecl_agent.object_encoder import EncoderConfig
from tools.config_flags import add_config_flags


def add_arguments(p) -> None:
    p.add_argument("--data", required=True, help="dataset root (holds the train split)")
    p.add_argument("--out", required=True, help="run directory (encoder.pt; resumes)")
    add_config_flags(p, EncoderConfig)
    p.add_argument("--threads", type=int, default=1,
                   help="torch threads (1: train all runs modules side by side)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def config_of(args) -> EncoderConfig:
    return EncoderConfig.from_dict({f.name: getattr(args, f.name) for f in fields(EncoderConfig)})


def run(args) -> dict:
    import torch
    from ecl_agent.object_encoder import train_encoder
    torch.set_num_threads(max(1, args.threads))
    return train_encoder(args.data, args.out, config_of(args), progress=not args.no_progress)
