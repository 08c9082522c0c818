"""The `ecl` command: a thin command-line layer over the ecl_sim and ecl_agent packages."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ecl_sim.spec import SpecError
from tools.commands import add_command


class CommandError(Exception):
    """A user-facing failure: printed as one line, exit status 2."""


def _print_json(obj) -> None:
    print(json.dumps(obj, indent=1, sort_keys=True))


# --- catalog ----------------------------------------------------------------------------

def cmd_catalog(args) -> None:
    from ecl_sim.catalog import catalog_json
    data = catalog_json()
    if args.json:
        _print_json(data)
        return
    for c in data:
        flags = [k for k in ("pickupable", "receptacle", "openable", "toggleable", "sliceable")
                 if c[k]]
        print(f"{c['name']:18s} {c['kind']:8s} {' '.join(flags)}")


# --- scenes -----------------------------------------------------------------------------

def cmd_scenes_list(args) -> None:
    from ecl_sim.splits import list_scenes
    for scene_id in list_scenes(args.split):
        print(scene_id)


def _load_spec(target: str):
    from ecl_sim.spec import SceneSpec
    from ecl_sim.splits import load_scene
    path = Path(target)
    if path.suffix == ".json" or path.exists():
        if not path.exists():
            raise CommandError(f"no such file: {path}")
        return SceneSpec.load(path)
    try:
        return load_scene(target)
    except FileNotFoundError as e:
        raise CommandError(str(e)) from None


def cmd_scenes_render(args) -> None:
    from ecl_sim.render import render_scene
    spec = _load_spec(args.scene)
    for path in render_scene(spec, args.out):
        print(path)


def cmd_scenes_validate(args) -> None:
    from ecl_sim.validate import ValidationError, check_scene
    failed = 0
    for target in args.files:
        try:
            check_scene(_load_spec(target))
            print(f"ok    {target}")
        except (SpecError, ValidationError) as e:
            failed += 1
            print(f"FAIL  {target}: {e}")
    if failed:
        raise CommandError(f"{failed} of {len(args.files)} scene(s) failed validation")


def cmd_scenes_generate(args) -> None:
    from ecl_sim.splits import SPLITS, regenerate, split_refs
    from tqdm import tqdm
    splits = args.split or list(SPLITS)
    total = sum(len(split_refs(s)) for s in splits)
    with tqdm(total=total, unit="scene", desc="generating") as bar:
        reasons = regenerate(Path(args.out), workers=args.workers, splits=splits,
                             progress=lambda ref: bar.update(1))
    print(json.dumps({"scenes": total, "rejected_by_reason": reasons}, sort_keys=True))


# --- bench ------------------------------------------------------------------------------

def _print_figures(result: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(result, sort_keys=True))
    else:
        for k, v in result.items():
            print(f"{k:28s} {v}")


def cmd_bench_scenes(args) -> None:
    from tools.bench import bench_scenes
    _print_figures(bench_scenes(n_cycles=args.cycles), args.json)


def cmd_bench_env(args) -> None:
    from tools.bench import bench_env
    _print_figures(bench_env(n=args.steps, resets=args.resets), args.json)


def _print_summary(summary, show: bool = True, brief: bool = False) -> None:
    """Print a command's result dict: JSON, or (``brief``) one ``key: value`` line per
    scalar entry."""
    if not isinstance(summary, dict):
        return
    if brief:
        for k, v in summary.items():
            if not isinstance(v, (dict, list)):
                print(f"{k:24s} {v}")
    elif show:
        print(json.dumps(summary, indent=1, sort_keys=True, default=str))


# --- demo and paper: the closed loop ----------------------------------------------------

def closed_loop(args, agents: list[str], splits: list[str], budget: str,
                fusion_ablation: tuple[str, ...] = (), record_agent: str = "ecl") -> None:
    """Demonstrations -> every module trained at ``budget`` -> ``agents`` evaluated on
    ``splits`` (and the ``fusion_ablation`` agents again with max fusion) -> the tables
    and one Rerun recording of ``record_agent``. Every stage resumes: rerun the same
    command after a stop."""
    import time
    from argparse import Namespace

    from ecl_sim import report
    from ecl_sim.generate import generate
    from tools import evaluate as evaluate_cmd
    from tools import train as train_cmd
    out = Path(args.out)
    data, models = out / "data", out / "models"
    t0 = time.time()

    def stage(k: int, text: str) -> None:
        print(f"== {k}/4 {text}  [{(time.time() - t0) / 60:.1f} min]", flush=True)

    stage(1, f"expert demonstrations: {args.episodes} train trajectories at {args.size}px")
    gen = generate("train", args.episodes, data, workers=args.workers,
                   width=args.size, height=args.size, progress=True)
    print(f"  accepted {gen['accepted']} ({gen['already_done']} already there), "
          f"rejected {gen['rejected']} {gen['rejected_by_reason']}", flush=True)
    stage(2, "train every module (parser, depth x2, proposals, concepts, search priors)")
    train_cmd.run_all(Namespace(data=str(data), out=str(models), budget=budget,
                                scale=args.scale, workers=args.workers, no_progress=False))
    runs = [(a, f) for a in agents for f in ("bayes", "max")
            if f == "bayes" or a in fusion_ablation]  # an agent's max run right after it
    stage(3, f"evaluate {', '.join(agents)} on {' and '.join(splits)} "
             f"({args.eval_episodes} episodes each"
             f"{', and max fusion for ' + ', '.join(fusion_ablation) if fusion_ablation else ''})")
    ev = None
    for agent, fusion in runs:
        ev = Namespace(agent=agent, split=list(splits), episodes=args.eval_episodes,
                       workers=args.workers, out=str(out), models=str(models), fusion=fusion,
                       name=None if fusion == "bayes" else f"{agent}-max", record=False,
                       executor="local", size=args.size, json=False, no_progress=False)
        evaluate_cmd.run(ev)
    stage(4, f"one Rerun recording of an {record_agent} episode")
    rec = Namespace(**{**vars(ev), "agent": record_agent, "fusion": "bayes", "name": None,
                       "split": [splits[-1]], "episodes": 1, "record": True, "workers": 0,
                       "out": str(out / "recordings_run")})
    evaluate_cmd.run(rec)
    rrds = sorted((out / "recordings_run" / record_agent / "recordings").glob("*.rrd"))
    (out / "recordings").mkdir(parents=True, exist_ok=True)
    for f in rrds:
        f.replace(out / "recordings" / f.name)
    results = report.read_results(out / "results.json")["agents"]
    print(report.table1(results))
    print(f"done in {(time.time() - t0) / 60:.1f} min: results {out / 'results.json'} and "
          f"{out / 'results.md'}, models {models}, recordings {out / 'recordings'} "
          f"(watch: ecl view FILE.rrd)")


FLOORS = ["noop", "random"]  # beside every learned agent, with the oracle as the ceiling


def cmd_demo(args) -> None:
    """The closed loop on small defaults: ECL on valid_seen and valid_unseen, between the
    floors and ECL-Oracle on the same episodes."""
    closed_loop(args, FLOORS + ["ecl-oracle", "ecl"], ["valid_seen", "valid_unseen"],
                budget="demo")


def cmd_paper(args) -> None:
    """The full-size configuration: the paper's Table 1 on test_seen and test_unseen."""
    # the fusion ablation on the oracle: the learned agents fail on grounding, and at
    # their success rates 40 episodes cannot tell two fusion rules apart
    closed_loop(args, FLOORS + ["ecl-oracle", "ecl-oracle-policy", "ecl", "ecl-depth",
                                "ecl-depth-policy", "ecl-paper-recipe", "ecl-geometric",
                                "bc-et", "bc-seq2seq"],
                ["test_seen", "test_unseen"],
                budget="paper", fusion_ablation=("ecl-oracle",))
    # the paper's Table 3: exist / count questions on fixed explorations
    from tools.paper_reasoning import run_reasoning
    out = Path(args.out)
    table = run_reasoning(out, out / "models", ["test_seen", "test_unseen"])
    with open(out / "results.md", "a") as f:
        f.write("\n## Concept reasoning (exist / count)\n\n" + table + "\n")
    print(table)


