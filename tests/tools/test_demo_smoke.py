"""`ecl demo` end to end on tiny budgets: generate -> train all -> evaluate -> record.

About 6 minutes on 2 shared cores (the parser's generated training text dominates), so
it runs with `make test-slow`."""

from __future__ import annotations

import json

import pytest

from tools.cli import main

MODULES = {"parser", "depth", "depth_supervised", "proposals", "encoder", "concepts", "prior"}


@pytest.mark.slow
def test_the_demo_runs_the_whole_loop_on_tiny_budgets(tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--episodes", "4", "--eval-episodes", "1",
                 "--size", "48", "--scale", "0.01", "--workers", "0"]) == 0
    models = out / "models"
    assert MODULES <= {p.name for p in models.iterdir() if p.is_dir()}
    for sub in MODULES - {"prior"}:
        assert (models / sub / "provenance.json").exists(), sub
    results = json.loads((out / "results.json").read_text())
    assert results["format"] == 2
    assert set(results["agents"]) == {"noop", "random", "ecl-oracle", "ecl"}
    for agent, by_split in results["agents"].items():
        assert set(by_split) == {"valid_seen", "valid_unseen"}, agent
        for split, summary in by_split.items():
            assert summary["complete"] and summary["crashed"] == 0, (agent, split)
            assert summary["provenance"]["benchmark"] == 2
    ecl = results["agents"]["ecl"]["valid_unseen"]["provenance"]["models"]
    assert {"encoder", "concepts", "proposals"} <= set(ecl)
    assert len(list((out / "recordings").glob("*.rrd"))) == 1
    assert (out / "results.md").exists()
