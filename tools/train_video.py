"""``ecl train video``: the supervised video QA baseline (C3D-style) of the concept
reasoning benchmark. Every flag but ``--out``, ``--cache``, ``--threads`` and
``--no-progress`` is a field of :class:`ecl_baselines.video.config.VideoConfig`, with
its default stated there once.

    ecl train video --out runs/models [--cache runs/reason/frames] [--steps 1500]

It records the train scenes' fixed explorations (once, under ``--cache``), asks the
simulator's questions of them, and writes ``OUT/video/video.pt`` (rerunning resumes),
where ``ecl evaluate-reasoning --models OUT`` finds it. Supervised: it learns from the
simulator's answers.
"""

from __future__ import annotations

from pathlib import Path

from ecl_baselines.video.config import VideoConfig
from tools.config_flags import add_config_flags, config_of

DEFAULT_FRAMES = "runs/reason/frames"


def model_dir(models: str | Path) -> Path:
    return Path(models) / "video"


def add_arguments(p) -> None:
    p.add_argument("--out", required=True, help="models directory (the model goes to "
                   "OUT/video; resumes)")
    p.add_argument("--cache", default=DEFAULT_FRAMES,
                   help=f"exploration cache shared with evaluate-reasoning (default "
                        f"{DEFAULT_FRAMES})")
    add_config_flags(p, VideoConfig)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument("--no-progress", action="store_true", help="hide progress lines")
    p.set_defaults(module_dir=lambda a: model_dir(a.out))


def run(args) -> dict:
    import torch
    from ecl_baselines.video.train import train_video
    torch.set_num_threads(max(1, args.threads))
    return train_video(args.cache, model_dir(args.out), config_of(VideoConfig, args),
                       progress=not args.no_progress)
