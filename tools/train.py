"""``ecl train depth|proposals|concepts|parser|prior|all``: train the ECL modules.

Each module trains into its own run directory, resumably (rerunning continues from the
last checkpoint). ``all`` trains every module of a models directory in dependency
order on small defaults (the ``make demo`` budget): parser, depth (self-supervised),
depth_supervised, proposals, concepts, prior.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import time
from pathlib import Path

from ecl_sim.files import write_text_atomic
from tools.commands import add_command
from tools.config_flags import flag, to_argv

# Steps of `ecl train all`. demo: small enough for `make demo` (minutes). paper: the
# budgets behind the headline figures, each chosen on valid_unseen: depth and proposals
# 6000 steps (the 1800-step depth measured AbsRel 0.44 against 0.32, the 2000-step
# proposals 55 % grounding against 59 %), the parser 1500 (exact match on generated
# phrasings 91.2 % against 88.6 % at 450), concepts at the command's default (2000
# steps measured 53.6 % grounding against 55.8 %).
# The object encoder (crops; contrast between views plus program words along the instance
# id) adds to the propagated recipe's features; the paper's recipe (concepts_paper, agent
# ecl-paper-recipe) trains beside it on pooled features, the propagated recipe with the
# geometric tracker (concepts_geometric, agent ecl-geometric) on the same features as the
# shipped one, and the end-to-end baseline (bc,
# agent bc-et) on the same demonstrations, at the paper budget only.
DEMO_STEPS = {"parser": 300, "depth": 400, "depth_supervised": 300, "proposals": 800,
              "encoder": 300, "concepts": 500}
PAPER_STEPS = {"parser": 1500, "depth": 6000, "depth_supervised": 6000, "proposals": 6000,
               "encoder": 1500, "concepts": 500, "concepts_paper": 1500,
               "concepts_geometric": 500, "bc": 2400, "bc_seq2seq": 2400,
               "search_policy": 1200}
BUDGETS = {"demo": DEMO_STEPS, "paper": PAPER_STEPS}


def _modules() -> dict:
    """name -> (help, add_arguments, run) of every trainable module."""
    from tools import (parse_cmd, train_bc, train_depth, train_encoder, train_perception,
                       train_search_policy)
    from tools import train_video
    return {
        "depth": ("monocular depth with uncertainty (self-supervised; --supervised for the "
                  "depth-label variant)", train_depth.add_arguments, train_depth.run),
        "proposals": ("class-agnostic proposals (instance masks only)",
                      train_perception.add_proposals_arguments, train_perception.run_proposals),
        "encoder": ("the object encoder (crops of instance views, no class labels)",
                    train_encoder.add_arguments, train_encoder.run),
        "concepts": ("the concept learner (words <-> proposals)",
                     train_perception.add_concepts_arguments, train_perception.run_concepts),
        "parser": ("instruction -> task type and arguments", parse_cmd.add_train_arguments,
                   parse_cmd.run_train),
        "prior": ("the search priors (averaged demo maps; where hidden things were kept)",
                  add_prior_arguments,
                  run_prior),
        "bc": ("the behaviour-cloning baseline (E.T.-style) into OUT/bc_<arch>",
               train_bc.add_arguments, train_bc.run),
        "search-policy": ("the learned search policy (ground-truth maps of train scenes)",
                          train_search_policy.add_arguments, train_search_policy.run),
        "video": ("the supervised video QA baseline (concept reasoning) into OUT/video",
                  train_video.add_arguments, train_video.run),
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
    p.add_argument("--budget", choices=sorted(BUDGETS), default="demo",
                   help="steps per module: demo (minutes) or paper (the headline figures)")
    p.add_argument("--scale", type=float, default=1.0, help="multiply every module's steps")
    p.add_argument("--workers", type=int, default=1,
                   help="modules trained side by side, each in its own process")
    p.add_argument("--no-progress", action="store_true")


def add_arguments(train) -> None:
    sub = train.add_subparsers(dest="module", required=True)
    for name, (help_, add, run) in _modules().items():
        add_command(sub, name, help_, add, train=with_provenance(run, reads_data=name != "parser"))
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


def _paths(**paths) -> list[str]:
    return [a for name, value in paths.items() for a in (flag(name), str(value))]


def _plan(data: Path, out: Path, steps: dict) -> list[tuple[str, str, list[str], tuple]]:
    """(name in the summary, module, argv, the names it waits for), in priority order.
    Each module's settings are fields of its config (by name, :func:`module_settings`);
    every other setting keeps the default its config states."""
    s = module_settings(steps)
    plan = [
        # depth is evaluated by `ecl evaluate-perception`, not here: the data may hold
        # only the train split
        ("depth", "depth", _paths(data=data, out=out / "depth") + ["--no-eval"]
         + to_argv(s["depth"]), ()),
        ("proposals", "proposals", _paths(data=data, out=out / "proposals")
         + to_argv(s["proposals"]), ()),
        ("encoder", "encoder", _paths(data=data, out=out / "encoder") + to_argv(s["encoder"]),
         ()),
        # the best-measured recipe (ecl_agent.concept_recipe_propagated), with metric cues
        # from the self-supervised depth just trained; `ecl train concepts` alone keeps the
        # paper's recipe as its default
        ("concepts", "concepts", ["--recipe", "propagated"] + _paths(
            data=data, out=out / "concepts", proposals_dir=out / "proposals",
            encoder_dir=out / "encoder", depth_dir=out / "depth") + to_argv(s["concepts"]),
         ("depth", "proposals", "encoder")),
        ("prior", "prior", _paths(data=data, models=out) + ["--trajectories", "30"],
         ("depth", "proposals", "encoder", "concepts")),
        ("depth_supervised", "depth", _paths(data=data, out=out / "depth_supervised")
         + ["--supervised", "--no-eval"] + to_argv(s["depth_supervised"]), ()),
        ("parser", "parser", _paths(out=out / "parser") + to_argv(s["parser"]), ()),
    ]
    if "concepts_paper" in s:   # pooled features: the encoder learned the tracker's words
        plan.append(("concepts_paper", "concepts", ["--recipe", "paper"] + _paths(
            data=data, out=out / "concepts_paper", proposals_dir=out / "proposals")
            + to_argv(s["concepts_paper"]), ("proposals",)))
    if "concepts_geometric" in s:   # the propagated recipe's ablation: no instance ids
        plan.append(("concepts_geometric", "concepts", ["--recipe", "propagated",
                                                        "--association", "geometric"]
                     + _paths(data=data, out=out / "concepts_geometric",
                              proposals_dir=out / "proposals", encoder_dir=out / "encoder",
                              depth_dir=out / "depth") + to_argv(s["concepts_geometric"]),
                     ("depth", "proposals", "encoder")))
    if "bc" in s:   # the end-to-end baseline (ecl_baselines/bc): OUT/bc_et, no ECL module
        plan.append(("bc_et", "bc", _paths(data=data, out=out) + to_argv(s["bc"]), ()))
    if "bc_seq2seq" in s:   # ALFRED's Seq2Seq in small: OUT/bc_seq2seq
        plan.append(("bc_seq2seq", "bc", _paths(data=data, out=out)
                     + to_argv(s["bc_seq2seq"]), ()))
    if "search_policy" in s:   # the learned search policy (GT maps of the train scenes)
        plan.append(("search_policy", "search-policy", _paths(out=out / "search_policy")
                     + to_argv(s["search_policy"]), ()))
    return plan


def module_settings(steps: dict) -> dict[str, dict]:
    """Each trained module's settings that differ from its config's defaults, by field
    name: the budget's steps, and the encoder's program-word term (the propagated
    recipe's tracker; valid_unseen grounding on ground-truth masks 70.7 % against 66.6 %
    pooled alone, on predicted proposals 43.2 % against 43.8 %). Names are checked
    against the config classes."""
    from ecl_agent.depth import DepthConfig
    from ecl_agent.object_encoder import EncoderConfig
    from ecl_agent.proposals import ProposalConfig
    from ecl_agent.search_policy import SearchPolicyConfig
    from ecl_baselines.bc.config import BCConfig
    from tools.train_perception import RECIPES
    settings = {name: {"steps": n} for name, n in steps.items()}
    settings["encoder"]["words"] = 1.0
    if "bc" in settings:
        settings["bc"]["batch"] = 4   # 2400 steps of 4 demonstrations: about 45 min on 2 cores
    if "bc_seq2seq" in settings:
        settings["bc_seq2seq"].update(batch=4, arch="seq2seq")
    classes = {"depth": DepthConfig, "depth_supervised": DepthConfig,
               "proposals": ProposalConfig, "encoder": EncoderConfig,
               "concepts": RECIPES["propagated"], "concepts_paper": RECIPES["paper"],
               "concepts_geometric": RECIPES["propagated"],
               "bc": BCConfig, "bc_seq2seq": BCConfig, "search_policy": SearchPolicyConfig}
    for name, values in settings.items():
        cls = classes.get(name)
        if cls is not None:
            dataclasses.replace(cls(), **values)     # a name that is no field fails here
    return settings


def budget_steps(budget: str, scale: float) -> dict[str, int]:
    """Each module's optimisation steps: the ``demo`` or ``paper`` table times ``scale``."""
    table = BUDGETS[budget]
    return {k: max(1, int(v * scale)) for k, v in table.items()}


