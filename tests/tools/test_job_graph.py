"""The job graph behind `ecl train all --workers N`: order, parallelism, failure."""

from __future__ import annotations

import sys

import pytest

from tools.job_graph import Job, JobFailed, check_graph, last_progress, run_graph


def _job(name: str, stamp_dir, after=(), seconds: float = 0.0, rc: int = 0) -> Job:
    """A job that records when it started and ended, sleeps, then exits with ``rc``."""
    code = (f"import time, pathlib; d = pathlib.Path({str(stamp_dir)!r}); "
            f"(d / '{name}.start').write_text(repr(time.time())); "
            f"print('step 1/2', end='\\r', flush=True); time.sleep({seconds}); "
            f"print('step 2/2 done', flush=True); "
            f"(d / '{name}.end').write_text(repr(time.time())); raise SystemExit({rc})")
    return Job(name, [sys.executable, "-c", code], tuple(after))


def _t(stamp_dir, name: str, what: str) -> float:
    return float((stamp_dir / f"{name}.{what}").read_text())


def test_jobs_wait_for_their_dependencies_and_run_side_by_side(tmp_path):
    jobs = [_job("a", tmp_path, seconds=1.0), _job("b", tmp_path, seconds=1.0),
            _job("c", tmp_path, after=("a", "b"))]
    seconds = run_graph(jobs, workers=2, log_dir=tmp_path / "logs", echo=lambda s: None,
                        poll=0.05)
    assert set(seconds) == {"a", "b", "c"}
    # a and b overlapped: each started before the other ended
    assert _t(tmp_path, "a", "start") < _t(tmp_path, "b", "end")
    assert _t(tmp_path, "b", "start") < _t(tmp_path, "a", "end")
    assert _t(tmp_path, "c", "start") >= max(_t(tmp_path, "a", "end"), _t(tmp_path, "b", "end"))
    assert "step 2/2 done" in (tmp_path / "logs" / "a.log").read_text()


def test_one_worker_runs_one_job_at_a_time_in_list_order(tmp_path):
    jobs = [_job("a", tmp_path, seconds=0.3), _job("b", tmp_path, seconds=0.3)]
    run_graph(jobs, workers=1, log_dir=tmp_path / "logs", echo=lambda s: None, poll=0.05)
    assert _t(tmp_path, "b", "start") >= _t(tmp_path, "a", "end")


def test_a_failed_job_stops_its_dependents_and_is_named(tmp_path):
    jobs = [_job("bad", tmp_path, rc=3), _job("slow", tmp_path, seconds=0.5),
            _job("after_bad", tmp_path, after=("bad",))]
    with pytest.raises(JobFailed, match=r"'bad' failed \(exit 3\).*bad\.log"):
        run_graph(jobs, workers=2, log_dir=tmp_path / "logs", echo=lambda s: None, poll=0.05)
    assert (tmp_path / "slow.end").exists()  # the running job was allowed to finish
    assert not (tmp_path / "after_bad.start").exists()


@pytest.mark.parametrize("jobs, message", [
    ([Job("a", ["x"], ("nope",))], "unknown jobs"),
    ([Job("a", ["x"]), Job("a", ["y"])], "duplicate"),
    ([Job("a", ["x"], ("b",)), Job("b", ["y"], ("a",))], "cycle"),
])
def test_bad_graphs_are_refused_with_the_culprit(jobs, message):
    with pytest.raises(ValueError, match=message):
        check_graph(jobs)


def test_last_progress_reads_the_latest_progress_bar_redraw(tmp_path):
    log = tmp_path / "x.log"
    log.write_text("loading\ndepth:  10%|#  | 10/100\rdepth:  20%|## | 20/100\r")
    assert last_progress(log).startswith("depth:  20%")
    assert last_progress(tmp_path / "missing.log") == ""


def test_train_all_waits_concepts_and_prior_for_the_models_they_read():
    from pathlib import Path

    from tools.train import _plan, budget_steps
    plan = {name: after for name, _, _, after in _plan(Path("D"), Path("O"),
                                                        budget_steps("demo", 1.0))}
    assert set(plan) == {"parser", "depth", "depth_supervised", "proposals", "encoder",
                         "concepts", "prior"}
    assert set(plan["concepts"]) == {"depth", "proposals", "encoder"}
    assert {"depth", "proposals", "encoder", "concepts"} <= set(plan["prior"])
    assert budget_steps("paper", 1.0)["proposals"] == 6000
    paper = {name: after for name, _, _, after in _plan(Path("D"), Path("O"),
                                                         budget_steps("paper", 1.0))}
    assert set(paper["concepts_paper"]) == {"proposals"}   # the paper's recipe: no tracker
    argv = {name: a for name, _, a, _ in _plan(Path("D"), Path("O"), budget_steps("paper", 1.0))}
    assert "--encoder-dir" in argv["concepts"] and "--encoder-dir" not in argv["concepts_paper"]
    # the geometric tracker's ablation: the shipped recipe's inputs, predicted proposals
    assert set(paper["concepts_geometric"]) == {"depth", "proposals", "encoder"}
    assert argv["concepts_geometric"][:4] == ["--recipe", "propagated", "--association",
                                              "geometric"]
    # the end-to-end baseline: paper budget only, on the same data, waiting for nothing
    assert "bc_et" not in plan and paper["bc_et"] == ()
    assert argv["bc_et"][:4] == ["--data", "D", "--out", "O"] and "--batch" in argv["bc_et"]
    # Seq2Seq beside it, and the learned search policy (scenes only): paper budget only
    assert "bc_seq2seq" not in plan and paper["bc_seq2seq"] == ()
    assert argv["bc_seq2seq"][argv["bc_seq2seq"].index("--arch") + 1] == "seq2seq"
    assert "search_policy" not in plan and paper["search_policy"] == ()
    assert argv["search_policy"][:2] == ["--out", "O/search_policy"]
    assert budget_steps("demo", 0.5)["depth"] == 200
