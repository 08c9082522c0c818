"""Dataset generation: determinism, rejection bookkeeping, crash isolation, kill -9 and
resume. The env-free SyntheticProducer exercises the process/IO machinery quickly; the
real expert runs in test_replay.py and in the slow tests here."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ecl_sim import dataset as ds
from ecl_sim.generate import SyntheticProducer, episode_seed, generate
from ecl_sim.splits import list_scenes

REPO = Path(__file__).resolve().parents[2]


def _snapshot(root: Path, split: str = "train") -> dict:
    """<task>/<trial> -> {file: sha256} as found on disk (not trusting the manifest)."""
    split_dir = root / split
    out = {}
    for d in sorted(p for p in split_dir.glob("*/*") if p.is_dir()):
        out[f"{d.parent.name}/{d.name}"] = {str(f.relative_to(d)): ds.sha256_file(f)
                       for f in sorted(d.rglob("*")) if f.is_file()}
    return out


def test_seeds_and_scenes_are_deterministic(tmp_path):
    s = generate("train", 3, tmp_path, workers=0, producer=SyntheticProducer(reject={1: 2}),
                 progress=False)
    assert s["accepted"] == 3 and s["rejected_by_reason"] == {"injected rejection": 2}
    scenes = list_scenes("train")
    entries = sorted(ds.read_manifest(tmp_path / "train").values(), key=lambda e: e["episode"])
    for k, e in enumerate(entries):
        attempt = 2 if k == 1 else 0  # episode 1 moved on twice
        assert e["attempt"] == attempt
        assert e["seed"] == episode_seed("train", k, attempt, 0)
        assert e["scene_id"] == scenes[k % len(scenes)]
        assert e["task_id"] == f"trial_{scenes[k]}_s{e['seed']}"
        assert e["path"].endswith("/" + e["task_id"])
    assert episode_seed("train", 0, 0, 0) != episode_seed("train", 0, 0, 1)
    assert episode_seed("train", 0, 0) != episode_seed("valid_seen", 0, 0)


def test_same_seed_identical_files_across_worker_counts(tmp_path):
    prod = SyntheticProducer(steps=5)
    a = generate("train", 4, tmp_path / "a", workers=0, producer=prod, progress=False)
    b = generate("train", 4, tmp_path / "b", workers=2, producer=prod, progress=False)
    assert a["accepted"] == b["accepted"] == 4
    sa, sb = _snapshot(tmp_path / "a"), _snapshot(tmp_path / "b")
    assert sa == sb and len(sa) == 4
    tid = next(iter(sa))
    assert ((tmp_path / "a" / "train" / tid / ds.TRAJ_JSON).read_bytes()
            == (tmp_path / "b" / "train" / tid / ds.TRAJ_JSON).read_bytes())
    assert (tmp_path / "a" / ds.SPLITS_JSON).read_bytes() == \
        (tmp_path / "b" / ds.SPLITS_JSON).read_bytes()
    c = generate("train", 4, tmp_path / "c", workers=0, producer=prod, seed=1, progress=False)
    assert c["accepted"] == 4 and not set(_snapshot(tmp_path / "c")) & set(sa)


def test_unfilled_episode_and_rates(tmp_path):
    s = generate("train", 3, tmp_path, workers=0, max_attempts=3,
                 producer=SyntheticProducer(reject={2: 99}), progress=False)
    assert s["accepted"] == 2 and s["unfilled"] == 1 and s["unfilled_episodes"] == [2]
    assert s["rejected"] == 3 and s["attempts"] == 5
    assert s["expert_success_rate"] == 1.0
    assert s["expert_success_rate_attempted"] == pytest.approx(2 / 5, abs=1e-4)
    assert not s["complete"]


def test_summary_accounts_for_start_up_and_worker_time(tmp_path):
    """The timing block says where wall time went; the benchmark's rate excludes the
    one-off start-up of the worker processes and reports it apart."""
    from ecl_sim.generate_bench import _throughput
    s = generate("train", 4, tmp_path, workers=2, progress=False,
                 producer=SyntheticProducer(delay=0.02))
    t = s["timing"]
    assert t["startup_s"] > 0  # spawning a process and importing take time
    assert 0 <= t["setup_s"] <= t["startup_s"]  # the worker's own set-up is part of it
    assert t["worker_run_s"] >= 4 * 5 * 0.02  # every job's frames slept
    assert 0 < t["utilisation"] <= 1 and 0 <= t["parent_s"] < s["seconds"]
    rates = _throughput(s)
    working = s["seconds"] - t["startup_s"]
    assert rates["traj_per_min"] == pytest.approx(4 / working * 60, rel=1e-2)
    assert rates["traj_per_min"] > rates["traj_per_min_end_to_end"]


def test_crashed_workers_are_isolated(tmp_path):
    prod = SyntheticProducer(raise_on=(1,), segfault_on=(3,), reject={1: 2})
    s = generate("train", 6, tmp_path, workers=2, producer=prod, progress=False)
    assert s["accepted"] == 4 and s["crashed"] == 2
    assert s["rejected_by_reason"] == {"injected rejection": 2}  # counted before the crash
    by_ep = {c["episode"]: c["error"] for c in s["crashes"]}
    assert "injected failure in episode 1" in by_ep[1]
    assert "SIGSEGV" in by_ep[3]
    done = sorted(e["episode"] for e in ds.read_manifest(tmp_path / "train").values())
    assert done == [0, 2, 4, 5]
    assert not [p for p in (tmp_path / "train").iterdir() if p.name.startswith(".tmp")]
    # the same run without the faults completes exactly the missing episodes
    r = generate("train", 6, tmp_path, workers=2, producer=SyntheticProducer(), progress=False)
    assert r["already_done"] == 4 and r["accepted"] == 2 and r["complete"]
    ref = generate("train", 6, tmp_path / "ref", workers=0, producer=SyntheticProducer(),
                   progress=False)
    assert ref["accepted"] == 6
    assert _snapshot(tmp_path) == _snapshot(tmp_path / "ref")


def test_settings_mismatch_refused(tmp_path):
    generate("train", 1, tmp_path, workers=0, producer=SyntheticProducer(), progress=False)
    with pytest.raises(ValueError, match="other settings.*width"):
        generate("train", 2, tmp_path, workers=0, producer=SyntheticProducer(width=40),
                 progress=False)
    with pytest.raises(ValueError, match="seed"):
        generate("train", 2, tmp_path, workers=0, seed=5, producer=SyntheticProducer(),
                 progress=False)


def test_a_version_1_split_is_not_extended_but_pointed_to_the_conversion(tmp_path):
    split = tmp_path / "train"
    old = split / "pick_and_place_simple-Apple-None-CounterTop-kitchen_0000_p0-s7"
    (old / "frames").mkdir(parents=True)
    (old / "traj_data.json").write_text("{}")
    settings = dict(format_version=1, seed=0, max_attempts=10, **SyntheticProducer().settings())
    (split / "generation.json").write_text(json.dumps(settings))
    with pytest.raises(ValueError, match="format_version: 1 -> 2.*ecl dataset convert"):
        generate("train", 1, tmp_path, workers=0, producer=SyntheticProducer(), progress=False)
    assert (old / "traj_data.json").exists()  # nothing of the old dataset was touched


def test_one_writer_per_split(tmp_path):
    with ds.SplitLock(tmp_path / "train"):
        with pytest.raises(RuntimeError, match="another generation is writing"):
            generate("train", 1, tmp_path, workers=0, producer=SyntheticProducer(),
                     progress=False)
        generate("valid_seen", 1, tmp_path, workers=0, producer=SyntheticProducer(),
                 progress=False)  # other splits are free
    assert generate("train", 1, tmp_path, workers=0, producer=SyntheticProducer(),
                    progress=False)["accepted"] == 1


_KILL_SCRIPT = """
import sys
from ecl_sim.generate import SyntheticProducer, generate
generate("train", {n}, sys.argv[1], workers=2, progress=False,
         producer=SyntheticProducer(steps=8, delay={delay}, width=48, height=40))
