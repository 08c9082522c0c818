"""``ecl dataset convert OLD NEW``: a version-1 demonstration dataset rewritten in
ALFRED's layout and schema (format version 2, :mod:`ecl_sim.dataset_convert`)."""

from __future__ import annotations

import json


def add_convert_arguments(p) -> None:
    p.add_argument("old", metavar="OLD", help="dataset root in format version 1")
    p.add_argument("new", metavar="NEW", help="new dataset root (version 2); resumes")
    p.add_argument("--scenes-root", default=None,
                   help="scene specs for ALFRED's object_poses (default: the benchmark's)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def cmd_convert(args) -> int:
    from ecl_sim.dataset_convert import convert
    summary = convert(args.old, args.new, scenes_root=args.scenes_root)
    failed = sum(len(s["failed"]) for s in summary["splits"].values())
    if args.json:
        print(json.dumps(summary, indent=1, sort_keys=True))
    else:
        for name, s in summary["splits"].items():
            print(f"{name:14s} converted {s['converted']}, already there {s['skipped']}, "
                  f"failed {len(s['failed'])}")
            for f in s["failed"]:
                print(f"  FAILED {f['task_id']}: {f['error']}")
        print(f"{summary['new']}: {summary['trajectories']} trajectories, format version "
              f"{summary['format_version']}")
    return 1 if failed else 0


def add_arguments(sub) -> None:
    """Register ``ecl dataset convert`` under ``sub`` (the ``ecl`` subparsers)."""
    from tools.commands import add_command
    dataset = sub.add_parser("dataset", help="demonstration datasets").add_subparsers(
        dest="dataset_command", required=True)
    add_command(dataset, "convert", "rewrite a version-1 dataset in ALFRED's format "
                "(version 2)", add_convert_arguments, func=cmd_convert)
