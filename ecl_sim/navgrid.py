"""The navigable grid: where the agent's body fits, on ALFRED's 0.25 m lattice.

Computed from the spec alone (footprint and fixture boxes), so the room
generator, the environment's collision rule and the expert's planner agree.
A cell is free when a square of side ``2 * AGENT_RADIUS`` around it lies in the
room and touches no fixture whose bottom is below the agent's height.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ecl_sim.geometry import footprint, polygon_bounds, rect_in_polygon, rects_overlap

GRID = 0.25
AGENT_RADIUS = 0.15
AGENT_HEIGHT = 1.6


@dataclass(frozen=True)
class NavGrid:
    """Free cells of the lattice ``x = x0 + i * GRID``, ``y = y0 + j * GRID``."""

    x0: float
    y0: float
    free: np.ndarray  # bool [nx, ny]

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape

    def point(self, i: int, j: int) -> tuple[float, float]:
        return round(self.x0 + i * GRID, 4), round(self.y0 + j * GRID, 4)

    def index(self, x: float, y: float) -> tuple[int, int] | None:
        """Lattice index of a point on the lattice (within 2 cm), or None."""
        i, j = round((x - self.x0) / GRID), round((y - self.y0) / GRID)
        px, py = self.point(i, j)
        if abs(px - x) > 0.02 or abs(py - y) > 0.02:
            return None
        if not (0 <= i < self.free.shape[0] and 0 <= j < self.free.shape[1]):
            return None
        return i, j

    def is_free(self, x: float, y: float) -> bool:
        ij = self.index(x, y)
        return ij is not None and bool(self.free[ij])

    def cells(self) -> list[tuple[float, float]]:
        return [self.point(i, j) for i, j in zip(*np.nonzero(self.free))]

    def component(self, x: float, y: float) -> np.ndarray:
        """Cells 4-connected to (x, y) through free cells (bool [nx, ny])."""
        seen = np.zeros_like(self.free)
        start = self.index(x, y)
        if start is None or not self.free[start]:
            return seen
        queue = deque([start])
        seen[start] = True
        nx, ny = self.free.shape
        while queue:
            i, j = queue.popleft()
            for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                if 0 <= a < nx and 0 <= b < ny and self.free[a, b] and not seen[a, b]:
                    seen[a, b] = True
                    queue.append((a, b))
        return seen

    def components(self) -> int:
        """Number of 4-connected components of free cells."""
        remaining = self.free.copy()
        n = 0
        while remaining.any():
            i, j = np.argwhere(remaining)[0]
            remaining &= ~self.component(*self.point(i, j))
            n += 1
        return n


def blocking_rects(fixtures) -> list:
    """Floor rectangles of fixtures low enough to stop the agent's body."""
    return [footprint(f.pose, f.size) for f in fixtures if f.pose.z < AGENT_HEIGHT]


def navgrid_for(footprint_poly, fixtures) -> NavGrid:
    x0, y0, x1, y1 = polygon_bounds(footprint_poly)
    nx = int(np.floor((x1 - x0) / GRID)) + 1
    ny = int(np.floor((y1 - y0) / GRID)) + 1
    blocks = blocking_rects(fixtures)
    free = np.zeros((nx, ny), dtype=bool)
    r = AGENT_RADIUS
    for i in range(nx):
        for j in range(ny):
            x, y = x0 + i * GRID, y0 + j * GRID
            body = (x - r, y - r, x + r, y + r)
            free[i, j] = rect_in_polygon(body, footprint_poly) and not any(
                rects_overlap(body, b) for b in blocks)
    return NavGrid(x0=x0, y0=y0, free=free)


def navgrid_of(spec) -> NavGrid:
    return navgrid_for(spec.footprint, spec.fixtures)
