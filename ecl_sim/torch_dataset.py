"""PyTorch views of a demonstration dataset, with random access and frames read on demand.

:class:`Frames` indexes every (trajectory, frame) of a split from the ``traj_data.json``
files (small per-trajectory metadata is kept; images are decoded only in
``__getitem__``). An item::

    rgb          uint8 [H, W, 3] (rgb="uint8_hwc", default) or float32 [3, H, W] in [0, 1]
                 (rgb="float_chw")
    depth        float32 [H, W] metres (0 = no reading)
    instance     int64 [H, W] instance ids (0 = room shell)
    odometry     float32 [4] (forward m, left m, yaw rad, horizon rad) of the action that
                 led to this frame (zeros for frame 0)
    pose         float32 [4] (x m, y m, yaw deg, horizon deg), privileged
    high_idx     int64 subgoal being executed from this frame (the last frame: the NoOp's)
    subgoal_start, subgoal_end   int64 first / last frame index of that subgoal's actions
    is_subgoal_start             bool: frame == subgoal_start
    action       int64 index into ecl_sim.actions.ACTIONS of the action taken from this
                 frame; -1 for the last frame (the implied Stop)
    action_mask  bool [H, W] that action's interaction mask (all False if none)
    task_desc, high_desc         str instruction texts (high_desc "" for the NoOp)
    traj, frame  int64 indices; task_id str

:class:`FramePairs` serves self-supervised depth training: a target frame and nearby
frames of the same view reached by a real translation (MoveAhead; pure rotations and
look up/down carry no parallax), with the 4x4 relative pose ``T_source_target`` mapping
target-camera (OpenCV: x right, y down, z forward) points into the source camera, and
the intrinsics ``K``.
"""

from __future__ import annotations

import bisect
import json
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from ecl_sim import dataset as ds
from ecl_sim.actions import ACTION_INDEX, NAVIGATION
from ecl_sim.camera import CameraPose, camera_to_world, intrinsics

RGB_MODES = ("uint8_hwc", "float_chw")


class _Index:
    """Per-trajectory metadata of a split, loaded once; arrays only, no images."""

    def __init__(self, root, split: str, verify: bool = False):
        split_dir = Path(root) / split
        entries = ds.read_manifest(split_dir)
        if not entries:
            raise ds.DatasetError(split_dir / ds.MANIFEST, "no completed trajectories")
        self.dirs: list[Path] = []
        self.meta: list[dict] = []
        for tid, entry in entries.items():
            d = split_dir / entry.get("path", tid)
            data = ds.load_trajectory(d, verify=verify, entry=entry)
            lows = data["plan"]["low_actions"]
            n = data["frames"]
            actions = np.full(n, -1, np.int64)
            actions[:len(lows)] = [ACTION_INDEX[a["api_action"]["action"]] for a in lows]
            high = ds.frame_high_idx(data)
            starts = np.zeros(n, np.int64)
            ends = np.zeros(n, np.int64)
            k = 0
            while k < n:
                j = k
                while j + 1 < n and high[j + 1] == high[k]:
                    j += 1
                starts[k:j + 1], ends[k:j + 1] = k, j
                k = j + 1
            ann = data["turk_annotations"]["anns"][0]
            self.dirs.append(d)
            self.meta.append({
                "task_id": tid, "frames": n, "actions": actions, "high": high,
                "start": starts, "end": ends,
                "pose": np.asarray(data["poses"]["pose"], np.float32),
                "odometry": np.asarray(data["poses"]["odometry"], np.float32),
                "task_desc": ann["task_desc"], "high_descs": list(ann["high_descs"]),
                "masks": [a["discrete_action"]["args"].get("mask") for a in lows],
                "size": (data["image_size"]["height"], data["image_size"]["width"]),
                "rgb_format": data.get("rgb_format", "png"),
            })
        self.offsets = np.cumsum([0] + [m["frames"] for m in self.meta])

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def locate(self, idx: int) -> tuple[int, int]:
        if idx < 0:
            idx += len(self)
        if not 0 <= idx < len(self):
            raise IndexError(f"frame index {idx} out of range for {len(self)} frames")
        t = bisect.bisect_right(self.offsets, idx) - 1
        return t, idx - int(self.offsets[t])


