"""The simulator's plain data (what an action returns, an observation, the agent's
pose), the physics steps a put or a slice settles for, and the yaw rotation that
carrying, putting and slicing share."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ecl_sim.camera import CameraPose

PUT_SETTLE_STEPS = 60  # physics steps a put or a slice settles for


@dataclass
class ActionResult:
    action: str
    success: bool
    error: str | None = None  # the failure reason, e.g. "blocked", "too far"
    target: str | None = None  # scene id of the interaction target


@dataclass
class Observation:
    rgb: np.ndarray  # [H, W, 3] uint8
    depth: np.ndarray  # [H, W] float32 metres (z-depth)
    instance: np.ndarray  # [H, W] int32 instance ids, 0 = room shell / nothing


@dataclass
class AgentState:
    x: float
    y: float
    yaw: float
    horizon: float

    def camera(self) -> CameraPose:
        return CameraPose(self.x, self.y, self.yaw, self.horizon)


def rot_z(yaw_deg: float) -> np.ndarray:
    """The 3x3 rotation by ``yaw_deg`` about +z."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
