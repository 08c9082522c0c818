"""Pinhole geometry: pixel rays agree with the intrinsics."""

from __future__ import annotations

import numpy as np

from ecl_sim.camera import intrinsics, pixel_rays


def test_pixel_rays_project_back_onto_their_pixel_centres():
    w, h = 40, 30
    rays = pixel_rays(w, h)
    assert rays.shape == (h, w, 3) and np.all(rays[..., 2] == 1.0)
    uvw = rays.reshape(-1, 3) @ intrinsics(w, h).T
    v, u = np.mgrid[0:h, 0:w]
    assert np.allclose(uvw[:, 0], u.reshape(-1) + 0.5)
    assert np.allclose(uvw[:, 1], v.reshape(-1) + 0.5)
    # the centre of a square image looks straight ahead; its corner 30 degrees off per axis
    sq = pixel_rays(64, 64)
    assert np.allclose(sq[31:33, 31:33, :2].mean(axis=(0, 1)), 0.0)
    assert np.isclose(abs(sq[0, 0, 0]), np.tan(np.radians(30)) * 63 / 64)
