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
"""

from __future__ import annotations

import bisect
import json
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from ecl_sim import dataset as ds
from ecl_sim.actions import ACTION_INDEX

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


def describe_item(item: dict) -> str:
    """One line per field: name, dtype, shape (for docs and debugging)."""
    lines = []
    for k, v in item.items():
        if isinstance(v, torch.Tensor):
            lines.append(f"{k}: {v.dtype} {tuple(v.shape)}")
        else:
            lines.append(f"{k}: {type(v).__name__} {json.dumps(v)[:40]}")
    return "\n".join(lines)
