"""Pictures of scenes for people: a top-down overview and a few egocentric views."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pybullet as p

from ecl_sim.builder import Builder, World
from ecl_sim.camera import CameraPose, Renderer
from ecl_sim.geometry import polygon_bounds
from ecl_sim.navgrid import navgrid_of
from ecl_sim.spec import SceneSpec


def overview(world: World, size: int = 512) -> np.ndarray:
    """Top-down RGB view of the room (ceiling hidden), navigable cells dotted."""
    c = world.client
    spec = world.spec
    ceiling = world.structure["Ceiling"]
    pos, orn = p.getBasePositionAndOrientation(ceiling, physicsClientId=c)
    p.resetBasePositionAndOrientation(ceiling, [pos[0], pos[1], 100.0], orn, physicsClientId=c)
    try:
        x0, y0, x1, y1 = polygon_bounds(spec.footprint)
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        span = max(x1 - x0, y1 - y0) + 0.6
        height = 12.0
        fov = float(np.degrees(2 * np.arctan(span / 2 / (height - 0.5))))
        view = p.computeViewMatrix([cx, cy, height], [cx, cy, 0.0], [0, 1, 0])
        proj = p.computeProjectionMatrixFOV(fov, 1.0, 1.0, 20.0)
        _, _, rgba, _, _ = p.getCameraImage(size, size, view, proj, renderer=p.ER_TINY_RENDERER,
                                            shadow=0, physicsClientId=c)
    finally:
        p.resetBasePositionAndOrientation(ceiling, pos, orn, physicsClientId=c)
    img = np.asarray(rgba, dtype=np.uint8).reshape(size, size, 4)[:, :, :3].copy()
    _draw_grid(img, spec, cx, cy, height, fov, size)
    return img


def _draw_grid(img, spec: SceneSpec, cx, cy, height, fov, size) -> None:
    """Mark navigable cells (small dots) and the agent start (large dot) on the overview."""
    f = (size / 2) / np.tan(np.radians(fov) / 2)

    def to_px(x, y, z=0.0):
        scale = f / (height - z)
        return int(round(size / 2 + (x - cx) * scale)), int(round(size / 2 - (y - cy) * scale))

    for x, y in navgrid_of(spec).cells():
        cv2.circle(img, to_px(x, y), 1, (40, 200, 40), -1)
    a = spec.agent_start
    u, v = to_px(a.x, a.y)
    cv2.circle(img, (u, v), 5, (220, 30, 30), -1)
    du, dv = to_px(a.x + 0.3 * np.cos(np.radians(a.yaw)), a.y + 0.3 * np.sin(np.radians(a.yaw)))
    cv2.line(img, (u, v), (du, dv), (220, 30, 30), 2)


def egocentric_views(world: World, n: int = 4, size: int = 300) -> list[np.ndarray]:
    """Views from the agent start and from a few spread-out navigable cells."""
    spec = world.spec
    cells = navgrid_of(spec).cells()
    renderer = Renderer(world.client)
    a = spec.agent_start
    poses = [CameraPose(a.x, a.y, a.yaw, a.horizon)]
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = polygon_bounds(spec.footprint)
    for k in rng.choice(len(cells), size=min(n - 1, len(cells)), replace=False):
        x, y = cells[int(k)]
        # Look roughly towards the room's centre, snapped to the agent's 90-degree headings.
        yaw = 90.0 * round(np.degrees(np.arctan2((y0 + y1) / 2 - y, (x0 + x1) / 2 - x)) / 90.0)
        poses.append(CameraPose(x, y, yaw % 360, 30.0))
    return [renderer.render(pose, size, size, seg=False)[0] for pose in poses]


def render_scene(spec: SceneSpec, out_dir: str | Path, builder: Builder | None = None) -> list[Path]:
    """Write ``<scene>_overview.png`` and ``<scene>_view<k>.png``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    builder = builder or Builder()
    world = builder.build(spec)
    paths = [out / f"{spec.scene_id}_overview.png"]
    cv2.imwrite(str(paths[0]), overview(world)[:, :, ::-1])
    for k, img in enumerate(egocentric_views(world)):
        path = out / f"{spec.scene_id}_view{k}.png"
        cv2.imwrite(str(path), img[:, :, ::-1])
        paths.append(path)
    return paths
