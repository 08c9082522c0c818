"""What makes a result trustworthy: per-episode determinism, honest floors, failures that
stay in n, and provenance that refuses to mix runs."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from ecl_sim import report
from ecl_sim.agent import EpisodeStart
from ecl_sim.env import HouseholdEnv
from ecl_sim.evaluation import (EvalJob, EvalWorker, evaluate, failure_record, load_records,
                                summarize_records)
from ecl_sim.floor_agents import NoopAgent, RandomAgent, random_box
from ecl_sim.provenance import (ProvenanceError, check_training_data, differences,
                                directory_hash, provenance, write_training_record)
from ecl_sim.splits import list_scenes, load_scene
from ecl_sim.tasks import feasible_tasks, goal_conditions, initial_state

SIZE = 64
EPISODES = (0, 1)


def _actions(records):
    return {r["episode"]: [(a["action"], a["success"]) for a in r["actions"]] for r in records}


def test_an_episode_acts_the_same_whatever_the_workers_and_the_order(tmp_path):
    """The random agent draws from the episode's seed: in-process, in two worker
    processes and in reverse order in one process, every episode's actions agree."""
    n = len(EPISODES)
    evaluate(RandomAgent, "valid_unseen", n, tmp_path / "w0", workers=0, progress=False,
             width=SIZE, height=SIZE)
    evaluate(RandomAgent, "valid_unseen", n, tmp_path / "w2", workers=2, progress=False,
             width=SIZE, height=SIZE)
    worker = EvalWorker(RandomAgent, SIZE, SIZE)
    worker.setup()
    try:
        reverse = [worker.run(EvalJob("valid_unseen", i, str(tmp_path)))["record"]
                   for i in reversed(EPISODES)]
    finally:
        worker.close()
    w0, w2 = (_actions(load_records(tmp_path / d, "valid_unseen")) for d in ("w0", "w2"))
    assert w0 == w2 == _actions(reverse)
    assert len({tuple(v) for v in w0.values()}) == n  # the episodes do differ
    assert all(len(v) > 1 for v in w0.values())


def test_random_agent_follows_its_seed_and_masks_stay_in_frame():
    def run(seed):
        agent = RandomAgent()
        agent.reset(EpisodeStart("x", [], width=40, height=30, seed=seed))
        return [agent.act({}) for _ in range(50)]
    a, b, c = run(7), run(7), run(8)
    assert [x["action"] for x in a] == [x["action"] for x in b] != [x["action"] for x in c]
    assert all(np.array_equal(x.get("mask"), y.get("mask")) for x, y in zip(a, b)
               if "mask" in x)
    assert all(x["action"] != "Stop" for x in a)
    mask = random_box(np.random.default_rng(0), (30, 40))
    rows, cols = np.nonzero(mask)
    assert mask.shape == (30, 40) and 0 < mask.sum() < 30 * 40
    assert mask.sum() == (np.ptp(rows) + 1) * (np.ptp(cols) + 1)  # one filled box


def test_no_feasible_task_starts_with_a_goal_condition_met():
    """The floor is zero by construction: ALFRED's counters give nothing at the start."""
    for split in ("valid_seen", "valid_unseen"):
        for scene_id in list_scenes(split)[:2]:
            spec = load_scene(scene_id)
            state = initial_state(spec)
            tasks = feasible_tasks(spec)
            assert tasks
            assert all(goal_conditions(t, state)[0] == 0 for t in tasks), scene_id


def test_noop_scores_zero_and_records_carry_provenance(tmp_path):
    prov = provenance(["valid_seen"], run={"agent": "noop", "size": SIZE})
    s = evaluate(NoopAgent, "valid_seen", 2, tmp_path / "noop", workers=0, progress=False,
                 width=SIZE, height=SIZE, provenance=prov)
    assert s["SR"] == 0.0 and s["GC"] == 0.0 and s["PLWGC"] == 0.0 and s["episodes"] == 2
    rec = load_records(tmp_path / "noop", "valid_seen")[0]
    assert set(rec["provenance"]) == {"code", "benchmark", "scenes", "models", "data", "run"}
    assert rec["provenance"]["scenes"].keys() == {"valid_seen"}
    results = report.merge_results(tmp_path / "results.json", "noop", "valid_seen", s)
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["provenance"]["benchmark"] == prov["benchmark"]
    assert results["noop"]["valid_seen"]["provenance"]["run"]["agent"] == "noop"


