"""Results laid out as the ECL paper lays them out: Table 1, per task type, error modes.

``results`` is plain data, ``{agent: {split: summary}}`` with the summaries of
:func:`ecl_sim.evaluation.summarize_records`. Seen splits (valid_seen, test_seen) and
unseen splits (valid_unseen, test_unseen) sit side by side as the paper's columns.

On disk (``results.json``, written by :func:`merge_results`) they sit under ``agents``,
beside the ``provenance`` every entry shares (the code and the benchmark version; each
summary carries its own full provenance, models and data included)::

    {"format": 2, "provenance": {"code": ..., "benchmark": 2}, "agents": {agent: {split: ...}}}
"""

from __future__ import annotations

import json
from pathlib import Path

from ecl_sim.error_modes import ERROR_MODES, FAILED_RUNS
from ecl_sim.files import write_text_atomic
from ecl_sim.tasks import TASK_TYPES

COLUMNS = ("SR", "GC", "PLWSR", "PLWGC")
PAIRS = (("valid_seen", "valid_unseen"), ("test_seen", "test_unseen"))


def _pct(v) -> str:
    return "–" if v is None else f"{100 * v:.2f}"


RESULTS_FORMAT = 2
SHARED = ("code", "benchmark")  # what every entry of one results file has in common


def read_results(path: Path) -> dict:
    """The whole results file (``{"format", "provenance", "agents"}``); a clear error for
    a malformed one or one written before provenance was recorded."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e}); move it away to start afresh") from None
    if not isinstance(data, dict) or data.get("format") != RESULTS_FORMAT:
        raise ValueError(f"{path}: not a results file of format {RESULTS_FORMAT} (written "
                         "before results carried provenance?); move it away to start afresh")
    return data


def merge_results(path: Path, agent: str, split: str, summary: dict) -> dict:
    """Add one summary to the results file at ``path`` (atomic rewrite); return the
    ``{agent: {split: summary}}`` table. Refuses (``ProvenanceError``) a summary whose
    code or benchmark version differs from the file's: one results file, one run."""
    from ecl_sim.provenance import ProvenanceError, differences
    path = Path(path)
    prov = summary.get("provenance") or {}
    shared = {k: prov.get(k) for k in SHARED}
    data = read_results(path) if path.exists() else \
        {"format": RESULTS_FORMAT, "provenance": shared, "agents": {}}
    diff = differences(data["provenance"], shared)
    if diff:
        raise ProvenanceError(f"{path}: holds results of another run; write to a new --out "
                              f"directory. Differences (file != this run): {'; '.join(diff)}")
    data["agents"].setdefault(agent, {})[split] = summary
    write_text_atomic(path, json.dumps(data, indent=1, sort_keys=True) + "\n")
    return data["agents"]


def _gap(seen: dict, unseen: dict) -> str:
    """Seen minus unseen SR in points, signed ("–" unless both splits were run)."""
    if seen.get("SR") is None or unseen.get("SR") is None:
        return "–"
    return f"{100 * (seen['SR'] - unseen['SR']):+.2f}"


def _training(*summaries: dict) -> str:
    """What the agent was trained with (its provenance's ``run.training``, as the command
    that evaluated it recorded it), "–" when no summary says."""
    for s in summaries:
        text = ((s.get("provenance") or {}).get("run") or {}).get("training")
        if text:
            return str(text)
    return "–"


def table1(results: dict) -> str:
    """Markdown: one row per agent, seen and unseen SR/GC/PLWSR/PLWGC (percent), the
    seen-minus-unseen SR gap (points), the episode counts and what the agent was trained
    with (the privileged signals named)."""
    lines = []
    for seen, unseen in PAIRS:
        if not any(seen in r or unseen in r for r in results.values()):
            continue
        kind = seen.split("_")[0]
        lines += [f"**{kind}** | Seen SR | GC | PLWSR | PLWGC | Unseen SR | GC | PLWSR | PLWGC"
                  " | SR seen − unseen | n seen / unseen | trained with",
                  "|".join(["---"] * 12)]
        for agent, by_split in results.items():
            s, u = by_split.get(seen, {}), by_split.get(unseen, {})
            cells = [_pct(s.get(c)) for c in COLUMNS] + [_pct(u.get(c)) for c in COLUMNS]
            lines.append(" | ".join([agent] + cells + [
                _gap(s, u), f"{s.get('episodes', 0)} / {u.get('episodes', 0)}",
                _training(s, u)]))
        lines.append("")
    return "\n".join(lines)


