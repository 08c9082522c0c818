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
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import tempfile
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ecl_sim import alfred_format as af
from ecl_sim import dataset as ds
from ecl_sim import episodes, pool
from ecl_sim.episodes import Rejected

DEFAULT_MAX_ATTEMPTS = 10
DEFAULT_SIZE = 300  # ALFRED's frame size: its mask decoder assumes it


def episode_seed(split: str, episode: int, attempt: int, seed: int = 0) -> int:
    """The seed of attempt ``attempt`` of episode ``episode`` (31-bit, from sha256)."""
    return episodes.generation_rule(seed).attempt_seed(split, episode, attempt)


@dataclass(frozen=True)
class Job:
    split: str
    episode: int
    scene_id: str
    seed: int
    max_attempts: int
    out: str
    record: bool = False


# --------------------------------------------------------------------------------------
# Recording one episode
# --------------------------------------------------------------------------------------

class TrajectoryRecorder:
    """Collects one episode's frames (streamed to a :class:`~ecl_sim.dataset.TrajectoryWriter`),
    actions and poses, and builds ``traj_data.json`` (:mod:`ecl_sim.alfred_format`),
    ``ecl_meta.json`` and ``poses.json``.

    ``step`` is called for every action the expert took, the final ``Stop`` included;
    ``frame`` for the initial view and after every action but the ``Stop`` (whose view
    is the last frame's: :mod:`ecl_sim.replay` checks it).
    """

    def __init__(self, split_dir: Path, path: str, width: int, height: int, rgb_format: str):
        self.writer = ds.TrajectoryWriter(split_dir, path, rgb_format)
        self.width, self.height = width, height
        self.low_actions: list[dict] = []
        self.poses: list[list[float]] = []
        self.odometry: list[list[float]] = []
        self.success: list[bool] = []
        self.errors: list[str | None] = []
        self.stop: dict | None = None
        self.held: str | None = None

    def frame(self, obs: dict, pose: dict) -> None:
        self.writer.add_frame(obs["rgb"], obs["depth"], obs["instance"])
        self.poses.append([float(pose["x"]), float(pose["y"]), float(pose["yaw"]),
                           float(pose["horizon"])])
        self.odometry.append([float(v) for v in np.asarray(obs["odometry"], np.float32)])

    def step(self, action: dict, high_idx: int, success: bool, error: str | None,
             object_id: str | None) -> None:
        name = action["action"]
        if self.stop is not None:
            raise ValueError(f"{name} after the Stop")
        if name == "Stop":
            self.stop = {"success": bool(success), "error": error}
            return
        mask = action.get("mask")
        rle = ds.encode_mask(mask) if mask is not None else None
        self.low_actions.append(af.low_action(name, high_idx, rle, mask, object_id, self.held))
        if success and name == "PickupObject":
            self.held = object_id
        elif success and name == "PutObject":
            self.held = None
        self.success.append(bool(success))
        self.errors.append(error)

    def abort(self) -> None:
        self.writer.abort()

    def finish(self, *, task: dict, split: str, seed: int, episode: int,
               attempt: int, scene: dict, program: list[dict], language: dict,
               goal_conditions, objects: list[dict] | None = None,
               extras: dict | None = None) -> tuple[Path, dict]:
        """``scene``: this suite's keys (``scene_id``, ``room_type``, ``layout_id``,
        ``layout_seed``, ``placement_seed``, ``agent_start``, ...); ``objects``: the
        movable objects' start poses (see :func:`ecl_sim.alfred_format.scene_block`)."""
        if self.stop is None:
            raise ValueError("the episode did not end with a Stop")
        tid = self.writer.task_id
        traj = af.traj_data(task_id=tid, task=task, scene=af.scene_block(scene, seed, objects),
                            program=program, low_actions=self.low_actions,
                            task_desc=language["task_desc"],
                            high_descs=list(language["high_descs"]))
        frames = self.writer.frames
        ext = self.writer.rgb_format
        meta = {
            "format_version": ds.FORMAT_VERSION,
            "split": split,
            "episode": int(episode),
            "attempt": int(attempt),
            "seed": int(seed),
            "task": dict(task),
            "expert_steps": len(self.low_actions) + 1,
            "stop": dict(self.stop),
            "goal_conditions": [int(goal_conditions[0]), int(goal_conditions[1])],
            "frames": frames,
            "image_size": {"height": self.height, "width": self.width},
            "rgb_format": ext,
            "depth_scale": ds.DEPTH_SCALE,
            "frame_files": {k: v.replace("000000000", "%09d")
                            for k, v in ds.frame_names(0, ext).items()},
        }
        meta.update(extras or {})
        poses = {"pose": self.poses, "odometry": self.odometry, "success": self.success,
                 "error": self.errors,
                 "fields": {"pose": ["x", "y", "yaw_deg", "horizon_deg"],
                            "odometry": ["forward_m", "left_m", "yaw_rad", "horizon_rad"]}}
        try:
            entry = self.writer.finish(traj, meta, poses)
        except BaseException:
            self.writer.abort()
            raise
        entry.update(episode=int(episode), attempt=int(attempt), seed=int(seed),
                     scene_id=scene["scene_id"], room_type=scene["room_type"],
                     task_type=task["task_type"], goal_conditions=meta["goal_conditions"],
                     expert_steps=meta["expert_steps"])
        return self.writer.tmp, entry


