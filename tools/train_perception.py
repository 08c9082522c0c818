"""CLI glue for training the perception models (``ecl train proposals|concepts``).

    python -m tools.train_perception proposals --data runs/data/d160 --out runs/models/proposals
    python -m tools.train_perception concepts --data runs/data/d160 \\
        --proposals-dir runs/models/proposals --out runs/models/concepts
    # the previous session's recipe (instance-mask proposals; anchored variant):
    python -m tools.train_perception concepts --data runs/data/d160 \\
        --proposals-dir runs/models/proposals --proposals oracle --objective ce \\
        --prior 1 --negatives 1 [--anchored] --steps 2000 --out runs/models/concepts_v2
    # the best-measured recipe: interaction-mask anchors propagated along instance ids
    # (+ self-training); --recipe paper (the default) is the paper's ablation path:
    python -m tools.train_perception concepts --recipe propagated --openings \\
        --data runs/data/d160 --proposals-dir runs/models/proposals \\
        --out runs/models/concepts_best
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
    p.add_argument("--steps", type=int, default=None,
                   help="optimisation steps (paper: default 1500; propagated: steps before "
                        "self-training, default 500)")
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
    p.add_argument("--batch-size", type=int, default=None,
                   help="frames per step (paper; default 32) or rows (propagated; 128)")
    p.add_argument("--anchored", action="store_true",
                   help="variant: anchor words with the demonstration's interaction masks")
    p.add_argument("--recipe", choices=["paper", "propagated"], default="paper",
                   help="paper: frame-level Hungarian matching of program words (and the "
                        "options above); propagated: interaction-mask anchors carried along "
                        "the instance id through the whole demonstration, cross-entropy, "
                        "self-training (uses --variant, --steps, --lr, --holdout, --seed)")
    g = p.add_argument_group("propagated recipe")
    g.add_argument("--stride", type=int, default=1,
                   help="every n-th frame of each demonstration is used")
    g.add_argument("--min-area", type=float, default=None,
                   help="smallest view trained on, image fraction (default 0.002)")
    g.add_argument("--balance", type=float, default=0.5,
                   help="class balance: rows drawn with weight count(word)**-balance")
    g.add_argument("--self-train", type=int, default=None,
                   help="self-training rounds on un-anchored instances (default 1)")
    g.add_argument("--self-train-steps", type=int, default=500,
                   help="steps per self-training round")
    g.add_argument("--self-train-threshold", type=float, default=None,
                   help="mean probability over an instance's views for a pseudo-word "
                        "(default 0.9)")
    g.add_argument("--openings", action=argparse.BooleanOptionalAction, default=None,
                   help="self-training: receptacles opened without a program word take "
                        "the most probable word the programs open (default on)")
    g.add_argument("--share-scenes", action="store_true",
                   help="pool anchors over the demonstrations of one scene (same ids)")
    g.add_argument("--holdout-scenes", action=argparse.BooleanOptionalAction, default=None,
                   help="hold out whole scenes for calibration (default on)")
    g.add_argument("--depth-dir", default=None,
                   help="trained depth run: features carry metric cues (size, height) from "
                        "its predicted depth; the agent must then use that depth too")
    p.add_argument("--encoder-dir", default=None,
                   help="trained object encoder run: its embedding joins the proposal features "
                        "(the agent then loads MODELS/encoder too)")
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    _add_seed_and_progress(p, "random seed")
    return p


PROPAGATED_DEFAULTS = {"steps": 500, "self_train": 1, "self_train_threshold": 0.9,
                       "min_area": 0.002, "batch_size": 128, "openings": True,
                       "holdout_scenes": True}


def run_propagated(args) -> dict:
    from ecl_agent import concept_propagation as cp

    def pick(name):
        v = getattr(args, name)
        return PROPAGATED_DEFAULTS[name] if v is None else v
    return cp.train_propagated(
        args.data, args.out, proposals_dir=args.proposals_dir, variant=args.variant,
        steps=pick("steps"), seed=args.seed, progress=not args.no_progress,
        batch_size=pick("batch_size"), lr=args.lr, holdout=args.holdout, stride=args.stride,
        min_area=pick("min_area"), balance=args.balance, self_train=pick("self_train"),
        self_train_steps=args.self_train_steps,
        self_train_threshold=pick("self_train_threshold"),
        language_model=args.language_model, openings=pick("openings"),
        share_scenes=args.share_scenes, holdout_scenes=pick("holdout_scenes"),
        depth_dir=args.depth_dir, encoder_dir=args.encoder_dir)


def run_concepts(args) -> dict:
    import torch
    from ecl_agent import concepts as cc
    torch.set_num_threads(getattr(args, "threads", None) or 1)
    if getattr(args, "recipe", "paper") == "propagated":
        return run_propagated(args)
    if getattr(args, "depth_dir", None):
        raise SystemExit("--depth-dir (metric cues) needs --recipe propagated")
    if getattr(args, "batch_size", None) is None:
        args.batch_size = 32
    if getattr(args, "steps", None) is None:
        args.steps = 1500
    samples = None
    if args.anchored:
        from ecl_agent.proposals import ProposalModel
        samples = cc.collect_samples(args.data, "train")
        cc.attach_anchors(samples, ProposalModel.load(args.proposals_dir, args.encoder_dir),
                          args.proposals,
                          progress=not args.no_progress)
    return cc.train_concepts(args.data, args.out, proposals_dir=args.proposals_dir,
                             variant=args.variant, proposals=args.proposals, steps=args.steps,
                             seed=args.seed, progress=not args.no_progress,
                             language_model=args.language_model, lr=args.lr,
                             warmup=args.warmup, objective=args.objective, prior=args.prior,
                             negatives=args.negatives, curriculum=args.curriculum,
                             holdout=args.holdout, batch_size=args.batch_size,
                             anchored=args.anchored, samples=samples,
                             encoder_dir=args.encoder_dir)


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
