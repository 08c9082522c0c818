"""The fixed exploration of the concept-reasoning benchmark: one trajectory per scene,
the same frames for every answerer (evaluation side).

The driver is deterministic and independent of any agent's perception. It chooses where
the camera goes from privileged geometry, the navigable grid (:mod:`ecl_sim.navgrid`),
which is identical for every answerer: it stands at the start, turns a full circle
(the arrival view and three 90° turns), then walks by the grid's shortest action path to
the free cell geodesically farthest from every spot it has turned at so far (ties: the
lowest cell index), turns there, and so on (farthest-point sampling of the room; once
every cell is within a metre of a spot it starts a new sweep). It stops after
:data:`STEPS` actions. The camera keeps the episode's start tilt (30° down).

The trajectory is recorded as ALFRED-sized frames: ``rgb``, ``odometry`` (what every
answerer may use), and, for the oracle only, ground-truth ``depth``, ``instance`` and
the instance-class table; the privileged world ``pose`` is kept for diagnostics. It is
cached as one compressed ``.npz`` per scene (a folder per split, steps and size),
written atomically, so a second answerer,
or a resumed run, reuses it.

Example:
    >>> plan = viewpoint_order(np.ones((3, 3), bool), (0, 0))
    >>> plan[:2]
    [(0, 0), (2, 2)]
"""

from __future__ import annotations

import json
import os
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ecl_sim.episodes import derive_seed

EXPLORATION_VERSION = 1
STEPS = 120  # actions per scene (frames = STEPS + 1: the start frame, then one per action)
SIZE = 160  # camera width = height (the evaluation harness's default)
TURNS = 3  # 90° left turns at each spot: with the arrival view, four headings
RESWEEP_CELLS = 4  # a new sweep once no free cell is farther than this (lattice steps)
_DIRS = ((1, 0), (0, 1), (-1, 0), (0, -1))


class ExplorationError(RuntimeError):
    """A cached exploration that cannot be read or is of another version or setting."""


@dataclass
class Exploration:
    """One scene's recorded exploration (arrays over frames t = 0..T-1)."""

    scene_id: str
    rgb: np.ndarray  # uint8 [T, H, W, 3]
    odometry: np.ndarray  # float32 [T, 4]: forward m, left m, dyaw rad, dhorizon rad
    success: np.ndarray  # bool [T]: did the action that led to frame t succeed (t=0: True)
    actions: list  # the T - 1 actions taken
    horizon: float  # camera tilt at the start, degrees
    pose: np.ndarray  # float32 [T, 4]: privileged world pose (diagnostics only)
    depth: np.ndarray | None = None  # float32 [T, H, W] ground truth (oracle only)
    instance: np.ndarray | None = None  # int32 [T, H, W] ground truth (oracle only)
    instance_classes: dict | None = None  # instance id -> class (oracle only)

    @property
    def frames(self) -> int:
        return int(self.rgb.shape[0])

    def view(self, t: int, oracle: bool = False) -> dict:
        """Frame ``t`` as the harness's ``agent_view`` gives it (``sensors`` or
        ``oracle`` access)."""
        v = {"rgb": self.rgb[t], "odometry": self.odometry[t],
             "last_action_success": bool(self.success[t])}
        if oracle:
            if self.depth is None:
                raise ExplorationError(f"{self.scene_id}: loaded without ground truth; "
                                       "load it with oracle=True")
            v.update(depth=self.depth[t], instance=self.instance[t],
                     instance_classes=self.instance_classes)
        return v


# --- where to go ----------------------------------------------------------------------

