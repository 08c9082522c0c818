"""Does an object of a given size fit in a receptacle right now? Free-spot search.

A receptacle region (:class:`ecl_sim.states.Region`, world frame) offers a spot for
a ``[w, d, h]`` object when the object's footprint, in one of two orientations,
lies inside the region and clear of every obstacle footprint whose height range
meets the region's free space, and its height fits under the region's ceiling.
The same search serves the task sampler (obstacles from the spec), the
simulator's PutObject (obstacles from the live world) and the expert.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from ecl_sim.geometry import Rect, point_rect_distance, rects_overlap
from ecl_sim.states import Region

GRID = 7
GAP = 0.005


def region_rect(r: Region) -> Rect:
    """The region's world footprint (regions are axis-aligned: yaw is a multiple of 90)."""
    c, s = abs(math.cos(math.radians(r.yaw))), abs(math.sin(math.radians(r.yaw)))
    hx, hy = c * r.half[0] + s * r.half[1], s * r.half[0] + c * r.half[1]
    return r.center[0] - hx, r.center[1] - hy, r.center[0] + hx, r.center[1] + hy


# Receptacles whose load may overhang their support: a pan on a burner, a mug on the
# coffee machine's drip tray. They offer their centre to anything that is too big.
OVERHANG = ("StoveBurner", "CoffeeMachine")


def free_spots(r: Region, size, obstacles: Iterable[tuple[Rect, float, float]],
               grid: int = GRID, overhang: bool = False) -> list[tuple[float, float, float]]:
    """Free (x, y, yaw) spots for a ``size`` object in region ``r``.

    ``obstacles``: (footprint rect, zmin, zmax) of things that could be in the way.
    Spots are ordered from the region's centre outwards. With ``overhang`` an object
    larger than the region may sit centred on it.
    """
    if r.hang:
        return [(r.center[0], r.center[1], r.yaw)]
    if size[2] > r.height + 0.01:
        return []
    z0, z1 = r.center[2], r.center[2] + size[2]
    blocks = [rect for rect, lo, hi in obstacles if lo < z1 - 0.005 and hi > z0 + 0.005]
    x0, y0, x1, y1 = region_rect(r)
    out = []
    for yaw_off in (0.0, 90.0):
        yaw = r.yaw + yaw_off
        c, s = abs(math.cos(math.radians(yaw))), abs(math.sin(math.radians(yaw)))
        hx = (c * size[0] + s * size[1]) / 2 + GAP
        hy = (s * size[0] + c * size[1]) / 2 + GAP
        if 2 * hx > x1 - x0 + 0.02 or 2 * hy > y1 - y0 + 0.02:
            cx, cy = r.center[0], r.center[1]
            rect = (cx - hx, cy - hy, cx + hx, cy + hy)
            if overhang and not any(rects_overlap(rect, b) for b in blocks):
                out.append((float(cx), float(cy), yaw % 360))
            continue
        xs = np.linspace(x0 + hx, x1 - hx, grid) if x1 - x0 > 2 * hx else [(x0 + x1) / 2]
        ys = np.linspace(y0 + hy, y1 - hy, grid) if y1 - y0 > 2 * hy else [(y0 + y1) / 2]
        for x in xs:
            for y in ys:
                rect = (x - hx, y - hy, x + hx, y + hy)
                if not any(rects_overlap(rect, b) for b in blocks):
                    out.append((float(x), float(y), yaw % 360))
    cx, cy = r.center[0], r.center[1]
    out.sort(key=lambda p: (math.hypot(p[0] - cx, p[1] - cy), p[2]))
    return out


def footprint_at(x: float, y: float, yaw: float, size) -> Rect:
    """The footprint of a ``size`` object at (x, y) turned by ``yaw`` (a multiple of 90),
    grown by the search's :data:`GAP`."""
    c, s = abs(math.cos(math.radians(yaw))), abs(math.sin(math.radians(yaw)))
    hx = (c * size[0] + s * size[1]) / 2 + GAP
    hy = (s * size[0] + c * size[1]) / 2 + GAP
    return x - hx, y - hy, x + hx, y + hy


def spot_distance(point, pos, yaw: float, size) -> float:
    """From ``point`` to the nearest point of a ``size`` object standing at ``pos``."""
    x0, y0, x1, y1 = footprint_at(pos[0], pos[1], yaw, size)
    return point_rect_distance(*point, (x0, y0, pos[2]), (x1, y1, pos[2] + float(size[2])))


def spot_box(r: Region, size, spot) -> tuple[Rect, float, float]:
    """The obstacle an object of ``size`` put at ``spot`` in ``r`` becomes: its footprint
    and height range."""
    return footprint_at(*spot, size), r.center[2], r.center[2] + float(size[2])


def room_for(regions: list[Region], sizes, obstacles=(), grid: int = GRID,
             overhang: bool = False) -> bool:
    """Can objects of ``sizes`` (one or two ``[w, d, h]``) be put in ``regions`` together?

    One object needs a free spot. Two need a free spot for the first from which the
    second, with the first standing there as one more obstacle, still has one: the
    same test :func:`free_spots` makes, so the sampler and the simulator agree on it.
    """
    obstacles = list(obstacles)
    spots = [[(r, sp) for r in regions for sp in free_spots(r, size, obstacles, grid, overhang)]
             for size in sizes]
    if not all(spots):
        return False
    if len(sizes) == 1:
        return True
    second = [spot_box(r, sizes[1], sp) for r, sp in spots[1]]
    rects = np.array([b[0] for b in second])
    z0 = np.array([b[1] for b in second])
    z1 = np.array([b[2] for b in second])
    for r, sp in spots[0]:
        (a0, b0, a1, b1), lo, hi = spot_box(r, sizes[0], sp)
        # free_spots' rule: an obstacle blocks a spot when its height range meets the
        # spot's and the footprints overlap.
        meets = (lo < z1 - 0.005) & (hi > z0 + 0.005)
        tol = 1e-6  # as geometry.rects_overlap
        overlaps = ((rects[:, 0] < a1 - tol) & (a0 < rects[:, 2] - tol)
                    & (rects[:, 1] < b1 - tol) & (b0 < rects[:, 3] - tol))
        if not (meets & overlaps).all():
            return True
    return False


def spec_obstacles(spec, exclude: set[str]) -> list[tuple[Rect, float, float]]:
    """Obstacle footprints of a spec's fixtures and objects (except ``exclude``)."""
    from ecl_sim.geometry import footprint
    out = []
    for t in spec.things():
        if t.id in exclude:
            continue
        out.append((footprint(t.pose, t.size), t.pose.z, t.pose.z + t.size[2]))
    return out


def fits_in_spec(spec, sizes, holder_id: str) -> bool:
    """Could objects of ``sizes`` (one or two) be put in ``holder_id`` together, as the
    spec places everything else?"""
    from ecl_sim import meshes
    from ecl_sim.states import world_regions
    holder = spec.get(holder_id)
    local = meshes.receptacle_regions(holder.cls, holder.size, holder.style)
    regions = world_regions(holder, (holder.pose.x, holder.pose.y, holder.pose.z),
                            holder.pose.yaw, 0.0, local)
    return room_for(regions, sizes, spec_obstacles(spec, {holder_id}), grid=5,
                    overhang=holder.cls in OVERHANG)
