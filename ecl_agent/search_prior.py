"""The semantic search policy's prior (ECL paper, Sec. 3.4), and frontier exploration.

The prior is the averaged semantic map of the demonstrations: each demonstration is
mapped by the agent's own perception in its episode-start frame (the frame every
episode's map lives in), and the per-class BEV probability maps are averaged over
demonstrations. No training: where a class tends to be, relative to where and how the
agent starts (e.g. a fridge is rarely behind the start pose in the layouts seen).
Stored coarse (``cell`` metres) as one ``[C, X, Y]`` array in ``search_prior.npz``.

When a target is not mapped yet, :meth:`SearchPrior.sample` draws a goal from the prior
restricted to unexplored, not-obstacle cells; :func:`frontier_goal` is the fallback:
the nearest explored floor cell next to unexplored space.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy import ndimage

from ecl_agent.perception import CLASS_INDEX, CLASSES

PRIOR_FILE = "search_prior.npz"
PRIOR_CELL = 0.25
PRIOR_EXTENT = 8.0


def draw_goal(weight: np.ndarray, grid, rng: np.random.Generator, min_total: float):
    """A cell of ``grid`` drawn with probability proportional to ``weight`` [X, Y], as world
    (x, y); None when the weights sum to ``min_total`` or less (nowhere left to look)."""
    total = float(weight.sum())
    if total <= min_total:
        return None
    k = rng.choice(weight.size, p=(weight / total).reshape(-1))
    i, j = np.unravel_index(k, weight.shape)
    return tuple(float(v) for v in grid.cell_to_world(i, j))


class SearchPrior:
    def __init__(self, maps: np.ndarray, cell: float = PRIOR_CELL,
                 extent: float = PRIOR_EXTENT, count: int = 0):
        self.maps = np.asarray(maps, np.float32)  # [C, X, Y], x0 = y0 = -extent
        self.cell, self.extent, self.count = float(cell), float(extent), int(count)

    @classmethod
    def empty(cls) -> "SearchPrior":
        n = int(round(2 * PRIOR_EXTENT / PRIOR_CELL))
        return cls(np.zeros((len(CLASSES), n, n), np.float32))

    def add(self, class_maps: np.ndarray, grid) -> None:
        """Accumulate one demonstration's fine class maps [C, X, Y] on ``grid``."""
        self.maps = (self.maps * self.count + self._coarse(class_maps, grid)) / (self.count + 1)
        self.count += 1

    def _coarse_cells(self, grid) -> tuple[np.ndarray, np.ndarray]:
        """The prior cell (ci, cj) under each cell of the fine ``grid`` (may lie outside)."""
        xs, ys = grid.centres
        return (np.floor((xs + self.extent) / self.cell).astype(np.int64),
                np.floor((ys + self.extent) / self.cell).astype(np.int64))

    def _coarse(self, class_maps: np.ndarray, grid) -> np.ndarray:
        n = self.maps.shape[1]
        ci, cj = self._coarse_cells(grid)
        ok = (ci >= 0) & (ci < n) & (cj >= 0) & (cj < n)
        flat = (ci * n + cj)[ok]
        out = np.zeros((len(class_maps), n * n), np.float32)
        for c in range(len(class_maps)):
            np.maximum.at(out[c], flat, class_maps[c][ok])
        return out.reshape(len(class_maps), n, n)

    def sample(self, cls: str, grid, explored: np.ndarray, obstacle: np.ndarray,
               rng: np.random.Generator):
        """A goal (x, y) where ``cls`` tends to be and the agent has not looked; None when
        the prior has nothing for it there."""
        if self.count == 0 or cls not in CLASS_INDEX:
            return None
        prior = self.maps[CLASS_INDEX[cls]]
        ci, cj = (np.clip(c, 0, prior.shape[0] - 1) for c in self._coarse_cells(grid))
        weight = prior[ci, cj] * (~explored) * (~obstacle)
        return draw_goal(weight, grid, rng, min_total=1e-6)

    def save(self, run_dir: Path) -> Path:
        path = Path(run_dir) / PRIOR_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, maps=self.maps, meta=json.dumps(
            {"cell": self.cell, "extent": self.extent, "count": self.count,
             "classes": list(CLASSES)}))
        return path

    @classmethod
    def load(cls, run_dir: Path) -> "SearchPrior":
        path = Path(run_dir) / PRIOR_FILE
        try:
            with np.load(path) as z:
                meta = json.loads(str(z["meta"]))
                maps = z["maps"]
        except (OSError, KeyError, ValueError) as e:
            raise ValueError(f"{path}: not a search prior ({e})") from None
        if meta.get("classes") != list(CLASSES) or maps.shape[0] != len(CLASSES):
            raise ValueError(f"{path}: built for another class list")
        return cls(maps, meta["cell"], meta["extent"], meta["count"])