def task_type_table(results: dict, split: str) -> str:
    """Markdown: SR per task type (rows) and agent (columns) on ``split``."""
    agents = [a for a in results if split in results[a]]
    if not agents:
        return ""
    lines = [" | ".join([f"{split} SR (n)"] + agents), "|".join(["---"] * (len(agents) + 1))]
    for t in TASK_TYPES:
        row = []
        for a in agents:
            m = results[a][split].get("by_task_type", {}).get(t)
            row.append("–" if m is None else f"{_pct(m['SR'])} ({m['episodes']})")
        lines.append(" | ".join([t] + row))
    return "\n".join(lines) + "\n"


def error_table(results: dict, split: str) -> str:
    """Markdown: failed episodes by error mode (share of failures) per agent."""
    agents = [a for a in results if split in results[a]]
    if not agents:
        return ""
    lines = [" | ".join([f"{split} errors"] + agents), "|".join(["---"] * (len(agents) + 1))]
    for mode in ERROR_MODES + FAILED_RUNS:
        row = []
        for a in agents:
            counts = results[a][split].get("error_modes", {})
            total = sum(counts.values())
            n = counts.get(mode, 0)
            row.append(f"{n} ({100 * n / total:.0f}%)" if total else "0")
        lines.append(" | ".join([mode] + row))
    return "\n".join(lines) + "\n"


def markdown(results: dict) -> str:
    parts = ["# Results", "", table1(results)]
    splits = sorted({s for r in results.values() for s in r})
    for s in splits:
        parts += [f"## {s}: per task type", "", task_type_table(results, s),
                  f"## {s}: error modes", "", error_table(results, s)]
        failed = failed_runs_list(results, s)
        if failed:
            parts += [f"## {s}: crashed or unavailable episodes (failures, kept in n)", "", failed]
    return "\n".join(parts)


def failed_runs_list(results: dict, split: str) -> str:
    """Markdown bullets: every crashed or unavailable episode of ``split``, per agent."""
    lines = []
    for agent, by_split in results.items():
        for r in by_split.get(split, {}).get("failed_runs", []):
            lines.append(f"- {agent}, episode {r['episode']}: {r['status']} ({r.get('error')})")
    return "\n".join(lines) + ("\n" if lines else "")


# short axis labels of the task types (ALFRED's names overlap under a bar chart)
TASK_LABELS = {"pick_and_place_simple": "pick & place", "pick_two_obj_and_place": "two objects",
               "look_at_obj_in_light": "look in light", "pick_clean_then_place_in_recep": "clean",
               "pick_heat_then_place_in_recep": "heat", "pick_cool_then_place_in_recep": "cool",
               "pick_and_place_with_movable_recep": "movable recep."}


def plot(results: dict, out_dir: Path) -> list[Path]:
    """Bar charts: SR per task type (0-100 %) and error modes, one PNG per split."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for split in sorted({s for r in results.values() for s in r}):
        agents = [a for a in results if split in results[a]]
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 4.2))
        width = 0.8 / max(len(agents), 1)
        x = np.arange(len(TASK_TYPES))
        for k, a in enumerate(agents):
            by = results[a][split].get("by_task_type", {})
            ax1.bar(x + k * width, [100 * by[t]["SR"] if t in by else 0 for t in TASK_TYPES],
                    width, label=a)
            modes = results[a][split].get("error_modes", {})
            ax2.bar(np.arange(len(ERROR_MODES)) + k * width,
                    [modes.get(m, 0) for m in ERROR_MODES], width, label=a)
        ax1.set_xticks(x + width * (len(agents) - 1) / 2,
                       [TASK_LABELS.get(t, t) for t in TASK_TYPES], fontsize=8, rotation=30,
                       ha="right")
        ax1.set_ylim(0, 100)
        ax1.set_ylabel("SR (%)")
        ax1.set_title(f"{split}: success by task type")
        ax2.set_xticks(np.arange(len(ERROR_MODES)) + width * (len(agents) - 1) / 2, ERROR_MODES,
                       fontsize=8, rotation=30, ha="right")
        ax2.set_ylabel("failed episodes")
        ax2.set_title(f"{split}: error modes")
        ax1.legend(fontsize=7)
        fig.tight_layout()
        path = out_dir / f"{split}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
