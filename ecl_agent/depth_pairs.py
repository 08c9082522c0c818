"""Training pairs for self-supervised depth: a target frame and nearby frames of the
same view reached by a real translation (MoveAhead; pure rotations and look up/down
carry no parallax), with the 4x4 relative pose ``T_source_target`` mapping target-camera
(OpenCV: x right, y down, z forward) points into the source camera, and the intrinsics
``K``. Frames come from :class:`ecl_sim.torch_dataset.Frames`.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import Dataset

from ecl_sim.actions import ACTION_INDEX, NAVIGATION
from ecl_sim.camera import CameraPose, camera_to_world, intrinsics
from ecl_sim.torch_dataset import Frames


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