def frontier_goal(pose, grid, explored: np.ndarray, obstacle: np.ndarray,
                  visited=(), min_distance: float = 0.75, min_unknown: float = 0.5):
    """The nearest explored free cell bordering a sizeable unexplored region (at least
    ``min_unknown`` m², so holes between observations do not count), at least
    ``min_distance`` m from the agent and from every goal in ``visited``; None when the
    map has no such frontier."""
    free = explored & ~obstacle
    unknown = ~explored
    labels, n = ndimage.label(unknown)
    if n == 0:
        return None
    sizes = np.bincount(labels.reshape(-1)) * grid.resolution ** 2
    big = (sizes >= min_unknown)[labels] & unknown
    frontier = free & ndimage.binary_dilation(big, structure=np.ones((3, 3), bool))
    if not frontier.any():
        return None
    xs, ys = grid.centres
    d = np.hypot(xs - pose[0], ys - pose[1])
    ok = frontier & (d >= min_distance)
    for gx, gy in visited:
        ok &= np.hypot(xs - gx, ys - gy) >= min_distance
    d = np.where(ok, d, np.inf)
    k = int(np.argmin(d))
    if not np.isfinite(d.reshape(-1)[k]):
        return None
    i, j = np.unravel_index(k, d.shape)
    return tuple(float(v) for v in grid.cell_to_world(i, j))


def prior_from_demonstrations(data_root, perception, split: str = "train",
                              max_trajectories: int = 40, stride: int = 3,
                              progress: bool = True) -> SearchPrior:
    """Map ``max_trajectories`` demonstrations with ``perception`` (every ``stride``-th
    frame; the pose follows every frame's odometry) and average their class maps."""
    from ecl_agent.pose import PoseTracker
    from ecl_agent.semantic_map import MapConfig, SemanticMap
    from ecl_sim import dataset as ds
    from ecl_sim.torch_dataset import Frames

    frames = Frames(data_root, split, masks=False)
    n = min(max_trajectories, frames.trajectories)
    picks = np.linspace(0, frames.trajectories - 1, n).round().astype(int) if n else []
    prior = SearchPrior.empty()
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(picks), unit="traj", desc="search prior")
    for t in picks:
        meta = frames.index.meta[t]
        traj = ds.load_trajectory(frames.index.dirs[t], verify=False)
        classes = {int(k): v[1] for k, v in traj.get("instance_table", {}).items()}
        start = traj["scene"]["agent_start"]
        tracker = PoseTracker(horizon_deg=float(start["horizon"]))
        smap = SemanticMap(len(CLASSES), MapConfig(), class_names=CLASSES)
        for i in range(meta["frames"]):
            tracker.update(meta["odometry"][i])
            if i % stride:
                continue
            f = frames.frame(t, i)
            obs = {"rgb": f["rgb"].numpy(), "depth": f["depth"].numpy(),
                   "instance": f["instance"].numpy(), "instance_classes": classes}
            p = perception.perceive(obs, horizon=tracker.pose[3])
            smap.update(tracker.camera_pose(), p.depth, p.segments(), p.probs, p.sigma)
        prior.add(np.stack([smap.class_prob(c) for c in range(len(CLASSES))]), smap.grid)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return prior
