"""Navigation on the BEV maps: fast-marching distance fields and ALFRED lattice actions.

:func:`plan` grows the obstacle map by the agent's body (a square of half-side
``agent_radius``, the rule of :mod:`ecl_sim.navgrid`), treats unknown cells as free
(optimistic: the agent explores as it goes) and runs fast marching
(``skfmm.travel_time``) from the goal cells outwards, giving every cell its geodesic
distance (metres) to the goal. An unreachable goal gives ``None``.

:func:`next_action` turns that field into ALFRED actions. The agent moves on a 0.25 m
lattice with 90-degree turns, so the choice is made on the lattice around it: a
receding-horizon value iteration over (node, heading) states of a window (a move costs
one step, a turn ``turn_cost``, moves only along segments clear of the grown obstacles;
paths end in the goal or at the window's edge, costed there by the FMM field), then the
cheapest first action. Inputs are in the episode-start frame of :mod:`ecl_agent.pose`;
grids are the :class:`~ecl_agent.semantic_map.BEVGrid` of the map.

Recovery: when a MoveAhead fails (odometry all zero) call
``SemanticMap.mark_blocked(pose)`` and plan again; the blocked node then has no edge.

Example:
    >>> from ecl_agent.semantic_map import BEVGrid
    >>> grid = BEVGrid(-2.0, -2.0, 0.05, (80, 80))
    >>> free = np.zeros((80, 80), bool)
    >>> goal = free.copy(); goal[70:75, 38:42] = True   # ~1.5 m ahead of the start
    >>> p = plan(free, free, (0.0, 0.0), goal, grid)
    >>> next_action((0.0, 0.0, 0.0, 30.0), p)
    'MoveAhead'
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import skfmm
from scipy import ndimage

from ecl_agent.semantic_map import EPS
from ecl_sim.actions import MOVE_STEP
from ecl_sim.navgrid import AGENT_RADIUS

HEADINGS = ((1, 0), (0, 1), (-1, 0), (0, -1))  # yaw 0, 90, 180, 270 degrees


@dataclass(frozen=True)
class NavConfig:
    """Planner and action-choice settings (metres)."""

    agent_radius: float = AGENT_RADIUS  # half-side of the body square that must stay clear
    step: float = MOVE_STEP  # lattice spacing of MoveAhead
    arrive_tol: float = 0.1  # arrived when inside the goal or this close to it
    window: int = 10  # lattice steps each way considered by next_action
    turn_cost: float = MOVE_STEP  # metres charged per 90-degree turn (one action = one step)
    unknown_speed: float = 1.0  # FMM speed in unexplored cells (< 1 prefers known floor)
    margin: float = 2.0  # FMM runs on the box around explored cells, goal, start + this


@dataclass
class Plan:
    """A distance field toward a goal set on one BEV grid (arrays [X, Y], episode frame).

    distance: float32 metres to the goal (0 inside it, inf where unreachable or blocked);
    traversable: bool, cells where the agent's centre may be; goal: bool goal cells kept.
    """

    distance: np.ndarray
    traversable: np.ndarray
    goal: np.ndarray
    grid: object
    config: NavConfig

    def distance_at(self, x, y) -> np.ndarray:
        """Distance (m) at episode-frame points (scalars or arrays); inf off the grid."""
        return self._lookup(self.distance, x, y, np.inf)

    def free_at(self, x, y) -> np.ndarray:
        """bool: the agent's centre may be at these points (False off the grid)."""
        return self._lookup(self.traversable, x, y, False)

    def segment_free(self, a, b) -> np.ndarray:
        """bool [...]: straight moves from points a [..., 2] to b [..., 2] stay traversable
        (sampled every half cell, both ends included)."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        length = float(np.max(np.linalg.norm(b - a, axis=-1), initial=0.0))
        n = max(2, math.ceil(length / (self.grid.resolution / 2)) + 1)
        t = np.linspace(0.0, 1.0, n)
        pts = a[..., None, :] + (b - a)[..., None, :] * t[:, None]
        return self.free_at(pts[..., 0], pts[..., 1]).all(axis=-1)

    def _lookup(self, array: np.ndarray, x, y, outside) -> np.ndarray:
        """array at the cells of points (x, y) (at least 1-D), ``outside`` off the grid."""
        g = self.grid
        i = np.atleast_1d(np.floor((np.asarray(x, float) - g.x0) / g.resolution + EPS))
        j = np.atleast_1d(np.floor((np.asarray(y, float) - g.y0) / g.resolution + EPS))
        i, j = i.astype(np.int64), j.astype(np.int64)
        inside = (i >= 0) & (i < array.shape[0]) & (j >= 0) & (j < array.shape[1])
        out = np.full(i.shape, outside, dtype=array.dtype)
        out[inside] = array[i[inside], j[inside]]
        return out


def traversable_map(obstacle: np.ndarray, grid, start_xy=None,
                    config: NavConfig | None = None) -> np.ndarray:
    """bool [X, Y]: cells where the agent's body square (half-side ``agent_radius``) holds
    no obstacle cell. Unknown cells count as free.

    A cell stands for its lower corner, where the lattice nodes fall (the lattice spacing
    is a whole number of cells), so the body at cell (i, j) covers cells i-n .. i+n-1
    (n = agent_radius / resolution): touching an obstacle is allowed, as in
    :mod:`ecl_sim.navgrid`. The body square at ``start_xy`` is always free (the agent
    stands there, so anything seen inside it is noise)."""
    cfg = config or NavConfig()
    n = max(1, math.ceil(cfg.agent_radius / grid.resolution - 1e-9))
    grown = ndimage.maximum_filter(obstacle, size=2 * n) if obstacle.any() \
        else np.zeros_like(obstacle)  # even window: offsets -n .. n-1
    free = ~grown
    if start_xy is not None:
        i, j = grid.world_to_cell(*start_xy)
        free[max(i - n, 0):i + n, max(j - n, 0):j + n] = True
    return free


def _check_maps(obstacle, explored, goal_mask, grid) -> None:
    for name, a in (("obstacle", obstacle), ("explored", explored), ("goal_mask", goal_mask)):
        if not isinstance(a, np.ndarray) or a.dtype != bool or a.shape != tuple(grid.shape):
            raise ValueError(f"{name}: expected bool array of shape {tuple(grid.shape)}, got "
                             f"{getattr(a, 'dtype', type(a))} {getattr(a, 'shape', '')}")


def _crop(masks, grid, start_xy, margin: float) -> tuple[slice, slice]:
    """Box around the cells set in any mask and the start, grown by ``margin`` m."""
    i0, j0 = grid.world_to_cell(*start_xy)
    lo, hi = np.array([i0, j0]), np.array([i0, j0])
    for m in masks:
        if m.any():
            ij = np.argwhere(m)
            lo, hi = np.minimum(lo, ij.min(axis=0)), np.maximum(hi, ij.max(axis=0))
    pad = math.ceil(margin / grid.resolution)
    lo = np.maximum(lo - pad, 0)
    hi = np.minimum(hi + pad + 1, grid.shape)
    return slice(int(lo[0]), int(hi[0])), slice(int(lo[1]), int(hi[1]))


def plan(obstacle: np.ndarray, explored: np.ndarray, start_xy, goal_mask: np.ndarray, grid,
         config: NavConfig | None = None) -> Plan | None:
    """Geodesic distance field to ``goal_mask`` (bool [X, Y]), or None when no goal cell is
    traversable or the start cannot reach one. ``start_xy`` (x, y) metres, episode frame.

    obstacle, explored: the map's BEV arrays (bool [X, Y] on ``grid``). Unknown cells are
    traversable; ``explored`` sets where fast marching runs at full speed (unknown cells
    at ``unknown_speed``) and, grown by ``margin``, the box it runs on."""
    cfg = config or NavConfig()
    _check_maps(obstacle, explored, goal_mask, grid)
    si, sj = grid.world_to_cell(*start_xy[:2])
    if not grid.inside(si, sj):
        raise ValueError(f"start_xy {tuple(start_xy[:2])} lies outside the map grid")
    free = traversable_map(obstacle, grid, start_xy[:2], cfg)
    goal = goal_mask & free
    if not goal.any():
        return None
    box = _crop((explored, goal), grid, start_xy[:2], cfg.margin)
    dist = np.full(grid.shape, np.inf, dtype=np.float32)
    if np.any(free[box] & ~goal[box]):  # else every cell is a goal cell: nothing to march
        phi = np.where(goal[box], -1.0, 1.0)
        speed = np.where(explored[box], 1.0, cfg.unknown_speed)
        try:
            field = skfmm.travel_time(np.ma.MaskedArray(phi, ~free[box]), speed,
                                      dx=grid.resolution)
        except ValueError as e:  # goal cells walled in: no free cell borders them
            if "zero contour" not in str(e):
                raise
            return None
        dist[box] = np.ma.filled(field.astype(np.float32), np.inf)
    dist[goal] = 0.0
    if not np.isfinite(dist[si, sj]):
        return None
    return Plan(distance=dist, traversable=free, goal=goal, grid=grid, config=cfg)


def arrived(pose, plan_: Plan) -> bool:
    """The agent at ``pose`` (x, y, ...) is in the goal set or within ``arrive_tol`` of it."""
    return bool(plan_.distance_at(pose[0], pose[1])[0] <= plan_.config.arrive_tol)


def _shift(values: np.ndarray, di: int, dj: int) -> np.ndarray:
    """out[node] = values[node + (di, dj)] (inf beyond the window)."""
    out = np.full_like(values, np.inf)
    n0, n1 = values.shape
    out[max(-di, 0):n0 + min(-di, 0), max(-dj, 0):n1 + min(-dj, 0)] = \
        values[max(di, 0):n0 + min(di, 0), max(dj, 0):n1 + min(dj, 0)]
    return out


def _lattice_values(x: float, y: float, plan_: Plan) -> tuple[np.ndarray, np.ndarray]:
    """Receding-horizon costs on the lattice window around (x, y).

    States are (heading h, node); a MoveAhead costs ``step`` metres, a turn ``turn_cost``.
    A state ends at a goal node (cost 0) or at the window's edge (cost = the FMM distance
    there); interior nodes never end, so a detour the FMM field does not see (a gap the
    lattice cannot pass) is still found. Returns (values [4, n, n] m, moves [4, n, n]:
    value after MoveAhead from each state, inf where the move is not clear).
    """
    cfg = plan_.config
    r = cfg.window
    k = np.arange(-r, r + 1) * cfg.step
    nx, ny = np.meshgrid(x + k, y + k, indexing="ij")
    nodes = np.stack([nx, ny], axis=-1)
    dist = plan_.distance_at(nx, ny)
    free = plan_.free_at(nx, ny)
    edge = np.zeros(nx.shape, dtype=bool)
    edge[[0, -1], :] = edge[:, [0, -1]] = True
    end = np.where(dist <= cfg.arrive_tol, 0.0, np.where(edge, dist, np.inf))
    end[~free] = np.inf
    clear = np.stack([plan_.segment_free(nodes, nodes + np.array(d) * cfg.step)
                      for d in HEADINGS])
    values = np.broadcast_to(end, (4, *end.shape)).copy()
    for _ in range(8 * (2 * r + 1)):
        moves = np.stack([np.where(clear[h], _shift(values[h], *HEADINGS[h]) + cfg.step, np.inf)
                          for h in range(4)])
        turns = np.minimum(np.roll(values, 1, axis=0), np.roll(values, -1, axis=0)) + cfg.turn_cost
        new = np.minimum(end[None], np.minimum(moves, turns))
        if np.array_equal(new, values):
            break
        values = new
    return values, moves


@dataclass(frozen=True)
class Decision:
    """What :func:`decide` chose: action (None when arrived) and why ("arrived",
    "move", "turn", "stuck": no clear lattice route to the goal or out of the window)."""

    action: str | None
    reason: str


def decide(pose, plan_: Plan) -> Decision:
    """The next lattice action toward the plan's goal from pose (x m, y m, yaw deg, ...):
    the cheapest of MoveAhead / RotateLeft / RotateRight under :func:`_lattice_values`
    (ties go to MoveAhead). Yaw is rounded to ALFRED's 90-degree headings."""
    x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
    if arrived(pose, plan_):
        return Decision(None, "arrived")
    cfg = plan_.config
    values, moves = _lattice_values(x, y, plan_)
    c = cfg.window
    h = round(yaw / 90.0) % 4
    options = [(moves[h, c, c], "MoveAhead"),
               (values[(h + 1) % 4, c, c] + cfg.turn_cost, "RotateLeft"),
               (values[(h - 1) % 4, c, c] + cfg.turn_cost, "RotateRight")]
    cost, action = min(options, key=lambda o: o[0] - (1e-6 if o[1] == "MoveAhead" else 0.0))
    if not np.isfinite(cost):
        return Decision("RotateLeft", "stuck")
    return Decision(action, "move" if action == "MoveAhead" else "turn")