class Frames(Dataset):
    """Every frame of a split; see the module docstring for the item fields.

    ``verify`` checks all checksums while indexing (slow on big datasets; off by default).
    ``masks=False`` leaves ``action_mask`` out.
    """

    def __init__(self, root, split: str, rgb: str = "uint8_hwc", verify: bool = False,
                 masks: bool = True):
        if rgb not in RGB_MODES:
            raise ValueError(f"rgb: expected one of {RGB_MODES}, got {rgb!r}")
        self.root, self.split, self.rgb_mode, self.masks = Path(root), split, rgb, masks
        self.index = _Index(root, split, verify=verify)

    def __len__(self) -> int:
        return len(self.index)

    @property
    def trajectories(self) -> int:
        return len(self.index.meta)

    def _rgb(self, rgb: np.ndarray) -> torch.Tensor:
        t = torch.from_numpy(np.ascontiguousarray(rgb))
        if self.rgb_mode == "float_chw":
            return t.permute(2, 0, 1).float().div_(255.0)
        return t

    def frame(self, traj: int, i: int) -> dict:
        m = self.index.meta[traj]
        f = ds.load_frame(self.index.dirs[traj], i, m["rgb_format"])
        return {"rgb": self._rgb(f["rgb"]), "depth": torch.from_numpy(f["depth"]),
                "instance": torch.from_numpy(f["instance"].astype(np.int64))}

    def __getitem__(self, idx: int) -> dict:
        t, i = self.index.locate(int(idx))
        m = self.index.meta[t]
        item = self.frame(t, i)
        hi = int(m["high"][i])
        item.update(
            odometry=torch.from_numpy(m["odometry"][i].copy()),
            pose=torch.from_numpy(m["pose"][i].copy()),
            high_idx=torch.tensor(hi), subgoal_start=torch.tensor(int(m["start"][i])),
            subgoal_end=torch.tensor(int(m["end"][i])),
            is_subgoal_start=torch.tensor(bool(m["start"][i] == i)),
            action=torch.tensor(int(m["actions"][i])),
            task_desc=m["task_desc"],
            high_desc=m["high_descs"][hi] if hi < len(m["high_descs"]) else "",
            traj=torch.tensor(t), frame=torch.tensor(i), task_id=m["task_id"])
        if self.masks:
            rle = m["masks"][i] if i < len(m["masks"]) else None
            item["action_mask"] = torch.from_numpy(ds.decode_mask(rle, m["size"]))
        return item


def camera_pose(pose) -> CameraPose:
    x, y, yaw, horizon = (float(v) for v in pose)
    return CameraPose(x, y, yaw, horizon)


def relative_pose(target_pose, source_pose) -> np.ndarray:
    """4x4 ``T_source_target``: target-camera points (OpenCV frame) -> source camera."""
    t_w_tgt = camera_to_world(camera_pose(target_pose))
    t_w_src = camera_to_world(camera_pose(source_pose))
    return (np.linalg.inv(t_w_src) @ t_w_tgt).astype(np.float32)


