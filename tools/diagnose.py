"""``ecl diagnose``: why a learned agent's episodes failed.

    ecl diagnose funnel --run runs/demo --agent ecl --split valid_unseen

``funnel`` re-runs every failed episode of an ``ecl evaluate`` output directory
(``RUN/<agent>/<split>/NNNN.json``) with the same agent and counts, for the objects each
task's program names, how many were seen, proposed, grounded, mapped, reached and acted
on (:mod:`ecl_agent.funnel`). Per-episode traces go to ``RUN/<agent>/funnel_<split>.json``.
``same-actions`` compares two runs' actions (:mod:`tools.diagnose_actions`); ``tracks``
scores the geometric tracker's labels against the instance ids (:mod:`tools.diagnose_tracks`);
``proposals`` says where the proposal network loses small objects (:mod:`tools.diagnose_proposals`).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

from ecl_sim.splits import SPLITS


def add_arguments(p) -> None:
    sub = p.add_subparsers(dest="diagnose_command", required=True)
    f = sub.add_parser("funnel", help="per object of each failed episode: seen, proposed, "
                       "grounded, mapped, reached, acted (re-runs the episodes)")
    f.add_argument("--run", required=True, help="an `ecl evaluate --out` directory")
    f.add_argument("--agent", action="append", default=None,
                   help="agent name in the run (repeatable; default: every learned agent)")
    f.add_argument("--split", action="append", default=None, choices=list(SPLITS),
                   help="split (repeatable; default: every split the agent has records of)")
    f.add_argument("--models", default=None, help="models directory (default: RUN/models)")
    f.add_argument("--episodes", type=int, default=None,
                   help="only the first N failed episodes per split")
    f.add_argument("--size", type=int, default=160, help="camera width = height of the run")
    f.add_argument("--workers", type=int, default=0, help="worker processes (0: in-process)")
    f.add_argument("--json", action="store_true", help="print one JSON object")
    f.add_argument("--no-progress", action="store_true")
    f.set_defaults(func=run_funnel)
    from tools import diagnose_actions  # ecl diagnose same-actions
    diagnose_actions.add_parser(sub)
    from tools import diagnose_tracks  # ecl diagnose tracks
    diagnose_tracks.add_parser(sub)
    from tools import diagnose_proposals  # ecl diagnose proposals
    diagnose_proposals.add_parser(sub)


# --- what the run holds ---------------------------------------------------------------

def agent_kind(name: str) -> tuple[str, str]:
    """(registry agent, fusion) of a run's agent name: ``ecl``, or ``ecl-max`` (its
    max-fusion run, as ``ecl evaluate --fusion max`` names it); the expert is refused."""
    from ecl_agent.registry import AGENTS
    base, fusion = (name[:-4], "max") if name.endswith("-max") else (name, "bayes")
    if base not in AGENTS:
        raise ValueError(f"agent {name!r}: not an agent of the registry ({', '.join(AGENTS)}"
                         " or their -max runs)")
    if base == "expert":
        raise ValueError(f"agent {name!r}: the funnel needs a learned agent's percept and "
                         "map; the expert has neither")
    return base, fusion


def run_agents(run: Path) -> list[str]:
    """Agent names with episode records in ``run`` (``run/<agent>/<split>/NNNN.json``)."""
    return sorted(d.name for d in run.iterdir() if d.is_dir() and record_splits(d))


def record_splits(agent_dir: Path) -> list[str]:
    return [s for s in SPLITS if any((agent_dir / s).glob("[0-9]*.json"))]


# failure records of episodes that never ran to their end (ecl_sim.evaluation writes them
# for a crashed or unavailable episode): no action log to diagnose
NOT_RUN = ("crashed", "unavailable")


def failed_records(agent_dir: Path, split: str, limit: int | None = None) -> list[Path]:
    """Paths of the records of ``split`` whose episode the agent ran and failed, in
    episode order (crashed or unavailable episodes left out)."""
    paths = []
    for path in sorted((agent_dir / split).glob("[0-9]*.json")):
        try:
            record = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not a valid episode record ({e})") from None
        if not record.get("success", False) and record.get("status") not in NOT_RUN:
            paths.append(path)
    return paths if limit is None else paths[:limit]


def resolve_agents(run: Path, names: list[str] | None) -> list[str]:
    if not run.is_dir():
        raise FileNotFoundError(f"--run {run}: not a directory")
    present = run_agents(run)
    if not present:
        raise ValueError(f"--run {run}: no episode records (expected "
                         f"{run}/<agent>/<split>/NNNN.json from `ecl evaluate --out {run}`)")
    if names is None:
        learned = [n for n in present if agent_kind_or_none(n) is not None]
        if not learned:
            raise ValueError(f"--run {run}: no learned agent's records "
                             f"(agents there: {', '.join(present)})")
        return learned
    for n in names:
        if n not in present:
            raise ValueError(f"--agent {n}: no records in {run} "
                             f"(agents there: {', '.join(present)})")
        agent_kind(n)
    return names


def agent_kind_or_none(name: str):
    try:
        return agent_kind(name)
    except ValueError:
        return None


# --- running ------------------------------------------------------------------------

def diagnose_split(factory, paths: list[Path], args, label: str) -> tuple[list, list]:
    """(episode results, crashes) of the failed records ``paths``."""
    from ecl_agent.funnel import FunnelJob, FunnelWorker
    from ecl_sim import pool
    results, crashes = {}, []
    bar = None
    if paths and not (args.no_progress or args.json):
        from tqdm import tqdm
        bar = tqdm(total=len(paths), unit="ep", desc=f"funnel {label}", dynamic_ncols=True)

    def on_result(job, result):
        if result["status"] == "done":
            results[job.record] = result["result"]
        else:
            crashes.append({"record": job.record, "error": result.get("error", "?")})
        if bar is not None:
            bar.update(1)

    jobs = [FunnelJob(str(p)) for p in paths]
    try:
        pool.run_local(jobs, FunnelWorker(factory, args.size, args.size), args.workers,
                       on_result)
    finally:
        if bar is not None:
            bar.close()
    return [results[j.record] for j in jobs if j.record in results], crashes


def run_funnel(args) -> dict:
    from ecl_agent.funnel import summarize
    from ecl_agent.registry import make_agent, require_models
    from ecl_sim.files import write_text_atomic
    run = Path(args.run)
    models = Path(args.models) if args.models else run / "models"
    out = {"run": str(run), "agents": {}}
    for name in resolve_agents(run, args.agent):
        base, fusion = agent_kind(name)
        require_models(base, models)
        factory = functools.partial(make_agent, base, str(models), fusion)
        agent_dir = run / name
        splits = args.split or record_splits(agent_dir)
        per_split = {}
        for split in splits:
            if not any((agent_dir / split).glob("[0-9]*.json")):
                raise ValueError(f"--split {split}: no records in {agent_dir / split}")
            paths = failed_records(agent_dir, split, args.episodes)
            episodes, crashes = diagnose_split(factory, paths, args, f"{name} {split}")
            summary = {**summarize(episodes), "crashed": len(crashes), "crashes": crashes}
            write_text_atomic(agent_dir / f"funnel_{split}.json", json.dumps(
                {"summary": summary, "episodes": episodes}, indent=1, sort_keys=True) + "\n")
            per_split[split] = summary
        out["agents"][name] = per_split
    print(json.dumps(out, sort_keys=True) if args.json else format_funnel(out))
    return out


# --- text -----------------------------------------------------------------------------

def _pct(n: int, total: int) -> str:
    return f"{n:4d} {100.0 * n / total:5.1f}%" if total else f"{n:4d}    - "


ROLE_LABELS = {"target": "target", "receptacle": "recep", "movable_receptacle": "mrecep",
               "toggle": "toggle", "slice": "slice", "other": "other"}


def format_table(summary: dict) -> str:
    """One split's funnel: per stage, the objects that passed it and the cumulative
    funnel (count and share of all objects), then the funnel per role (passed / all)."""
    from ecl_agent.funnel import STAGES
    n = summary["objects"]
    roles = [r for r in ROLE_LABELS if r in summary["by_role"]]
    roles += [r for r in summary["by_role"] if r not in roles]
    lines = [f"{'stage':14s} {'passed':>11s} {'funnel':>11s}"
             + "".join(f" {ROLE_LABELS.get(r, r):>9s}" for r in roles)]
    for s in STAGES:
        row = f"{s:14s} {_pct(summary['passed'][s], n)} {_pct(summary['funnel'][s], n)}"
        for r in roles:
            byr = summary["by_role"][r]
            row += f" {byr['funnel'][s]:>4d}/{byr['objects']:<4d}"
        lines.append(row)
    lost = [f"{s} {summary['lost_at'][s]['n']}{_lost_detail(summary['lost_at'][s])}"
            for s in (*STAGES, "none") if summary["lost_at"][s]["n"]]
    lines.append("lost at: " + "; ".join(lost))
    return "\n".join(lines)


def _lost_detail(row: dict) -> str:
    parts = []
    if row["median_max_area"] is not None:
        parts.append(f"median max area {100 * row['median_max_area']:.2f} %")
    if row["median_min_distance"] is not None:
        parts.append(f"nearest {row['median_min_distance']:.2f} m")
    return f" ({', '.join(parts)})" if parts else ""


def format_funnel(out: dict) -> str:
    blocks = []
    for name, splits in out["agents"].items():
        for split, s in splits.items():
            blocks.append(f"{name} {split}: {s['episodes']} failed episodes re-run, "
                          f"{s['objects']} objects; {s['mismatched']} re-runs acted "
                          f"differently from their record ({s['rerun_succeeded']} succeeded), "
                          f"{s['crashed']} crashed")
            blocks.append(format_table(s))
            blocks.append(f"traces: {Path(out['run']) / name / f'funnel_{split}.json'}")
    return "\n".join(blocks)
