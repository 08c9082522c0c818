"""Demonstration datasets at scale: the scripted expert, recorded into :mod:`ecl_sim.dataset`.

``generate(split, episodes, out, workers)`` fills ``<out>/<split>/`` with ``episodes``
trajectories. It is deterministic and resumable:

* **Episodes and seeds.** An episode is what :mod:`ecl_sim.episodes` defines, with
  the generator's seed stream: episode ``k`` of split ``S`` uses scene
  ``list_scenes(S)[k % n]``. Its attempt ``j`` (0, 1, ...) uses the seed
  :func:`episode_seed` ``(S, k, j, seed)``: the task is ``sample_task(spec,
  np.random.default_rng(seed))``, the language generator draws from
  ``default_rng([seed, 1])``, and the env is reset with ``seed``. An attempt whose
  task is infeasible or whose expert fails (or does not meet every goal condition) is
  *rejected* (counted by reason) and the episode moves on to attempt ``j + 1``, up to
  ``max_attempts``; an episode that exhausts them is *unfilled*. Which seed fills
  episode ``k`` therefore never depends on scheduling, so "N accepted" and every
  file's bytes are reproducible.
* **Processes.** ``workers >= 1`` worker processes (``spawn``), each keeping one env,
  take one episode at a time. A worker that raises, segfaults or is killed costs only
  its episode, counted as ``crashed`` (with the error); a fresh worker replaces it.
  ``workers=0`` runs in-process (no crash isolation; for debugging).
* **Atomic, resumable output.** Workers write ``<split>/.tmp-<task_id>-<pid>``; the
  parent renames it into place and then appends the manifest line (fsync). On start
  :func:`ecl_sim.dataset.prepare_split` removes ``.tmp-*`` leftovers, torn manifest
  lines and unlisted folders, and episodes already in the manifest are skipped: a rerun
  after ``kill -9`` completes the set with identical files and no duplicates. Workers
  die with their parent (``PR_SET_PDEATHSIG``), so a killed run leaves no writer behind.
  ``<split>/generation.json`` pins the settings (seed, image size, RGB format, renderer):
  resuming with different ones is refused. One writer per split at a time
  (:class:`ecl_sim.dataset.SplitLock`, an ``flock`` the kernel drops if the writer dies).
* Worker processes use the ``spawn`` start method: a script that calls :func:`generate`
  with ``workers >= 1`` needs the usual ``if __name__ == "__main__":`` guard.
* ``record=True`` also writes a Rerun recording of each accepted episode, logged live by
  :class:`ecl_sim.recording.EpisodeRecorder` (with the privileged info), to
  ``<out>/recordings/<split>/<task_id>.rrd`` (moved into place after the commit; outside
  the checksummed trajectory folder).
* ``executor="ray"`` runs the same jobs on Ray actors (optional extra ``ecl-sim[ray]``;
  ``out`` must be on a filesystem the actors share).

The summary (also what ``ecl generate --json`` prints) is described in :func:`generate`.
What a worker runs for one attempt is a *producer*: :class:`ecl_sim.producers.EnvProducer`
(the expert in the env) or :class:`ecl_sim.synthetic_producer.SyntheticProducer` (no
env, for tests); one demonstration's files come from
:class:`ecl_sim.demonstration.TrajectoryRecorder`; ``ecl bench generate`` is
:mod:`ecl_sim.generate_bench`.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ecl_sim import dataset as ds
from ecl_sim import pool
from ecl_sim.demonstration import TrajectoryRecorder, trajectory_path  # noqa: F401
from ecl_sim.episodes import Rejected, generation_rule, scene_for
from ecl_sim.producers import DEFAULT_SIZE, EnvProducer, Job
from ecl_sim.synthetic_producer import SyntheticProducer  # noqa: F401

DEFAULT_MAX_ATTEMPTS = 10


def episode_seed(split: str, episode: int, attempt: int, seed: int = 0) -> int:
    """The seed of attempt ``attempt`` of episode ``episode`` (31-bit, from sha256)."""
    return generation_rule(seed).attempt_seed(split, episode, attempt)


# --------------------------------------------------------------------------------------
# Running jobs
# --------------------------------------------------------------------------------------

def run_job(producer, job: Job) -> dict:
    """All attempts of one episode, in this process: ``{"status": "accepted" | "unfilled" |
    "crashed", "rejections": [[reason, expert_ran], ...], ...}``. An exception other than
    :class:`Rejected` ends the episode as ``crashed`` (with ``error`` and ``traceback``)."""
    rejections: list[list] = []
    try:
        for attempt in range(job.max_attempts):
            seed = episode_seed(job.split, job.episode, attempt, job.seed)
            try:
                tmp, entry = producer.attempt(job, attempt, seed)
            except Rejected as r:
                rejections.append([r.reason, bool(r.expert_ran),
                                   f"episode {job.episode} {job.scene_id} seed {seed}: {r}"])
                continue
            out = {"status": "accepted", "tmp": str(tmp), "entry": entry,
                   "rejections": rejections}
            rrd = entry.pop("_recording", None)
            if rrd:
                out["recording"] = rrd  # (tmp path, final path), moved after the commit
            return out
    except Exception as e:
        return {"status": "crashed", "error": pool.error_text(e), "traceback": traceback.format_exc(),
                "rejections": rejections}
    return {"status": "unfilled", "rejections": rejections}


@dataclass
class GenerateWorker:
    """The pool worker of a generation run: all attempts of one episode per job.

    It times itself, whatever runs it: ``result["timing"]["run_s"]`` (this job) and, on
    the first job after a ``setup``, ``setup_s`` (imports and env construction), so the
    summary's timing is real under Ray too (whose actors report nothing else)."""

    producer: object
    _setup_s: float | None = field(default=None, repr=False)

    def setup(self) -> None:
        t = time.perf_counter()
        self.producer.setup()
        self._setup_s = time.perf_counter() - t

    def close(self) -> None:
        self.producer.close()

    def run(self, job: Job) -> dict:
        t = time.perf_counter()
        result = run_job(self.producer, job)
        timing = result.setdefault("timing", {})
        timing["run_s"] = time.perf_counter() - t
        if self._setup_s is not None:
            timing["worker_setup_s"] = self._setup_s
            self._setup_s = None
        return result