def run_all(args) -> dict:
    """Train every module with the defaults of each command, at ``--budget`` steps
    scaled by ``--scale``; with ``--workers 2``, independent modules train side by side
    in their own processes (logs under OUT/logs/)."""
    out, data = Path(args.out), Path(args.data)
    quiet = args.no_progress
    steps = budget_steps(args.budget, args.scale)
    plan = _plan(data, out, steps)
    if args.workers > 1:
        summary = _run_parallel(plan, out, args.workers)
    else:
        summary = _run_in_process(plan, quiet)
    summary["steps"] = steps
    _write_json(out / "train_all.json", summary)
    return summary


def _write_json(path: Path, summary: dict) -> None:
    write_text_atomic(path, json.dumps(summary, indent=1, sort_keys=True, default=str) + "\n")


def _run_module(module: str, argv: list[str]) -> dict:
    _, add, run = _modules()[module]
    p = argparse.ArgumentParser(prog=f"ecl train {module}")
    add(p)
    return with_provenance(run, reads_data=module != "parser")(p.parse_args(argv))


def module_dir(args) -> Path:
    """Where a module's training writes (the prior goes into MODELS/prior; a module may
    name its own with a ``module_dir(args)`` default)."""
    if callable(getattr(args, "module_dir", None)):
        return Path(args.module_dir(args))
    return Path(args.models) / "prior" if getattr(args, "models", None) and \
        not getattr(args, "out", None) else Path(args.out)


