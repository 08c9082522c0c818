"""``ecl replay TRAJ_DIR...``: re-execute demonstrations and check every frame
(:func:`ecl_sim.replay.replay_many`).

``python -m tools.replay_cmd ...`` takes the same arguments and exits 1 when a
trajectory does not replay exactly.
"""

from __future__ import annotations

import json
import sys

from ecl_sim.replay import expand_dirs, replay_many


class ReplayMismatch(ValueError):
    """Some trajectories did not replay exactly (``ecl`` prints it as one line, exit 2)."""


def add_replay_arguments(p) -> None:
    """``ecl replay TRAJ_DIR... [--json]`` (a split folder or dataset root expands to its
    trajectories)."""
    p.add_argument("dirs", nargs="+", metavar="TRAJ_DIR")
    p.add_argument("--json", action="store_true")


def cmd_replay(args) -> dict:
    """Replay every trajectory ``args.dirs`` names; print the result (JSON with
    ``--json``, else one line per mismatch or error and a count); raise
    :class:`ReplayMismatch` unless all matched."""
    result = replay_many(expand_dirs(args.dirs))
    if args.json:
        print(json.dumps(result, indent=1, sort_keys=True))
    else:
        for m in result["mismatched"]:
            print(f"MISMATCH {m['dir']}: {m['first_mismatch']}")
        for e in result["errors"]:
            print(f"ERROR    {e['dir']}: {e['error']}")
        print(f"{result['matched']} of {result['checked']} trajectories replay exactly")
    if result["matched"] != result["checked"]:
        raise ReplayMismatch(f"{result['checked'] - result['matched']} of {result['checked']} "
                             f"trajectories did not replay exactly")
    return result


def main(argv: list[str] | None = None) -> int:
    """``python -m tools.replay_cmd TRAJ_DIR... [--json]``."""
    import argparse
    ap = argparse.ArgumentParser(prog="python -m tools.replay_cmd")
    add_replay_arguments(ap)
    try:
        cmd_replay(ap.parse_args(argv))
    except ReplayMismatch as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
