"""Shortest action sequences on the navigable grid (the expert's navigation).

States are (i, j, heading) with heading in {0, 1, 2, 3} x 90 degrees; actions are
MoveAhead, RotateLeft and RotateRight, each costing one step, so breadth-first
search gives the shortest action sequence. Horizon changes (LookUp/LookDown)
are appended once the goal cell and heading are reached.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ecl_sim.actions import LOOK_STEP

_DIRS = ((1, 0), (0, 1), (-1, 0), (0, -1))  # heading k faces yaw = 90 * k


def heading(yaw: float) -> int:
    return int(round((yaw % 360) / 90.0)) % 4


def _neighbours(state, free: np.ndarray):
    i, j, k = state
    di, dj = _DIRS[k]
    a, b = i + di, j + dj
    if 0 <= a < free.shape[0] and 0 <= b < free.shape[1] and free[a, b]:
        yield "MoveAhead", (a, b, k)
    yield "RotateLeft", (i, j, (k + 1) % 4)
    yield "RotateRight", (i, j, (k - 1) % 4)


def search(start: tuple[int, int, int], free: np.ndarray):
    """BFS from ``start`` over (i, j, heading): returns (distance, parent) maps."""
    dist = {start: 0}
    parent: dict = {start: None}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        for action, t in _neighbours(s, free):
            if t not in dist:
                dist[t] = dist[s] + 1
                parent[t] = (s, action)
                queue.append(t)
    return dist, parent


def actions_to(goal, parent) -> list[str]:
    """The action sequence from the search start to ``goal``."""
    out = []
    s = goal
    while parent[s] is not None:
        s, action = parent[s]
        out.append(action)
    return out[::-1]


def look_actions(horizon: float, target: float) -> list[str]:
    steps = int(round((target - horizon) / LOOK_STEP))
    return ["LookDown"] * steps if steps > 0 else ["LookUp"] * (-steps)
