"""CLI glue for training the perception models (``ecl train proposals|concepts``).

    python -m tools.train_perception proposals --data runs/data/d160 --out runs/models/proposals
    python -m tools.train_perception concepts --data runs/data/d160 \\
        --proposals-dir runs/models/proposals --out runs/models/concepts
    # the best-measured recipe (train on instance-mask proposals; anchored variant):
    python -m tools.train_perception concepts --data runs/data/d160 \\
        --proposals-dir runs/models/proposals --proposals oracle --objective ce \\
        --prior 1 --negatives 1 [--anchored] --steps 2000 --out runs/models/concepts_v2
"""

from __future__ import annotations

import argparse
import json
import sys


def _add_run_arguments(p: argparse.ArgumentParser, checkpoint: str) -> None:
    p.add_argument("--data", required=True, help="dataset root (holds the train split)")
    p.add_argument("--out", required=True, help=f"run directory ({checkpoint}; resumes)")


def _add_seed_and_progress(p: argparse.ArgumentParser, seed_help: str) -> None:
    p.add_argument("--seed", type=int, default=0, help=seed_help)
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def add_proposals_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    _add_run_arguments(p, "proposals.pt")
    p.add_argument("--steps", type=int, default=1500, help="optimisation steps")
    p.add_argument("--batch-size", type=int, default=16, help="frames per step")
    p.add_argument("--max-frames", type=int, default=8000,
                   help="frames decoded into memory (evenly spread)")
    p.add_argument("--frame-stride", type=int, default=2, help="use every n-th frame")
    _add_seed_and_progress(p, "random seed (batches, init)")
    return p


def run_proposals(args) -> dict:
    import torch
    from ecl_agent.proposals import train_proposals
    torch.set_num_threads(1)
    return train_proposals(args.data, args.out, steps=args.steps, batch_size=args.batch_size,
                           seed=args.seed, progress=not args.no_progress,
                           max_frames=args.max_frames, frame_stride=args.frame_stride)


def add_concepts_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    _add_run_arguments(p, "concepts.pt")
    p.add_argument("--proposals-dir", required=True, help="trained proposal run directory")
    p.add_argument("--variant", choices=["words", "learned"], default="words",
                   help="targets: language-model word embeddings or learned encodings")
    p.add_argument("--proposals", choices=["predicted", "oracle"], default="predicted",
                   help="train on the network's proposals or ground-truth instance masks")
    p.add_argument("--language-model", default="all-MiniLM-L6-v2",
                   help="encoder name for the word embeddings (e.g. bert-base-uncased)")
    p.add_argument("--steps", type=int, default=1500, help="optimisation steps")
    p.add_argument("--lr", type=float, default=5e-4, help="AdamW learning rate")
    p.add_argument("--warmup", type=float, default=0.0,
                   help="fraction of steps with uniform soft matching before Hungarian")
    p.add_argument("--objective", choices=["mse", "ce", "mil"], default="mse",
                   help="loss on matched pairs: MSE to the word (paper), cross-entropy "
                        "over concepts, or soft (EM-like) matching")
    p.add_argument("--prior", type=float, default=0.0,
                   help="weight of the large-and-central proposal prior in the matching")
    p.add_argument("--negatives", type=float, default=0.0,
                   help="weight pushing unmatched proposals off the frame's words (ce, mil)")
    p.add_argument("--curriculum", type=float, default=0.0,
                   help="fraction of steps drawing single-word frames only")
    p.add_argument("--holdout", type=float, default=0.1,
                   help="fraction of trajectories held out to calibrate probabilities")
    p.add_argument("--batch-size", type=int, default=32, help="frames per step")
    p.add_argument("--anchored", action="store_true",
                   help="variant: anchor words with the demonstration's interaction masks")
    _add_seed_and_progress(p, "random seed")
    return p


def run_concepts(args) -> dict:
    import torch
    from ecl_agent import concepts as cc
    torch.set_num_threads(1)
    samples = None
    if args.anchored:
        from ecl_agent.proposals import ProposalModel
        samples = cc.collect_samples(args.data, "train")
        cc.attach_anchors(samples, ProposalModel.load(args.proposals_dir), args.proposals,
                          progress=not args.no_progress)
    return cc.train_concepts(args.data, args.out, proposals_dir=args.proposals_dir,
                             variant=args.variant, proposals=args.proposals, steps=args.steps,
                             seed=args.seed, progress=not args.no_progress,
                             language_model=args.language_model, lr=args.lr,
                             warmup=args.warmup, objective=args.objective, prior=args.prior,
                             negatives=args.negatives, curriculum=args.curriculum,
                             holdout=args.holdout, batch_size=args.batch_size,
                             anchored=args.anchored, samples=samples)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.train_perception",
                                     description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="model", required=True)
    add_proposals_arguments(sub.add_parser("proposals", help="class-agnostic proposals"))
    add_concepts_arguments(sub.add_parser("concepts", help="the concept learner"))
    args = parser.parse_args(argv)
    summary = run_proposals(args) if args.model == "proposals" else run_concepts(args)
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
