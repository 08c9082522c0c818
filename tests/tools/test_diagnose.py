"""``ecl diagnose funnel`` end to end on a tiny evaluation directory."""

from __future__ import annotations

import functools
import json

import pytest
import torch

from ecl_agent import funnel as fn
from ecl_sim.actions import INTERACT_DISTANCE, INTERACTION
from tools.cli import main
from tools.diagnose import format_funnel

SIZE = 96  # a small camera keeps the two episode runs quick


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """An `ecl evaluate` directory: ecl-oracle (a 2-step parser, so it misreads its task
    and fails) on valid_seen episode 0."""
    from ecl_agent import parser as P
    from ecl_agent.registry import make_agent
    from ecl_sim.evaluation import evaluate
    from tests.ecl_agent.test_parser import TINY_ARGS
    torch.set_num_threads(1)
    run = tmp_path_factory.mktemp("run")
    P.train_parser(run / "models" / "parser", steps=2, **TINY_ARGS)
    evaluate(functools.partial(make_agent, "ecl-oracle", str(run / "models")), "valid_seen",
             1, run / "ecl-oracle", workers=0, progress=False, width=SIZE, height=SIZE)
    return run


def test_funnel_of_the_oracle_agents_failed_episode(tiny_run, capsys):
    record = json.loads((tiny_run / "ecl-oracle" / "valid_seen" / "0000.json").read_text())
    assert not record["success"]
    assert main(["diagnose", "funnel", "--run", str(tiny_run), "--size", str(SIZE),
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    s = out["agents"]["ecl-oracle"]["valid_seen"]
    assert s["episodes"] == 1 and s["crashed"] == 0
    assert s["mismatched"] == 0  # the same agent, the same episode: the same actions
    traces = json.loads((tiny_run / "ecl-oracle" / "funnel_valid_seen.json").read_text())
    objects = traces["episodes"][0]["objects"]
    assert {o["role"] for o in objects} >= {"target"} and len(objects) == s["objects"]
    # acted: exactly the program's classes the record interacted with
    named = {o["cls"] for o in objects}
    acted = {a["target_class"] for a in record["actions"]
             if a["action"] in INTERACTION and a.get("target_class")} & named
    assert {o["cls"] for o in objects if "acted" in o["first"]} == acted
    assert s["passed"]["acted"] == len(acted)
    # the oracle perceives the ground truth: what it proposes it grounds right and maps
    p = s["passed"]
    assert p["seen"] >= p["proposed"] >= 1
    assert p["proposed"] == p["grounded_top1"] == p["grounded_top3"]
    for o in objects:
        if "proposed" in o["first"]:
            assert o["best_iou"] == 1.0 and o["best_rank"] == 0
        if "reached" in o["first"]:
            assert o["min_distance"] <= INTERACT_DISTANCE
    funnel = [s["funnel"][k] for k in fn.STAGES]
    assert funnel == sorted(funnel, reverse=True) and funnel[0] == p["parsed"]

    text = format_funnel(out)  # what the command prints without --json
    assert "ecl-oracle valid_seen: 1 failed episodes re-run" in text
    assert "grounded_top1" in text and "target" in text and "lost at: " in text


def test_clear_errors(tmp_path, tiny_run, capsys):
    def error(*argv) -> str:
        assert main(["diagnose", "funnel", *argv]) == 2
        return capsys.readouterr().err

    (tmp_path / "empty").mkdir()
    assert "no episode records" in error("--run", str(tmp_path / "empty"))
    assert "not a directory" in error("--run", str(tmp_path / "nowhere"))
    assert "--agent ecl: no records" in error("--run", str(tiny_run), "--agent", "ecl")
    assert "parser: missing" in error("--run", str(tiny_run), "--models",
                                      str(tmp_path / "empty"))
    assert "no records in" in error("--run", str(tiny_run), "--split", "valid_unseen")
    expert = tmp_path / "expert_run" / "expert" / "valid_seen"
    expert.mkdir(parents=True)
    (expert / "0000.json").write_text(json.dumps({"success": False}))
    assert "no learned agent" in error("--run", str(tmp_path / "expert_run"))
    assert "the expert has neither" in error("--run", str(tmp_path / "expert_run"),
                                             "--agent", "expert")


def test_only_episodes_the_agent_ran_and_failed_are_re_run(tmp_path):
    from tools.diagnose import failed_records
    split = tmp_path / "ecl" / "valid_seen"
    split.mkdir(parents=True)
    for i, rec in enumerate([{"success": False}, {"success": True},
                             {"success": False, "status": "crashed"},
                             {"success": False, "status": "unavailable"}, {"success": False}]):
        (split / f"{i:04d}.json").write_text(json.dumps(rec))
    assert [p.name for p in failed_records(tmp_path / "ecl", "valid_seen")] == \
        ["0000.json", "0004.json"]
    assert len(failed_records(tmp_path / "ecl", "valid_seen", limit=1)) == 1
    (split / "0005.json").write_text("{not json")
    with pytest.raises(ValueError, match="0005.json: not a valid episode record"):
        failed_records(tmp_path / "ecl", "valid_seen")


def test_text_table_keeps_the_stage_order_of_a_summary_read_back_from_json():
    from tools.diagnose import format_table
    traces = [{"cls": "Apple", "role": "target", "first": {"parsed": 0}, "max_area": 0.01,
               "min_distance": 2.0},
              {"cls": "Fridge", "role": "receptacle", "first": dict.fromkeys(fn.STAGES, 0),
               "max_area": 0.3, "min_distance": 0.8}]
    summary = fn.summarize([{"mismatch": None, "rerun_success": False, "objects": traces}])
    summary = json.loads(json.dumps(summary, sort_keys=True))  # as --json prints it
    text = format_table(summary)
    assert text.splitlines()[0].split()[3:] == ["target", "recep"]
    assert "lost at: seen 1 (nearest 2.00 m); none 1 (median max area 30.00 %" in text
