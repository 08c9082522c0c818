"""The map constructor (ECL paper, Sec. 3.3): a sparse semantic voxel map and its BEV maps.

Frame: the episode-start frame of :mod:`ecl_agent.pose` (metres; x forward at the start,
y left, z up, floor at z = 0). Each frame's depth is back-projected with the pinhole
intrinsics of :func:`ecl_sim.camera.intrinsics`, moved to the episode frame with
:func:`ecl_sim.camera.camera_to_world`, and binned into cubic voxels (``voxel`` metres,
5 cm by default) inside a fixed window ``|x|, |y| < extent`` and ``z_min <= z < z_max``.

Every voxel keeps a probability vector over ``num_classes`` + 1 entries (the last is
"none": floor, walls, anything outside every proposal), a depth-derived uncertainty
sigma (metres) and a hit count; observations are fused by :mod:`ecl_agent.fusion`
(``fusion="bayes"``, the paper's rule, or ``"max"``, the ablation).

Storage is sparse voxel hashing: a dict maps 16^3-voxel blocks to slices of a dense int32
index, which maps voxels to rows of growing arrays; memory grows with the observed
surface, not with the window.

Bird's-eye-view (BEV) maps are dense 2-D arrays over the window, one cell per voxel
column, indexed ``[i, j]`` with ``x = x0 + (i + 0.5) * res``, ``y = y0 + (j + 0.5) * res``
at the cell centre (see :class:`BEVGrid`).

Example:
    >>> m = SemanticMap(num_classes=3)
    >>> depth = np.full((32, 32), 2.0, np.float32)
    >>> segments = np.full((32, 32), -1); segments[10:20, 10:20] = 0
    >>> m.update(CameraPose(0, 0, 0, 30), depth, segments, np.array([[0.1, 0.8, 0.1]])) > 0
    True
    >>> m.instances(1)[0]["score"] > 0.5
    True
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ecl_agent import fusion
from ecl_sim.actions import MOVE_STEP
from ecl_sim.camera import CameraPose, camera_to_world, pixel_rays
from ecl_sim.catalog import CATALOG
from ecl_sim.navgrid import AGENT_HEIGHT

CLASSES: tuple[str, ...] = tuple(CATALOG)  # default class order: ecl_sim.catalog's
BLOCK = 16  # voxels per block side (voxel hashing)
_B3 = BLOCK ** 3
EPS = 1e-2  # cells: a point this close below a cell boundary belongs to the upper cell
# (absorbs the float32 drift of integrated odometry, ~1e-7 m per step)
FORGET_RADIUS = 0.15  # metres: reach of :meth:`SemanticMap.forget` around a changed object


SCALES_FLOOR_RATIO = 0.3  # floor_ratio for maps fed the depth's "scales" sigma: it is
# small where the network's heads agree (smooth floors) and large at object edges, so the
# floor's evidence outweighs an obstacle's more than under the photometric head's sigma


@dataclass(frozen=True)
class MapConfig:
    """Map constructor settings (metres unless stated)."""

    voxel: float = 0.05  # voxel side = BEV cell side
    extent: float = 8.0  # window half-width around the episode start
    z_min: float = -0.2  # lowest stored height (floor noise below 0 is kept)
    z_max: float = 3.0  # highest stored height
    stride: int = 2  # keep every stride-th pixel in both image axes
    max_depth: float = 6.0  # ignore readings beyond this depth
    max_sigma: float = 1.0  # ignore pixels whose depth sigma exceeds this
    sigma_per_metre: float = 0.05  # sigma = sigma_per_metre * depth when none is given
    sigma_min: float = 0.01  # floor on sigma (avoids infinite confidence)
    obstacle_min_z: float = 0.05  # voxels whose bottom is at/above this and
    agent_height: float = AGENT_HEIGHT  # below this height block the agent
    min_hits: int = 1  # points a column's obstacle voxels need before it blocks
    floor_ratio: float = 1.0  # obstacle evidence must reach this times the floor evidence
    # (SCALES_FLOOR_RATIO for a depth's scale-disagreement sigma, which is small on floors)
    obstacle_sigmas: float = 2.0  # and a voxel must lie this many of its sigmas above min_z
    fusion: str = "bayes"  # "bayes" (paper) or "max" (ablation)
    prob_dtype: str = "float32"  # storage of the probability vectors ("float16" halves it)

    def __post_init__(self):
        if self.fusion not in fusion.RULES:
            raise ValueError(f"fusion: expected one of {fusion.RULES}, got {self.fusion!r}")
        if self.stride < 1 or self.voxel <= 0 or self.extent <= 0 or self.z_max <= self.z_min:
            raise ValueError(f"invalid MapConfig geometry: {self}")
        if self.prob_dtype not in ("float32", "float16"):
            raise ValueError(f"prob_dtype: expected float32 or float16, got {self.prob_dtype!r}")


@dataclass(frozen=True)
class BEVGrid:
    """Geometry of the BEV arrays: cell (i, j) spans [x0 + i res, x0 + (i+1) res) in x
    (and likewise in y). The window's corner x0, y0 is a whole number of cells from the
    origin, so ALFRED's 0.25 m lattice nodes (episode frame) sit on cell corners; points
    within ``EPS`` cells below a boundary are taken to lie on it (float noise of poses)."""

    x0: float
    y0: float
    resolution: float
    shape: tuple[int, int]

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """Cell (i, j) containing the episode-frame point (x, y); may lie outside the grid."""
        return (math.floor((x - self.x0) / self.resolution + EPS),
                math.floor((y - self.y0) / self.resolution + EPS))

    def world_to_cells(self, xy: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`world_to_cell`: points [N, 2] m -> cells int [N, 2]."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return np.floor((xy - [self.x0, self.y0]) / self.resolution + EPS).astype(np.int64)

    def cell_to_world(self, i, j) -> tuple[float, float]:
        """Centre (x, y) in metres of cell (i, j) (scalars or arrays)."""
        return (self.x0 + (np.asarray(i) + 0.5) * self.resolution,
                self.y0 + (np.asarray(j) + 0.5) * self.resolution)

    @functools.cached_property
    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """(xs, ys) float [X, Y]: every cell's centre in metres (computed once per grid)."""
        return self.cell_to_world(*np.indices(self.shape))

    def inside(self, i: int, j: int) -> bool:
        return 0 <= i < self.shape[0] and 0 <= j < self.shape[1]


