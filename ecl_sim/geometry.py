"""Small 2D/3D geometry helpers shared by the room generator, builder and env.

Everything is plain numbers. Rooms are rectilinear and fixtures are axis-aligned
(yaw is a multiple of 90 degrees), so footprints are axis-aligned rectangles
``(xmin, ymin, xmax, ymax)``; small objects may have any yaw, and their
footprint is the rectangle bounding their rotated box.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Rect = tuple[float, float, float, float]  # xmin, ymin, xmax, ymax


def rotate(x: float, y: float, yaw_deg: float) -> tuple[float, float]:
    """Rotate the vector (x, y) by yaw degrees counter-clockwise."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return c * x - s * y, s * x + c * y


def local_to_world(pose, local: Sequence[float]) -> tuple[float, float, float]:
    """Map a point from a thing's local frame (bottom centre origin) to the world."""
    dx, dy = rotate(local[0], local[1], pose.yaw)
    return pose.x + dx, pose.y + dy, pose.z + local[2]


def footprint(pose, size: Sequence[float], margin: float = 0.0) -> Rect:
    """Axis-aligned world rectangle covering a box of ``size`` at ``pose``."""
    c, s = abs(math.cos(math.radians(pose.yaw))), abs(math.sin(math.radians(pose.yaw)))
    hx = (c * size[0] + s * size[1]) / 2 + margin
    hy = (s * size[0] + c * size[1]) / 2 + margin
    return pose.x - hx, pose.y - hy, pose.x + hx, pose.y + hy


def rects_overlap(a: Rect, b: Rect, tol: float = 1e-6) -> bool:
    return a[0] < b[2] - tol and b[0] < a[2] - tol and a[1] < b[3] - tol and b[1] < a[3] - tol


def rect_contains(outer: Rect, inner: Rect, tol: float = 1e-6) -> bool:
    return (inner[0] >= outer[0] - tol and inner[1] >= outer[1] - tol
            and inner[2] <= outer[2] + tol and inner[3] <= outer[3] + tol)


def point_in_polygon(x: float, y: float, poly: Sequence[Sequence[float]]) -> bool:
    """Even-odd rule; points on an edge may land either way."""
    inside = False
    n = len(poly)
    for i in range(n):
        x0, y0 = poly[i]
        x1, y1 = poly[(i + 1) % n]
        if (y0 > y) != (y1 > y):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            if x < xc:
                inside = not inside
    return inside


def polygon_bounds(poly: Sequence[Sequence[float]]) -> Rect:
    xs = [p[0] for p in poly]
    ys = [p[1] for p in poly]
    return min(xs), min(ys), max(xs), max(ys)


def rect_in_polygon(r: Rect, poly: Sequence[Sequence[float]]) -> bool:
    """True when a rectangle lies inside a rectilinear polygon (corners and centre test,
    plus no polygon vertex strictly inside the rectangle)."""
    pts = [(r[0], r[1]), (r[2], r[1]), (r[2], r[3]), (r[0], r[3]),
           ((r[0] + r[2]) / 2, (r[1] + r[3]) / 2)]
    eps = 1e-4
    shrunk = [(min(max(px, r[0] + eps), r[2] - eps), min(max(py, r[1] + eps), r[3] - eps))
              for px, py in pts]
    if not all(point_in_polygon(px, py, poly) for px, py in shrunk):
        return False
    return not any(r[0] + eps < vx < r[2] - eps and r[1] + eps < vy < r[3] - eps
                   for vx, vy in poly)


def point_rect_distance(x: float, y: float, z: float, lo: Sequence[float],
                        hi: Sequence[float]) -> float:
    """Euclidean distance from a point to an axis-aligned 3D box (0 inside)."""
    dx = max(lo[0] - x, 0.0, x - hi[0])
    dy = max(lo[1] - y, 0.0, y - hi[1])
    dz = max(lo[2] - z, 0.0, z - hi[2])
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def polygon_edges(poly: Sequence[Sequence[float]]):
    """Yield (p0, p1, inward_normal) for each edge of a counter-clockwise polygon."""
    n = len(poly)
    for i in range(n):
        x0, y0 = poly[i]
        x1, y1 = poly[(i + 1) % n]
        length = math.hypot(x1 - x0, y1 - y0)
        yield (x0, y0), (x1, y1), (-(y1 - y0) / length, (x1 - x0) / length)


def polygon_area(poly: Sequence[Sequence[float]]) -> float:
    """Signed area (positive for counter-clockwise)."""
    n = len(poly)
    return 0.5 * sum(poly[i][0] * poly[(i + 1) % n][1] - poly[(i + 1) % n][0] * poly[i][1]
                     for i in range(n))