"""


def _run_and_kill(out: Path, n: int, delay: float, script: str, min_lines: int = 1,
                  timeout: float = 60.0) -> int:
    proc = subprocess.Popen([sys.executable, "-c", script.format(n=n, delay=delay), str(out)],
                            cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    manifest = out / "train" / ds.MANIFEST
    t0 = time.time()
    try:
        while time.time() - t0 < timeout:
            if manifest.exists() and manifest.read_text().count("\n") >= min_lines:
                break
            if proc.poll() is not None:
                pytest.fail(f"generation ended before it could be killed: "
                            f"{proc.stderr.read().decode()[-2000:]}")
            time.sleep(0.01)
        else:
            pytest.fail("no trajectory landed in time")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    lines = manifest.read_text().count("\n")
    return lines


def _assert_no_writers_left(split_dir: Path) -> None:
    """Workers die with their parent: nothing keeps writing after the kill."""
    def listing():
        return sorted((p.name, p.stat().st_mtime_ns) for p in split_dir.rglob("*"))
    time.sleep(0.3)
    before = listing()
    time.sleep(0.5)
    assert listing() == before


def test_kill_9_then_resume_equals_uninterrupted(tmp_path):
    n = 6
    out = tmp_path / "killed"
    lines = _run_and_kill(out, n, 0.03, _KILL_SCRIPT)
    assert 1 <= lines < n, "the kill should land mid-run"
    _assert_no_writers_left(out / "train")
    r = generate("train", n, out, workers=2, progress=False,
                 producer=SyntheticProducer(steps=8, width=48, height=40))
    assert r["complete"] and r["already_done"] + r["accepted"] == n
    assert r["already_done"] >= lines - 1
    ref = generate("train", n, tmp_path / "ref", workers=2, progress=False,
                   producer=SyntheticProducer(steps=8, width=48, height=40))
    assert ref["accepted"] == n
    assert _snapshot(out) == _snapshot(tmp_path / "ref")
    m_out = ds.read_manifest(out / "train")
    m_ref = ds.read_manifest(tmp_path / "ref" / "train")
    assert len(m_out) == n and (out / "train" / ds.MANIFEST).read_text().count("\n") == n
    assert {k: v["files"] for k, v in m_out.items()} == {k: v["files"] for k, v in m_ref.items()}
    assert sorted(p.name for p in (out / "train").iterdir()) == \
        sorted(p.name for p in (tmp_path / "ref" / "train").iterdir())
    for d in ds.trajectory_dirs(out, "train"):
        ds.load_trajectory(d)  # every checksum verifies


def test_ray_missing_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if not installed
    with pytest.raises(RuntimeError, match=r"pip install 'ecl-sim\[ray\]'"):
        generate("train", 1, tmp_path, executor="ray", producer=SyntheticProducer(),
                 progress=False)
    assert not (tmp_path / "train").exists()


def test_worker_times_itself_so_any_executor_reports_real_timing(tmp_path):
    """Ray's actors report no process timing: the generation worker measures its own
    set-up and job time, and the summary leaves out only what Ray hides (start-up)."""
    from ecl_sim.generate import GenerateWorker, Job, _timing_summary
    w = GenerateWorker(SyntheticProducer(delay=0.01))
    w.setup()
    jobs = [Job("train", k, "kitchen_0000_p0", 0, 2, str(tmp_path)) for k in range(2)]
    first, second = w.run(jobs[0]), w.run(jobs[1])
    assert first["status"] == second["status"] == "accepted"
    assert first["timing"]["run_s"] >= 5 * 0.01 and second["timing"]["run_s"] >= 5 * 0.01
    assert "worker_setup_s" in first["timing"] and "worker_setup_s" not in second["timing"]
    timing = {"run_s": 0.5, "startup_s": [], "setup_s": [0.2], "parent_s": 0.1}
    ray = _timing_summary(timing, 1.0, 2, "ray")
    assert ray == {"parent_s": 0.1, "setup_s": 0.2, "utilisation": 0.25, "worker_run_s": 0.5}
    assert _timing_summary(timing, 1.0, 2)["startup_s"] == 0.0


def test_ray_executor(tmp_path):
    pytest.importorskip("ray")
    s = generate("train", 3, tmp_path / "ray", workers=2, executor="ray", progress=False,
                 producer=SyntheticProducer(raise_on=(1,)))
    assert s["accepted"] == 2 and s["crashed"] == 1
    generate("train", 3, tmp_path / "ref", workers=0, progress=False,
                   producer=SyntheticProducer(raise_on=(1,)))
    assert _snapshot(tmp_path / "ray") == _snapshot(tmp_path / "ref")
    t = s["timing"]
    assert "startup_s" not in t and t["worker_run_s"] > 0 and t["utilisation"] > 0


# --- the real expert ----------------------------------------------------------------------

# Three cheap episodes (the expert accepts early attempts here); 64x64 keeps them fast.
REAL_SCENES = ["bathroom_0003_p0", "kitchen_0000_p0", "bathroom_0000_p0"]
REAL_SIZE = 64


def scenes_root_for(tmp_path_factory, ids, split="train"):
    """The benchmark's scenes/ if it holds ``ids``, else those scenes generated into a
    temporary root (the generator is deterministic: same files)."""
    from ecl_sim.splits import SCENES_DIR, generate_ref, scene_path, split_refs
    if all(scene_path(split, s).exists() for s in ids):
        return SCENES_DIR
    root = tmp_path_factory.mktemp("scenes")
    refs = {r.scene_id: r for r in split_refs(split)}
    for s in ids:
        p = scene_path(split, s, root)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(generate_ref(refs[s]).to_json())
    return root


_REAL_KILL_SCRIPT = """
import sys
from ecl_sim.generate import generate
generate("train", {n}, sys.argv[1], workers=2, progress=False, width=%d, height=%d,
         scenes=%r, scenes_root=%r)