def _geodesic(free: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Lattice steps from ``start`` to every free cell (4-connected; inf elsewhere)."""
    dist = np.full(free.shape, np.inf)
    dist[start] = 0
    queue = deque([start])
    while queue:
        i, j = queue.popleft()
        for di, dj in _DIRS:
            a, b = i + di, j + dj
            if 0 <= a < free.shape[0] and 0 <= b < free.shape[1] and free[a, b] \
                    and not np.isfinite(dist[a, b]):
                dist[a, b] = dist[i, j] + 1
                queue.append((a, b))
    return dist


def next_viewpoint(free: np.ndarray, visited: list[tuple[int, int]]) -> tuple[int, int]:
    """The reachable free cell farthest (geodesically) from every cell in ``visited``
    (the last one is where the agent stands); a new sweep from there when every cell is
    within :data:`RESWEEP_CELLS` steps of a visited one."""
    here = visited[-1]
    reach = np.isfinite(_geodesic(free, here))
    nearest = np.full(free.shape, np.inf)
    for v in visited:
        nearest = np.minimum(nearest, _geodesic(free, v))
    score = np.where(reach, nearest, -1)
    if score.max() <= RESWEEP_CELLS:
        del visited[:-1]  # a new sweep: only the current spot counts as seen
        score = np.where(reach, _geodesic(free, here), -1)
    k = int(np.argmax(score))  # first maximum in row-major order: the lowest index
    return tuple(int(a) for a in np.unravel_index(k, free.shape))


def viewpoint_order(free: np.ndarray, start: tuple[int, int], n: int = 4) -> list:
    """The first ``n`` spots the driver turns at, from ``start`` (for tests and docs)."""
    visited = [tuple(start)]
    order = [tuple(start)]
    for _ in range(n - 1):
        v = next_viewpoint(free, visited)
        visited.append(v)
        order.append(v)
    return order


# --- driving and recording ------------------------------------------------------------

def _state(sim) -> tuple[int, int, int]:
    from ecl_sim.planner import heading
    pose = sim.agent_pose()
    ij = sim.grid.index(pose["x"], pose["y"])
    if ij is None:
        raise RuntimeError(f"agent at ({pose['x']}, {pose['y']}) is off the lattice")
    return ij[0], ij[1], heading(pose["yaw"])


def _path(sim, goal: tuple[int, int]) -> list[str]:
    from ecl_sim.planner import actions_to, search
    _, parent = search(_state(sim), sim.grid.free)
    ends = [(goal[0], goal[1], k) for k in range(4) if (goal[0], goal[1], k) in parent]
    if not ends:
        return []
    return min((actions_to(e, parent) for e in ends), key=len)


def explore(env, spec, steps: int = STEPS) -> Exploration:
    """Drive ``env`` (a :class:`~ecl_sim.env.HouseholdEnv` with privileged info) through
    ``spec`` for ``steps`` actions and record every frame."""
    obs, info = env.reset(seed=derive_seed("ecl-sim-explore", spec.scene_id),
                          options={"spec": spec, "task": None})
    sim = env.sim
    rec = {"rgb": [], "depth": [], "instance": [], "odometry": [], "success": [], "pose": []}

    def record(o, ok):
        p = sim.agent_pose()
        rec["rgb"].append(o["rgb"])
        rec["depth"].append(o["depth"].astype(np.float32))
        rec["instance"].append(o["instance"].astype(np.int32))
        rec["odometry"].append(np.asarray(o["odometry"], np.float32))
        rec["success"].append(bool(ok))
        rec["pose"].append([p["x"], p["y"], p["yaw"], p["horizon"]])

    record(obs, True)
    classes = {int(i): cls for i, (_, cls) in info["privileged"]["instances"].items()}
    horizon = float(sim.agent_pose()["horizon"])
    actions: list[str] = []
    visited = [_state(sim)[:2]]
    queue = ["RotateLeft"] * TURNS
    while len(actions) < steps:
        if not queue:
            goal = next_viewpoint(sim.grid.free, visited)
            visited.append(goal)
            queue = _path(sim, goal) + ["RotateLeft"] * TURNS
            if len(queue) == TURNS:  # unreachable or already there: still turn
                queue = ["RotateLeft"] * 4
        action = queue.pop(0)
        obs, _, _, _, info = env.step(action)
        actions.append(action)
        record(obs, info["success"])
        if not info["success"]:
            queue = []  # replan from where the agent is
    return Exploration(spec.scene_id, np.stack(rec["rgb"]), np.stack(rec["odometry"]),
                       np.array(rec["success"]), actions, horizon,
                       np.asarray(rec["pose"], np.float32), np.stack(rec["depth"]),
                       np.stack(rec["instance"]), classes)


# --- the cache ------------------------------------------------------------------------

def cache_path(root: str | Path, split: str, scene_id: str, steps: int = STEPS,
               size: int = SIZE) -> Path:
    """Where a scene's exploration is cached: one folder per (split, steps, size), so
    other settings never overwrite it."""
    return Path(root) / f"{split}_{int(steps)}steps_{int(size)}px" / f"{scene_id}.npz"


def _meta(ex: Exploration, steps: int, size: int) -> dict:
    return {"version": EXPLORATION_VERSION, "scene_id": ex.scene_id, "steps": int(steps),
            "size": int(size), "actions": list(ex.actions), "horizon": ex.horizon,
            "instance_classes": {str(k): v for k, v in (ex.instance_classes or {}).items()}}


def save(path: str | Path, ex: Exploration, steps: int, size: int) -> Path:
    """Write ``ex`` to ``path`` atomically (a temporary file renamed over it)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}.npz")
    np.savez_compressed(tmp, rgb=ex.rgb, odometry=ex.odometry, success=ex.success,
                        pose=ex.pose, depth=ex.depth.astype(np.float16),
                        instance=ex.instance.astype(np.int16 if ex.instance.max() < 32767
                                                    else np.int32),
                        meta=np.array(json.dumps(_meta(ex, steps, size))))
    os.replace(tmp, path)
    return path


