"""``ecl train depth``: train the monocular depth network (self-supervised or supervised).

Example::

    python -m tools.train_depth --data runs/data/d160 --out runs/models/depth
    python -m tools.train_depth --data runs/data/d160 --out runs/models/depth_supervised --supervised

Rerunning with the same ``--out`` resumes from its checkpoint. Prints the final losses
and (unless ``--no-eval``) the valid_unseen depth metrics and the 1-thread inference time
at 300x300, as JSON (also written to ``<out>/eval.json``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ecl_agent.depth import DepthConfig
    d = DepthConfig()      # the defaults, stated once there
    p.add_argument("--data", type=Path, required=True, help="dataset root (e.g. runs/data/d160)")
    p.add_argument("--out", type=Path, required=True, help="run directory (holds depth.pt)")
    p.add_argument("--supervised", action="store_true", help="train on ground-truth depth")
    p.add_argument("--steps", type=int, default=d.steps,
                   help=f"optimiser steps (default {d.steps})")
    p.add_argument("--batch-size", type=int, default=d.batch_size,
                   help=f"batch size (default {d.batch_size})")
    p.add_argument("--seed", type=int, default=d.seed, help=f"random seed (default {d.seed})")
    p.add_argument("--pair-window", type=int, default=d.pair_window,
                   help=f"frames on each side searched for photometric sources (default "
                        f"{d.pair_window}; 1 = immediate neighbours, the recipe before "
                        "close-range targets)")
    p.add_argument("--split", default="train", help="split to train on")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--eval-split", default="valid_unseen",
                   help="split to evaluate on afterwards (test splits only when named)")
    p.add_argument("--eval-frames", type=int, default=300, help="frames to evaluate on")
    p.add_argument("--no-eval", action="store_true", help="skip evaluation and timing")
    p.add_argument("--bench-repeats", type=int, default=50,
                   help="predict() calls timed at 300x300 after training")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> dict:
    import torch
    from ecl_agent.depth import DepthModel, train_depth
    from ecl_agent.depth_eval import evaluate_depth, time_inference
    torch.set_num_threads(args.threads)
    result = {"train": train_depth(args.data, args.out, supervised=args.supervised,
                                   steps=args.steps, batch_size=args.batch_size, seed=args.seed,
                                   progress=not args.no_progress, split=args.split,
                                   pair_window=args.pair_window)}
    if not args.no_eval:
        model = DepthModel.load(args.out)
        result["eval"] = evaluate_depth(model, args.data, args.eval_split, args.eval_frames)
        result["eval"]["split"] = args.eval_split
        torch.set_num_threads(1)
        result["inference"] = time_inference(model, 300, 300, repeats=args.bench_repeats)
        (Path(args.out) / "eval.json").write_text(json.dumps(result, indent=1, sort_keys=True))
    return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.train_depth", description=__doc__.split("\n")[0])
    add_arguments(p)
    args = p.parse_args(argv)
    print(json.dumps(run(args), indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