def _add_loop_arguments(p, out: str, episodes: int, eval_episodes: int) -> None:
    p.add_argument("--out", default=out)
    p.add_argument("--episodes", type=int, default=episodes, help="train demonstrations")
    p.add_argument("--eval-episodes", type=int, default=eval_episodes, help="per split")
    p.add_argument("--size", type=int, default=160, help="camera width = height")
    p.add_argument("--scale", type=float, default=1.0, help="scale every training budget")
    p.add_argument("--workers", type=int, default=2,
                   help="processes for generation, training and evaluation")


# --- parser -----------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ecl", description="ECL-Sim: households, demonstrations "
                                 "and the Embodied Concept Learner")
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("catalog", help="the object catalog")
    c.add_argument("--json", action="store_true", help="print the catalog as a JSON list")
    c.set_defaults(func=cmd_catalog)
    _add_scene_commands(sub)
    bench = sub.add_parser("bench", help="benchmarks").add_subparsers(dest="bench_command",
                                                                      required=True)
    _add_simulator_benches(bench)
    _add_data_commands(sub, bench)
    _add_learning_commands(sub, bench)
    _add_loop_commands(sub)
    return ap


def _add_scene_commands(sub) -> None:
    """``ecl scenes list | render | validate | generate``."""
    scenes = sub.add_parser("scenes", help="the frozen benchmark scenes").add_subparsers(
        dest="scenes_command", required=True)
    s = scenes.add_parser("list", help="scene ids of a split, one per line")
    s.add_argument("--split", required=True, choices=["train", "valid_seen", "valid_unseen",
                                                      "test_seen", "test_unseen"])
    s.set_defaults(func=cmd_scenes_list)
    s = scenes.add_parser("render", help="overview PNG and egocentric views of a scene")
    s.add_argument("scene", help="scene id (e.g. kitchen_0003_p0) or a spec .json file")
    s.add_argument("--out", required=True, help="output directory")
    s.set_defaults(func=cmd_scenes_render)
    s = scenes.add_parser("validate", help="validate scene spec files or ids")
    s.add_argument("files", nargs="+")
    s.set_defaults(func=cmd_scenes_validate)
    s = scenes.add_parser("generate", help="regenerate the benchmark scene files")
    s.add_argument("--out", default="scenes")
    s.add_argument("--split", action="append", help="only this split (repeatable)")
    s.add_argument("--workers", type=int, default=2)
    s.set_defaults(func=cmd_scenes_generate)


