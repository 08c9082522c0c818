"""Plane and view geometry the executor's skills stand on: boxes, headings and tilts,
approach rings, a fixture's front, stretches of long receptacles, interaction masks.

Boxes are ``(xmin, ymin, zmin, xmax, ymax, zmax)`` in metres; poses are
``(x, y, yaw°, horizon°)``; BEV grids are :class:`ecl_agent.semantic_map.BEVGrid`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from ecl_agent import navigation
from ecl_agent.executor.config import DEFAULT, ExecutorConfig
from ecl_sim.actions import HORIZON_MAX, HORIZON_MIN, LOOK_STEP, MOVE_STEP
from ecl_sim.camera import CAMERA_HEIGHT

SIDES = ((1, 0), (-1, 0), (0, 1), (0, -1))  # +x, -x, +y, -y


def in_box(xyz, box, margin: float) -> bool:
    """Whether the point lies in the box, grown by ``margin`` metres in x and y (z is not
    looked at)."""
    return (box[0] - margin <= xyz[0] <= box[3] + margin
            and box[1] - margin <= xyz[1] <= box[4] + margin)


def bbox_centre(box) -> tuple[float, float]:
    """The (x, y) middle of a box."""
    return (box[0] + box[3]) / 2, (box[1] + box[4]) / 2


def same_part(a, b) -> bool:
    """Whether two points seen on receptacle parts are on the same door or drawer."""
    return math.hypot(a[0] - b[0], a[1] - b[1]) < 0.3 and abs(a[2] - b[2]) < 0.2


def main_part(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected part of a mask. The simulator acts on the instance a mask
    overlaps most, so a thin knife's mask with slivers of the counter's edge strayed into
    it would pick up the counter."""
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    if n <= 1:
        return mask
    return labels == np.argmax(np.bincount(labels.ravel())[1:]) + 1


# --- headings and tilts ---------------------------------------------------------------

def yaw_toward(pose, xy) -> float:
    """The multiple of 90° nearest to the bearing from ``pose`` to ``xy``."""
    bearing = math.degrees(math.atan2(xy[1] - pose[1], xy[0] - pose[0]))
    return (round(bearing / 90.0) * 90.0) % 360.0


def horizon_toward(pose, xyz) -> float:
    """The look-step multiple of horizon that centres the point ``xyz``."""
    dist = max(math.hypot(xyz[0] - pose[0], xyz[1] - pose[1]), 0.2)
    angle = math.degrees(math.atan2(CAMERA_HEIGHT - xyz[2], dist))
    h = round(angle / LOOK_STEP) * LOOK_STEP
    return float(min(max(h, HORIZON_MIN), HORIZON_MAX))


def turn_actions(yaw_now: float, yaw_goal: float) -> list[str]:
    """The 90° turns, the shorter way round, from one heading to another."""
    diff = (yaw_goal - yaw_now + 180.0) % 360.0 - 180.0
    n = int(round(abs(diff) / 90.0))
    return ["RotateLeft" if diff > 0 else "RotateRight"] * n


def tilt_actions(h_now: float, h_goal: float) -> list[str]:
    """The look steps from one horizon to another."""
    n = int(round(abs(h_goal - h_now) / LOOK_STEP))
    return ["LookDown" if h_goal > h_now else "LookUp"] * n


# --- where to stand -------------------------------------------------------------------

def approach_radii(top_z: float, close: bool,
                   config: ExecutorConfig = DEFAULT) -> tuple[float, float]:
    """Horizontal distances (m) to stand at so that a target whose top is at ``top_z`` m
    lies within reach of the camera."""
    lo, hi = config.close_approach if close else config.approach
    vertical = CAMERA_HEIGHT - top_z
    limit = math.sqrt(max(config.reach ** 2 - vertical ** 2, 0.0)) - 0.1
    hi = max(min(hi, limit), lo + 0.15)
    return lo, hi


def ring_mask(instance_cells: np.ndarray, grid, radii: tuple[float, float],
              obstacle: np.ndarray) -> np.ndarray:
    """BEV cells between ``radii`` metres of an instance's cells, off obstacles."""
    return navigation.goal_near(instance_cells, grid, *radii) & ~obstacle


def disc(grid, xy, radius: float) -> np.ndarray:
    """BEV cells within ``radius`` m of ``xy``."""
    xs, ys = grid.centres
    return np.hypot(xs - xy[0], ys - xy[1]) <= radius


def axis_band(xy, grid, half_width: float = DEFAULT.head_on) -> np.ndarray:
    """BEV cells within ``half_width`` m of the x or y line through ``xy``."""
    xs, ys = grid.centres
    return (np.abs(xs - xy[0]) <= half_width) | (np.abs(ys - xy[1]) <= half_width)