def next_action(pose, plan_: Plan) -> str | None:
    """The next action, "MoveAhead" | "RotateLeft" | "RotateRight", or None once arrived
    (see :func:`decide`; when stuck it turns left, which also uncovers more of the map)."""
    return decide(pose, plan_).action


def goal_near(target_cells: np.ndarray, grid, r_min: float = 1.0, r_max: float = 1.3,
              obstacle: np.ndarray | None = None, ignore_near: float = 0.3) -> np.ndarray:
    """bool [X, Y]: cells between ``r_min`` and ``r_max`` m of the nearest target cell
    (``target_cells`` int [2, n] or [n, 2] BEV indices). With ``obstacle``, keep only cells
    whose straight line to that nearest target cell crosses no obstacle cell farther than
    ``ignore_near`` m from the target (the target's own support may block the line)."""
    cells = np.asarray(target_cells, dtype=np.int64)
    if cells.ndim != 2 or 2 not in cells.shape:
        raise ValueError(f"target_cells: expected int [n, 2] or [2, n], got shape {cells.shape}")
    cells = cells if cells.shape[1] == 2 else cells.T
    target = np.zeros(grid.shape, dtype=bool)
    if cells.size == 0:
        return target
    target[cells[:, 0], cells[:, 1]] = True
    dist, (ni, nj) = ndimage.distance_transform_edt(~target, return_indices=True)
    dist = dist * grid.resolution
    ring = (dist >= r_min) & (dist <= r_max)
    if obstacle is None or not ring.any():
        return ring
    near_target = dist <= ignore_near
    blockers = obstacle & ~near_target
    ci, cj = np.nonzero(ring)
    ti, tj = ni[ci, cj], nj[ci, cj]
    n = math.ceil(r_max / grid.resolution) + 1
    t = np.linspace(0.0, 1.0, n)
    li = np.rint(ci[:, None] + (ti - ci)[:, None] * t).astype(np.int64)
    lj = np.rint(cj[:, None] + (tj - cj)[:, None] * t).astype(np.int64)
    visible = ~blockers[li, lj].any(axis=1)
    out = np.zeros_like(ring)
    out[ci[visible], cj[visible]] = True
    return out
