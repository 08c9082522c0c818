"""Frames as the policy sees them: resized to a square side, the same way for the
demonstrations and for the agent (evaluation frames may be at another resolution)."""

from __future__ import annotations

import cv2
import numpy as np
import torch


def resize_frame(rgb: np.ndarray, size: int) -> np.ndarray:
    """uint8 [size, size, 3] from an RGB frame of any size (area-averaged)."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb: expected an [H, W, 3] uint8 frame, got {rgb.shape} {rgb.dtype}")
    if rgb.shape[:2] == (size, size):
        return np.ascontiguousarray(rgb)
    return cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA)


def to_tensor(frames: np.ndarray | torch.Tensor) -> torch.Tensor:
    """float32 [..., 3, S, S] in [-1, 1] from uint8 [..., S, S, 3]."""
    t = torch.as_tensor(frames)
    return t.movedim(-1, -3).float().div(127.5).sub(1.0)
