"""``ecl train depth|proposals|concepts|parser|prior|all``: train the ECL modules.

Each module trains into its own run directory, resumably (rerunning continues from the
last checkpoint). ``all`` trains every module of a models directory in dependency
order on small defaults (the ``make demo`` budget): parser, depth (self-supervised),
depth_supervised, proposals, concepts, prior.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from tools.commands import add_command

# Steps of `ecl train all`: small enough for `make demo` (about 30 minutes, all included).
DEMO_STEPS = {"parser": 300, "depth": 400, "depth_supervised": 300, "proposals": 800,
              "concepts": 500}


def _modules() -> dict:
    """name -> (help, add_arguments, run) of every trainable module."""
    from tools import parse_cmd, train_depth, train_perception
    return {
        "depth": ("monocular depth with uncertainty (self-supervised; --supervised for the "
                  "depth-label variant)", train_depth.add_arguments, train_depth.run),
        "proposals": ("class-agnostic proposals (instance masks only)",
                      train_perception.add_proposals_arguments, train_perception.run_proposals),
        "concepts": ("the concept learner (words <-> proposals)",
                     train_perception.add_concepts_arguments, train_perception.run_concepts),
        "parser": ("instruction -> task type and arguments", parse_cmd.add_train_arguments,
                   parse_cmd.run_train),
        "prior": ("the search priors (averaged demo maps; where hidden things were kept)",
                  add_prior_arguments,
                  run_prior),
    }


def add_prior_arguments(p) -> None:
    p.add_argument("--data", required=True)
    p.add_argument("--models", required=True, help="models directory with depth, proposals, "
                   "concepts (the prior is written to MODELS/prior)")
    p.add_argument("--trajectories", type=int, default=40)
    p.add_argument("--no-progress", action="store_true")


def add_all_arguments(p) -> None:
    p.add_argument("--data", required=True, help="dataset root with a train split")
    p.add_argument("--out", required=True, help="models directory")
    p.add_argument("--scale", type=float, default=1.0, help="multiply every module's steps")
    p.add_argument("--no-progress", action="store_true")


def add_arguments(train) -> None:
    sub = train.add_subparsers(dest="module", required=True)
    for name, (help_, add, run) in _modules().items():
        add_command(sub, name, help_, add, train=run)
    add_command(sub, "all", "every module into OUT/<module> (small defaults)",
                add_all_arguments, train=run_all)


def run_prior(args) -> dict:
    import torch
    from ecl_agent.registry import load_perception
    from ecl_agent.container_prior import container_prior_from_demonstrations
    from ecl_agent.search_prior import prior_from_demonstrations
    torch.set_num_threads(1)
    perception = load_perception("ecl", Path(args.models))
    prior = prior_from_demonstrations(args.data, perception, max_trajectories=args.trajectories,
                                      progress=not args.no_progress)
    path = prior.save(Path(args.models) / "prior")
    containers = container_prior_from_demonstrations(args.data)
    cpath = containers.save(Path(args.models) / "prior")
    return {"prior": str(path), "trajectories": prior.count, "container_prior": str(cpath),
            "container_pairs": sum(sum(v.values()) for v in containers.counts.values())}


def run_all(args) -> dict:
    """Train every module with the defaults of each command, scaled by ``--scale``."""
    out, data = Path(args.out), Path(args.data)
    quiet = args.no_progress
    steps = {k: max(1, int(v * args.scale)) for k, v in DEMO_STEPS.items()}
    summary: dict = {}
    modules = _modules()
    plan = [  # (name in the summary, module, argv)
        ("parser", "parser", ["--out", str(out / "parser"), "--steps", str(steps["parser"])]),
        # depth is evaluated by `ecl evaluate-perception`, not here: the data may hold
        # only the train split
        ("depth", "depth", ["--data", str(data), "--out", str(out / "depth"), "--no-eval",
                            "--steps", str(steps["depth"])]),
        ("depth_supervised", "depth", ["--data", str(data), "--out", str(out / "depth_supervised"),
                                       "--supervised", "--no-eval",
                                       "--steps", str(steps["depth_supervised"])]),
        ("proposals", "proposals", ["--data", str(data), "--out", str(out / "proposals"),
                                    "--steps", str(steps["proposals"])]),
        # the best-measured recipe (ecl_agent.concept_propagation), with metric cues from
        # the self-supervised depth just trained; `ecl train concepts` alone keeps the
        # paper's recipe as its default
        ("concepts", "concepts", ["--recipe", "propagated", "--data", str(data),
                                  "--out", str(out / "concepts"),
                                  "--proposals-dir", str(out / "proposals"),
                                  "--depth-dir", str(out / "depth"),
                                  "--steps", str(steps["concepts"])]),
        ("prior", "prior", ["--data", str(data), "--models", str(out), "--trajectories", "30"]),
    ]
    for k, (name, module, argv) in enumerate(plan, 1):
        print(f"== train {k}/{len(plan)}: {name}", flush=True)
        _, add, run = modules[module]
        p = argparse.ArgumentParser(prog=f"ecl train {module}")
        add(p)
        t0 = time.time()
        summary[name] = run(p.parse_args(argv + (["--no-progress"] if quiet else [])))
        summary[name + "_seconds"] = round(time.time() - t0, 1)
    (out / "train_all.json").write_text(json.dumps(summary, indent=1, sort_keys=True,
                                                   default=str) + "\n")
    return summary