"""


def test_kill_9_then_resume_real_expert(tmp_path, tmp_path_factory):
    root = scenes_root_for(tmp_path_factory, REAL_SCENES)
    n = len(REAL_SCENES)
    kw = dict(width=REAL_SIZE, height=REAL_SIZE, scenes=REAL_SCENES, scenes_root=root,
              progress=False)
    out = tmp_path / "killed"
    script = _REAL_KILL_SCRIPT % (REAL_SIZE, REAL_SIZE, REAL_SCENES, str(root))
    lines = _run_and_kill(out, n, 0, script, timeout=120)
    assert lines < n, "the kill should land before the end"
    _assert_no_writers_left(out / "train")
    r = generate("train", n, out, workers=2, **kw)
    assert r["crashed"] == 0 and r["complete"], r
    assert r["already_done"] + r["accepted"] == n
    ref = generate("train", n, tmp_path / "ref", workers=0, **kw)  # in-process: same bytes
    assert ref["accepted"] == n and ref["expert_success_rate"] == 1.0
    assert _snapshot(out) == _snapshot(tmp_path / "ref")
    assert (out / "train" / ds.MANIFEST).read_text().count("\n") == n
    for d in ds.trajectory_dirs(out, "train"):
        data = ds.load_trajectory(d)
        assert data["goal_conditions"][0] == data["goal_conditions"][1] > 0
        assert data["image_size"] == {"height": REAL_SIZE, "width": REAL_SIZE}
        assert ds.load_frame(d, 0)["rgb"].shape == (REAL_SIZE, REAL_SIZE, 3)
