"""An env-free producer of demonstrations in the real format, with fault injection
(for tests and I/O benchmarks of :mod:`ecl_sim.generate`)."""

from __future__ import annotations

import math
import os
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ecl_sim import alfred_format as af
from ecl_sim.demonstration import TrajectoryRecorder, trajectory_path
from ecl_sim.episodes import Rejected
from ecl_sim.producers import Job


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