def on_lattice(mask: np.ndarray, grid, step: float = MOVE_STEP) -> np.ndarray:
    """The cells of ``mask`` on the agent's lattice (multiples of ``step`` m from the
    episode start), where it can stand; all of ``mask`` when none is. Navigation
    arrives within a tolerance of a goal cell, so without this a narrow goal band
    would be "reached" from a lattice point beside it."""
    xs, ys = grid.centres
    tol = 0.6 * grid.resolution

    def near(v):
        return np.abs((v + step / 2) % step - step / 2) <= tol
    on = mask & near(xs) & near(ys)
    return on if on.any() else mask


def is_low(inst: dict, tall: float = DEFAULT.tall) -> bool:
    """Whether a receptacle instance is low enough to look into from up close (a drawer,
    a cabinet); a tall one (a fridge) is looked into from the normal approach ring, where
    its open door and shelves fit the view."""
    return inst["bbox"][5] < tall


# --- long receptacles -----------------------------------------------------------------

def split_long(inst: dict, grid, length: float = DEFAULT.stretch) -> list[dict]:
    """An instance cut into stretches about ``length`` m long along its longer horizontal
    side (each with its own cells, centroid and bbox), so each can be walked up to."""
    lo, hi = inst["bbox"][:2], inst["bbox"][3:5]
    axis = int(hi[1] - lo[1] > hi[0] - lo[0])
    span = hi[axis] - lo[axis]
    n = max(1, int(round(span / length)))
    if n == 1:
        return [inst]
    xy = np.stack(grid.cell_to_world(inst["cells"][:, 0], inst["cells"][:, 1]), axis=1)
    piece = np.minimum(((xy[:, axis] - lo[axis]) / span * n).astype(int), n - 1)
    out = []
    for k in range(n):
        sel = piece == k
        if not sel.any():
            continue
        c = xy[sel].mean(axis=0)
        box = list(inst["bbox"])
        box[axis], box[3 + axis] = xy[sel, axis].min(), xy[sel, axis].max() + grid.resolution
        out.append({**inst, "cells": inst["cells"][sel], "bbox": tuple(box),
                    "centroid": (float(c[0]), float(c[1]), float(inst["centroid"][2]))})
    return out


def nearest(insts, xy):
    """The instance whose centroid is nearest ``xy`` in the plane (the first of ties);
    None if there is none."""
    return min(insts, key=lambda i: math.hypot(i["centroid"][0] - xy[0],
                                               i["centroid"][1] - xy[1]), default=None)


# --- a fixture's front ----------------------------------------------------------------

def clearance(bbox, side, grid, free: np.ndarray, limit: float = DEFAULT.clearance) -> float:
    """Metres of free floor straight out from the middle of ``bbox``'s ``side`` (a unit
    axis direction) within ``limit`` m, counting past what stands in the way (the counter
    a microwave stands on)."""
    axis = 0 if side[0] else 1
    sign = side[axis]
    mid = list(bbox_centre(bbox))
    edge = bbox[3 + axis] if sign > 0 else bbox[axis]
    res = grid.resolution
    n = 0
    for k in range(int(limit / res)):
        point = list(mid)
        point[axis] = edge + sign * (k + 1.5) * res
        i, j = grid.world_to_cell(*point)
        n += bool(grid.inside(i, j) and free[i, j])
    return n * res


def front_side(bbox, grid, free: np.ndarray, seen_from=None,
               config: ExecutorConfig = DEFAULT) -> tuple[int, int]:
    """The side a fixture faces: the one with the most free floor in front of it compared
    with behind it (a fridge's back and a counter's back stand against a wall). A fixture
    mapped only as a thin slab (its front, seen from afar) faces along its thin axis.
    Sides within ``config.tie`` m of the best (a microwave at the end of a counter has
    free floor before it and beside it) go to the one facing ``seen_from`` (x, y), where
    the agent saw it from."""
    sides = SIDES
    extent = (bbox[3] - bbox[0], bbox[4] - bbox[1])
    if min(extent) < config.thin and max(extent) >= 2 * config.thin:
        thin = int(np.argmin(extent))
        sides = tuple(d for d in SIDES if d[thin])
    # each side's opposite is in too
    out = {d: clearance(bbox, d, grid, free, config.clearance) for d in sides}
    score = {d: out[d] - out[(-d[0], -d[1])] for d in sides}
    best = max(sides, key=score.get)
    if seen_from is None:
        return best
    cx, cy = bbox_centre(bbox)
    near = [d for d in sides if score[d] >= score[best] - config.tie]
    return max(near, key=lambda d: d[0] * (seen_from[0] - cx) + d[1] * (seen_from[1] - cy))


def front_band(bbox, grid, side, half_width: float = DEFAULT.head_on) -> np.ndarray:
    """BEV cells square in front of a fixture's ``side`` (see :func:`front_side`): within
    ``half_width`` m of the line out of the middle of that side, beyond it."""
    axis = 0 if side[0] else 1
    xs, ys = grid.centres
    along, across = (xs, ys) if axis == 0 else (ys, xs)
    mid = (bbox[1 - axis] + bbox[4 - axis]) / 2
    edge = bbox[3 + axis] if side[axis] > 0 else bbox[axis]
    return (np.abs(across - mid) <= half_width) & ((along - edge) * side[axis] > 0)