class FramePairs(Dataset):
    """Target frames with ``num_sources`` nearby source frames at a real baseline.

    A frame ``j`` within ``window`` frames of target ``i`` can be a source when the
    camera moved at least ``min_baseline`` metres between them (a MoveAhead: pure
    rotations and look up/down carry no parallax), faces the same way (same yaw, tilt
    within ``max_tilt`` degrees, so the two views overlap) and only navigation actions
    lie between them (no interaction changed the scene). Of the candidates the nearest
    in time on each side are taken. With ``num_sources=2`` a target takes one source per
    side, or the two nearest of one side when the other has none; with 1, each side's
    nearest is an item of its own. ``window=1`` keeps only the immediate neighbours:
    targets in the middle of a walk. A larger window also reaches the frames where the
    agent stands still in front of what it acts on (looking down at a counter after
    walking up to it), the close range the immediate neighbours never cover.

    Items: ``target`` (the :class:`Frames` image fields of t), ``sources`` rgb stacked
    [S, ...], ``source_depth`` [S, H, W], ``T_source_target`` [S, 4, 4], ``K`` [3, 3],
    ``baseline`` [S] metres, ``traj``, ``frame``, ``source_frames`` [S].
    """

    def __init__(self, root, split: str, num_sources: int = 2, min_baseline: float = 0.1,
                 rgb: str = "float_chw", verify: bool = False, window: int = 1,
                 max_tilt: float = 30.0):
        if num_sources not in (1, 2):
            raise ValueError(f"num_sources: expected 1 or 2, got {num_sources!r}")
        if window < 1:
            raise ValueError(f"window: expected >= 1, got {window!r}")
        self.frames = Frames(root, split, rgb=rgb, verify=verify, masks=False)
        self.num_sources = num_sources
        self.pairs: list[tuple[int, int, tuple[int, ...]]] = []
        for t, m in enumerate(self.frames.index.meta):
            for i in range(m["frames"]):
                before, after = source_candidates(m["pose"], m["actions"], i, window,
                                                  min_baseline, max_tilt)
                self.pairs.extend((t, i, srcs) for srcs in
                                  _choose_sources(before, after, num_sources))

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, idx: int) -> dict:
        t, i, srcs = self.pairs[idx]
        m = self.frames.index.meta[t]
        h, w = m["size"]
        tgt = self.frames.frame(t, i)
        src = [self.frames.frame(t, s) for s in srcs]
        rel = np.stack([relative_pose(m["pose"][i], m["pose"][s]) for s in srcs])
        base = [float(np.linalg.norm(m["pose"][s][:2] - m["pose"][i][:2])) for s in srcs]
        return {
            "target": tgt["rgb"], "target_depth": tgt["depth"],
            "sources": torch.stack([s["rgb"] for s in src]),
            "source_depth": torch.stack([s["depth"] for s in src]),
            "T_source_target": torch.from_numpy(rel),
            "K": torch.from_numpy(intrinsics(w, h).astype(np.float32)),
            "baseline": torch.tensor(base, dtype=torch.float32),
            "traj": torch.tensor(t), "frame": torch.tensor(i),
            "source_frames": torch.tensor(srcs),
        }


NAVIGATION_INDICES = frozenset(ACTION_INDEX[a] for a in NAVIGATION)


def _facing_same_way(a, b, max_tilt: float) -> bool:
    yaw = abs((float(a[2]) - float(b[2]) + 180.0) % 360.0 - 180.0)
    return yaw < 1.0 and abs(float(a[3]) - float(b[3])) <= max_tilt + 1e-6


def source_candidates(pose: np.ndarray, actions: np.ndarray, i: int, window: int,
                      min_baseline: float, max_tilt: float) -> tuple[list[int], list[int]]:
    """Frames that can serve target ``i`` as sources (see :class:`FramePairs`), nearest
    in time first: ``(before, after)``. ``pose`` [N, 4] (x, y, yaw deg, horizon deg);
    ``actions`` [N] indices into :data:`ecl_sim.actions.ACTIONS` (action k leads from
    frame k to k + 1)."""
    n = len(pose)
    out: tuple[list[int], list[int]] = ([], [])
    for side, step in ((0, -1), (1, 1)):
        j = i + step
        while 0 <= j < n and abs(j - i) <= window:
            if int(actions[j - 1 if step == 1 else j]) not in NAVIGATION_INDICES:
                break  # the scene may have changed: nothing further this way
            moved = float(np.linalg.norm(pose[j][:2] - pose[i][:2])) >= min_baseline
            if moved and _facing_same_way(pose[i], pose[j], max_tilt):
                out[side].append(j)
            j += step
    return out


def _choose_sources(before: list[int], after: list[int], num_sources: int):
    if num_sources == 1:
        return [(side[0],) for side in (before, after) if side]
    if before and after:
        return [(before[0], after[0])]
    one_side = before or after
    return [tuple(one_side[:2])] if len(one_side) >= 2 else []


def describe_item(item: dict) -> str:
    """One line per field: name, dtype, shape (for docs and debugging)."""
    lines = []
    for k, v in item.items():
        if isinstance(v, torch.Tensor):
            lines.append(f"{k}: {v.dtype} {tuple(v.shape)}")
        else:
            lines.append(f"{k}: {type(v).__name__} {json.dumps(v)[:40]}")
    return "\n".join(lines)