def _remove_tmp_of(split_dir: Path, pid: int | None) -> None:
    if pid is None or not split_dir.exists():
        return
    for child in split_dir.iterdir():
        if child.name.startswith(ds.TMP_PREFIX) and child.name.endswith(f"-{pid}"):
            shutil.rmtree(child, ignore_errors=True)


# --------------------------------------------------------------------------------------
# The generation job
# --------------------------------------------------------------------------------------

def _check_settings(split_dir: Path, settings: dict) -> None:
    path = split_dir / "generation.json"
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except json.JSONDecodeError:
            old = None
        if old is not None and old != settings:
            diff = {k: (old.get(k), settings.get(k)) for k in set(old) | set(settings)
                    if old.get(k) != settings.get(k)}
            hint = (f"; {ds.CONVERT_HINT} first" if "format_version" in diff else
                    "; use the same settings to resume, or another --out")
            raise ValueError(f"{split_dir} was generated with other settings "
                             f"({', '.join(f'{k}: {a!r} -> {b!r}' for k, (a, b) in sorted(diff.items()))})"
                             f"{hint}")
        if old is not None:
            return
    tmp = split_dir / f"{ds.TMP_PREFIX}generation-{os.getpid()}"
    tmp.write_text(json.dumps(settings, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)


def generate(split: str, episodes: int, out: str | Path, workers: int = 1, seed: int = 0,
             executor: str = "local", progress: bool = True, record: bool = False,
             width: int = DEFAULT_SIZE, height: int = DEFAULT_SIZE, rgb_format: str = "png",
             max_attempts: int = DEFAULT_MAX_ATTEMPTS, scenes: list[str] | None = None,
             producer=None, scenes_root: str | Path | None = None, egl: bool = False) -> dict:
    """Generate (or complete) episodes ``0 .. episodes-1`` of ``split`` into ``out``.

    Args:
        scenes: scene ids to cycle through (default ``list_scenes(split)``).
        producer: what runs an attempt (default :class:`EnvProducer` with ``width``,
            ``height``, ``rgb_format``, ``scenes_root``); tests pass a
            :class:`SyntheticProducer`.

    Returns the summary: ``accepted`` (trajectories written by this run), ``already_done``
    (skipped: in the manifest before), ``complete`` (all episodes now in the manifest),
    ``unfilled`` (episodes whose ``max_attempts`` attempts were all rejected),
    ``crashed`` (episodes whose worker raised or died) and ``crashes`` (their errors),
    ``rejected`` / ``rejected_by_reason`` (attempts) with up to three
    ``rejected_examples`` per reason (episode, scene, seed, detail), ``attempts``,
    ``expert_success_rate`` (accepted demos whose final state meets every goal
    condition, over accepted: 1.0 by construction, checked from the records),
    ``expert_success_rate_attempted`` (accepted over attempts where the expert ran,
    i.e. excluding infeasible scenes), ``by_task_type`` /
    ``by_room_type`` (accepted by this run), ``frames``, ``bytes``, ``bytes_per_frame``
    (frame files only), ``seconds``, ``traj_per_min``, ``timing`` (see :func:`_timing_summary`), ``dataset``
    (the split's card).
    """
    from ecl_sim.splits import list_scenes
    _check_arguments(split, episodes, workers, executor, rgb_format, record)
    t0 = time.perf_counter()
    if producer is None:
        producer = EnvProducer(width=width, height=height, rgb_format=rgb_format,
                               scenes_root=str(scenes_root) if scenes_root else None, egl=egl)
    scene_ids = list(scenes) if scenes else list_scenes(split)
    if not scene_ids:
        raise ValueError(f"split {split!r} has no scenes")
    if record and not isinstance(producer, EnvProducer):
        raise ValueError("record=True needs the env producer (recordings are of live episodes)")
    run = _Run(split, episodes, Path(out), scene_ids, producer, workers, int(seed), executor,
               progress, bool(record), int(max_attempts), bool(scenes), t0)
    with ds.SplitLock(run.split_dir):
        return _generate_locked(run)


def _check_arguments(split, episodes, workers, executor, rgb_format, record) -> None:
    """Refuse bad settings, naming the culprit, before anything is written."""
    from ecl_sim.splits import SPLITS
    if split not in SPLITS:
        raise ValueError(f"split: expected one of {', '.join(SPLITS)}, got {split!r}")
    if not isinstance(episodes, int) or episodes < 0:
        raise ValueError(f"episodes: expected a non-negative integer, got {episodes!r}")
    if not isinstance(workers, int) or workers < 0:
        raise ValueError(f"workers: expected a non-negative integer, got {workers!r}")
    if executor not in ("local", "ray"):
        raise ValueError(f"executor: expected 'local' or 'ray', got {executor!r}")
    if executor == "ray":
        pool.import_ray()  # fail before touching the output
    if rgb_format not in ds.RGB_FORMATS:
        raise ValueError(f"rgb_format: expected one of {ds.RGB_FORMATS}, got {rgb_format!r}")
    if record:
        try:
            import ecl_sim.recording  # noqa: F401
        except ImportError as e:
            raise RuntimeError(f"record=True needs ecl_sim.recording and rerun-sdk ({e})") from None


@dataclass(frozen=True)
class _Run:
    """One call's settings, checked."""

    split: str
    episodes: int
    out: Path
    scene_ids: list
    producer: object
    workers: int
    seed: int
    executor: str
    progress: bool
    record: bool
    max_attempts: int
    named_scenes: bool
    t0: float

    @property
    def split_dir(self) -> Path:
        return self.out / self.split

    def settings(self) -> dict:
        """What ``generation.json`` pins: resuming with other settings is refused."""
        settings = {"format_version": ds.FORMAT_VERSION, "seed": self.seed,
                    "max_attempts": self.max_attempts, **self.producer.settings()}
        if self.named_scenes:
            settings["scenes"] = self.scene_ids
        return settings


def _generate_locked(run: _Run) -> dict:
    cleanup = ds.prepare_split(run.split_dir)
    rec_dir = run.out / "recordings" / run.split
    if rec_dir.exists():
        for leftover in rec_dir.glob(f"{ds.TMP_PREFIX}*"):
            leftover.unlink(missing_ok=True)
    _check_settings(run.split_dir, run.settings())
    done = {int(e["episode"]) for e in cleanup["entries"].values() if "episode" in e}
    jobs = [Job(run.split, k, scene_for(run.split, k, run.scene_ids), run.seed,
                run.max_attempts, str(run.out), run.record)
            for k in range(run.episodes) if k not in done]
    tally = _Tally(run.split, len(jobs), run.progress)
    worker = GenerateWorker(run.producer)
    try:
        if run.executor == "ray":
            pool.run_ray(jobs, worker, max(run.workers, 1), tally.on_result)
        else:
            pool.run_local(jobs, worker, run.workers, tally.on_result,
                           on_death=lambda job, pid: _remove_tmp_of(Path(job.out) / job.split, pid))
    finally:
        tally.close()
        card = ds.write_dataset_card(run.out)
    seconds = time.perf_counter() - run.t0
    entries = ds.read_manifest(run.split_dir)
    have = {int(e["episode"]) for e in entries.values() if "episode" in e}
    return {"split": run.split, "out": str(run.out), "episodes": run.episodes,
            "already_done": len(done & set(range(run.episodes))),
            "accepted": tally.stats["accepted"],
            "complete": all(k in have for k in range(run.episodes)),
            **tally.counts(seconds),
            "timing": _timing_summary(tally.timing, seconds, run.workers, run.executor),
            "cleanup": {k: v for k, v in cleanup.items() if k != "entries"},
            "dataset": card["splits"].get(run.split)}


class _Tally:
    """The parent's side of a run: commits each accepted trajectory, counts outcomes,
    rejections and time, and moves the progress bar."""

    def __init__(self, split: str, jobs: int, progress: bool):
        self.stats = {"accepted": 0, "unfilled": 0, "crashed": 0, "attempts": 0,
                      "expert_ran": 0, "goal_met": 0, "frames": 0, "frame_bytes": 0,
                      "bytes": 0}
        self.reasons: Counter = Counter()
        self.examples: dict[str, list[str]] = {}
        self.by_type: Counter = Counter()
        self.by_room: Counter = Counter()
        self.crashes: list[dict] = []
        self.unfilled: list[int] = []
        self.timing = {"run_s": 0.0, "startup_s": [], "setup_s": [], "parent_s": 0.0}
        self.bar = None
        if progress:
            from tqdm import tqdm
            self.bar = tqdm(total=jobs, unit="traj", desc=f"generate {split}",
                            dynamic_ncols=True, smoothing=0.1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def on_result(self, job: Job, result: dict) -> None:
        t = time.perf_counter()
        try:
            self._record(job, result)
        finally:
            self.timing["parent_s"] += time.perf_counter() - t
        worker_timing = result.get("timing", {})
        self.timing["run_s"] += worker_timing.get("run_s", 0.0)
        if "startup_s" in worker_timing:
            self.timing["startup_s"].append(worker_timing["startup_s"])
        if "worker_setup_s" in worker_timing:
            self.timing["setup_s"].append(worker_timing["worker_setup_s"])

    def _record(self, job: Job, result: dict) -> None:
        stats = self.stats
        for reason, ran, *detail in result.get("rejections", []):
            self.reasons[reason] += 1
            if detail and len(self.examples.setdefault(reason, [])) < 3:
                self.examples[reason].append(detail[0])
            stats["attempts"] += 1
            stats["expert_ran"] += int(ran)
        status = result["status"]
        if status == "accepted":
            status = self._commit(result)
        if status == "unfilled":
            stats["unfilled"] += 1
            self.unfilled.append(job.episode)
        elif status == "crashed":
            stats["crashed"] += 1
            self.crashes.append({"episode": job.episode, "scene_id": job.scene_id,
                                 "error": result.get("error", "?")})
        if self.bar is not None:
            self.bar.set_postfix(ok=stats["accepted"], rejected=sum(self.reasons.values()),
                                 crashed=stats["crashed"], refresh=False)
            self.bar.update(1)

    def _commit(self, result: dict) -> str:
        """Move an accepted trajectory (and its recording) into place: ``accepted``, or
        ``unfilled`` when its task id is already in the split."""
        entry, stats = result["entry"], self.stats
        stats["attempts"] += 1
        try:
            ds.commit_trajectory(result["tmp"], entry)
        except FileExistsError:
            shutil.rmtree(result["tmp"], ignore_errors=True)
            if result.get("recording"):
                Path(result["recording"][0]).unlink(missing_ok=True)
            self.reasons["duplicate task id"] += 1
            return "unfilled"
        if result.get("recording"):
            os.replace(*result["recording"])
        stats["accepted"] += 1
        stats["expert_ran"] += 1
        met, total = entry.get("goal_conditions", (0, 0))
        stats["goal_met"] += int(total > 0 and met == total)
        for key in ("frames", "frame_bytes", "bytes"):
            stats[key] += int(entry.get(key, 0))
        self.by_type[entry.get("task_type")] += 1
        self.by_room[entry.get("room_type")] += 1
        return "accepted"

    def counts(self, seconds: float) -> dict:
        """The summary's counts and rates (see :func:`generate`)."""
        stats, acc = self.stats, self.stats["accepted"]
        return {
            "accepted": acc,
            "unfilled": stats["unfilled"], "unfilled_episodes": sorted(self.unfilled),
            "crashed": stats["crashed"], "crashes": self.crashes,
            "rejected": sum(self.reasons.values()),
            "rejected_by_reason": dict(sorted(self.reasons.items())),
            "rejected_examples": dict(sorted(self.examples.items())),
            "attempts": stats["attempts"],
            "expert_success_rate": round(stats["goal_met"] / acc, 4) if acc else None,
            "expert_success_rate_attempted": (round(acc / stats["expert_ran"], 4)
                                              if stats["expert_ran"] else None),
            "by_task_type": dict(sorted(self.by_type.items())),
            "by_room_type": dict(sorted(self.by_room.items())),
            "frames": stats["frames"], "bytes": stats["bytes"],
            "bytes_per_frame": (round(stats["frame_bytes"] / stats["frames"], 1)
                                if stats["frames"] else None),
            "seconds": round(seconds, 3),
            "traj_per_min": round(acc / seconds * 60, 2) if seconds > 0 else None,
        }


def _timing_summary(timing: dict, seconds: float, workers: int, executor: str = "local") -> dict:
    """Where a run's wall time went: ``startup_s`` (slowest worker process from spawn to
    its first job: interpreter, imports, env; local workers only: Ray starts its actors
    out of sight), ``setup_s`` (slowest worker's imports and env construction, either
    executor), ``worker_run_s`` (all workers' time in jobs), ``parent_s`` (this process
    handling results: commits, manifest), ``utilisation`` (``worker_run_s`` over
    ``seconds`` x workers)."""
    slots = max(workers, 1)
    out = {"setup_s": round(max(timing["setup_s"], default=0.0), 3),
           "worker_run_s": round(timing["run_s"], 3),
           "parent_s": round(timing["parent_s"], 3),
           "utilisation": round(timing["run_s"] / (seconds * slots), 3) if seconds > 0 else None}
    if executor != "ray":
        out["startup_s"] = round(max(timing["startup_s"], default=0.0), 3)
    return dict(sorted(out.items()))