def test_evaluate_refuses_to_mix_provenances(tmp_path):
    base = provenance(["valid_seen"], run={"agent": "noop", "size": SIZE})
    evaluate(NoopAgent, "valid_seen", 1, tmp_path / "a", workers=0, progress=False,
             width=SIZE, height=SIZE, provenance=base)
    other = {**base, "models": {"concepts": "0" * 64}, "run": {"agent": "noop", "size": 96}}
    with pytest.raises(ProvenanceError, match=r"models\.concepts.*run\.size: 64 != 96"):
        evaluate(NoopAgent, "valid_seen", 2, tmp_path / "a", workers=0, progress=False,
                 width=SIZE, height=SIZE, provenance=other)
    assert len(load_records(tmp_path / "a", "valid_seen")) == 1  # nothing was added


def test_results_file_refuses_another_run(tmp_path):
    path = tmp_path / "results.json"
    summary = {"SR": 0.0, "provenance": {"code": {"commit": "a" * 40}, "benchmark": 2}}
    report.merge_results(path, "noop", "valid_seen", summary)
    later = {"SR": 0.0, "provenance": {"code": {"commit": "b" * 40}, "benchmark": 2}}
    with pytest.raises(ProvenanceError, match="code.commit"):
        report.merge_results(path, "random", "valid_seen", later)
    path.write_text(json.dumps({"noop": {"valid_seen": {}}}))  # the format before
    with pytest.raises(ValueError, match="format 2"):
        report.read_results(path)


def test_crashed_and_unavailable_episodes_stay_in_n():
    ok = {"episode": 0, "task_type": "pick_and_place_simple", "goal_met": 1, "goal_total": 1,
          "success": True, "strict_success": True, "agent_steps": 10, "expert_steps": 10,
          "actions": [], "agent_events": []}
    crashed = failure_record(EvalJob("valid_seen", 1, "x"), {
        "status": "crashed", "error": "boom", "episode": {
            "task_type": "pick_and_place_simple", "goal_total": 2, "expert_steps": 10}})
    unavailable = failure_record(EvalJob("valid_seen", 2, "x"),
                                 {"status": "unavailable", "error": "no task"})
    s = summarize_records([ok, crashed, unavailable])
    assert s["episodes"] == 3 and s["SR"] == pytest.approx(1 / 3)
    assert s["GC"] == pytest.approx(1 / 3)  # 1 of 1 + 0 of 2 conditions
    assert s["PLWSR"] == pytest.approx(0.5)  # L* known for the crashed one only
    assert [r["status"] for r in s["failed_runs"]] == ["crashed", "unavailable"]
    assert s["error_modes"]["crashed"] == s["error_modes"]["unavailable"] == 1
    md = report.markdown({"agent": {"valid_seen": s}})
    assert "episode 1: crashed (boom)" in md and "episode 2: unavailable" in md


class Crasher(NoopAgent):
    def act(self, observation):
        raise RuntimeError("agent bug")


def test_a_crashing_agent_is_a_failure_not_a_missing_episode(tmp_path):
    s = evaluate(Crasher, "valid_seen", 2, tmp_path / "c", workers=0, progress=False,
                 width=SIZE, height=SIZE)
    assert s["episodes"] == 2 and s["SR"] == 0.0 and s["crashed"] == 2
    assert s["GC"] == 0.0  # the crashed episodes' conditions are in the denominator
    rec = load_records(tmp_path / "c", "valid_seen")[0]
    assert rec["status"] == "crashed" and "agent bug" in rec["error"]


def test_training_refuses_to_resume_on_other_demonstrations(tmp_path):
    data = {"manifest": "1" * 64, "trajectories": 3, "split": "train"}
    write_training_record(tmp_path, data, {"steps": 5})
    check_training_data(tmp_path, data)  # the same data resumes
    with pytest.raises(ProvenanceError, match="111111111111.*3 trajectories"):
        check_training_data(tmp_path, {**data, "manifest": "2" * 64, "trajectories": 4})


def test_model_hash_follows_content_not_caches(tmp_path):
    (tmp_path / "model.pt").write_bytes(b"weights")
    h = directory_hash(tmp_path)
    for cache in ("cache", "feature_cache"):  # the parser's examples, proposal features
        (tmp_path / cache).mkdir()
        (tmp_path / cache / "x.json").write_text("[]")
    write_training_record(tmp_path, None, {})
    assert directory_hash(tmp_path) == h
    (tmp_path / "model.pt").write_bytes(b"other weights")
    assert directory_hash(tmp_path) != h


def test_differences_name_every_leaf():
    a = {"code": {"commit": "x", "dirty": False}, "models": {"p": "1"}}
    b = {"code": {"commit": "x", "dirty": True}, "models": {"p": "1", "q": "2"}}
    assert differences(a, b) == ["code.dirty: false != true", "models.q: null != \"2\""]
    assert differences(a, a) == []
