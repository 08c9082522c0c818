"""``ecl generate`` and ``ecl bench generate``: scripted-expert demonstrations
(:func:`ecl_sim.generate.generate`) and their throughput and storage
(:func:`ecl_sim.generate_bench.bench_generate`).

``python -m tools.generate_cmd ...`` takes the same arguments as ``ecl generate`` and
exits 1 when an episode crashed.
"""

from __future__ import annotations

import json
import sys

from ecl_sim import dataset as ds
from ecl_sim.generate import DEFAULT_MAX_ATTEMPTS, DEFAULT_SIZE, generate
from ecl_sim.generate_bench import BENCH_EPISODES, bench_generate

SUMMARY_KEYS = ("accepted", "already_done", "complete", "unfilled", "crashed", "rejected",
                "rejected_by_reason", "expert_success_rate", "expert_success_rate_attempted",
                "by_task_type", "by_room_type", "bytes_per_frame", "seconds", "traj_per_min")


class CommandFailure(ValueError):
    """A run-time failure turned into the CLI's one-line error (tools/cli.py catches
    ValueError): Ray missing, the split locked by another run, a corrupt dataset."""


def add_generate_arguments(p) -> None:
    """``ecl generate --split S --episodes N --workers W --out DIR [--executor ray] [--record]
    [--json] [--seed N] [--width W] [--height H] [--rgb-format png|jpg] [--max-attempts K]
    [--egl] [--no-progress]``."""
    from ecl_sim.splits import SPLITS
    p.add_argument("--split", required=True, choices=list(SPLITS))
    p.add_argument("--episodes", type=int, required=True, help="episodes 0..N-1 (resumes)")
    p.add_argument("--workers", type=int, default=2, help="worker processes (0: in-process)")
    p.add_argument("--out", required=True, help="dataset root")
    p.add_argument("--executor", choices=["local", "ray"], default="local")
    p.add_argument("--record", action="store_true", help="also write Rerun .rrd recordings")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--width", type=int, default=DEFAULT_SIZE)
    p.add_argument("--height", type=int, default=DEFAULT_SIZE)
    p.add_argument("--rgb-format", choices=list(ds.RGB_FORMATS), default="png")
    p.add_argument("--max-attempts", type=int, default=DEFAULT_MAX_ATTEMPTS)
    p.add_argument("--egl", action="store_true", help="render with PyBullet's EGL plugin")
    p.add_argument("--no-progress", action="store_true")


def cmd_generate(args) -> dict:
    """Run ``ecl generate`` from parsed arguments; print the summary (JSON with
    ``--json``, else one line per headline figure and one per crashed episode)."""
    try:
        summary = generate(args.split, args.episodes, args.out, workers=args.workers,
                           seed=args.seed, executor=args.executor,
                           progress=not args.no_progress and not args.json,
                           record=args.record, width=args.width, height=args.height,
                           rgb_format=args.rgb_format, max_attempts=args.max_attempts,
                           egl=getattr(args, "egl", False))
    except RuntimeError as e:
        raise CommandFailure(str(e)) from e
    if args.json:
        print(json.dumps(summary, indent=1, sort_keys=True))
        return summary
    for k in SUMMARY_KEYS:
        print(f"{k:30s} {summary[k]}")
    for c in summary["crashes"]:
        print(f"crashed episode {c['episode']} ({c['scene_id']}): {c['error']}")
    return summary


def add_bench_generate_arguments(p) -> None:
    """``ecl bench generate [--json] [--split S] [--episodes N] [--width W] [--height H]
    [--seed N]``."""
    p.add_argument("--json", action="store_true")
    p.add_argument("--split", default="train")
    p.add_argument("--episodes", type=int, default=BENCH_EPISODES)
    p.add_argument("--width", type=int, default=DEFAULT_SIZE)
    p.add_argument("--height", type=int, default=DEFAULT_SIZE)
    p.add_argument("--seed", type=int, default=0)


def cmd_bench_generate(args) -> dict:
    """Run ``ecl bench generate``; print one JSON line (``--json``) or one line per figure."""
    try:
        result = bench_generate(split=args.split, episodes=args.episodes, width=args.width,
                                height=args.height, seed=args.seed)
    except RuntimeError as e:
        raise CommandFailure(str(e)) from e
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        for k, v in result.items():
            print(f"{k:32s} {v}")
    return result


def run_generate(args) -> int:
    """``ecl generate``: :func:`cmd_generate`, exit status 1 when an episode crashed (the
    summary names them; a rerun retries them)."""
    return 0 if cmd_generate(args)["crashed"] == 0 else 1


def main(argv: list[str] | None = None) -> int:
    """``python -m tools.generate_cmd ...`` (the arguments of ``ecl generate``)."""
    import argparse
    ap = argparse.ArgumentParser(prog="python -m tools.generate_cmd")
    add_generate_arguments(ap)
    return run_generate(ap.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