def trajectory_path(task: dict, scene: dict, seed: int) -> str:
    """``<task folder>/<trial>`` of one attempt (ALFRED's layout)."""
    num = af.scene_num(scene["room_type"], scene["layout_seed"], scene["placement_seed"])
    return f"{af.task_folder(task, num)}/{af.trial_name(scene['scene_id'], seed)}"


# --------------------------------------------------------------------------------------
# Producers: what a worker runs for one attempt
# --------------------------------------------------------------------------------------

@dataclass
class EnvProducer:
    """The real producer: the scripted expert in :class:`ecl_sim.env.HouseholdEnv`."""

    width: int = DEFAULT_SIZE
    height: int = DEFAULT_SIZE
    rgb_format: str = "png"
    scenes_root: str | None = None
    egl: bool = False

    def setup(self) -> None:
        from ecl_sim.env import HouseholdEnv
        self.env = HouseholdEnv(width=self.width, height=self.height, egl=self.egl)
        self._specs: dict = {}

    def close(self) -> None:
        env = getattr(self, "env", None)
        if env is not None:
            env.close()
            self.env = None

    def settings(self) -> dict:
        return {"producer": "env", "width": self.width, "height": self.height,
                "rgb_format": self.rgb_format, "renderer": "egl" if self.egl else "tiny"}

    def _spec(self, scene_id: str):
        from ecl_sim.splits import SCENES_DIR, load_scene
        if scene_id not in self._specs:
            root = Path(self.scenes_root) if self.scenes_root else SCENES_DIR
            spec = load_scene(scene_id, root)
            self._specs = {scene_id: spec}  # one scene at a time: k % n rarely repeats
        return self._specs[scene_id]

    def attempt(self, job: Job, attempt: int, seed: int) -> tuple[Path, dict]:
        """One attempt of ``job``'s episode (:mod:`ecl_sim.episodes`), recorded as it
        runs; raises :class:`Rejected` when it yields no demonstration."""
        spec = self._spec(job.scene_id)
        rule = episodes.generation_rule(job.seed)
        prepared = episodes.prepare(spec, job.split, seed, rule)
        scene = _scene_keys(spec)
        path = trajectory_path(prepared.task, scene, seed)
        rec = TrajectoryRecorder(Path(job.out) / job.split, path, self.width, self.height,
                                 self.rgb_format)
        live = _LiveLog(rec, job, path.split("/")[1], prepared.language, self)
        try:
            result = episodes.solve(self.env, spec, prepared, rule, on_reset=live.reset,
                                    on_step=live.step)
            tmp, entry = rec.finish(
                task=prepared.task, split=job.split, seed=seed, episode=job.episode,
                attempt=attempt, scene=scene, program=prepared.program,
                language=prepared.language,
                goal_conditions=(result["goal_met"], result["goal_total"]),
                objects=_object_poses(spec), extras=self._extras(live.info))
            live.close_recording(entry)
            return tmp, entry
        except BaseException:
            rec.abort()
            live.discard_recording()
            raise

    def _extras(self, info: dict) -> dict:
        """``ecl_meta.json``'s privileged fields, from the last step's info."""
        priv = info["privileged"]
        state = priv["state"]
        return {"final_state": state,
                "final_state_sha256": ds.state_hash(state),
                "start_state_sha256": ds.state_hash(self.env.unwrapped.start_state),
                "instance_table": {str(k): list(v) for k, v in sorted(priv["instances"].items())},
                "renderer": "egl" if self.egl else "tiny"}