def _add_simulator_benches(bench) -> None:
    """``ecl bench scenes | env``."""
    b = bench.add_parser("scenes", help="scene build time, triangles, memory")
    b.add_argument("--json", action="store_true")
    b.add_argument("--cycles", type=int, default=200)
    b.set_defaults(func=cmd_bench_scenes)
    b = bench.add_parser("env", help="env step cost, throughput, scaling, reset memory")
    b.add_argument("--json", action="store_true")
    b.add_argument("--steps", type=int, default=200)
    b.add_argument("--resets", type=int, default=1000)
    b.set_defaults(func=cmd_bench_env)


def _add_data_commands(sub, bench) -> None:
    """Demonstrations: ``ecl generate``, ``replay``, ``dataset``, ``view``, ``bench generate``."""
    from tools import dataset_cmd, generate_cmd, replay_cmd, view_cmd
    add_command(sub, "generate", "scripted-expert demonstrations",
                generate_cmd.add_generate_arguments, func=generate_cmd.run_generate)
    add_command(sub, "replay", "replay trajectories and check frames match",
                replay_cmd.add_replay_arguments, func=replay_cmd.cmd_replay)
    dataset_cmd.add_arguments(sub)
    add_command(bench, "generate", "trajectories per minute (1, 2 workers), bytes/frame",
                generate_cmd.add_bench_generate_arguments, func=generate_cmd.cmd_bench_generate)
    add_command(sub, "view", "watch an episode in the Rerun viewer",
                view_cmd.add_view_arguments, func=view_cmd.cmd_view)


def _add_learning_commands(sub, bench) -> None:
    """Training, parsing, evaluation, diagnosis and the learned modules' benchmarks."""
    from tools import bench_agent, diagnose, evaluate_perception, parse_cmd
    from tools import evaluate as evaluate_cmd
    from tools import train as train_cmd
    add_command(sub, "train", "train the ECL modules (depth, proposals, concepts, parser, "
                "prior, all)", train_cmd.add_arguments,
                func=lambda a: _print_summary(a.train(a), a.module != "parser"))
    add_command(sub, "parse", "instructions -> task type, arguments and program",
                parse_cmd.add_parse_arguments, func=parse_cmd.run_parse)
    add_command(sub, "evaluate-perception", "grounding accuracy and depth metrics",
                evaluate_perception.add_arguments,
                func=lambda a: _print_summary(evaluate_perception.run(a), a.json,
                                              brief=not a.json))
    add_command(sub, "evaluate", "closed-loop evaluation of an agent on splits",
                evaluate_cmd.add_arguments, func=evaluate_cmd.run)
    from tools import evaluate_reasoning
    add_command(sub, "evaluate-reasoning", "exist / count questions answered on fixed "
                "exploration frames (ecl, ecl-oracle, video, random)",
                evaluate_reasoning.add_arguments, func=evaluate_reasoning.run)
    add_command(sub, "diagnose", "why episodes failed (funnel: seen, proposed, grounded, "
                "mapped, reached, acted)", diagnose.add_arguments)
    add_command(bench, "parser", "parser latency, single and batched",
                parse_cmd.add_bench_arguments, func=parse_cmd.run_bench)
    add_command(bench, "perception", "depth + proposals + grounding per frame (ms)",
                bench_agent.add_perception_arguments, func=bench_agent.run_perception)
    add_command(bench, "agent", "ECL agent compute per step, env step excluded (ms)",
                bench_agent.add_agent_arguments, func=bench_agent.run_agent)
    add_command(bench, "parser-accuracy", "parser exact match: generated and human",
                parse_cmd.add_eval_arguments, func=parse_cmd.run_eval)


def _add_loop_commands(sub) -> None:
    """``ecl demo`` and ``ecl paper``: the whole closed loop."""
    d = sub.add_parser("demo", help="the closed loop on small defaults (under an hour on 2 cores)")
    _add_loop_arguments(d, "runs/demo", episodes=60, eval_episodes=10)
    d.set_defaults(func=cmd_demo)
    pp = sub.add_parser("paper", help="the full-size configuration: Table 1 (hours)")
    _add_loop_arguments(pp, "runs/paper", episodes=1500, eval_episodes=40)
    pp.set_defaults(func=cmd_paper)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        status = args.func(args)
    except (CommandError, SpecError, ValueError, KeyError, FileNotFoundError) as e:
        print(f"ecl: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    return status if isinstance(status, int) else 0


if __name__ == "__main__":
    sys.exit(main())
