"""What a generation worker runs for one attempt: :class:`EnvProducer`, the scripted
expert in :class:`ecl_sim.env.HouseholdEnv` playing an episode of :mod:`ecl_sim.episodes`,
recorded into a demonstration (:mod:`ecl_sim.demonstration`) and, if asked, a Rerun
recording. :class:`Job` is one episode of a generation run.

A producer has ``setup()``, ``close()``, ``settings()`` (what ``generation.json`` pins)
and ``attempt(job, attempt, seed) -> (tmp folder, manifest entry)``, raising
:class:`ecl_sim.episodes.Rejected` for an attempt that yields no demonstration
(:class:`ecl_sim.synthetic_producer.SyntheticProducer` is the env-free one).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ecl_sim import dataset as ds
from ecl_sim import episodes
from ecl_sim.demonstration import TrajectoryRecorder, trajectory_path

DEFAULT_SIZE = 300  # ALFRED's frame size: its mask decoder assumes it


@dataclass(frozen=True)
class Job:
    split: str
    episode: int
    scene_id: str
    seed: int
    max_attempts: int
    out: str
    record: bool = False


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
