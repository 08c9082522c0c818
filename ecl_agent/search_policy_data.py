"""Training examples for the learned search policy, from the simulator's ground truth.

This is the policy's privileged supervision, at training time only (as FILM trained its
semantic policy on ground-truth semantic maps): a train scene's spec gives every
instance's footprint, which is rasterised into the agent's episode-start frame (x
forward at the start, y left; :mod:`ecl_agent.pose`) on the policy's coarse window. A
*partial* map is then made by revealing what an agent plausibly saw: the start view, then
the views at a few stops of a random walk over the free floor (a 60° cone or a full turn,
each out to a random range, with line of sight cut by the walls). The example's target is
a Gaussian around the instances of one class the partial map has not shown, over the
unexplored cells inside the room.

Everything here is plain numpy on :class:`Window` cells (``[i, j]``: x then y, as the
agent's BEV grid indexes them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ecl_agent.perception import CLASS_INDEX, CLASSES
from ecl_sim.catalog import CATALOG
from ecl_sim.navgrid import AGENT_HEIGHT
from ecl_sim.spec import SceneSpec

OBSTACLE_MIN_Z = 0.05  # metres: what starts lower or ends lower does not block (a rug)
FOOTPRINT_STEP = 0.05  # metres between the points a footprint is sampled at
FOV_HALF = math.radians(30.0)  # half the camera's horizontal field of view
WALL_SLACK = 0.3  # metres a sight line may run past the room's inside (the wall's cells)


@dataclass(frozen=True)
class Window:
    """The coarse start-frame window the policy sees: ``n`` x ``n`` cells of ``cell``
    metres, covering ``[-extent, extent)`` in x and y."""

    cell: float = 0.5
    extent: float = 8.0

    @property
    def n(self) -> int:
        return int(round(2 * self.extent / self.cell))

    def cells_of(self, xy: np.ndarray) -> np.ndarray:
        """Start-frame points [N, 2] -> cells int [N, 2] (may lie outside the window)."""
        return np.floor((np.asarray(xy, np.float64) + self.extent) / self.cell).astype(np.int64)

    def centres(self) -> np.ndarray:
        """[n, n, 2]: every cell's centre (x, y) in metres."""
        c = -self.extent + (np.arange(self.n) + 0.5) * self.cell
        return np.stack(np.meshgrid(c, c, indexing="ij"), -1)


@dataclass
class SceneTruth:
    """One scene's ground truth on a window, in the episode-start frame."""

    scene_id: str
    inside: np.ndarray  # bool [n, n]: cell centres inside the room's footprint
    obstacle: np.ndarray  # bool [n, n]: footprints of what blocks the agent
    instances: list[tuple[int, np.ndarray, bool]]  # (class index, cells bool [n, n], hidden)
    fine_inside: np.ndarray  # bool [m, m]: the footprint at FOOTPRINT_STEP (sight lines)
    window: Window

    @property
    def start_cell(self) -> tuple[int, int]:
        i, j = self.window.cells_of(np.zeros((1, 2)))[0]
        return int(i), int(j)


def to_start_frame(spec: SceneSpec, xy: np.ndarray) -> np.ndarray:
    """World points [N, 2] -> the scene's episode-start frame (inverse of
    :func:`ecl_agent.pose.start_to_world`)."""
    a = spec.agent_start
    c, s = math.cos(math.radians(a.yaw)), math.sin(math.radians(a.yaw))
    d = np.asarray(xy, np.float64).reshape(-1, 2) - [a.x, a.y]
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], -1)