def load(path: str | Path, oracle: bool = False, steps: int | None = None,
         size: int | None = None) -> Exploration:
    """A cached exploration; ground truth only with ``oracle``. Raises
    :class:`ExplorationError` naming the file when it is unreadable, of another
    :data:`EXPLORATION_VERSION`, or made with other ``steps`` / ``size``."""
    path = Path(path)
    try:
        z = np.load(path, allow_pickle=False)
        meta = json.loads(str(z["meta"]))
    except Exception as e:  # a missing, truncated or foreign file
        raise ExplorationError(f"{path}: not a readable exploration ({type(e).__name__}: "
                               f"{e})") from None
    if meta.get("version") != EXPLORATION_VERSION:
        raise ExplorationError(f"{path}: exploration version {meta.get('version')!r}, this "
                               f"code reads {EXPLORATION_VERSION}; delete it to re-record")
    for name, want in (("steps", steps), ("size", size)):
        if want is not None and meta.get(name) != int(want):
            raise ExplorationError(f"{path}: recorded with {name} {meta.get(name)}, asked "
                                   f"for {want}; use another cache directory")
    ex = Exploration(meta["scene_id"], z["rgb"], z["odometry"], z["success"],
                     meta["actions"], float(meta["horizon"]), z["pose"])
    if oracle:
        ex.depth = z["depth"].astype(np.float32)
        ex.instance = z["instance"].astype(np.int32)
        ex.instance_classes = {int(k): v for k, v in meta["instance_classes"].items()}
    return ex


def ensure(root: str | Path, split: str, scene_ids, steps: int = STEPS, size: int = SIZE,
           env=None, progress=None) -> list[Path]:
    """Record (once) the exploration of each scene of ``split`` under ``root``; returns
    their paths. ``progress(k, n, scene_id)`` is called before each scene."""
    from ecl_sim.splits import load_scene
    scene_ids = list(scene_ids)
    paths = [cache_path(root, split, s, steps, size) for s in scene_ids]
    todo = [(s, p) for s, p in zip(scene_ids, paths) if not _valid(p, steps, size)]
    if todo:
        own = env is None
        if own:
            from ecl_sim.env import HouseholdEnv
            env = HouseholdEnv(width=size, height=size)
        try:
            for k, (scene_id, path) in enumerate(todo):
                if progress is not None:
                    progress(k, len(todo), scene_id)
                save(path, explore(env, load_scene(scene_id), steps), steps, size)
        finally:
            if own:
                env.close()
    return paths


def _valid(path: Path, steps: int, size: int) -> bool:
    """Whether ``path`` holds an exploration of this version, ``steps`` and ``size``
    (its metadata only is read)."""
    if not path.is_file():
        return False
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
    except Exception:
        return False
    return (meta.get("version"), meta.get("steps"), meta.get("size")) == \
        (EXPLORATION_VERSION, int(steps), int(size))
