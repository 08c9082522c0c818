"""``ecl paper``'s concept-reasoning stage (the paper's Table 3), after the closed loop:

1. the supervised video baseline trains on the train scenes' fixed explorations
   (``ecl train video``, into ``MODELS/video``);
2. ``ecl evaluate-reasoning`` on valid_seen with ``--calibrate`` chooses the map
   answerers' thresholds (never on a test split);
3. the same on test_seen and test_unseen, with those thresholds.

Every step resumes from what is on disk. The table goes to ``OUT/reasoning/results.md``
and is appended to ``OUT/results.md``.
"""

from __future__ import annotations

import json
from argparse import Namespace
from pathlib import Path

QUESTIONS = 80             # per split: 40 exist, 40 count
CALIBRATE_ON = "valid_seen"
AGENTS = ("random", "video", "ecl", "ecl-oracle")
SUPERVISION = {"random": "– (the train answers' prior)",
               "video": "the simulator's answers on train scenes (supervised)",
               "ecl": "none beyond the ECL modules' own training",
               "ecl-oracle": "ground-truth depth and segmentation at inference"}


def run_reasoning(out: Path, models: Path, splits: list[str],
                  questions: int = QUESTIONS) -> str:
    """Train the video baseline, calibrate on valid_seen, answer on ``splits``; returns the
    markdown table (also written to ``out/reasoning/results.md``)."""
    from ecl_baselines.video.config import VideoConfig
    from ecl_baselines.video.train import train_video
    from ecl_sim.exploration import SIZE, STEPS
    from tools import evaluate_reasoning as er
    from tools.train_video import model_dir
    root = Path(out) / "reasoning"
    cache = root / "frames"
    train_video(cache, model_dir(models), VideoConfig(), progress=True)
    for split in [CALIBRATE_ON] + [s for s in splits if s != CALIBRATE_ON]:
        er.run(Namespace(models=str(models), split=split, questions=questions, out=str(root),
                         agent=None, cache=str(cache), steps=STEPS, size=SIZE,
                         calibrate=split == CALIBRATE_ON, threads=1, json=False,
                         no_progress=False))
    table = reasoning_table(root, splits)
    (root / "results.md").write_text(table + "\n")
    return table


def reasoning_table(root: Path, splits: list[str]) -> str:
    """Markdown: exist / count accuracy per agent on each split of ``splits`` (from
    ``summary_<split>.json``), with each answerer's supervision and the question counts."""
    by_split = {s: {r["agent"]: r for r in json.loads(
        (Path(root) / f"summary_{s}.json").read_text())} for s in splits}
    head = ["answerer", "supervision"] + [f"{k} {s}" for s in splits for k in ("exist", "count")]
    lines = [" | ".join(head), "|".join(["---"] * len(head))]
    for agent in AGENTS:
        cells = []
        for s in splits:
            r = by_split[s].get(agent)
            cells += ["–", "–"] if r is None else [_pct(r.get("exist_acc")),
                                                   _pct(r.get("count_acc"))]
        lines.append(" | ".join([agent, SUPERVISION[agent]] + cells))
    counts = ", ".join(f"{s}: {_n(by_split[s])}" for s in splits)
    return "\n".join(lines + ["", f"Questions (exist / count): {counts}. Thresholds of "
                              f"ecl and ecl-oracle chosen on {CALIBRATE_ON}."])


def _n(rows: dict) -> str:
    r = next(iter(rows.values()), {})
    return f"{r.get('n_exist', 0)} / {r.get('n_count', 0)}"


def _pct(v) -> str:
    return "–" if v is None else f"{100 * v:.1f}"
