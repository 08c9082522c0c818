"""Stage 2 of the room generator (:mod:`ecl_sim.layout`): ``(layout, placement seed)
-> small objects``, sampled per class (:data:`SPAWN`) onto compatible receptacle regions
(counters, shelves, inside cabinets, drawers and the fridge, into bowls and pots...)
without overlap, with initial states; towels hang on their holders."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from ecl_sim import meshes
from ecl_sim.catalog import CATALOG
from ecl_sim.geometry import Rect, local_to_world, rects_overlap, rotate
from ecl_sim.layout import Layout
from ecl_sim.spec import FixtureSpec, ObjectSpec, Pose

# class -> (probability present, max count); a present class gets 1..max instances.
SPAWN = {
    "kitchen": {
        "Apple": (0.85, 3), "Bread": (0.65, 2), "Lettuce": (0.65, 2), "Potato": (0.75, 3),
        "Tomato": (0.75, 3), "Egg": (0.65, 3), "Mug": (0.85, 3), "Cup": (0.75, 2),
        "Bowl": (0.75, 2), "Plate": (0.75, 3), "Pan": (0.65, 2), "Pot": (0.65, 2),
        "Kettle": (0.45, 1), "Knife": (0.9, 2), "ButterKnife": (0.65, 2), "Fork": (0.65, 3),
        "Spoon": (0.65, 3), "Spatula": (0.55, 2), "Ladle": (0.45, 1), "DishSponge": (0.65, 2),
        "SoapBottle": (0.65, 2), "PepperShaker": (0.55, 2), "SaltShaker": (0.55, 2),
        "WineBottle": (0.45, 2), "Vase": (0.25, 1), "SprayBottle": (0.35, 1), "Cloth": (0.35, 1),
        "Candle": (0.2, 1),
    },
    "bathroom": {
        "SoapBar": (0.85, 3), "SoapBottle": (0.75, 2), "SprayBottle": (0.55, 2),
        "Cloth": (0.65, 3), "Candle": (0.55, 3), "ToiletPaper": (0.75, 3), "Plunger": (0.6, 1),
        "ScrubBrush": (0.6, 1), "HandTowel": (0.35, 1), "Towel": (0.25, 1),
        "TissueBox": (0.55, 2), "DishSponge": (0.35, 2), "Vase": (0.35, 2),
    },
}
_HANGING = {"TowelHolder": "Towel", "HandTowelHolder": "HandTowel",
            "ToiletPaperHanger": "ToiletPaper"}


@dataclass
class _Region:
    holder: FixtureSpec | ObjectSpec
    region: dict
    placed: list[Rect] = field(default_factory=list)


def _region_pose(holder, region: dict, dx: float, dy: float, yaw: float) -> Pose:
    """World pose of a point in a receptacle region (base or moving-link frame)."""
    cx, cy, cz = region["center"]
    if region.get("link") == "moving":
        ox, oy, oz = holder.joint["origin"]
        cx, cy, cz = cx + ox, cy + oy, cz + oz  # joint at 0 (closed): frames only translate
    x, y, z = local_to_world(holder.pose, (cx + dx, cy + dy, cz))
    return Pose(round(x, 4), round(y, 4), round(z + 0.002, 4), round((holder.pose.yaw + yaw) % 360, 2))


def _local_rect(holder, region: dict, thing) -> Rect:
    """A thing's footprint in a region's frame (both axis-aligned, yaws differ by k*90)."""
    cx, cy, _ = region["center"]
    dx, dy = rotate(thing.pose.x - holder.pose.x, thing.pose.y - holder.pose.y, -holder.pose.yaw)
    rel = (thing.pose.yaw - holder.pose.yaw) % 180
    w, d = (thing.size[0], thing.size[1]) if abs(rel) < 45 or abs(rel - 180) < 45 else \
        (thing.size[1], thing.size[0])
    x, y = dx - cx, dy - cy
    return x - w / 2, y - d / 2, x + w / 2, y + d / 2


def _regions(things, fixtures=()) -> list[_Region]:
    """Placement regions of ``things``; fixtures standing on a holder are kept clear."""
    out = []
    for t in things:
        children = [f for f in fixtures if f.parent == t.id]
        for r in meshes.receptacle_regions(t.cls, t.size, t.style):
            reg = _Region(t, r)
            if r.get("link") != "moving":
                reg.placed.extend(_local_rect(t, r, f) for f in children)
            out.append(reg)
    return out


def _try_place(rng, reg: _Region, size, reachable, tries: int = 12):
    r = reg.region
    if size[2] > r["max_height"] - 0.01:
        return None
    hx, hy = r["half_extents"]
    for _ in range(tries):
        yaw = float(rng.choice([0.0, 90.0, 180.0, 270.0]))
        w, d = (size[0], size[1]) if yaw in (0.0, 180.0) else (size[1], size[0])
        if w / 2 > hx or d / 2 > hy:
            continue
        dx = rng.uniform(-(hx - w / 2), hx - w / 2)
        dy = rng.uniform(-(hy - d / 2), hy - d / 2)
        rect = (dx - w / 2, dy - d / 2, dx + w / 2, dy + d / 2)
        if any(rects_overlap(rect, p, tol=-0.01) for p in reg.placed):
            continue
        pose = _region_pose(reg.holder, r, dx, dy, yaw)
        if not reachable(pose, size, reg.holder):
            continue
        reg.placed.append(rect)
        return pose
    return None


def place_objects(layout: Layout, placement_seed: int, attempt: int = 0,
                  reachable=None) -> list[ObjectSpec]:
    """Stage 2: sample the small objects of a layout (deterministic in its arguments).

    ``reachable(pose, size, holder) -> bool`` vetoes spots the agent could not
    interact with (see :func:`ecl_sim.validate.reach_test`); default: all allowed.
    """
    rng = np.random.default_rng([layout.layout_seed, placement_seed, attempt, 7])
    reachable = reachable or (lambda pose, size, holder: True)
    counts: Counter = Counter()
    objects: list[ObjectSpec] = []

    def new(cls: str, pose: Pose, size, style, holder_id: str) -> ObjectSpec:
        states = {}
        if CATALOG[cls].dirtyable:
            states["dirty"] = bool(rng.random() < 0.3)
        obj = ObjectSpec(id=f"{cls}_{counts[cls]}", cls=cls, pose=pose, size=size, style=style,
                         receptacle=holder_id, states=states)
        counts[cls] += 1
        objects.append(obj)
        return obj

    for fx in layout.fixtures:  # hanging items first: each holder holds its item sometimes
        item = _HANGING.get(fx.cls)
        if item and rng.random() < 0.8:
            region = meshes.receptacle_regions(fx.cls, fx.size, fx.style)[0]
            size = meshes.sample_size(item, rng)
            style = meshes.sample_style(item, rng)
            pose = _region_pose(fx, region, 0.0, 0.0, 0.0)
            if reachable(pose, size, fx):
                new(item, pose, size, style, fx.id)

    regions = [r for r in _regions(layout.fixtures, layout.fixtures) if not r.region.get("hang")]
    spawn = SPAWN[layout.room_type]
    for cls in spawn:
        p, max_n = spawn[cls]
        if rng.random() >= p:
            continue
        for _ in range(int(rng.integers(1, max_n + 1))):
            size = meshes.sample_size(cls, rng)
            style = meshes.sample_style(cls, rng)
            options = [r for r in regions if cls in CATALOG[r.holder.cls].accepts]
            if not options:
                continue
            weights = np.array([_region_weight(r) for r in options])
            for i in rng.choice(len(options), size=min(6, len(options)), replace=False,
                                p=weights / weights.sum()):
                pose = _try_place(rng, options[i], size, reachable)
                if pose is not None:
                    obj = new(cls, pose, size, style, options[i].holder.id)
                    if CATALOG[cls].receptacle:
                        regions.extend(_regions([obj]))
                    break
    return objects


def _region_weight(reg: _Region) -> float:
    """Open surfaces are preferred; enclosed ones still get a share."""
    hx, hy = reg.region["half_extents"]
    area = max(hx * hy * 4, 0.01)
    base = 0.6 if reg.region.get("inside") else 1.0
    if CATALOG[reg.holder.cls].pickupable:
        base *= 0.5
    return base * math.sqrt(area)