def with_provenance(run, reads_data: bool = True):
    """``run`` keyed on its demonstrations: it refuses to resume a module directory that
    was started on another dataset (the train split's manifest hash), and afterwards
    writes ``provenance.json`` there (code, data, settings) for results to cite. The
    parser (``reads_data=False``) trains on generated instructions only."""
    from ecl_sim.provenance import check_training_data, data_identity, write_training_record

    @functools.wraps(run)
    def trained(args) -> dict:
        data = data_identity(args.data) if reads_data and getattr(args, "data", None) else None
        out = module_dir(args)
        check_training_data(out, data)
        result = run(args)
        settings = {k: v for k, v in vars(args).items() if not callable(v)}
        write_training_record(out, data, settings)
        return result

    return trained


def _run_in_process(plan, quiet: bool) -> dict:
    summary: dict = {}
    for k, (name, module, argv, _) in enumerate(plan, 1):
        print(f"== train {k}/{len(plan)}: {name}", flush=True)
        t0 = time.time()
        summary[name] = _run_module(module, argv + (["--no-progress"] if quiet else []))
        summary[name + "_seconds"] = round(time.time() - t0, 1)
    return summary


def _run_parallel(plan, out: Path, workers: int) -> dict:
    import sys
    from tools.job_graph import Job, JobFailed, run_graph
    logs = out / "logs"
    jobs = [Job(name, [sys.executable, "-m", "tools.train", module,
                       str(logs / f"{name}.json"), *argv], after)
            for name, module, argv, after in plan]
    print(f"== train {len(jobs)} modules, {workers} at a time (logs {logs})", flush=True)
    try:
        seconds = run_graph(jobs, workers, logs)
    except JobFailed as e:
        raise SystemExit(str(e)) from None
    summary: dict = {}
    for name, _, _, _ in plan:
        summary[name] = json.loads((logs / f"{name}.json").read_text())
        summary[name + "_seconds"] = seconds[name]
    return summary


def main(argv=None) -> int:
    """``python -m tools.train MODULE SUMMARY_JSON ARGS...``: train one module and write
    its summary (a child of ``ecl train all --workers N``)."""
    import sys
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 2 or argv[0] not in _modules() or not argv[1].endswith(".json"):
        raise SystemExit(f"usage: python -m tools.train {{{','.join(_modules())}}} "
                         "SUMMARY_JSON ARGS... (the child of `ecl train all`; to train one "
                         "module, run `ecl train MODULE ARGS...`)")
    _write_json(Path(argv[1]), _run_module(argv[0], argv[2:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
