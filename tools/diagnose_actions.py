"""``ecl diagnose same-actions RUN_A RUN_B``: did two evaluations act the same?

    ecl diagnose same-actions runs/before runs/after

Both arguments are ``ecl evaluate --out`` directories (``RUN/<agent>/<split>/NNNN.json``,
one record per episode). Episodes are paired by (agent, split, episode index) and their
action logs compared step by step, every logged field (action, success, error, target
class, intent). Prints ``N of M episodes have identical actions``, then each episode that
differs with its first differing step, and each episode only one run holds. Exits 0 when
every episode is in both runs with identical actions, 1 otherwise. A refactoring that
must not change behaviour is checked this way.
"""

from __future__ import annotations

import json
from pathlib import Path

from ecl_sim.splits import SPLITS


def add_parser(sub) -> None:
    """Register ``same-actions`` under ``ecl diagnose``'s subcommands ``sub``."""
    p = sub.add_parser("same-actions", help="whether two evaluation directories hold the "
                       "same episodes with identical actions (exit 1 if not)")
    p.add_argument("run_a", metavar="RUN_A", help="an `ecl evaluate --out` directory")
    p.add_argument("run_b", metavar="RUN_B", help="another one, to compare with RUN_A")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run_same_actions)


def load_actions(run: Path) -> dict[tuple[str, str, int], list | None]:
    """(agent, split, episode index) -> the record's action log (None when the record
    has none: a crashed or unavailable episode), for every record under ``run``."""
    if not run.is_dir():
        raise ValueError(f"{run}: not a directory (expected an `ecl evaluate --out` one)")
    out: dict[tuple[str, str, int], list | None] = {}
    for agent_dir in sorted(d for d in run.iterdir() if d.is_dir()):
        for split in SPLITS:
            for path in sorted((agent_dir / split).glob("[0-9]*.json")):
                out[(agent_dir.name, split, _episode_index(path))] = _actions(path)
    if not out:
        raise ValueError(f"{run}: no episode records (RUN/<agent>/<split>/NNNN.json)")
    return out


def _episode_index(path: Path) -> int:
    try:
        return int(path.stem)
    except ValueError:
        raise ValueError(f"{path}: not an episode record name (NNNN.json)") from None


def _actions(path: Path) -> list | None:
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not a valid episode record ({e})") from None
    if not isinstance(record, dict):
        raise ValueError(f"{path}: not an episode record (a JSON object)")
    actions = record.get("actions")
    if actions is not None and not isinstance(actions, list):
        raise ValueError(f"{path}: 'actions' is not a list")
    return actions


def first_difference(a: list | None, b: list | None) -> dict | None:
    """Where two action logs first differ: ``{"step", "a", "b"}`` (a step one log lacks
    is None there); None if they are equal. A missing log (a crashed episode) cannot be
    shown to match anything, another missing one included: it differs at step None."""
    if a is None or b is None:
        return {"step": None, "a": None, "b": None}
    for step, (x, y) in enumerate(zip(a, b)):
        if x != y:
            return {"step": step, "a": x, "b": y}
    if len(a) != len(b):
        step = min(len(a), len(b))
        return {"step": step, "a": a[step] if step < len(a) else None,
                "b": b[step] if step < len(b) else None}
    return None


def compare(actions_a: dict, actions_b: dict) -> dict:
    """The comparison of two runs' action logs, as plain data: ``identical`` (count),
    ``episodes`` (in either run), ``differ`` (each with its first difference),
    ``only_a`` and ``only_b`` (episodes one run lacks)."""
    keys = sorted(set(actions_a) | set(actions_b))
    differ, only_a, only_b, same = [], [], [], 0
    for key in keys:
        name = {"agent": key[0], "split": key[1], "episode": key[2]}
        if key not in actions_b:
            only_a.append(name)
        elif key not in actions_a:
            only_b.append(name)
        elif (d := first_difference(actions_a[key], actions_b[key])) is not None:
            differ.append({**name, **d, "steps_a": _length(actions_a[key]),
                           "steps_b": _length(actions_b[key])})
        else:
            same += 1
    return {"identical": same, "episodes": len(keys), "differ": differ,
            "only_a": only_a, "only_b": only_b}


def _length(actions: list | None) -> int | None:
    return None if actions is None else len(actions)


def format_comparison(c: dict, run_a: str, run_b: str) -> str:
    lines = [f"{c['identical']} of {c['episodes']} episodes have identical actions"]
    for d in c["differ"]:
        where = ("no action log to compare (a crashed or unavailable episode)"
                 if d["step"] is None
                 else f"first differing step {d['step']}: A {_step(d['a'])} | B {_step(d['b'])}")
        lines.append(f"  differ: {d['agent']} {d['split']} {d['episode']:04d} "
                     f"({d['steps_a']} vs {d['steps_b']} steps), {where}")
    for side, run in (("only_a", run_a), ("only_b", run_b)):
        for e in c[side]:
            lines.append(f"  missing: {e['agent']} {e['split']} {e['episode']:04d} "
                         f"is only in {run}")
    return "\n".join(lines)


def _step(entry: dict | None) -> str:
    if entry is None:
        return "(none)"
    fields = [entry.get("action", "?")]
    if entry.get("target_class") is not None:
        fields.append(str(entry["target_class"]))
    fields.append("ok" if entry.get("success") else f"failed ({entry.get('error')})")
    return " ".join(fields)


def run_same_actions(args) -> int:
    c = compare(load_actions(Path(args.run_a)), load_actions(Path(args.run_b)))
    print(json.dumps(c, sort_keys=True) if args.json
          else format_comparison(c, args.run_a, args.run_b))
    return 0 if c["identical"] == c["episodes"] else 1