class _LiveLog:
    """The expert's steps as they happen: into the trajectory, and into a Rerun
    recording when the job asks for one."""

    def __init__(self, rec: TrajectoryRecorder, job: Job, tid: str, language: dict, producer):
        self.rec, self.job, self.tid = rec, job, tid
        self.descs = language["high_descs"]
        self.instruction = language["task_desc"]
        self.width, self.height = producer.width, producer.height
        self.info: dict = {}
        self.rrd = None

    def reset(self, obs, info) -> None:
        self.info = info
        if self.job.record:
            self.rrd = _open_recording(self.job, self.tid, self.instruction, self.width,
                                       self.height)
            self.rrd[0].log_step(0, obs, info)
        self.rec.frame(obs, info["privileged"]["agent"])

    def step(self, action, obs, info, sg) -> None:
        rec = self.rec
        rec.step(action, sg, info["success"], info["error"], info["privileged"]["target"])
        self.info = info
        if rec.stop is not None:  # its view is the last frame's: not stored again
            return
        rec.frame(obs, info["privileged"]["agent"])
        if self.rrd:
            self.rrd[0].log_step(len(rec.low_actions), obs, info, action=action["action"],
                                 subgoal=self.descs[sg] if sg < len(self.descs) else "Stop")

    def close_recording(self, entry: dict) -> None:
        """Close the recording; the parent moves it into place after the commit."""
        if self.rrd:
            self.rrd[0].close()
            entry["_recording"] = (str(self.rrd[1]), str(self.rrd[2]))
            self.rrd = None

    def discard_recording(self) -> None:
        if self.rrd:
            try:
                self.rrd[0].close()
            finally:
                Path(self.rrd[1]).unlink(missing_ok=True)
            self.rrd = None


def _scene_keys(spec) -> dict:
    """This suite's keys of a trajectory's ``scene`` (beside ALFRED's)."""
    a = spec.agent_start
    return {"scene_id": spec.scene_id, "room_type": spec.room_type,
            "layout_id": spec.layout_id,
            "agent_start": {"x": a.x, "y": a.y, "yaw": a.yaw, "horizon": a.horizon},
            "layout_seed": spec.layout_seed, "placement_seed": spec.placement_seed,
            "spec_sha256": ds.sha256_bytes(spec.to_json().encode())}


def _object_poses(spec) -> list[dict]:
    """The movable objects' start poses (ALFRED's ``object_poses``, in this suite's axes)."""
    return [{"id": o.id, "x": o.pose.x, "y": o.pose.y, "z": o.pose.z, "yaw": o.pose.yaw}
            for o in spec.objects]


def _open_recording(job: Job, tid: str, instruction: str, width: int, height: int):
    """A Rerun recorder (:mod:`ecl_sim.recording`) writing to a temporary ``.rrd``; the
    parent moves it to ``<out>/recordings/<split>/<task_id>.rrd`` after the commit."""
    from ecl_sim.recording import EpisodeRecorder as RerunRecorder
    final = Path(job.out) / "recordings" / job.split / f"{tid}.rrd"
    tmp = final.with_name(f"{ds.TMP_PREFIX}{tid}-{os.getpid()}.rrd")
    return RerunRecorder(tmp, instruction, width, height, name=tid), tmp, final


_SYNTH_TASK = {"task_type": "pick_and_place_simple", "object_target": "Apple",
               "parent_target": "CounterTop", "mrecep_target": None, "toggle_target": None,
               "object_sliced": False}
_SYNTH_ACTIONS = ("MoveAhead", "MoveAhead", "RotateLeft", "MoveAhead", "LookDown",
                  "PickupObject", "RotateRight", "MoveAhead", "PutObject")


