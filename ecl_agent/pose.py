"""Pose tracking: integrate the environment's odometry into the episode-start frame.

The agent works in its *episode-start frame*: origin where the episode began, x forward
at the start, y to the left, z up (floor at z = 0), yaw 0 at the start (degrees,
counter-clockwise), horizon in degrees (positive looks down, ALFRED's convention).

Each observation's ``odometry`` is (forward m, left m, dyaw rad, dhorizon rad) of the
last action, expressed in the agent frame *before* that action (all zeros when the
action failed). :class:`PoseTracker` composes these increments.

Example:
    >>> t = PoseTracker()
    >>> t.update([0.25, 0.0, 0.0, 0.0]); t.update([0.0, 0.0, math.pi / 2, 0.0])
    >>> t.update([0.25, 0.0, 0.0, 0.0]); [round(v, 6) for v in t.pose]
    [0.25, 0.25, 90.0, 30.0]
"""

from __future__ import annotations

import math

import numpy as np

from ecl_sim.camera import CAMERA_HEIGHT, CameraPose


def _wrap_deg(angle: float) -> float:
    """Angle in degrees wrapped to [0, 360)."""
    wrapped = angle % 360.0
    return 0.0 if math.isclose(wrapped, 360.0, abs_tol=1e-9) else wrapped


def compose(pose: tuple[float, float, float, float], odometry) -> tuple[float, float, float, float]:
    """Pose (x m, y m, yaw deg, horizon deg) after one odometry increment.

    The translation (forward, left) is rotated by the *previous* yaw; yaw wraps to
    [0, 360). Raises ValueError for an odometry that is not 4 finite numbers.
    """
    try:
        odom = np.asarray(odometry, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        odom = np.full(0, np.nan)
    if odom.shape != (4,) or not np.all(np.isfinite(odom)):
        raise ValueError(f"odometry: expected 4 finite numbers (forward m, left m, dyaw rad, "
                         f"dhorizon rad), got {odometry!r}")
    x, y, yaw, horizon = pose
    fwd, left, dyaw, dhor = odom.tolist()
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    # rounding to 1e-9 removes the 1e-16 residue of cos(90 deg) so lattice poses stay exact
    return (round(x + c * fwd - s * left, 9), round(y + s * fwd + c * left, 9),
            _wrap_deg(round(yaw + math.degrees(dyaw), 9)), round(horizon + math.degrees(dhor), 9))


def relative_pose(start: dict, now: dict) -> tuple[float, float, float, float]:
    """A world pose expressed in the frame of ``start`` (dicts with x, y, yaw, horizon).

    For tests and evaluation with privileged poses (``info["privileged"]["agent"]``);
    the horizon is absolute in both frames.
    """
    dx, dy = now["x"] - start["x"], now["y"] - start["y"]
    c, s = math.cos(math.radians(start["yaw"])), math.sin(math.radians(start["yaw"]))
    return (c * dx + s * dy, -s * dx + c * dy, _wrap_deg(now["yaw"] - start["yaw"]),
            float(now["horizon"]))


def start_to_world(start: dict, points_xy: np.ndarray) -> np.ndarray:
    """Episode-frame points [N, 2] (metres) -> world points [N, 2] given the world start pose."""
    pts = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    c, s = math.cos(math.radians(start["yaw"])), math.sin(math.radians(start["yaw"]))
    rot = np.array([[c, -s], [s, c]])
    return pts @ rot.T + np.array([start["x"], start["y"]])


class PoseTracker:
    """Dead-reckoned agent pose in the episode-start frame.

    ``horizon_deg`` is the camera tilt at the start (ALFRED episodes start at 30).
    """

    def __init__(self, horizon_deg: float = 30.0, camera_height: float = CAMERA_HEIGHT):
        if not math.isfinite(horizon_deg):
            raise ValueError(f"horizon_deg: expected a finite number, got {horizon_deg!r}")
        self.camera_height = float(camera_height)
        self._pose = (0.0, 0.0, 0.0, float(horizon_deg))
        self.steps = 0

    def update(self, odometry) -> None:
        """Apply one step's odometry (forward m, left m, dyaw rad, dhorizon rad)."""
        self._pose = compose(self._pose, odometry)
        self.steps += 1

    @property
    def pose(self) -> tuple[float, float, float, float]:
        """(x m, y m, yaw deg in [0, 360), horizon deg) in the episode-start frame."""
        return self._pose

    def camera_pose(self) -> CameraPose:
        """The camera pose for :func:`ecl_sim.camera.camera_to_world` (episode frame)."""
        x, y, yaw, horizon = self._pose
        return CameraPose(x, y, yaw, horizon, height=self.camera_height)

    def cell(self, grid) -> tuple[int, int]:
        """The map cell (i, j) under the agent; ``grid`` has ``world_to_cell(x, y)``
        (a :class:`~ecl_agent.semantic_map.SemanticMap` or its ``BEVGrid``)."""
        return grid.world_to_cell(self._pose[0], self._pose[1])
