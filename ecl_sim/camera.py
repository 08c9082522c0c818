"""The agent's pinhole camera: pose convention, intrinsics and rendering.

Pose: the agent stands at (x, y) with heading ``yaw`` degrees (0 looks along +x,
90 along +y) and camera tilt ``horizon`` degrees (positive looks down, ALFRED's
convention). The camera sits ``height`` metres above the floor. The field of
view is fixed at 60 degrees (horizontal = vertical for square images), so the
focal length in pixels is ``f = (W / 2) / tan(30 deg)``.

:func:`render` returns RGB (uint8), metric z-depth (float32, metres along the
optical axis) and the raw PyBullet segmentation (body ids), from TinyRenderer by
default or from the EGL plugin when a :class:`Renderer` is created with ``egl=True``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

FOV_DEG = 60.0
NEAR = 0.05
FAR = 12.0
CAMERA_HEIGHT = 1.5
HAND_OFFSET = (0.42, -0.14, 0.06)  # a held object's anchor: forward, up, right of the camera, m


@dataclass(frozen=True)
class CameraPose:
    x: float
    y: float
    yaw: float
    horizon: float
    height: float = CAMERA_HEIGHT

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y, self.height])

    def forward(self) -> np.ndarray:
        y, h = math.radians(self.yaw), math.radians(self.horizon)
        return np.array([math.cos(y) * math.cos(h), math.sin(y) * math.cos(h), -math.sin(h)])

    def up(self) -> np.ndarray:
        y, h = math.radians(self.yaw), math.radians(self.horizon)
        return np.array([math.cos(y) * math.sin(h), math.sin(y) * math.sin(h), math.cos(h)])


def intrinsics(width: int, height: int, fov_deg: float = FOV_DEG) -> np.ndarray:
    """3x3 pinhole matrix K (pixels; principal point at the image centre)."""
    f = (height / 2) / math.tan(math.radians(fov_deg) / 2)
    return np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])


def pixel_rays(width: int, height: int, fov_deg: float = FOV_DEG) -> np.ndarray:
    """float64 [H, W, 3]: the camera-frame ray through each pixel centre, scaled to z = 1
    (OpenCV frame), so ``depth[..., None] * pixel_rays(...)`` back-projects a depth image."""
    K = intrinsics(width, height, fov_deg)
    v, u = np.mgrid[0:height, 0:width]
    return np.stack([(u + 0.5 - K[0, 2]) / K[0, 0], (v + 0.5 - K[1, 2]) / K[1, 1],
                     np.ones(u.shape)], axis=-1)


def hand_pixel(width: int, height: int, fov_deg: float = FOV_DEG) -> tuple[float, float]:
    """(u, v): where the held object's anchor appears in the image. It rides at a fixed
    offset from the camera, so this pixel never changes."""
    K = intrinsics(width, height, fov_deg)
    f, up, right = HAND_OFFSET
    return float(K[0, 0] * right / f + K[0, 2]), float(K[1, 1] * -up / f + K[1, 2])


def camera_to_world(pose: CameraPose) -> np.ndarray:
    """4x4 transform from the OpenCV camera frame (x right, y down, z forward) to world."""
    fwd, up = pose.forward(), pose.up()
    right = np.cross(fwd, up)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, -up, fwd, pose.position
    return T


def view_matrix(pose: CameraPose) -> list[float]:
    eye = pose.position
    return p.computeViewMatrix(eye.tolist(), (eye + pose.forward()).tolist(), pose.up().tolist())


def projection_matrix(width: int, height: int) -> list[float]:
    return p.computeProjectionMatrixFOV(FOV_DEG, width / height, NEAR, FAR)


def linear_depth(buffer: np.ndarray) -> np.ndarray:
    """PyBullet's non-linear depth buffer -> metric z-depth."""
    return (FAR * NEAR / (FAR - (FAR - NEAR) * buffer)).astype(np.float32)


class Renderer:
    """Renders camera images from one PyBullet client (TinyRenderer or EGL)."""

    def __init__(self, client: int, egl: bool = False):
        self.client = client
        self.egl = egl
        self._plugin = None
        if egl:
            import pkgutil
            egl_mod = pkgutil.get_loader("eglRenderer")
            path = egl_mod.get_filename() if egl_mod else None
            self._plugin = (p.loadPlugin(path, "_eglRendererPlugin", physicsClientId=client)
                            if path else p.loadPlugin("eglRendererPlugin", physicsClientId=client))
            if self._plugin < 0:
                raise RuntimeError("could not load PyBullet's EGL renderer plugin")

    def render(self, pose: CameraPose, width: int, height: int, seg: bool = True):
        renderer = p.ER_BULLET_HARDWARE_OPENGL if self.egl else p.ER_TINY_RENDERER
        flags = 0 if seg else p.ER_NO_SEGMENTATION_MASK
        _, _, rgba, depth, segm = p.getCameraImage(
            width, height, view_matrix(pose), projection_matrix(width, height),
            renderer=renderer, flags=flags, shadow=0, lightDirection=[0.3, 0.2, 1.0],
            physicsClientId=self.client)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
        z = linear_depth(np.asarray(depth, dtype=np.float32).reshape(height, width))
        segm = np.asarray(segm, dtype=np.int32).reshape(height, width) if seg else None
        return np.ascontiguousarray(rgb), z, segm