def _as_camera_pose(pose) -> CameraPose:
    if isinstance(pose, CameraPose):
        return pose
    try:
        x, y, yaw, horizon = (float(v) for v in pose)
    except (TypeError, ValueError):
        raise TypeError(f"pose: expected a CameraPose or (x, y, yaw_deg, horizon_deg), "
                        f"got {pose!r}") from None
    return CameraPose(x, y, yaw, horizon)


class SemanticMap:
    """Sparse semantic voxel map with BEV obstacle / explored / class maps and instances.

    ``num_classes`` C: columns of the proposals' ``probs`` (class c = column c; by default
    the order of :data:`CLASSES`); ``class_names`` lets :meth:`class_prob` and
    :meth:`instances` take names. Internally K = C + 1 (the last entry is "none").
    """

    def __init__(self, num_classes: int = len(CLASSES), config: MapConfig | None = None,
                 class_names: tuple[str, ...] | None = None):
        self.config = config or MapConfig()
        self.num_classes = int(num_classes)
        if self.num_classes < 1:
            raise ValueError(f"num_classes: expected >= 1, got {num_classes!r}")
        if class_names is None and self.num_classes == len(CLASSES):
            class_names = CLASSES
        if class_names is not None and len(class_names) != self.num_classes:
            raise ValueError(f"class_names: expected {self.num_classes} names, got "
                             f"{len(class_names)}")
        self.class_names = tuple(class_names) if class_names else None
        cfg = self.config
        half = math.ceil(cfg.extent / cfg.voxel)  # cells from the origin to the edge
        n_xy = 2 * half
        self.grid = BEVGrid(-half * cfg.voxel, -half * cfg.voxel, cfg.voxel, (n_xy, n_xy))
        self._nz = math.ceil((cfg.z_max - cfg.z_min) / cfg.voxel)
        self._nblk = (-(-n_xy // BLOCK), -(-self._nz // BLOCK))
        self._blocks: dict[int, int] = {}
        self._index = np.full(0, -1, dtype=np.int32)
        self.n_voxels = 0
        self._alloc(1024)
        self._blocked = np.zeros(self.grid.shape, dtype=bool)
        self._version = 0
        self._cache: dict = {}
        self._rays: dict = {}

    # --- storage ---------------------------------------------------------------------------
    @property
    def version(self) -> int:
        """Grows with every change to the map (an update, a blocked cell)."""
        return self._version

    @property
    def K(self) -> int:
        return self.num_classes + 1

    @property
    def none_index(self) -> int:
        return self.num_classes

    def _alloc(self, capacity: int) -> None:
        """Grow the per-voxel arrays to ``capacity`` rows (x1.5 steps keep memory tight)."""
        old = getattr(self, "_p", None)
        n = self.n_voxels
        p = np.zeros((capacity, self.K), dtype=self.config.prob_dtype)
        sigma = np.zeros(capacity, dtype=np.float32)
        hits = np.zeros(capacity, dtype=np.uint16)
        vox = np.zeros((capacity, 3), dtype=np.int16)
        stale = np.zeros(capacity, dtype=bool)  # rows :meth:`forget` marked
        if old is not None:
            p[:n], sigma[:n], hits[:n], vox[:n] = old[:n], self._sigma[:n], self._hits[:n], \
                self._vox[:n]
            stale[:n] = self._stale[:n]
        self._p, self._sigma, self._hits, self._vox, self._stale = p, sigma, hits, vox, stale

    def _rows(self, vox: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows of unique voxels [G, 3] (allocating new ones); returns (rows, is_new)."""
        nbx, nbz = self._nblk
        blk = vox // BLOCK
        local = ((vox[:, 0] % BLOCK) * BLOCK + vox[:, 1] % BLOCK) * BLOCK + vox[:, 2] % BLOCK
        bkey = (blk[:, 0] * nbx + blk[:, 1]) * nbz + blk[:, 2]
        ukeys, inv = np.unique(bkey, return_inverse=True)
        bids = np.empty(ukeys.size, dtype=np.int64)
        for k, key in enumerate(ukeys.tolist()):
            bid = self._blocks.get(key)
            if bid is None:
                bid = self._blocks[key] = len(self._blocks)
                if self._index.size < len(self._blocks) * _B3:
                    grown = np.full(max(2 * self._index.size, _B3), -1, dtype=np.int32)
                    grown[:self._index.size] = self._index
                    self._index = grown
            bids[k] = bid
        flat = bids[inv.reshape(-1)] * _B3 + local
        rows = self._index[flat].astype(np.int64)
        new = rows < 0
        n_new = int(new.sum())
        if n_new:
            if self.n_voxels + n_new > self._p.shape[0]:
                self._alloc(max(int(1.5 * self._p.shape[0]), self.n_voxels + n_new))
            rows[new] = np.arange(self.n_voxels, self.n_voxels + n_new)
            self._index[flat[new]] = rows[new].astype(np.int32)
            self._vox[rows[new]] = vox[new]
            self.n_voxels += n_new
        return rows, new

    @property
    def nbytes(self) -> int:
        """Bytes held by the map's arrays (capacity, index, BEV caches, block dict)."""
        arrays = [self._p, self._sigma, self._hits, self._vox, self._stale, self._index,
                  self._blocked]
        arrays += [v for v in self._cache.values() if isinstance(v, np.ndarray)]
        arrays += list(self._rays.values())
        return int(sum(a.nbytes for a in arrays) + 100 * len(self._blocks))

    # --- update ----------------------------------------------------------------------------
    def _ray_grid(self, h: int, w: int) -> np.ndarray:
        """Camera-frame rays [M, 3] (z = 1) of the kept pixels (pixel centres)."""
        key = (h, w, self.config.stride)
        if key not in self._rays:
            s = self.config.stride
            rays = pixel_rays(w, h)[s // 2::s, s // 2::s]
            self._rays[key] = rays.reshape(-1, 3).astype(np.float32)
        return self._rays[key]

    def _labels(self, segments, probs, shape) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel label rows [H, W] (int) and the label table [L, K] (last row = none)."""
        none = np.zeros((1, self.K))
        none[0, self.none_index] = 1.0
        if segments is None:
            return np.zeros(shape, dtype=np.int64), none
        segments = np.asarray(segments)
        if segments.shape != shape or not np.issubdtype(segments.dtype, np.integer):
            raise ValueError(f"segments: expected int [H, W] = {shape}, got "
                             f"{segments.dtype} {segments.shape}")
        probs = np.zeros((0, self.num_classes)) if probs is None else np.asarray(probs, float)
        if probs.ndim != 2 or probs.shape[1] not in (self.num_classes, self.K):
            raise ValueError(f"probs: expected [N, {self.num_classes}] or [N, {self.K}], got "
                             f"{probs.shape}")
        if not np.all(np.isfinite(probs)) or np.any(probs < 0):
            raise ValueError("probs: entries must be finite and >= 0")
        n = probs.shape[0]
        if segments.size and (segments.min() < -1 or segments.max() >= n):
            raise ValueError(f"segments: values must be -1 or 0..{n - 1} (rows of probs), got "
                             f"range {segments.min()}..{segments.max()}")
        if probs.shape[1] == self.num_classes:
            probs = np.concatenate([probs, np.zeros((n, 1))], axis=1)
        table = np.concatenate([fusion.normalise(probs), none], axis=0)
        return np.where(segments < 0, n, segments).astype(np.int64), table

    def update(self, pose, depth: np.ndarray, segments: np.ndarray | None = None,
               probs: np.ndarray | None = None, sigma: np.ndarray | None = None) -> int:
        """Fuse one frame; returns the number of voxels it touched.

        pose: the camera's :class:`~ecl_sim.camera.CameraPose` (or (x, y, yaw_deg,
        horizon_deg)) in the episode frame. depth: float [H, W] metres of z-depth (0 or
        non-finite = no reading). segments: int [H, W], -1 = no proposal, else a row of
        probs: float [N, C] (or [N, C+1] with "none" last), rows are normalised; pixels
        outside proposals observe "none"; segments None = geometry only. sigma: float
        [H, W] metres, per-pixel depth uncertainty (default ``sigma_per_metre * depth``).
        """
        cfg = self.config
        depth = np.asarray(depth, dtype=np.float32)
        if depth.ndim != 2:
            raise ValueError(f"depth: expected [H, W] metres, got shape {depth.shape}")
        labels, table = self._labels(segments, probs, depth.shape)
        if sigma is None:
            sigma = np.maximum(cfg.sigma_per_metre * depth, cfg.sigma_min)
        sigma = np.asarray(sigma, dtype=np.float32)
        if sigma.shape != depth.shape:
            raise ValueError(f"sigma: expected shape {depth.shape} like depth, got {sigma.shape}")
        s = cfg.stride
        z = depth[s // 2::s, s // 2::s].reshape(-1)
        lab = labels[s // 2::s, s // 2::s].reshape(-1)
        sig = np.maximum(sigma[s // 2::s, s // 2::s].reshape(-1), cfg.sigma_min)
        keep = np.isfinite(z) & (z > 1e-3) & (z <= cfg.max_depth) & np.isfinite(sig) \
            & (sig <= cfg.max_sigma)
        T = camera_to_world(_as_camera_pose(pose)).astype(np.float32)
        cam = self._ray_grid(*depth.shape)[keep] * z[keep, None]
        world = cam @ T[:3, :3].T + T[:3, 3]
        vox = np.floor((world - [self.grid.x0, self.grid.y0, cfg.z_min]) / cfg.voxel)
        inside = np.all((vox >= 0) & (vox < [*self.grid.shape, self._nz]), axis=1)
        vox, lab, sig = vox[inside].astype(np.int64), lab[keep][inside], sig[keep][inside]
        if not len(vox):
            return 0
        key = (vox[:, 0] * self.grid.shape[1] + vox[:, 1]) * self._nz + vox[:, 2]
        ukey, first, group = np.unique(key, return_index=True, return_inverse=True)
        group = group.reshape(-1)
        p_obs, s_obs = fusion.combine_observations(cfg.fusion, group, ukey.size, lab, table, sig)
        rows, new = self._rows(vox[first])
        old = ~new & ~self._stale[rows]
        self._stale[rows] = False
        if old.any():
            r = rows[old]
            p_m, s_m = fusion.fuse(cfg.fusion, self._p[r].astype(np.float32), self._sigma[r],
                                   p_obs[old], s_obs[old])
            p_obs[old], s_obs[old] = p_m, s_m
        self._p[rows] = p_obs
        self._sigma[rows] = s_obs
        counts = np.bincount(group, minlength=ukey.size)
        self._hits[rows] = np.minimum(self._hits[rows].astype(np.int64) + counts, 65535)
        self._version += 1
        self._cache.clear()
        return int(ukey.size)

    def mark_blocked(self, pose, distance: float = MOVE_STEP, radius: float = 0.05) -> None:
        """Record that the agent could not move ``distance`` m ahead from ``pose``
        ((x, y, yaw_deg, ...) or CameraPose): cells within ``radius`` m of that point
        become obstacles in :meth:`obstacle` for the rest of the episode."""
        cp = _as_camera_pose(tuple(pose)[:4]) if not isinstance(pose, CameraPose) else pose
        px = cp.x + distance * math.cos(math.radians(cp.yaw))
        py = cp.y + distance * math.sin(math.radians(cp.yaw))
        xs, ys = self.grid.centres
        self._blocked |= np.hypot(xs - px, ys - py) <= max(radius, self.grid.resolution / 2)
        self._version += 1
        self._cache.clear()

    def forget(self, xyz, radius: float = FORGET_RADIUS) -> int:
        """Drop what the map believes about the objects within ``radius`` m of the point
        ``xyz`` (episode frame), after an action changed what they are (a sliced tomato
        is slices now): the next observation of those voxels replaces their class vector
        and sigma, as if they were new, under either fusion rule. Until then they keep
        both, so the geometry (obstacles) stays. Returns the number of voxels marked."""
        v, _ = self._live()
        if not len(v):
            return 0
        origin = np.array([self.grid.x0, self.grid.y0, self.config.z_min])
        centres = origin + (v + 0.5) * self.config.voxel
        near = np.linalg.norm(centres - np.asarray(xyz, float)[:3], axis=1) <= radius
        self._stale[:self.n_voxels] |= near
        return int(near.sum())

    # --- BEV maps --------------------------------------------------------------------------
    def _live(self):
        n = self.n_voxels
        v = self._vox[:n].astype(np.int64)
        return v, v[:, 0] * self.grid.shape[1] + v[:, 1]

    def _cached(self, key, compute):
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]

    def _heights(self, v: np.ndarray) -> np.ndarray:
        """Bottom height (m) of voxels with integer coords v [N, 3]."""
        return self.config.z_min + v[:, 2] * self.config.voxel

    def obstacle(self) -> np.ndarray:
        """bool [X, Y]: obstacle columns, plus the cells from :meth:`mark_blocked`.

        A column blocks when its voxels between ``obstacle_min_z`` (raised by
        ``obstacle_sigmas`` times each voxel's fused sigma) and the agent's height were hit
        at least ``min_hits`` times and their evidence (sum of sigma^-2) reaches
        ``floor_ratio`` times that of the column's floor voxels, so a few noisy points
        above well-seen floor do not block it."""
        def compute():
            cfg = self.config
            v, flat = self._live()
            bottom = self._heights(v)
            n = self.n_voxels
            info = 1.0 / np.square(self._sigma[:n].astype(np.float64))
            sure = cfg.obstacle_min_z + cfg.obstacle_sigmas * self._sigma[:n]
            band = (bottom >= sure - 1e-6) & (bottom < cfg.agent_height)
            low = bottom < cfg.obstacle_min_z - 1e-6
            cells = self._ncells()
            hits = np.bincount(flat[band], weights=self._hits[:n][band], minlength=cells)
            occupied = np.bincount(flat[band], weights=info[band], minlength=cells)
            free = np.bincount(flat[low], weights=info[low], minlength=cells)
            occ = (hits >= cfg.min_hits) & (occupied > 0) & (occupied >= cfg.floor_ratio * free)
            return occ.reshape(self.grid.shape) | self._blocked
        return self._cached("obstacle", compute)

    def floor(self) -> np.ndarray:
        """bool [X, Y]: columns where the floor (a voxel below ``obstacle_min_z``) was seen."""
        def compute():
            v, flat = self._live()
            low = self._heights(v) < self.config.obstacle_min_z - 1e-6
            return (np.bincount(flat[low], minlength=self._ncells()) > 0).reshape(self.grid.shape)
        return self._cached("floor", compute)

    def explored(self) -> np.ndarray:
        """bool [X, Y]: cells seen as floor or obstacle."""
        return self._cached("explored", lambda: self.floor() | self.obstacle())

    def _ncells(self) -> int:
        return self.grid.shape[0] * self.grid.shape[1]

    def class_index(self, c) -> int:
        """Column of class ``c`` (an index, or a name when class_names are known)."""
        if isinstance(c, str):
            if not self.class_names or c not in self.class_names:
                raise ValueError(f"class {c!r} is not one of this map's class names")
            return self.class_names.index(c)
        if not isinstance(c, (int, np.integer)) or not 0 <= c < self.num_classes:
            raise ValueError(f"class index: expected 0..{self.num_classes - 1}, got {c!r}")
        return int(c)

    def class_prob(self, c) -> np.ndarray:
        """float32 [X, Y]: max over each column's voxels of the fused probability of c."""
        c = self.class_index(c)

        def compute():
            _, flat = self._live()
            out = np.zeros(self._ncells(), dtype=np.float32)
            np.maximum.at(out, flat, self._p[:self.n_voxels, c].astype(np.float32))
            return out.reshape(self.grid.shape)
        return self._cached(("class", c), compute)

    def instances(self, c, min_prob: float = 0.5, min_cells: int = 2,
                  merge: float = 0.15) -> list[dict]:
        """Distinct objects of class c, best score first: 3-D connected components of the
        voxels whose fused probability of c is at least ``min_prob`` (so a cabinet above
        a cabinet stays two), joining voxels about ``merge`` metres apart (distant
        surfaces are sampled sparser than a voxel; see ``_components``); components covering
        fewer than ``min_cells`` BEV cells are dropped. Floor voxels (below
        ``obstacle_min_z``) take part in none: an object seen there is a proposal that
        spilled onto the floor, or a depth error. Each is a dict: centroid (x, y, z)
        m (mean of its voxels), cells int [n, 2] (BEV i, j), score (max probability),
        bbox (xmin, ymin, zmin, xmax, ymax, zmax) m, n_voxels."""
        c = self.class_index(c)
        found = self._cached(("instances", c, min_prob, min_cells, merge),
                             lambda: self._instances(c, min_prob, min_cells, merge))
        return [dict(d) for d in found]

    def _instances(self, c: int, min_prob: float, min_cells: int, merge: float) -> list[dict]:
        v, _ = self._live()
        pc = self._p[:self.n_voxels, c].astype(np.float32)
        above = self._heights(v) >= self.config.obstacle_min_z - 1e-6
        sel = np.flatnonzero((pc >= min_prob) & above)
        if not sel.size:
            return []
        labels = self._components(v[sel], merge)
        origin = np.array([self.grid.x0, self.grid.y0, self.config.z_min])
        res = self.grid.resolution
        out = []
        for k in range(1, int(labels.max()) + 1):
            mine = sel[labels == k]
            vk = v[mine]
            cells = np.unique(vk[:, :2], axis=0)
            if len(cells) < min_cells:
                continue
            lo, hi = vk.min(axis=0) * res + origin, (vk.max(axis=0) + 1) * res + origin
            centre = (vk + 0.5).mean(axis=0) * res + origin
            out.append({"centroid": tuple(float(a) for a in centre), "cells": cells,
                        "score": float(pc[mine].max()),
                        "bbox": tuple(float(a) for a in (*lo, *hi)), "n_voxels": len(mine)})
        return sorted(out, key=lambda d: -d["score"])

    def _components(self, vox: np.ndarray, merge: float) -> np.ndarray:
        """Component label (1..n) of each voxel (int coords [N, 3]). Voxels join when their
        centres are at most 2k + 1 voxels apart along every axis, k = floor(merge / (2
        voxel)) (merge 0.15 m at 5 cm: gaps of two empty voxels close). Works on the
        voxels' bounding box."""
        k = max(0, math.floor(merge / (2 * self.grid.resolution) + 1e-9))
        lo = vox.min(axis=0) - k - 1
        idx = tuple((vox - lo).T)
        occupied = np.zeros(vox.max(axis=0) - lo + k + 2, dtype=bool)
        occupied[idx] = True
        cube = np.ones((3, 3, 3), dtype=bool)
        joined = ndimage.binary_dilation(occupied, cube, iterations=k) if k else occupied
        labels, _ = ndimage.label(joined, structure=cube)
        return labels[idx]

    def semantic(self, min_prob: float = 0.5) -> np.ndarray:
        """int16 [X, Y]: per column, the class of its most confident voxel (-1 where no
        class reaches ``min_prob``)."""
        _v, flat = self._live()
        p = self._p[:self.n_voxels, :self.num_classes].astype(np.float32)
        best = p.argmax(axis=1) if len(p) else np.zeros(0, np.int64)
        conf = p[np.arange(len(p)), best] if len(p) else np.zeros(0, np.float32)
        order = np.lexsort((-conf, flat))
        first = np.ones(order.size, dtype=bool)
        first[1:] = flat[order][1:] != flat[order][:-1]
        top = order[first]
        out = np.full(self._ncells(), -1, dtype=np.int16)
        ok = conf[top] >= min_prob
        out[flat[top][ok]] = best[top][ok]
        return out.reshape(self.grid.shape)

    # --- coordinates and recordings --------------------------------------------------------
    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        return self.grid.world_to_cell(x, y)

    def cell_to_world(self, i, j) -> tuple[float, float]:
        return self.grid.cell_to_world(i, j)

    def voxels(self) -> dict:
        """Plain copies of the live voxels: centre [V, 3] m, p [V, K], sigma [V], hits [V]."""
        v, _ = self._live()
        centre = (v + 0.5) * self.config.voxel + [self.grid.x0, self.grid.y0, self.config.z_min]
        n = self.n_voxels
        return {"centre": centre, "p": self._p[:n].astype(np.float32).copy(),
                "sigma": self._sigma[:n].copy(), "hits": self._hits[:n].copy()}

    def snapshot(self) -> dict:
        """BEV images for recordings: obstacle / explored uint8 [X, Y] (0/1), semantic int16
        [X, Y] (class index or -1), plus the grid origin and resolution."""
        return {"obstacle": self.obstacle().astype(np.uint8),
                "explored": self.explored().astype(np.uint8),
                "semantic": self.semantic(),
                "origin": np.array([self.grid.x0, self.grid.y0]),
                "resolution": np.array(self.grid.resolution)}
