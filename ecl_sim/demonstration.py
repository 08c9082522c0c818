"""One demonstration's files, collected as the expert acts: frames streamed to a
:class:`~ecl_sim.dataset.TrajectoryWriter`, ALFRED's ``traj_data.json``
(:mod:`ecl_sim.alfred_format`), ``ecl_meta.json`` and ``poses.json``, and the folder
each attempt is written to."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ecl_sim import alfred_format as af
from ecl_sim import dataset as ds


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