@dataclass
class SyntheticProducer:
    """A fast, env-free producer with the real format (for tests and I/O benchmarks).

    Frames are seeded noise; poses follow the actions (MoveAhead moves 0.25 m).
    Fault injection, by episode: ``reject`` maps an episode to how many of its first
    attempts are rejected; ``raise_on`` episodes raise; ``segfault_on`` episodes kill
    their worker with SIGSEGV; ``delay`` sleeps per frame.
    """

    width: int = 32
    height: int = 24
    steps: int = 6
    rgb_format: str = "png"
    reject: dict = field(default_factory=dict)
    raise_on: tuple = ()
    segfault_on: tuple = ()
    delay: float = 0.0
    fail_after_frames: int | None = None  # raise inside the writer after this many frames

    def setup(self) -> None:
        pass

    def close(self) -> None:
        pass

    def settings(self) -> dict:
        return {"producer": "synthetic", "width": self.width, "height": self.height,
                "rgb_format": self.rgb_format, "steps": self.steps}

    def attempt(self, job: Job, attempt: int, seed: int) -> tuple[Path, dict]:
        from ecl_sim.programs import build_program
        if attempt < int(self.reject.get(job.episode, 0)):
            raise Rejected("injected rejection")
        if job.episode in self.segfault_on:
            os.kill(os.getpid(), signal.SIGSEGV)
        if job.episode in self.raise_on:
            raise ValueError(f"injected failure in episode {job.episode}")
        rng = np.random.default_rng(seed)
        task = dict(_SYNTH_TASK)
        scene = _synthetic_scene(job.scene_id)
        program = build_program(task)
        rec = TrajectoryRecorder(Path(job.out) / job.split, trajectory_path(task, scene, seed),
                                 self.width, self.height, self.rgb_format)
        h, w = self.height, self.width
        pose = {"x": 1.0, "y": 1.0, "yaw": 0.0, "horizon": 30.0}

        def obs(odom):
            return {"rgb": rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
                    "depth": rng.uniform(0.3, 6.0, (h, w)).astype(np.float32),
                    "instance": rng.integers(0, 40, (h, w)).astype(np.int32),
                    "odometry": np.asarray(odom, np.float32)}
        try:
            last = obs(np.zeros(4))
            rec.frame(last, pose)
            names = list(_SYNTH_ACTIONS[: max(self.steps - 1, 0)]) + ["Stop"]
            for t, name in enumerate(names):
                if self.fail_after_frames is not None and rec.writer.frames >= self.fail_after_frames:
                    raise OSError("injected write failure")
                before = dict(pose)
                action = {"action": name}
                if name in ("PickupObject", "PutObject"):
                    action["mask"] = last["instance"] == int(last["instance"][h // 2, w // 2])
                if name == "MoveAhead":
                    pose["x"] = round(pose["x"] + 0.25 * math.cos(math.radians(pose["yaw"])), 4)
                    pose["y"] = round(pose["y"] + 0.25 * math.sin(math.radians(pose["yaw"])), 4)
                elif name in ("RotateLeft", "RotateRight"):
                    pose["yaw"] = (pose["yaw"] + (90.0 if name == "RotateLeft" else -90.0)) % 360
                elif name == "LookDown":
                    pose["horizon"] += 15.0
                odom = _synthetic_odometry(before, pose)
                hi = min(t * len(program) // max(len(names) - 1, 1), len(program) - 1) \
                    if name != "Stop" else len(program)
                target = {"PickupObject": "Apple_0", "PutObject": "CounterTop_0"}.get(name)
                rec.step(action, hi, True, None, target)
                if name != "Stop":
                    last = obs(odom)
                    rec.frame(last, pose)
                if self.delay:
                    time.sleep(self.delay)
            language = {"task_desc": f"Put an apple on the counter ({seed}).",
                        "high_descs": [f"Step {k}." for k in range(len(program))]}
            return rec.finish(task=task, split=job.split, seed=seed,
                              episode=job.episode, attempt=attempt, scene=scene,
                              program=program, language=language, goal_conditions=(1, 1),
                              extras={"synthetic": True})
        except BaseException:
            rec.abort()
            raise


def _synthetic_scene(scene_id: str) -> dict:
    """A scene's own keys from its id (``kitchen_0003_p1``; any other id reads as a
    kitchen with seeds 0)."""
    parts = scene_id.split("_")
    room, layout, placement = "kitchen", 0, 0
    if len(parts) == 3 and parts[0] in af.ROOM_DIGIT and parts[1].isdigit() \
            and parts[2][1:].isdigit():
        room, layout, placement = parts[0], int(parts[1]), int(parts[2][1:])
    return {"scene_id": scene_id, "room_type": room, "layout_id": scene_id.rsplit("_", 1)[0],
            "layout_seed": layout, "placement_seed": placement,
            "agent_start": {"x": 1.0, "y": 1.0, "yaw": 0.0, "horizon": 30.0}}


def _synthetic_odometry(before: dict, after: dict) -> list[float]:
    """The env's odometry convention (forward, left, dyaw rad, dhorizon rad)."""
    dx, dy = after["x"] - before["x"], after["y"] - before["y"]
    yaw = math.radians(before["yaw"])
    dyaw = (after["yaw"] - before["yaw"] + 180.0) % 360.0 - 180.0
    return [math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy,
            math.radians(dyaw), math.radians(after["horizon"] - before["horizon"])]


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
    from ecl_sim.splits import SPLITS, list_scenes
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
    t0 = time.perf_counter()
    if producer is None:
        producer = EnvProducer(width=width, height=height, rgb_format=rgb_format,
                               scenes_root=str(scenes_root) if scenes_root else None, egl=egl)
    scene_ids = list(scenes) if scenes else list_scenes(split)
    if not scene_ids:
        raise ValueError(f"split {split!r} has no scenes")
    if record and not isinstance(producer, EnvProducer):
        raise ValueError("record=True needs the env producer (recordings are of live episodes)")
    out = Path(out)
    split_dir = out / split
    with ds.SplitLock(split_dir):
        return _generate_locked(split, episodes, out, split_dir, scene_ids, producer, workers,
                                seed, executor, progress, record, max_attempts, scenes, t0)


def _generate_locked(split, episodes, out, split_dir, scene_ids, producer, workers, seed,
                     executor, progress, record, max_attempts, scenes, t0) -> dict:
    cleanup = ds.prepare_split(split_dir)
    rec_dir = out / "recordings" / split
    if rec_dir.exists():
        for leftover in rec_dir.glob(f"{ds.TMP_PREFIX}*"):
            leftover.unlink(missing_ok=True)
    settings = {"format_version": ds.FORMAT_VERSION, "seed": int(seed),
                "max_attempts": int(max_attempts), **producer.settings()}
    if scenes:
        settings["scenes"] = scene_ids
    _check_settings(split_dir, settings)
    done = {int(e["episode"]) for e in cleanup["entries"].values() if "episode" in e}
    jobs = [Job(split, k, scene_ids[k % len(scene_ids)], int(seed), int(max_attempts),
                str(out), bool(record))
            for k in range(episodes) if k not in done]

    stats = {"accepted": 0, "unfilled": 0, "crashed": 0, "attempts": 0, "expert_ran": 0,
             "goal_met": 0, "frames": 0, "frame_bytes": 0, "bytes": 0}
    reasons: Counter = Counter()
    examples: dict[str, list[str]] = {}
    by_type: Counter = Counter()
    by_room: Counter = Counter()
    crashes: list[dict] = []
    unfilled: list[int] = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(jobs), unit="traj", desc=f"generate {split}", dynamic_ncols=True,
                   smoothing=0.1)

    timing = {"run_s": 0.0, "startup_s": [], "setup_s": [], "parent_s": 0.0}

    def on_result(job: Job, result: dict) -> None:
        t = time.perf_counter()
        try:
            record_result(job, result)
        finally:
            timing["parent_s"] += time.perf_counter() - t
        worker_timing = result.get("timing", {})
        timing["run_s"] += worker_timing.get("run_s", 0.0)
        if "startup_s" in worker_timing:
            timing["startup_s"].append(worker_timing["startup_s"])
        if "worker_setup_s" in worker_timing:
            timing["setup_s"].append(worker_timing["worker_setup_s"])

    def record_result(job: Job, result: dict) -> None:
        for reason, ran, *detail in result.get("rejections", []):
            reasons[reason] += 1
            if detail and len(examples.setdefault(reason, [])) < 3:
                examples[reason].append(detail[0])
            stats["attempts"] += 1
            stats["expert_ran"] += int(ran)
        status = result["status"]
        if status == "accepted":
            entry = result["entry"]
            try:
                ds.commit_trajectory(result["tmp"], entry)
            except FileExistsError:
                shutil.rmtree(result["tmp"], ignore_errors=True)
                if result.get("recording"):
                    Path(result["recording"][0]).unlink(missing_ok=True)
                reasons["duplicate task id"] += 1
                stats["attempts"] += 1
                status = "unfilled"
            else:
                if result.get("recording"):
                    os.replace(*result["recording"])
                stats["accepted"] += 1
                stats["attempts"] += 1
                stats["expert_ran"] += 1
                met, total = entry.get("goal_conditions", (0, 0))
                stats["goal_met"] += int(total > 0 and met == total)
                stats["frames"] += int(entry.get("frames", 0))
                stats["frame_bytes"] += int(entry.get("frame_bytes", 0))
                stats["bytes"] += int(entry.get("bytes", 0))
                by_type[entry.get("task_type")] += 1
                by_room[entry.get("room_type")] += 1
        if status == "unfilled":
            stats["unfilled"] += 1
            unfilled.append(job.episode)
        elif status == "crashed":
            stats["crashed"] += 1
            crashes.append({"episode": job.episode, "scene_id": job.scene_id,
                            "error": result.get("error", "?")})
        if bar is not None:
            bar.set_postfix(ok=stats["accepted"], rejected=sum(reasons.values()),
                            crashed=stats["crashed"], refresh=False)
            bar.update(1)

    try:
        if executor == "ray":
            pool.run_ray(jobs, GenerateWorker(producer), max(workers, 1), on_result)
        else:
            pool.run_local(jobs, GenerateWorker(producer), workers, on_result,
                           on_death=lambda job, pid: _remove_tmp_of(Path(job.out) / job.split, pid))
    finally:
        if bar is not None:
            bar.close()
        card = ds.write_dataset_card(out)
    seconds = time.perf_counter() - t0
    entries = ds.read_manifest(split_dir)
    have = {int(e["episode"]) for e in entries.values() if "episode" in e}
    acc = stats["accepted"]
    return {
        "split": split, "out": str(out), "episodes": episodes,
        "already_done": len(done & set(range(episodes))),
        "accepted": acc,
        "complete": all(k in have for k in range(episodes)),
        "unfilled": stats["unfilled"], "unfilled_episodes": sorted(unfilled),
        "crashed": stats["crashed"], "crashes": crashes,
        "rejected": sum(reasons.values()),
        "rejected_by_reason": dict(sorted(reasons.items())),
        "rejected_examples": dict(sorted(examples.items())),
        "attempts": stats["attempts"],
        "expert_success_rate": round(stats["goal_met"] / acc, 4) if acc else None,
        "expert_success_rate_attempted": (round(acc / stats["expert_ran"], 4)
                                          if stats["expert_ran"] else None),
        "by_task_type": dict(sorted(by_type.items())),
        "by_room_type": dict(sorted(by_room.items())),
        "frames": stats["frames"], "bytes": stats["bytes"],
        "bytes_per_frame": round(stats["frame_bytes"] / stats["frames"], 1)
        if stats["frames"] else None,
        "seconds": round(seconds, 3),
        "traj_per_min": round(acc / seconds * 60, 2) if seconds > 0 else None,
        "timing": _timing_summary(timing, seconds, workers, executor),
        "cleanup": {k: v for k, v in cleanup.items() if k != "entries"},
        "dataset": card["splits"].get(split),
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


# --------------------------------------------------------------------------------------
# Benchmark: `ecl bench generate`
# --------------------------------------------------------------------------------------

def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * math.log10(255.0 ** 2 / mse)


BENCH_EPISODES = 16


def _per_worker_key(name: str, w: int) -> str:
    return f"{name}_{w}_worker" + ("s" if w != 1 else "")


def _throughput(summary: dict) -> dict:
    """A run's rates: ``traj_per_min`` counts from when its worker processes were ready
    (the one-off start-up, ``startup_s``, is excluded and reported apart); ``..._end_to_end``
    is over the whole wall time."""
    t = summary["timing"]
    working = summary["seconds"] - t["startup_s"]
    acc = summary["accepted"]
    return {"traj_per_min": round(acc / working * 60, 2) if working > 0 else None,
            "traj_per_min_end_to_end": summary["traj_per_min"],
            "seconds": summary["seconds"], "startup_s": t["startup_s"],
            "parent_s": t["parent_s"], "utilisation": t["utilisation"]}


def bench_generate(split: str = "train", episodes: int = BENCH_EPISODES,
                   width: int = DEFAULT_SIZE, height: int = DEFAULT_SIZE, seed: int = 0,
                   out: str | Path | None = None, workers: tuple[int, ...] = (1, 2),
                   scenes_root: str | Path | None = None) -> dict:
    """Throughput with 1 and 2 workers and storage per frame, measured on ``episodes``
    episodes of ``split`` (fresh output folders, so nothing is resumed).

    Returns ``traj_per_min_1_worker``, ``traj_per_min_2_workers`` (from when the workers
    are ready: process start, imports and env set-up are a one-off latency, reported as
    ``startup_s_*``; ``traj_per_min_end_to_end_*`` include it), ``speedup_2_workers``
    (and ``_end_to_end``), ``utilisation_*`` (workers' time in jobs over wall time x
    workers), ``parent_s_*`` (time the parent spent committing results),
    ``bytes_per_frame`` (PNG RGB + 16-bit depth + 16-bit instance, the default format),
    the RGB share of it, what JPEG q95 would take instead and its PSNR, and the
    acceptance figures.
    """
    result: dict = {"split": split, "episodes": episodes, "image_size": [height, width]}
    base = Path(out) if out else Path(tempfile.mkdtemp(prefix="ecl-bench-generate-"))
    try:
        first = None
        rates = {}
        for w in workers:
            s = generate(split, episodes, base / f"w{w}", workers=w, seed=seed, progress=False,
                         width=width, height=height, scenes_root=scenes_root)
            rates[w] = _throughput(s)
            result.update({_per_worker_key(k, w): v for k, v in rates[w].items()})
            first = first or s
        if 1 in rates and 2 in rates:
            for key in ("traj_per_min", "traj_per_min_end_to_end"):
                one, two = rates[1][key], rates[2][key]
                name = "speedup_2_workers" + key[len("traj_per_min"):]
                result[name] = round(two / one, 3) if one and two else None
        result.update(accepted=first["accepted"], rejected_by_reason=first["rejected_by_reason"],
                      expert_success_rate=first["expert_success_rate"],
                      expert_success_rate_attempted=first["expert_success_rate_attempted"],
                      bytes_per_frame=first["bytes_per_frame"],
                      frames_per_traj=(round(first["frames"] / first["accepted"], 1)
                                       if first["accepted"] else None))
        result.update(_rgb_codecs(base / f"w{workers[0]}", split))
    finally:
        if out is None:
            shutil.rmtree(base, ignore_errors=True)
    return result


def _rgb_codecs(root: Path, split: str) -> dict:
    """PNG against JPEG q95 (size, PSNR) on a sample of the RGB frames just written."""
    png, jpg, psnr = [], [], []
    for tdir in ds.trajectory_dirs(root, split):
        data = ds.load_trajectory(tdir, verify=False)
        for i in range(0, data["frames"], max(1, data["frames"] // 10)):
            rgb = ds.load_frame(tdir, i)["rgb"]
            png.append(len(ds.encode_rgb(rgb, "png")))
            j = ds.encode_rgb(rgb, "jpg")
            jpg.append(len(j))
            psnr.append(_psnr(rgb, ds.decode_rgb(Path("jpg"), j)))
    if not png:
        return {}
    return {"rgb_png_bytes_per_frame": round(float(np.mean(png)), 1),
            "rgb_jpg95_bytes_per_frame": round(float(np.mean(jpg)), 1),
            "rgb_jpg95_psnr_db": round(float(np.mean(psnr)), 2), "rgb_format": "png"}