def inside_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """bool [N]: points [N, 2] inside ``polygon`` [V, 2] (even-odd crossings)."""
    x, y = points[:, 0:1], points[:, 1:2]
    a, b = polygon, np.roll(polygon, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (np.count_nonzero(crosses & (x < at), axis=1) % 2) == 1


def footprint_points(pose, size) -> np.ndarray:
    """World points [N, 2] sampled over a box's footprint (its centre always included)."""
    w, d = float(size[0]), float(size[1])
    u = np.arange(-w / 2, w / 2 + 1e-9, FOOTPRINT_STEP)
    v = np.arange(-d / 2, d / 2 + 1e-9, FOOTPRINT_STEP)
    local = np.concatenate([np.stack(np.meshgrid(u, v, indexing="ij"), -1).reshape(-1, 2),
                            np.zeros((1, 2))])
    c, s = math.cos(math.radians(pose.yaw)), math.sin(math.radians(pose.yaw))
    return local @ np.array([[c, s], [-s, c]]) + [pose.x, pose.y]


def _raster(window: Window, xy: np.ndarray) -> np.ndarray:
    out = np.zeros((window.n, window.n), bool)
    ij = window.cells_of(xy)
    ok = ((ij >= 0) & (ij < window.n)).all(1)
    out[ij[ok, 0], ij[ok, 1]] = True
    return out


def _blocks(pose, size) -> bool:
    return pose.z < AGENT_HEIGHT and pose.z + float(size[2]) > OBSTACLE_MIN_Z


def scene_truth(spec: SceneSpec, window: Window = Window()) -> SceneTruth:
    """Rasterise ``spec``'s footprint, obstacles and instances into its start frame.
    An object kept in an openable receptacle (a drawer, a fridge) is *hidden*: exploring
    never shows it on the map, though it is still where the class is."""
    polygon = to_start_frame(spec, np.asarray(spec.footprint, np.float64))
    inside = inside_polygon(window.centres().reshape(-1, 2), polygon).reshape(window.n, window.n)
    m = int(round(2 * window.extent / FOOTPRINT_STEP))
    fc = -window.extent + (np.arange(m) + 0.5) * FOOTPRINT_STEP
    fine = np.stack(np.meshgrid(fc, fc, indexing="ij"), -1).reshape(-1, 2)
    fine_inside = inside_polygon(fine, polygon).reshape(m, m)
    openable = {f.id for f in spec.fixtures if CATALOG[f.cls].openable}
    obstacle = np.zeros((window.n, window.n), bool)
    instances = []
    for thing in list(spec.fixtures) + list(spec.objects):
        cells = _raster(window, to_start_frame(spec, footprint_points(thing.pose, thing.size)))
        if _blocks(thing.pose, thing.size) and not CATALOG[thing.cls].pickupable:
            obstacle |= cells
        if thing.cls in CLASS_INDEX:
            hidden = getattr(thing, "receptacle", None) in openable
            instances.append((CLASS_INDEX[thing.cls], cells, hidden))
    return SceneTruth(spec.scene_id, inside, obstacle & inside, instances, fine_inside, window)


# --- partial maps --------------------------------------------------------------------------
def _visible(truth: SceneTruth, at: np.ndarray, heading: float | None,
             reach: float) -> np.ndarray:
    """bool [n, n]: cells seen from ``at`` (metres) looking along ``heading`` (radians;
    None for a full turn) out to ``reach`` metres; sight lines stop at the walls."""
    w = truth.window
    rel = w.centres() - at
    dist = np.hypot(rel[..., 0], rel[..., 1])
    ok = dist <= reach
    if heading is not None:
        off = np.angle(np.exp(1j * (np.arctan2(rel[..., 1], rel[..., 0]) - heading)))
        ok &= (np.abs(off) <= FOV_HALF) | (dist < w.cell)
    idx = np.nonzero(ok)
    if not len(idx[0]):
        return ok
    d = dist[idx]
    t = np.linspace(0.0, 1.0, 16)[None, :]  # sample points along each sight line
    along = np.clip(t * d[:, None], 0.0, np.maximum(d[:, None] - WALL_SLACK, 0.0))
    unit = rel[idx] / np.maximum(d, 1e-9)[:, None]
    pts = at + along[..., None] * unit[:, None, :]
    f = np.floor((pts + w.extent) / FOOTPRINT_STEP).astype(np.int64)
    m = truth.fine_inside.shape[0]
    inb = ((f >= 0) & (f < m)).all(-1)
    clear = np.zeros(inb.shape, bool)
    clear[inb] = truth.fine_inside[f[inb][:, 0], f[inb][:, 1]]
    out = np.zeros_like(ok)
    out[idx] = clear.all(1)
    return out


def _walk(truth: SceneTruth, rng: np.random.Generator,
          stops: int) -> list[tuple[np.ndarray, float]]:
    """``stops`` (position m, heading rad) along a random walk over free cells."""
    free = truth.inside & ~truth.obstacle
    i, j = truth.start_cell
    steps = ((1, 0), (0, 1), (-1, 0), (0, -1))
    out = []
    for _ in range(stops):
        for _ in range(int(rng.integers(2, 10))):
            options = [(di, dj) for di, dj in steps if 0 <= i + di < free.shape[0]
                       and 0 <= j + dj < free.shape[1] and free[i + di, j + dj]]
            if not options:
                break
            di, dj = options[int(rng.integers(len(options)))]
            i, j = i + di, j + dj
        centre = truth.window.centres()[i, j]
        out.append((centre, float(rng.uniform(-math.pi, math.pi))))
    return out


def reveal(truth: SceneTruth, rng: np.random.Generator, max_stops: int = 5) -> np.ndarray:
    """bool [n, n]: the explored cells of a plausible partial map: the start view (a cone
    ahead), then up to ``max_stops`` stops of a random walk, each a cone or a full turn."""
    explored = _visible(truth, np.zeros(2), 0.0, float(rng.uniform(1.5, 4.0)))
    for at, heading in _walk(truth, rng, int(rng.integers(0, max_stops + 1))):
        turn = rng.random() < 0.5
        explored |= _visible(truth, at, None if turn else heading, float(rng.uniform(1.0, 3.5)))
    return explored


@dataclass
class Example:
    """One training example: the partial map's channels, the target class, the target
    distribution over cells and the cells it may put mass on."""

    maps: np.ndarray  # float32 [C + 2, n, n]: class channels, explored, obstacle
    target: int  # class index
    goal: np.ndarray  # float32 [n, n], sums to 1 over ``valid``
    valid: np.ndarray  # bool [n, n]: unexplored cells


def partial_maps(truth: SceneTruth, explored: np.ndarray) -> np.ndarray:
    """float32 [C + 2, n, n]: what a map holds after exploring ``explored``: the classes
    seen there (hidden instances never), the explored cells, and the obstacles seen there
    (the walls: explored cells outside the room)."""
    n = truth.window.n
    maps = np.zeros((len(CLASSES) + 2, n, n), np.float32)
    for c, cells, hidden in truth.instances:
        if not hidden:
            maps[c] = np.maximum(maps[c], cells & explored)
    maps[-2] = explored
    maps[-1] = explored & (truth.obstacle | ~truth.inside)
    return maps


def goal_distribution(truth: SceneTruth, cells: np.ndarray, valid: np.ndarray,
                      sigma: float) -> np.ndarray | None:
    """float32 [n, n]: a Gaussian (``sigma`` metres) around ``cells`` over the valid cells
    inside the room (one cell around it: an object by a wall), normalised; None when it
    puts no mass there."""
    from scipy import ndimage
    w = truth.window
    blur = ndimage.gaussian_filter(cells.astype(np.float64), sigma / w.cell, mode="constant")
    room = ndimage.binary_dilation(truth.inside, np.ones((3, 3), bool))
    goal = blur * (valid & room)
    total = goal.sum()
    return None if total <= 1e-9 else (goal / total).astype(np.float32)


def make_example(truth: SceneTruth, rng: np.random.Generator, sigma: float = 0.5,
                 max_stops: int = 5, tries: int = 8) -> Example | None:
    """A random example of ``truth`` (None when no class is left unseen in ``tries``
    partial maps): the target is a class with an instance the partial map does not show;
    the goal covers its unshown instances."""
    for _ in range(tries):
        explored = reveal(truth, rng, max_stops)
        unseen: dict[int, np.ndarray] = {}
        for c, cells, hidden in truth.instances:
            if hidden or not (cells & explored).any():
                unseen[c] = unseen.get(c, np.zeros_like(cells)) | cells
        if not unseen:
            continue
        c = sorted(unseen)[int(rng.integers(len(unseen)))]
        valid = ~explored
        goal = goal_distribution(truth, unseen[c], valid, sigma)
        if goal is not None:
            return Example(partial_maps(truth, explored), c, goal, valid)
    return None
