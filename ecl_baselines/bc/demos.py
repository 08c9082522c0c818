"""Demonstrations of an ``ecl generate`` dataset as the policy trains on them: plain
arrays per trajectory, read once into memory at the policy's resolution.

A :class:`Demo` holds ``T + 1`` frames (frame ``i`` is the input of action ``i``; the last
frame's action is the implied Stop), the action indices, the previous action of each
time step, and for each interaction its frame index and the grid cells its mask covers
(the pointer's target: the demonstration's interaction mask, used at training time only).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ecl_baselines.bc.frames import resize_frame
from ecl_baselines.bc.language import instruction_text
from ecl_baselines.bc.masks import cell_coverage, target_cells
from ecl_baselines.bc.model import START
from ecl_sim import dataset as ds
from ecl_sim.actions import ACTION_INDEX


@dataclass
class Demo:
    task_id: str
    text: str  # goal, then the step instructions
    frames: np.ndarray  # uint8 [N, S, S, 3]
    actions: np.ndarray  # int64 [N], Stop last
    prev_actions: np.ndarray  # int64 [N], START first
    mask_frames: np.ndarray  # int64 [K]: frames whose action is an interaction
    mask_cells: np.ndarray  # bool [K, G, G]: the cells its mask covers


def _rgb(traj_dir: Path, i: int, fmt: str) -> np.ndarray:
    path = traj_dir / ds.frame_names(i, fmt)["rgb"]
    try:
        return ds.decode_rgb(path, path.read_bytes())
    except FileNotFoundError:
        raise ds.DatasetError(path, "missing frame") from None


def load_demo(traj_dir: str | Path, image_size: int, grid: int, entry: dict | None = None,
              verify: bool = False) -> Demo:
    """One trajectory as a :class:`Demo` (frames resized to ``image_size``)."""
    traj_dir = Path(traj_dir)
    data = ds.load_trajectory(traj_dir, verify=verify, entry=entry)
    lows = data["plan"]["low_actions"]
    n, fmt = int(data["frames"]), data.get("rgb_format", "png")
    if n != len(lows) + 1:
        raise ds.DatasetError(traj_dir, f"{n} frames for {len(lows)} actions "
                                        f"(expected actions + 1)")
    h, w = data["image_size"]["height"], data["image_size"]["width"]
    actions = np.array([ACTION_INDEX[a["api_action"]["action"]] for a in lows]
                       + [ACTION_INDEX["Stop"]], np.int64)
    prev = np.concatenate([[START], actions[:-1]]).astype(np.int64)
    frames = np.stack([resize_frame(_rgb(traj_dir, i, fmt), image_size) for i in range(n)])
    mask_frames, cells = [], []
    for i, low in enumerate(lows):
        rle = low["discrete_action"]["args"].get("mask")
        if rle is None:
            continue
        target = target_cells(cell_coverage(ds.decode_mask(rle, (h, w)), grid))
        if target.any():
            mask_frames.append(i)
            cells.append(target)
    ann = data["turk_annotations"]["anns"][0]
    return Demo(task_id=data["task_id"], text=instruction_text(ann["task_desc"],
                                                               ann["high_descs"]),
                frames=frames, actions=actions, prev_actions=prev,
                mask_frames=np.array(mask_frames, np.int64),
                mask_cells=np.array(cells, bool).reshape(-1, grid, grid))


def load_demos(root: str | Path, image_size: int, grid: int, split: str = "train",
               limit: int | None = None, progress: bool = False) -> list[Demo]:
    """Every completed trajectory of ``root/split`` (manifest order; the first ``limit``)."""
    split_dir = Path(root) / split
    entries = list(ds.read_manifest(split_dir).items())
    if not entries:
        raise ds.DatasetError(split_dir / ds.MANIFEST, "no completed trajectories")
    entries = entries[:limit] if limit else entries
    if progress:
        from tqdm import tqdm
        entries = tqdm(entries, desc="reading demonstrations", unit="traj")
    return [load_demo(split_dir / e.get("path", tid), image_size, grid, entry=e)
            for tid, e in entries]
