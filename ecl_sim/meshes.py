"""Procedural low-poly geometry and appearance for every catalog class.

Every class in :data:`ecl_sim.catalog.CATALOG` gets a size distribution, a
colour/shape-variant distribution and a deterministic mesh builder, so a room
generator can plan with sizes alone and a builder can turn ``(cls, size, style)``
into PyBullet shapes.

Frames (see :mod:`ecl_sim.spec`): metres, z up. A mesh is given in its local
frame with the origin at the *bottom centre* of its bounding box: ``min z == 0``
and x/y centred. Local x is the width, y the depth, z the height; a fixture's
front (doors, drawers, the side an agent uses) faces local **+y** (seen from
the front, local +x is on the viewer's left). Small objects are built in their
natural resting pose: cutlery, knives, brushes and eggs lie along x; a mug's,
pan's and spray bottle's handle/nozzle points to +x; loaves lie along x.

Public API (plain data in and out)::

    sample_size(cls, rng)  -> [w, d, h]        per-class size distribution
    sample_style(cls, rng) -> dict              {"colors": {part: [r,g,b]}, "variant": int, "seed": int, ...}
    make_mesh(cls, size, style) -> MeshAsset    any non-articulated class; bbox == size
    articulation(cls, size, style) -> dict|None joint of Fridge/Cabinet/Drawer/Microwave
    make_articulated(cls, size, style) -> (carcass, moving part in the joint frame)
    receptacle_regions(cls, size, style) -> [region dict, ...]
    slice_layout(cls, size) -> [{"cls", "size", "offset", "yaw"}, ...]
    write_obj(asset, cache_dir) -> Path         content-addressed .obj/.mtl/.png
    default_cache_dir() -> Path

Determinism: ``sample_size``/``sample_style`` consume only the given generator;
``make_mesh`` is a pure function of ``(cls, size, style)`` -- organic jitter
(lumpy potatoes, leaf placement, apple blush) comes from ``style["seed"]``.
Missing style entries fall back to the class palette's base colours.

Styles: ``colors`` maps part names (see ``_PALETTES``) to RGB; ``variant``
picks a shape variant (mug band, footed cup, round table, ...); Fridge and
Cabinet styles also carry ``"hinge": "-x" | "+x"`` (the local side of the
hinge); a Cabinet style may carry ``"wall_mounted": true`` (set by the room
generator; moves the pull to the bottom of the door). Slice classes
(``AppleSliced``...) use the *parent's* style -- its palette has the ``"cut"``
colour -- so a sliced object's style passes unchanged.

Collision: ``MeshAsset.collision_boxes`` is ``None`` for convex-ish things
(collide with the convex hull of the vertices) and a tuple of axis-aligned
``(center, half_extents)`` boxes for concave things -- vessels (Mug, Cup, Bowl,
Plate, Pan, Pot, SinkBasin, BathtubBasin, GarbageCan), tables, shelves,
Toilet, CoffeeMachine, Faucet, FloorLamp, towel racks and every articulated
carcass and moving part -- so objects can rest *inside* them.

Articulation: a door hinges about a vertical axis at the front edge of its
hinge side (the axis sign makes positive angles swing it outward, toward +y);
a drawer slides along +y. The moving part's mesh is in the joint frame (vertices
relative to ``articulation()["origin"]``) at joint value 0 (closed).

Regions: ``center`` z is the supporting surface; ``half_extents`` the usable
area (about 2 cm off walls). Drawer regions ride on the moving part
(``link == "moving"``, joint frame). ``hang`` regions (towel racks, the toilet
paper rod) give where the hanging object's bottom centre goes: folded towels
lie across the rack's top rails, a standing roll slides over a vertical rod.
A StoveBurner's region is its grate top: pans and pots are larger and overhang.
"""

from __future__ import annotations

import colorsys
import hashlib
import math
import os
import uuid
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import trimesh

from ecl_sim.catalog import CATALOG

__all__ = [
    "MeshAsset", "sample_size", "sample_style", "make_mesh", "articulation",
    "make_articulated", "receptacle_regions", "slice_layout", "write_obj",
    "default_cache_dir", "ARTICULATED",
]

ARTICULATED = ("Fridge", "Cabinet", "Drawer", "Microwave")
_HINGED = ("Fridge", "Cabinet")  # styles of these carry "hinge": "-x" | "+x" (local side of the hinge)
_FORMAT_VERSION = b"ecl_sim.meshes/1"

RGB = tuple[int, int, int]


# ====================================================================== the asset

@dataclass(frozen=True, eq=False)
class MeshAsset:
    """A coloured triangle mesh in an object's local frame (bottom centre origin).

    vertices:        (N, 3) float64
    faces:           (M, 3) int64, counter-clockwise seen from outside
    face_colors:     (M, 3) uint8, base colour of each face
    collision_boxes: None (use the convex hull of ``vertices``) or a tuple of
                     ``((cx, cy, cz), (hx, hy, hz))`` axis-aligned boxes in the same frame.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_colors: np.ndarray
    collision_boxes: tuple | None = None

    def __post_init__(self) -> None:
        v = np.array(self.vertices, dtype=np.float64).reshape(-1, 3)
        f = np.array(self.faces, dtype=np.int64).reshape(-1, 3)
        c = np.array(self.face_colors, dtype=np.uint8).reshape(-1, 3)
        if len(c) != len(f):
            raise ValueError(f"MeshAsset: {len(f)} faces but {len(c)} face colours")
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError("MeshAsset: face index out of range")
        for a in (v, f, c):
            a.flags.writeable = False
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        object.__setattr__(self, "face_colors", c)
        if self.collision_boxes is not None:
            boxes = tuple((tuple(float(x) for x in ctr), tuple(float(x) for x in half))
                          for ctr, half in self.collision_boxes)
            object.__setattr__(self, "collision_boxes", boxes)

    @property
    def triangles(self) -> int:
        return int(len(self.faces))

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) array: min and max corner of the vertices."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def extents(self) -> np.ndarray:
        b = self.bounds
        return b[1] - b[0]

    @property
    def digest(self) -> str:
        """sha256 of the content (vertices, faces, colours, collision boxes)."""
        h = hashlib.sha256(_FORMAT_VERSION)
        for a in (self.vertices, self.faces, self.face_colors):
            h.update(str(a.shape).encode())
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr(self.collision_boxes).encode())
        return h.hexdigest()


# ====================================================================== colours

def _rgb(c: Sequence[float]) -> RGB:
    return tuple(int(np.clip(round(float(x)), 0, 255)) for x in c)  # type: ignore[return-value]


def _shade(c: RGB, f: float) -> RGB:
    """Darken (f < 1) or brighten (f > 1) a colour."""
    return _rgb([x * f for x in c])


def _mix(a: RGB, b: RGB, t: float) -> RGB:
    return _rgb([x * (1 - t) + y * t for x, y in zip(a, b)])


def _lighten(c: RGB, t: float) -> RGB:
    return _mix(c, (255, 255, 255), t)


@dataclass(frozen=True)
class _Hue:
    """A colour distribution: one of ``bases`` (or any hue), jittered in HSV."""

    bases: tuple[RGB, ...]
    dh: float = 0.02
    ds: float = 0.08
    dv: float = 0.08
    any_hue: bool = False

    @property
    def base(self) -> RGB:
        return self.bases[0]

    def sample(self, rng: np.random.Generator) -> list[int]:
        b = self.bases[int(rng.integers(len(self.bases)))]
        h, s, v = colorsys.rgb_to_hsv(*(x / 255.0 for x in b))
        h = rng.random() if self.any_hue else h + rng.uniform(-self.dh, self.dh)
        s = float(np.clip(s + rng.uniform(-self.ds, self.ds), 0, 1))
        v = float(np.clip(v + rng.uniform(-self.dv, self.dv), 0, 1))
        return list(_rgb([x * 255 for x in colorsys.hsv_to_rgb(h % 1.0, s, v)]))


def _c(*bases: RGB, dh: float = 0.02, ds: float = 0.08, dv: float = 0.08) -> _Hue:
    return _Hue(tuple(bases), dh, ds, dv)


def _any(base: RGB, ds: float = 0.1, dv: float = 0.1) -> _Hue:
    """Any hue with roughly ``base``'s saturation and value."""
    return _Hue((base,), 0.0, ds, dv, any_hue=True)


STEEL, DARK_STEEL, BLACK, WHITE = (190, 192, 196), (120, 122, 126), (32, 32, 34), (236, 236, 232)
WOOD, DARK, GLOW = (150, 105, 62), (45, 45, 48), (255, 240, 200)

_PALETTES: dict[str, dict[str, _Hue]] = {
    # food (each palette carries the "cut" colour its slices show)
    "Apple": {"skin": _c((180, 25, 30), (125, 175, 50), (205, 170, 45), dh=0.03),
              "blush": _c((150, 20, 30), (200, 60, 40), dh=0.03),
              "stem": _c((95, 65, 35)), "leaf": _c((60, 130, 45)),
              "cut": _c((242, 232, 190), dv=0.04)},
    "Tomato": {"skin": _c((215, 40, 28), (225, 70, 30), dh=0.02),
               "calyx": _c((55, 125, 40)), "cut": _c((240, 110, 85), dv=0.05),
               "seeds": _c((240, 200, 120))},
    "Bread": {"crust": _c((175, 115, 58), dh=0.015), "crust_top": _c((140, 82, 38), dh=0.015),
              "cut": _c((236, 216, 172), dv=0.04)},
    "Lettuce": {"leaf": _c((85, 160, 60), (110, 175, 60), dh=0.03),
                "heart": _c((185, 218, 120)), "cut": _c((215, 235, 175), dv=0.04)},
    "Potato": {"skin": _c((165, 122, 78), (185, 145, 95), dh=0.02),
               "cut": _c((242, 228, 170), dv=0.04)},
    "Egg": {"shell": _c((242, 236, 226), (205, 155, 105), dh=0.02, ds=0.05)},
    # dishes and cookware
    "Mug": {"body": _any((200, 60, 60), ds=0.2, dv=0.15), "inside": _c(WHITE, ds=0.03),
            "band": _c(WHITE, (40, 40, 40))},
    "Cup": {"body": _c((205, 218, 228), (225, 225, 215), dv=0.05), "accent": _any((70, 120, 190))},
    "Bowl": {"outside": _any((90, 140, 190), ds=0.2), "inside": _c(WHITE, (245, 235, 210), ds=0.04)},
    "Plate": {"body": _c(WHITE, (240, 232, 212), ds=0.04, dv=0.04), "rim": _any((60, 90, 160))},
    "Pan": {"body": _c((48, 48, 52), (70, 70, 74), dv=0.05), "inside": _c((30, 30, 33), dv=0.04),
            "handle": _c(BLACK, WOOD, dv=0.05)},
    "Pot": {"body": _c(STEEL, (170, 40, 35), (40, 70, 140), dh=0.02), "inside": _c((160, 162, 166)),
            "handle": _c(BLACK, DARK_STEEL)},
    "Kettle": {"body": _c(STEEL, (190, 40, 35), WHITE, (40, 40, 44)), "handle": _c(BLACK),
               "knob": _c(BLACK, DARK_STEEL)},
    # cutlery
    "Knife": {"blade": _c(STEEL, dv=0.04), "handle": _c(BLACK, WOOD, (120, 30, 30)),
              "rivet": _c((215, 215, 218))},
    "ButterKnife": {"blade": _c((205, 206, 210), dv=0.04), "handle": _c((175, 176, 182), WOOD, WHITE)},
    "Fork": {"metal": _c(STEEL, dv=0.04), "handle": _c(STEEL, BLACK, WOOD)},
    "Spoon": {"metal": _c(STEEL, dv=0.04), "handle": _c(STEEL, BLACK, WOOD)},
    "Spatula": {"head": _c(BLACK, (200, 60, 40), STEEL), "handle": _c(BLACK, WOOD)},
    "Ladle": {"bowl": _c(STEEL, BLACK), "handle": _c(STEEL, BLACK)},
    # kitchen misc
    "DishSponge": {"sponge": _c((235, 205, 60), (120, 190, 230), (240, 140, 160), dh=0.03),
                   "scour": _c((40, 125, 60), (60, 60, 60))},
    "SaltShaker": {"body": _c((238, 240, 242), (215, 228, 235), ds=0.03, dv=0.04),
                   "cap": _c((205, 205, 210), WHITE, ds=0.03)},
    "PepperShaker": {"body": _c((45, 45, 48), (95, 62, 38), dv=0.05),
                     "cap": _c((30, 30, 32), (80, 80, 84), dv=0.05)},
    "WineBottle": {"glass": _c((30, 75, 40), (75, 40, 20), (150, 170, 150), dh=0.03),
                   "label": _c((235, 225, 200), (200, 40, 50), WHITE),
                   "foil": _c((120, 20, 30), (200, 170, 80), BLACK)},
    "SoapBottle": {"body": _any((120, 190, 210), ds=0.2), "pump": _c(WHITE, BLACK),
                   "label": _c(WHITE, (230, 230, 200))},
    "SprayBottle": {"body": _c((80, 150, 220), (90, 190, 120), WHITE, (230, 200, 60), dh=0.03),
                    "head": _c(WHITE, (220, 50, 40), (40, 40, 40))},
    "Vase": {"body": _any((70, 110, 170), ds=0.25, dv=0.15), "accent": _any((220, 200, 120))},
    # bathroom small
    "SoapBar": {"soap": _any((235, 200, 210), ds=0.1, dv=0.05)},
    "Cloth": {"cloth": _any((90, 140, 200), ds=0.2, dv=0.15), "trim": _c(WHITE, (60, 60, 60))},
    "Candle": {"wax": _c((245, 240, 225), (240, 200, 200), (200, 60, 60), dh=0.04),
               "wick": _c((30, 30, 30)), "jar": _c((150, 100, 60), (130, 40, 50), (175, 178, 182))},
    "ToiletPaper": {"paper": _c((245, 245, 240), ds=0.02, dv=0.03), "core": _c((170, 125, 85))},
    "Plunger": {"cup": _c((165, 25, 25), (30, 30, 30)), "handle": _c(WOOD, (230, 230, 230))},
    "ScrubBrush": {"back": _any((60, 140, 200), ds=0.2), "bristles": _c(WHITE, (40, 40, 40))},
    "HandTowel": {"towel": _any((180, 200, 230), ds=0.25, dv=0.1), "stripe": _c(WHITE, (60, 60, 60))},
    "Towel": {"towel": _any((200, 170, 140), ds=0.25, dv=0.1), "stripe": _c(WHITE, (60, 60, 60))},
    "TissueBox": {"box": _any((120, 170, 210), ds=0.25), "pattern": _c(WHITE, (230, 220, 180)),
                  "slot": _c(DARK), "tissue": _c((250, 250, 248), ds=0.01, dv=0.01)},
    # fixtures
    "CounterTop": {"top": _c((230, 228, 222), (60, 60, 62), (165, 125, 85), (180, 175, 165)),
                   "edge": _c((200, 198, 192), (45, 45, 48)), "fleck": _c((120, 118, 115), (200, 200, 200))},
    "DiningTable": {"top": _c(WOOD, (200, 170, 120), WHITE, (70, 50, 35)),
                    "legs": _c((110, 75, 45), BLACK, (200, 170, 120))},
    "SinkBasin": {"basin": _c(WHITE, STEEL, ds=0.03, dv=0.04), "drain": _c(DARK_STEEL)},
    "Faucet": {"metal": _c(STEEL, (60, 60, 62), (200, 170, 110))},
    "StoveBurner": {"plate": _c((30, 30, 32), (60, 60, 62)), "grate": _c((20, 20, 22)),
                    "cap": _c((60, 60, 62), (170, 140, 80))},
    "Cabinet": {"body": _c(WHITE, (150, 110, 70), (95, 115, 130), (120, 140, 110), (210, 200, 180)),
                "inside": _c((225, 222, 215)), "handle": _c(STEEL, BLACK, (200, 170, 100))},
    "Drawer": {"body": _c(WHITE, (150, 110, 70), (95, 115, 130), (120, 140, 110), (210, 200, 180)),
               "inside": _c((225, 222, 215)), "handle": _c(STEEL, BLACK, (200, 170, 100))},
    "Fridge": {"body": _c((238, 238, 236), (175, 178, 182), (45, 45, 48), (235, 225, 200)),
               "inside": _c((240, 242, 244), ds=0.02), "shelf": _c((200, 222, 232), ds=0.04),
               "handle": _c((170, 172, 176), (40, 40, 42)), "grille": _c((40, 40, 42))},
    "Microwave": {"body": _c((235, 235, 235), (50, 50, 52), (175, 178, 182)),
                  "window": _c((28, 30, 34)), "inside": _c((215, 215, 210)),
                  "panel": _c((40, 40, 44), (200, 200, 200)), "handle": _c((170, 172, 176), BLACK)},
    "CoffeeMachine": {"body": _c((35, 35, 38), (180, 182, 186), (170, 35, 35), WHITE),
                      "tray": _c((150, 152, 156)), "tank": _c((150, 190, 215)),
                      "accent": _c((60, 160, 220), (230, 120, 40))},
    "Toaster": {"body": _c((195, 197, 201), (190, 40, 35), WHITE, (40, 40, 44), (150, 200, 190)),
                "slot": _c((25, 25, 27)), "lever": _c(BLACK)},
    "Shelf": {"wood": _c((150, 110, 70), WHITE, (60, 45, 35), (200, 170, 125))},
    "GarbageCan": {"body": _c((160, 162, 166), (40, 40, 42), WHITE, (70, 120, 80), (60, 90, 160)),
                   "rim": _c(BLACK, (120, 122, 126)), "inside": _c((50, 50, 52))},
    "Toilet": {"ceramic": _c(WHITE, (240, 235, 225), ds=0.02, dv=0.03), "seat": _c(WHITE, BLACK, WOOD),
               "water": _c((170, 200, 220)), "lever": _c(STEEL)},
    "BathtubBasin": {"enamel": _c(WHITE, (240, 236, 226), ds=0.02, dv=0.03),
                     "outside": _c(WHITE, (180, 190, 200), (150, 120, 90)), "drain": _c(STEEL)},
    "TowelHolder": {"metal": _c(STEEL, (200, 170, 110), BLACK)},
    "HandTowelHolder": {"metal": _c(STEEL, (200, 170, 110), BLACK)},
    "ToiletPaperHanger": {"metal": _c(STEEL, (200, 170, 110), BLACK)},
    "DeskLamp": {"body": _c(BLACK, WHITE, (180, 150, 90), (60, 100, 160)),
                 "shade": _c((240, 230, 205), WHITE, (40, 40, 40), (170, 60, 50)), "glow": _c(GLOW, ds=0.02)},
    "FloorLamp": {"body": _c(BLACK, (180, 150, 90), STEEL), "shade": _c((240, 230, 205), WHITE, (60, 60, 60)),
                  "glow": _c(GLOW, ds=0.02)},
}

_SLICE_PARENT = {n: n[: -len("Sliced")] for n in CATALOG if n.endswith("Sliced")}

# How many shape variants each class has (style["variant"] in [0, n)).
_VARIANTS: dict[str, int] = {
    "Apple": 2, "Bread": 2, "Mug": 2, "Cup": 3, "Plate": 2, "Pot": 2, "Kettle": 2,
    "ButterKnife": 2, "DishSponge": 2, "SaltShaker": 3, "PepperShaker": 3, "SoapBottle": 2,
    "Vase": 3, "Candle": 2, "DiningTable": 2, "Cabinet": 2, "Drawer": 2, "Fridge": 2,
    "Shelf": 2, "GarbageCan": 3, "Toilet": 2, "TowelHolder": 2, "DeskLamp": 2, "FloorLamp": 2,
    "CounterTop": 2, "CoffeeMachine": 2, "HandTowel": 2, "Towel": 2, "Bowl": 2,
}


# ====================================================================== sizes

def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _round_size(r, lo, hi):  # d == w (round things)
    return lambda g: (lambda D: [D, D, _u(g, lo, hi)])(_u(g, *r))


def _tissue_size(g):
    if g.random() < 0.5:  # cube box
        s = _u(g, 0.11, 0.13)
        return [s, s * _u(g, 0.97, 1.0), _u(g, 0.12, 0.145)]
    return [_u(g, 0.22, 0.25), _u(g, 0.11, 0.13), _u(g, 0.08, 0.1)]


def _ratio(w, dr, hr):
    """w from a range; d and h as ranges of ratios of w."""
    return lambda g: (lambda W: [W, W * _u(g, *dr), W * _u(g, *hr)])(_u(g, *w))


_SIZES: dict[str, Callable[[np.random.Generator], list[float]]] = {
    "Apple": _ratio((0.07, 0.09), (0.95, 1.0), (0.95, 1.05)),
    "Tomato": _ratio((0.06, 0.085), (0.95, 1.0), (0.65, 0.78)),
    "Bread": lambda g: [_u(g, 0.22, 0.32), _u(g, 0.11, 0.14), _u(g, 0.085, 0.12)],
    "Lettuce": _ratio((0.14, 0.19), (0.92, 1.0), (0.75, 0.9)),
    "Potato": lambda g: (lambda W, D: [W, D, D * _u(g, 0.75, 0.9)])(_u(g, 0.08, 0.13), _u(g, 0.055, 0.075)),
    "Egg": lambda g: (lambda W: [W, W * 0.76, W * 0.76])(_u(g, 0.055, 0.062)),
    "AppleSliced": lambda g: (lambda D: [D / 2, D / 2, 0.85 * D])(_u(g, 0.07, 0.09)),
    "BreadSliced": lambda g: [_u(g, 0.018, 0.028), _u(g, 0.11, 0.14), _u(g, 0.085, 0.12)],
    "LettuceSliced": lambda g: (lambda D: [D / 3, D, 0.8 * D])(_u(g, 0.14, 0.19)),
    "PotatoSliced": lambda g: [_u(g, 0.018, 0.025), _u(g, 0.055, 0.075), _u(g, 0.045, 0.06)],
    "TomatoSliced": lambda g: (lambda D: [D / 4, D, 0.7 * D])(_u(g, 0.06, 0.085)),
    "Mug": lambda g: (lambda D: [D + _u(g, 0.025, 0.035), D, _u(g, 0.085, 0.11)])(_u(g, 0.075, 0.09)),
    "Cup": _round_size((0.07, 0.09), 0.09, 0.13),
    "Bowl": lambda g: (lambda D: [D, D, D * _u(g, 0.38, 0.5)])(_u(g, 0.13, 0.2)),
    "Plate": _round_size((0.2, 0.27), 0.018, 0.028),
    "Pan": lambda g: (lambda D: [D + _u(g, 0.15, 0.2), D, _u(g, 0.05, 0.07)])(_u(g, 0.22, 0.28)),
    "Pot": lambda g: (lambda D: [D + _u(g, 0.05, 0.07), D, _u(g, 0.12, 0.18)])(_u(g, 0.18, 0.25)),
    "Kettle": lambda g: (lambda D: [D + _u(g, 0.05, 0.08), D, _u(g, 0.2, 0.26)])(_u(g, 0.15, 0.19)),
    "Knife": lambda g: [_u(g, 0.28, 0.34), _u(g, 0.03, 0.045), _u(g, 0.016, 0.022)],
    "ButterKnife": lambda g: [_u(g, 0.19, 0.23), _u(g, 0.017, 0.022), _u(g, 0.01, 0.014)],
    "Fork": lambda g: [_u(g, 0.18, 0.21), _u(g, 0.022, 0.028), _u(g, 0.012, 0.018)],
    "Spoon": lambda g: [_u(g, 0.16, 0.2), _u(g, 0.035, 0.045), _u(g, 0.015, 0.022)],
    "Spatula": lambda g: [_u(g, 0.28, 0.34), _u(g, 0.06, 0.08), _u(g, 0.018, 0.025)],
    "Ladle": lambda g: [_u(g, 0.28, 0.34), _u(g, 0.075, 0.09), _u(g, 0.04, 0.05)],
    "DishSponge": lambda g: [_u(g, 0.09, 0.11), _u(g, 0.06, 0.07), _u(g, 0.025, 0.035)],
    "PepperShaker": _round_size((0.035, 0.045), 0.08, 0.1),
    "SaltShaker": _round_size((0.035, 0.045), 0.08, 0.1),
    "WineBottle": _round_size((0.07, 0.08), 0.28, 0.32),
    "SoapBottle": lambda g: (lambda W: [W, W * _u(g, 0.6, 0.8), _u(g, 0.15, 0.2)])(_u(g, 0.06, 0.08)),
    "SprayBottle": lambda g: (lambda D: [D + _u(g, 0.02, 0.035), D, _u(g, 0.22, 0.28)])(_u(g, 0.06, 0.075)),
    "Vase": _round_size((0.09, 0.14), 0.16, 0.3),
    "Cloth": lambda g: [_u(g, 0.15, 0.2), _u(g, 0.12, 0.15), _u(g, 0.008, 0.014)],
    "Candle": _round_size((0.05, 0.075), 0.06, 0.12),
    "SoapBar": lambda g: [_u(g, 0.08, 0.095), _u(g, 0.05, 0.06), _u(g, 0.022, 0.03)],
    "ToiletPaper": _round_size((0.1, 0.12), 0.095, 0.11),
    "Plunger": _round_size((0.12, 0.15), 0.42, 0.52),
    "ScrubBrush": lambda g: [_u(g, 0.22, 0.28), _u(g, 0.06, 0.08), _u(g, 0.045, 0.06)],
    "HandTowel": lambda g: [_u(g, 0.22, 0.3), _u(g, 0.12, 0.16), _u(g, 0.02, 0.03)],
    "Towel": lambda g: [_u(g, 0.35, 0.45), _u(g, 0.22, 0.27), _u(g, 0.035, 0.05)],
    "TissueBox": _tissue_size,
    "CounterTop": lambda g: [_u(g, 0.8, 2.0), _u(g, 0.6, 0.66), _u(g, 0.035, 0.045)],
    "DiningTable": lambda g: [_u(g, 0.9, 1.6), _u(g, 0.75, 1.0), _u(g, 0.72, 0.78)],
    "SinkBasin": lambda g: [_u(g, 0.42, 0.58), _u(g, 0.34, 0.44), _u(g, 0.14, 0.2)],
    "Faucet": lambda g: [_u(g, 0.05, 0.08), _u(g, 0.15, 0.22), _u(g, 0.2, 0.3)],
    "Fridge": lambda g: [_u(g, 0.65, 0.85), _u(g, 0.65, 0.75), _u(g, 1.6, 1.9)],
    "Microwave": lambda g: [_u(g, 0.45, 0.55), _u(g, 0.32, 0.4), _u(g, 0.26, 0.32)],
    "StoveBurner": _round_size((0.2, 0.25), 0.025, 0.035),
    "Cabinet": lambda g: [_u(g, 0.45, 0.9), _u(g, 0.5, 0.6), _u(g, 0.7, 0.88)],
    "Drawer": lambda g: [_u(g, 0.4, 0.7), _u(g, 0.5, 0.58), _u(g, 0.15, 0.24)],
    "Shelf": lambda g: [_u(g, 0.6, 1.0), _u(g, 0.28, 0.4), _u(g, 0.8, 1.8)],
    "GarbageCan": lambda g: (lambda D: [D, D * _u(g, 0.8, 1.0), _u(g, 0.35, 0.5)])(_u(g, 0.25, 0.35)),
    "CoffeeMachine": lambda g: [_u(g, 0.2, 0.28), _u(g, 0.26, 0.34), _u(g, 0.32, 0.4)],
    "Toaster": lambda g: [_u(g, 0.25, 0.3), _u(g, 0.15, 0.2), _u(g, 0.18, 0.22)],
    "Toilet": lambda g: [_u(g, 0.36, 0.42), _u(g, 0.62, 0.72), _u(g, 0.72, 0.82)],
    "BathtubBasin": lambda g: [_u(g, 1.4, 1.7), _u(g, 0.7, 0.8), _u(g, 0.5, 0.6)],
    "TowelHolder": lambda g: [_u(g, 0.45, 0.65), _u(g, 0.24, 0.3), _u(g, 0.1, 0.16)],
    "HandTowelHolder": lambda g: [_u(g, 0.22, 0.3), _u(g, 0.14, 0.18), _u(g, 0.06, 0.1)],
    "ToiletPaperHanger": lambda g: [_u(g, 0.05, 0.07), _u(g, 0.075, 0.09), _u(g, 0.14, 0.18)],
    "DeskLamp": _round_size((0.15, 0.25), 0.35, 0.5),
    "FloorLamp": _round_size((0.3, 0.45), 1.5, 1.8),
}


# ====================================================================== public sampling API

def _check_class(cls: str) -> None:
    if cls not in CATALOG:
        raise ValueError(f"unknown object class {cls!r}")


def sample_size(cls: str, rng: np.random.Generator) -> list[float]:
    """Draw ``[w, d, h]`` (metres, natural resting pose) from ``cls``'s size distribution."""
    _check_class(cls)
    return [round(float(x), 4) for x in _SIZES[cls](rng)]


def sample_style(cls: str, rng: np.random.Generator) -> dict:
    """Draw a JSON-serialisable style: ``{"colors": {part: [r, g, b]}, "variant": int, "seed": int}``.

    Fridge and Cabinet styles also carry ``"hinge": "-x" | "+x"``: the local side
    of the door's hinge (seen from the front, local +x is on the viewer's left). A slice
    class draws its parent's style (the parent's palette has the ``"cut"`` colour).
    """
    _check_class(cls)
    base = _SLICE_PARENT.get(cls, cls)
    colors = {part: hue.sample(rng) for part, hue in _PALETTES[base].items()}
    style: dict = {"colors": colors, "variant": int(rng.integers(_VARIANTS.get(base, 1))),
                   "seed": int(rng.integers(2 ** 31 - 1))}
    if base in _HINGED:
        style["hinge"] = "-x" if rng.random() < 0.5 else "+x"
    return style


# ====================================================================== geometry core

_ICOSPHERES = {s: trimesh.creation.icosphere(subdivisions=s) for s in (0, 1)}


def _signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _frame(u: np.ndarray, side: Sequence[float] = (0.0, 1.0, 0.0)) -> np.ndarray:
    """Right-handed rotation whose columns are (u, v, w): u the given direction,
    v the part of ``side`` perpendicular to u (or x/z if side is parallel), w = u x v."""
    u = np.asarray(u, float) / np.linalg.norm(u)
    for s in (side, (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)):
        v = np.asarray(s, float) - np.dot(s, u) * u
        if np.linalg.norm(v) > 1e-6:
            break
    v /= np.linalg.norm(v)
    return np.column_stack([u, v, np.cross(u, v)])


def _superellipse(sections: int, exponent: float, phase: float = 0.0) -> np.ndarray:
    """(S, 2) unit superellipse points (|x|^e + |y|^e = 1), counter-clockwise from +x."""
    t = phase + 2 * np.pi * np.arange(sections) / sections
    c, s = np.cos(t), np.sin(t)
    p = 2.0 / exponent
    return np.column_stack([np.sign(c) * np.abs(c) ** p, np.sign(s) * np.abs(s) ** p])


def _loft(rings: Sequence[np.ndarray], closed_loop: bool = False) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Connect consecutive rings ((S,3) arrays, or (1,3) single points) with quads / fans.

    Returns vertices, faces and the band index of each face (band i joins ring i, i+1).
    """
    verts, idx, n = [], [], 0
    for r in rings:
        r = np.atleast_2d(np.asarray(r, float))
        verts.append(r)
        idx.append(np.arange(n, n + len(r)))
        n += len(r)
    pairs = [(i, i + 1) for i in range(len(rings) - 1)]
    if closed_loop:
        pairs.append((len(rings) - 1, 0))
    faces, bands = [], []
    for band, (i, j) in enumerate(pairs):
        a, b = idx[i], idx[j]
        if len(a) == 1 and len(b) > 1:
            S = len(b)
            tri = [(a[0], b[(k + 1) % S], b[k]) for k in range(S)]
        elif len(b) == 1 and len(a) > 1:
            S = len(a)
            tri = [(a[k], a[(k + 1) % S], b[0]) for k in range(S)]
        elif len(a) == len(b) > 1:
            S = len(a)
            tri = []
            for k in range(S):
                k1 = (k + 1) % S
                tri += [(a[k], a[k1], b[k1]), (a[k], b[k1], b[k])]
        else:
            continue
        faces += tri
        bands += [band] * len(tri)
    return np.concatenate(verts), np.asarray(faces, np.int64).reshape(-1, 3), bands


# Box topology over corners indexed 4*ix + 2*iy + iz; faces in -x,+x,-y,+y,-z,+z order.
_BOX_FACES = np.array([(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
                       (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)])


def _box_corners(lo, hi) -> np.ndarray:
    """(8, 3) corners of the box [lo, hi], indexed 4*ix + 2*iy + iz."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.array([[(lo, hi)[ix][0], (lo, hi)[iy][1], (lo, hi)[iz][2]]
                     for ix in (0, 1) for iy in (0, 1) for iz in (0, 1)])


class _Parts:
    """Accumulates coloured triangle meshes and collision boxes in one local frame.

    Every primitive is a closed solid; ``add_solid`` fixes its winding so that
    normals point outward (signed volume > 0).
    """

    def __init__(self) -> None:
        self._v: list[np.ndarray] = []
        self._f: list[np.ndarray] = []
        self._c: list[np.ndarray] = []
        self._n = 0
        self.boxes: list[tuple[tuple, tuple]] = []

    # -- raw -------------------------------------------------------------------
    def add_solid(self, v, f, colors) -> "_Parts":
        """Add a closed solid. ``colors``: one RGB, one per face, or a function
        ``(centroids (M,3), outward unit normals (M,3)) -> per-face colours``."""
        v = np.asarray(v, float).reshape(-1, 3)
        f = np.asarray(f, np.int64).reshape(-1, 3)
        if _signed_volume(v, f) < 0:
            f = f[:, ::-1]
        if callable(colors):
            tri = v[f]
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
            colors = colors(tri.mean(axis=1), n)
        col = np.asarray(colors, np.uint8)
        if col.ndim == 1:
            col = np.tile(col, (len(f), 1))
        self._v.append(v)
        self._f.append(f + self._n)
        self._c.append(col)
        self._n += len(v)
        return self

    def collide(self, lo, hi) -> None:
        """Add an axis-aligned collision box from its min and max corners."""
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        self.boxes.append((tuple((lo + hi) / 2), tuple((hi - lo) / 2)))

    def arrays(self):
        if not self._v:
            raise ValueError("empty mesh")
        return np.concatenate(self._v), np.concatenate(self._f), np.concatenate(self._c)

    # -- primitives --------------------------------------------------------------
    def box(self, lo, hi, color, faces: dict | None = None, collide: bool = False) -> None:
        """Axis-aligned box by corners. ``faces`` overrides colours per side ('+x', '-z', ...)."""
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        cols = []
        for side in ("-x", "+x", "-y", "+y", "-z", "+z"):
            c = (faces or {}).get(side, color)
            cols += [c, c]
        self.add_solid(_box_corners(lo, hi), _BOX_FACES, cols)
        if collide:
            self.collide(lo, hi)

    def bar(self, p0, p1, width: float, thick: float, color, side=(0.0, 1.0, 0.0),
            extend: float | None = None) -> None:
        """Square-section box from p0 to p1: ``width`` along ``side`` (made perpendicular),
        ``thick`` along the third axis; ends extended by ``extend`` (default thick/2)."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        R = _frame(p1 - p0, side)
        e = thick / 2 if extend is None else extend
        L = float(np.linalg.norm(p1 - p0))
        v = _box_corners((-e, -width / 2, -thick / 2), (L + e, width / 2, thick / 2))
        self.add_solid(v @ R.T + p0, _BOX_FACES, color)

    def lathe(self, rings, colors, sections: int = 12, exponent: float = 2.0, center=(0, 0, 0),
              R: np.ndarray | None = None, closed_loop: bool = False,
              radial: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        """Surface of revolution about local z. ``rings``: (rx, ry, z) per profile point
        (rx == ry == 0 is a point on the axis); ``colors``: one colour, one per band, or a
        colour function (see ``add_solid``).
        Sections should be a multiple of 4 so that the extremes lie on the axes."""
        unit = _superellipse(sections, exponent)
        if radial is not None:
            t = 2 * np.pi * np.arange(sections) / sections
            unit = unit * radial(t)[:, None]
        pts = []
        for rx, ry, z in rings:
            if rx == 0 and ry == 0:
                pts.append(np.array([[0.0, 0.0, z]]))
            else:
                pts.append(np.column_stack([unit[:, 0] * rx, unit[:, 1] * ry, np.full(sections, z)]))
        v, f, bands = _loft(pts, closed_loop)
        if R is not None:
            v = v @ np.asarray(R).T
        v = v + np.asarray(center, float)
        self.add_solid(v, f, _band_colors(colors, bands))

    def rod(self, p0, p1, r0: float, color, r1: float | None = None, sections: int = 8) -> None:
        """Capped cylinder (or frustum, radius r0 -> r1) from p0 to p1."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        L = float(np.linalg.norm(p1 - p0))
        r1 = r0 if r1 is None else r1
        F = _frame(p1 - p0, (1.0, 0.0, 0.0))
        R = np.column_stack([F[:, 1], F[:, 2], F[:, 0]])  # local z -> direction
        self.lathe([(0, 0, 0), (r0, r0, 0), (r1, r1, L), (0, 0, L)], color, sections, center=p0, R=R)

    def prism(self, poly, z0: float, z1: float, colors, R: np.ndarray | None = None, center=(0, 0, 0)) -> None:
        """Extrude a polygon (star-shaped about its centroid) from z0 to z1.
        ``colors``: one colour or (bottom, side, top)."""
        poly = np.asarray(poly, float)
        c = poly.mean(axis=0)
        rings = [np.array([[c[0], c[1], z0]]), np.column_stack([poly, np.full(len(poly), z0)]),
                 np.column_stack([poly, np.full(len(poly), z1)]), np.array([[c[0], c[1], z1]])]
        v, f, bands = _loft(rings)
        if R is not None:
            v = v @ np.asarray(R).T
        self.add_solid(v + np.asarray(center, float), f, _band_colors(colors, bands))

    def blob(self, center, radii, color, subdiv: int = 1, noise: float = 0.0,
             rng: np.random.Generator | None = None, power: float = 1.0,
             color_fn: Callable[[np.ndarray, np.ndarray], list] | None = None,
             clip: Sequence[float] | None = None) -> None:
        """Icosphere scaled to ``radii``; ``power`` < 1 makes it boxier, ``noise`` lumpy
        (smooth, seeded), ``clip`` flattens it at +-clip (in units of radii).
        ``color_fn(centroids, normals)`` may colour faces individually."""
        ico = _ICOSPHERES[subdiv]
        v = np.array(ico.vertices, float)
        f = np.array(ico.faces, np.int64)
        if power != 1.0:
            v = np.sign(v) * np.abs(v) ** power
        if noise and rng is not None:
            k = rng.normal(size=(4, 3)) * 1.6
            ph = rng.uniform(0, 2 * np.pi, 4)
            a = rng.uniform(0.5, 1.0, 4)
            lump = (a[None, :] * np.cos(v @ k.T + ph[None, :])).sum(axis=1) / a.sum()
            v = v * (1 + noise * lump)[:, None]
        if clip is not None:
            v = np.clip(v, -np.asarray(clip), np.asarray(clip))
        v = v * np.asarray(radii, float) + np.asarray(center, float)
        self.add_solid(v, f, color if color_fn is None else color_fn)

    def hull(self, points, color_fn) -> None:
        """Convex hull of ``points`` with per-face colours from ``color_fn(centroids, normals)``."""
        h = trimesh.convex.convex_hull(np.asarray(points, float))
        self.add_solid(np.asarray(h.vertices), np.asarray(h.faces), color_fn)


def _band_colors(colors, bands: list[int]):
    """Per-face colours from one colour, a colour per band, or a colour function (passed on)."""
    if callable(colors):
        return colors
    if len(colors) == 3 and not isinstance(colors[0], (tuple, list)):
        return [colors] * len(bands)
    return [colors[b] for b in bands]


def _ring_walls(p: _Parts, cx: float, cy: float, rx: float, ry: float, t: float, z0: float, z1: float) -> None:
    """Four axis-aligned collision walls approximating a round/oval wall of thickness t."""
    p.collide((cx - rx, cy - ry, z0), (cx - rx + t, cy + ry, z1))
    p.collide((cx + rx - t, cy - ry, z0), (cx + rx, cy + ry, z1))
    p.collide((cx - rx + t, cy - ry, z0), (cx + rx - t, cy - ry + t, z1))
    p.collide((cx - rx + t, cy + ry - t, z0), (cx + rx - t, cy + ry, z1))


def _vessel(p: _Parts, cx: float, cy: float, rx: float, ry: float, z_floor: float, h: float,
            t: float, floor_r: float = 1.0) -> None:
    """Collision for an open vessel: a floor box plus four walls."""
    p.collide((cx - rx * floor_r, cy - ry * floor_r, 0), (cx + rx * floor_r, cy + ry * floor_r, z_floor))
    _ring_walls(p, cx, cy, rx, ry, t, 0, h)


def _region(center, half, max_height: float = 0.5, inside: bool = False, link: str = "base",
            hang: bool = False) -> dict:
    return {"center": [float(x) for x in center], "half_extents": [float(max(x, 0.003)) for x in half],
            "max_height": float(max_height), "inside": bool(inside), "link": link, "hang": bool(hang)}


def _margin(half: float, m: float = 0.02) -> float:
    """Usable half extent: ``m`` off each wall, but never less than a quarter of it."""
    return max(half - m, 0.5 * half)


# ====================================================================== style access

class _Style:
    """Colour lookup (with the class palette's base colours as defaults), variant and rng."""

    def __init__(self, cls: str, style: dict | None):
        if style is None:
            style = {}
        if not isinstance(style, dict):
            raise ValueError(f"{cls}: style must be a dict, got {type(style).__name__}")
        self.cls = cls
        self.base_cls = _SLICE_PARENT.get(cls, cls)
        self.palette = _PALETTES[self.base_cls]
        colors = style.get("colors", {}) or {}
        if not isinstance(colors, dict):
            raise ValueError(f"{cls}: style['colors'] must be a dict")
        self._colors: dict[str, RGB] = {}
        for k, v in colors.items():
            if (not isinstance(v, (list, tuple)) or len(v) != 3
                    or not all(isinstance(x, (int, float)) and 0 <= x <= 255 for x in v)):
                raise ValueError(f"{cls}: style colour {k!r} must be [r, g, b] in 0-255, got {v!r}")
            self._colors[k] = _rgb(v)
        self.variant = int(style.get("variant", 0)) % _VARIANTS.get(self.base_cls, 1)
        self.seed = int(style.get("seed", 0))
        self.wall_mounted = bool(style.get("wall_mounted", False))
        self.hinge = style.get("hinge", "-x")
        if self.hinge not in ("-x", "+x"):
            raise ValueError(f"{cls}: style['hinge'] must be '-x' or '+x', got {self.hinge!r}")

    def __getitem__(self, part: str) -> RGB:
        if part in self._colors:
            return self._colors[part]
        return self.palette[part].base

    def rng(self) -> np.random.Generator:
        return np.random.default_rng([self.seed & 0x7FFFFFFF, zlib.crc32(self.cls.encode())])


# ====================================================================== builders: food

_BUILDERS: dict[str, Callable[[_Parts, list[float], _Style], None]] = {}


def _builder(*names: str):
    def register(fn):
        for n in names:
            _BUILDERS[n] = fn
        return fn
    return register


_APPLE_PROFILE = [(0, 0.05), (0.4, 0.0), (0.8, 0.1), (1.0, 0.42), (0.93, 0.75), (0.62, 0.96),
                  (0.3, 1.0), (0.12, 0.93), (0, 0.88)]


def _blush_fn(s: _Style, key: str, base: str):
    """Colour faces by how much they face a seeded random 'sunny side': base -> half -> ``key``."""
    d = s.rng().normal(size=3)
    d[2] = abs(d[2])
    d /= np.linalg.norm(d)
    half = _mix(s[base], s[key], 0.5)

    def fn(centroids, normals):
        dots = normals @ d
        return [s[key] if k > 0.5 else half if k > 0.1 else s[base] for k in dots]
    return fn


@_builder("Apple")
def _apple(p: _Parts, size, s: _Style) -> None:
    """Round, slightly taller body with a top dimple, a brown stem (and maybe a leaf)."""
    w, d, h = size
    hb = h / 1.08  # body height; the stem tip rises 0.08 hb above the shoulders
    rings = [(w / 2 * r, d / 2 * r, hb * z) for r, z in _APPLE_PROFILE]
    p.lathe(rings, _blush_fn(s, "blush", "skin"), sections=12)
    rng = s.rng()
    tip = (rng.uniform(-0.06, 0.06) * w, rng.uniform(-0.06, 0.06) * d, h)
    p.rod((0, 0, 0.86 * hb), tip, max(0.0025, 0.045 * w), s["stem"], sections=4)
    if s.variant == 1:
        leaf = [(0, 0), (0.12, -0.05), (0.3, 0), (0.12, 0.05)]
        z = h - 0.006
        p.prism([(x * w + tip[0], y * w + tip[1]) for x, y in leaf], z - 0.002, z, s["leaf"])


@_builder("Tomato")
def _tomato(p: _Parts, size, s: _Style) -> None:
    """Flattened, faintly lobed red body with a green star calyx and stub."""
    w, d, h = size
    hb = 0.9 * h
    prof = [(0, 0.04), (0.45, 0.0), (0.85, 0.12), (1.0, 0.45), (0.92, 0.78), (0.6, 0.96), (0.25, 1.0), (0, 0.97)]
    p.lathe([(w / 2 * r, d / 2 * r, hb * z) for r, z in prof], s["skin"], sections=12,
            radial=lambda t: (1 + 0.05 * np.cos(4 * t)) / 1.05)
    star = []
    for k in range(10):
        a = 2 * np.pi * k / 10
        r = (0.36 if k % 2 == 0 else 0.1) * w
        star.append((r * math.cos(a), r * math.sin(a)))
    p.prism(star, 0.96 * hb, 0.96 * hb + 0.004, s["calyx"])
    p.rod((0, 0, 0.95 * hb), (0, 0, h), max(0.002, 0.035 * w), s["calyx"], sections=4)


@_builder("Egg")
def _egg(p: _Parts, size, s: _Style) -> None:
    """Egg lying on its side along x (one end blunter)."""
    w, d, h = size
    xs = np.linspace(-1, 1, 7)
    prof = []
    for x in xs:
        r = math.sqrt(max(0.0, 1 - x * x)) * (1 - 0.12 * x)
        prof.append((h / 2 * r, d / 2 * r, w / 2 * x))
    R = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float)  # lathe axis z -> world x
    p.lathe(prof, s["shell"], sections=8, R=R, center=(0, 0, h / 2))


@_builder("Potato")
def _potato(p: _Parts, size, s: _Style) -> None:
    """Lumpy brown ellipsoid with a few darker eyes."""
    w, d, h = size
    rng = s.rng()
    eyes = set(rng.choice(80, 8, replace=False).tolist())
    p.blob((0, 0, h / 2), (w / 2, d / 2, h / 2), s["skin"], noise=0.12, rng=rng, power=0.9,
           color_fn=lambda c, n: [_shade(s["skin"], 0.72) if i in eyes else s["skin"] for i in range(len(c))])


@_builder("Lettuce")
def _lettuce(p: _Parts, size, s: _Style) -> None:
    """A pale lumpy heart wrapped in a few darker flattened leaves."""
    w, d, h = size
    rng = s.rng()
    p.blob((0, 0, h / 2), (0.42 * w, 0.42 * d, 0.45 * h), s["heart"], noise=0.1, rng=rng)
    for k in range(6):
        az = 2 * np.pi * k / 6 + rng.uniform(-0.3, 0.3)
        el = rng.uniform(-0.2, 0.6)
        dirn = np.array([math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el)])
        c = dirn * np.array([0.28 * w, 0.28 * d, 0.3 * h]) + (0, 0, h / 2)
        leaf = _mix(s["leaf"], s["heart"], rng.uniform(0, 0.35))
        p.blob(c, (0.26 * w, 0.26 * d, 0.3 * h), leaf, subdiv=0, noise=0.1, rng=rng)


def _loaf_section(variant: int) -> np.ndarray:
    """Bread cross-section in (y, z), y in [-0.5, 0.5], z in [0, 1], counter-clockwise."""
    side = 0.45 if variant == 0 else 0.62
    pts = [(-0.46, 0.0), (0.46, 0.0), (0.5, 0.06)]
    for a in np.linspace(0, np.pi, 7):
        pts.append((0.5 * math.cos(a), side + (1 - side) * math.sin(a)))
    pts.append((-0.5, 0.06))
    return np.array(pts)


def _crust_colors(s: _Style, cut_axis: int | None = None):
    def fn(centroids, normals):
        out = []
        for n in normals:
            if cut_axis is not None and abs(n[cut_axis]) > 0.9:
                out.append(s["cut"])
            elif n[2] > 0.45:
                out.append(s["crust_top"])
            else:
                out.append(s["crust"])
        return out
    return fn


def _colored_loft(p: _Parts, rings, color_fn) -> None:
    v, f, _ = _loft(rings)
    p.add_solid(v, f, color_fn)


def _section_rings(sec: np.ndarray, xs_scales, d: float, h: float) -> list[np.ndarray]:
    rings = [np.array([[xs_scales[0][0], 0.0, h * sec[:, 1].mean() * xs_scales[0][1]]])]
    for x, sc in xs_scales:
        rings.append(np.column_stack([np.full(len(sec), x), sec[:, 0] * d * sc, sec[:, 1] * h * sc]))
    rings.append(np.array([[xs_scales[-1][0], 0.0, h * sec[:, 1].mean() * xs_scales[-1][1]]]))
    return rings


@_builder("Bread")
def _bread(p: _Parts, size, s: _Style) -> None:
    """Loaf along x: flat bottom, domed darker top crust, rounded ends."""
    w, d, h = size
    sec = _loaf_section(s.variant)
    e = min(0.03, 0.12 * w)
    xs = [(-w / 2, 0.8), (-w / 2 + e * 0.4, 0.95), (-w / 2 + e, 1.0), (w / 2 - e, 1.0),
          (w / 2 - e * 0.4, 0.95), (w / 2, 0.8)]
    _colored_loft(p, _section_rings(sec, xs, d, h), _crust_colors(s))


@_builder("BreadSliced")
def _bread_slice(p: _Parts, size, s: _Style) -> None:
    """One standing slice: loaf cross-section, crumb on both faces, crust around."""
    w, d, h = size
    sec = _loaf_section(s.variant)
    _colored_loft(p, _section_rings(sec, [(-w / 2, 1.0), (w / 2, 1.0)], d, h), _crust_colors(s, cut_axis=0))


@_builder("AppleSliced")
def _apple_wedge(p: _Parts, size, s: _Style) -> None:
    """A quarter apple: skin on the +x/+y outside, flesh on the two cut faces (x=min, y=min)."""
    w, d, h = size
    pts = []
    for r, z in _APPLE_PROFILE[:7]:
        for a in np.linspace(0, np.pi / 2, 4):
            pts.append((r * math.cos(a) * w, r * math.sin(a) * d, z / 0.98 * h))
        pts.append((0, 0, z / 0.98 * h))
    pts = np.array(pts) - (w / 2, d / 2, 0)

    def fn(centroids, normals):
        return [s["cut"] if (n[0] < -0.9 or n[1] < -0.9) else s["skin"] for n in normals]
    p.hull(pts, fn)


def _round_slab(p: _Parts, size, skin: RGB, cut: RGB, jitter: float = 0.0,
                rng: np.random.Generator | None = None, core: RGB | None = None) -> None:
    """A standing round slice (axis along x): ``cut`` colour on both faces, ``skin`` rim."""
    w, d, h = size
    t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    r = np.ones(12)
    if jitter and rng is not None:
        r = 1 + jitter * rng.uniform(-1, 1, 12)
        r /= r.max()
    ring = np.column_stack([r * np.cos(t) * d / 2, r * np.sin(t) * h / 2 + h / 2])
    wc = w - (0.001 if core else 0.0)
    R = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float)  # prism z -> x, poly (x,y) -> (y,z)
    p.prism(ring, -wc / 2, wc / 2, (cut, skin, cut), R=R)
    if core:
        small = np.column_stack([ring[:, 0] * 0.55, (ring[:, 1] - h / 2) * 0.55 + h / 2])
        p.prism(small, -w / 2, w / 2, (core, core, core), R=R)


@_builder("TomatoSliced")
def _tomato_slice(p: _Parts, size, s: _Style) -> None:
    _round_slab(p, size, s["skin"], s["cut"], core=s["seeds"])


@_builder("PotatoSliced")
def _potato_slice(p: _Parts, size, s: _Style) -> None:
    _round_slab(p, size, s["skin"], s["cut"], jitter=0.08, rng=s.rng())


@_builder("LettuceSliced")
def _lettuce_chunk(p: _Parts, size, s: _Style) -> None:
    """A lumpy chunk: flat pale cut faces at +-x, leafy green elsewhere."""
    w, d, h = size
    rng = s.rng()
    leaf = s["leaf"]

    def fn(centroids, normals):
        return [s["cut"] if abs(n[0]) > 0.85 else (leaf if i % 3 else s["heart"]) for i, n in enumerate(normals)]
    p.blob((0, 0, h / 2), (w / 2 / 0.7, d / 2, h / 2), leaf, noise=0.08, rng=rng, clip=(0.7, 1.0, 1.0),
           color_fn=fn)


# ====================================================================== builders: dishes & cookware

def _body_radii(w: float, d: float, min_ext: float) -> tuple[float, float]:
    """(rx, ry) of a round body of depth d that leaves at least ``min_ext`` of width for handles
    (the body turns oval only for unusually narrow sizes)."""
    return min(d / 2, max((w - min_ext) / 2, 0.25 * d)), d / 2


def _handle_c(p: _Parts, x_body: float, x_out: float, z_top: float, z_bot: float, width: float,
              thick: float, color) -> None:
    """A C-shaped handle in the xz plane from a body wall at x_body out to x_out (either side)."""
    sg = 1.0 if x_out > x_body else -1.0
    xo = x_out - sg * thick / 2
    xb = x_body - sg * thick
    xm = xb + 0.6 * (xo - xb)
    zc, hz = (z_top + z_bot) / 2, z_top - z_bot
    pts = [(xb, z_top), (xm, z_top), (xo, zc + 0.3 * hz), (xo, zc - 0.3 * hz), (xm, z_bot), (xb, z_bot)]
    for k, ((x0, z0), (x1, z1)) in enumerate(zip(pts, pts[1:])):
        p.bar((x0, 0, z0), (x1, 0, z1), width, thick, color, extend=0.0 if k == 2 else thick / 2)


@_builder("Mug")
def _mug(p: _Parts, size, s: _Style) -> None:
    """Straight-walled cylinder (handle toward +x), optional coloured band."""
    w, d, h = size
    L = _mug_dims(size)
    rx, ry, xc, t, tb = L["rx"], L["ry"], L["xc"], L["t"], L["tb"]
    body, band = s["body"], s["band"]
    if s.variant == 1:
        outer = [(1, 0.55 * h), (1, 0.68 * h)]
        cols = [body, body, body, band, body, body, s["inside"], s["inside"]]
    else:
        outer = []
        cols = [body, body, body, body, s["inside"], s["inside"]]
    prof = [(0, 0), (0.92, 0), (1, 0.04 * h), *outer, (1, h)]
    rings = [(rx * r, ry * r, z) for r, z in prof]
    rings += [(rx - t, ry - t, h), (rx - t, ry - t, tb), (0, 0, tb)]
    p.lathe(rings, cols, sections=12, center=(xc, 0, 0))
    hw = min(0.014, 0.18 * d)
    _handle_c(p, xc + rx, w / 2, 0.8 * h, 0.25 * h, hw, 0.01, body)
    _vessel(p, xc, 0, rx, ry, tb, h, t)
    p.collide((xc + rx, -hw / 2, 0.22 * h), (w / 2, hw / 2, 0.82 * h))


def _mug_dims(size) -> dict:
    w, d, h = size
    rx, ry = _body_radii(w, d, 0.02)
    return {"rx": rx, "ry": ry, "xc": -w / 2 + rx, "t": float(np.clip(0.08 * ry, 0.004, 0.007)), "tb": 0.01}


@_builder("Cup")
def _cup(p: _Parts, size, s: _Style) -> None:
    """Tapered tumbler without a handle (variant: plain, footed, banded)."""
    w, d, h = size
    rx, ry = w / 2, d / 2
    t = 0.004
    tb = 0.008
    body, acc = s["body"], s["accent"]
    if s.variant == 1:   # stemless foot
        prof = [(0, 0), (0.7, 0), (0.7, 0.05), (0.62, 0.08), (1.0, 1.0), (1 - t / rx, 1.0),
                (0.62 - t / rx, 0.08 + tb / h), (0, 0.08 + tb / h)]
        cols = [acc, acc, acc, body, body, body, body]
        zf = 0.08 * h + tb
    else:
        prof = [(0, 0), (0.76, 0), (0.88, 0.5), (0.94, 0.75), (1.0, 1.0), (1 - t / rx, 1.0),
                (0.76 - t / rx, tb / h), (0, tb / h)]
        band = acc if s.variant == 2 else body
        cols = [body, body, band, body, body, body, body]
        zf = tb
    p.lathe([(rx * r, ry * r, h * z) for r, z in prof], cols, sections=12)
    _vessel(p, 0, 0, 0.9 * rx, 0.9 * ry, zf, h, t)


@_builder("Bowl")
def _bowl(p: _Parts, size, s: _Style) -> None:
    """Wide hemispherical bowl on a foot ring, lighter inside."""
    w, d, h = size
    rx, ry = w / 2, d / 2
    t = max(0.004, 0.03 * rx)
    tb = 0.012
    o, i = s["outside"], s["inside"]
    prof = [(0, 0), (0.45, 0), (0.47, 0.08), (0.72, 0.3), (0.92, 0.65), (1.0, 1.0), (1 - t / rx, 1.0),
            (0.9 - t / rx, 0.66), (0.66, 0.3), (0.42, tb / h), (0, tb / h)]
    cols = [o, o, o, o, o, i if s.variant else o, i, i, i, i]
    p.lathe([(rx * r, ry * r, h * z) for r, z in prof], cols, sections=12)
    _vessel(p, 0, 0, 0.8 * rx, 0.8 * ry, tb, h, t, floor_r=0.7)


@_builder("Plate")
def _plate(p: _Parts, size, s: _Style) -> None:
    """Flat disc with a raised rim (variant: coloured rim band)."""
    w, d, h = size
    rx, ry = w / 2, d / 2
    b, rim = s["body"], (s["rim"] if s.variant == 1 else s["body"])
    prof = [(0, 0), (0.6, 0), (0.64, 0.3), (0.68, 0.5), (0.88, 0.75), (1.0, 1.0), (0.97, 1.0),
            (0.86, 0.82), (0.66, 0.55), (0, 0.55)]
    cols = [b, b, b, b, b, rim, rim, rim, b]
    p.lathe([(rx * r, ry * r, h * z) for r, z in prof], cols, sections=16)
    p.collide((-0.68 * rx, -0.68 * ry, 0), (0.68 * rx, 0.68 * ry, 0.55 * h))
    _ring_walls(p, 0, 0, rx, ry, 0.3 * rx, 0.55 * h, h)


@_builder("Pan")
def _pan(p: _Parts, size, s: _Style) -> None:
    """Shallow dark pan with one long handle rising toward +x."""
    w, d, h = size
    rx, ry = _body_radii(w, d, 0.08)
    xc = -w / 2 + rx
    hb = 0.72 * h
    t, tb = 0.005, 0.006
    b, i = s["body"], s["inside"]
    rings = [(0, 0, 0), (0.84 * rx, 0.84 * ry, 0), (0.96 * rx, 0.96 * ry, 0.5 * hb), (rx, ry, hb),
             (rx - t, ry - t, hb), (0.84 * rx - t, 0.84 * ry - t, tb), (0, 0, tb)]
    p.lathe(rings, [b, b, b, b, i, i], sections=16, center=(xc, 0, 0))
    th, hw = 0.014, min(0.026, 0.12 * d)
    x0 = xc + 0.97 * rx
    p.box((x0 - 0.01, -hw * 0.6, 0.45 * hb), (x0 + 0.012, hw * 0.6, 0.9 * hb), s["handle"])
    p.bar((x0, 0, 0.7 * hb), (w / 2 - 0.02, 0, h - th / 2), hw, th, s["handle"], extend=0.0)
    p.box((w / 2 - 0.03, -hw / 2, h - th), (w / 2, hw / 2, h), s["handle"])
    _vessel(p, xc, 0, rx, ry, tb, hb, t, floor_r=0.84)
    p.collide((xc + rx, -hw / 2, 0.6 * hb), (w / 2, hw / 2, h))


@_builder("Pot")
def _pot(p: _Parts, size, s: _Style) -> None:
    """Deep straight-walled pot with two loop handles on the sides (+-x)."""
    w, d, h = size
    rx, ry = _body_radii(w, d, 0.03)
    e = w / 2 - rx
    t, tb = 0.005, 0.008
    b, i = s["body"], s["inside"]
    rim = _shade(b, 0.8) if s.variant == 1 else b
    prof = [(0, 0), (0.95, 0), (1, 0.05 * h), (1, 0.9 * h), (1, h)]
    rings = [(rx * r, ry * r, z) for r, z in prof] + [(rx - t, ry - t, h), (rx - t, ry - t, tb), (0, 0, tb)]
    p.lathe(rings, [b, b, b, rim, rim, i, i], sections=16)
    z = 0.8 * h
    hw = min(0.05, 0.3 * d)
    for sgn in (-1, 1):
        x0, x1 = sgn * (rx - 0.004), sgn * (rx + e - 0.005)
        p.bar((x0, -hw / 2, z), (x1, -hw / 2, z), 0.01, 0.012, s["handle"], side=(0, 0, 1))
        p.bar((x1, -hw / 2, z), (x1, hw / 2, z), 0.01, 0.012, s["handle"], side=(0, 0, 1))
        p.bar((x1, hw / 2, z), (x0, hw / 2, z), 0.01, 0.012, s["handle"], side=(0, 0, 1))
        p.collide((sgn * rx, -hw / 2 - 0.006, z - 0.006), (sgn * (rx + e), hw / 2 + 0.006, z + 0.006))
    _vessel(p, 0, 0, rx, ry, tb, h, t)


@_builder("Kettle")
def _kettle(p: _Parts, size, s: _Style) -> None:
    """Stove kettle (arched top handle, long spout) or electric jug (side handle)."""
    w, d, h = size
    R = d / 2
    b = s["body"]
    if s.variant == 0:
        xc, hb = -w / 2 + R, 0.7 * h
        prof = [(0, 0), (0.95, 0), (1.0, 0.08), (1.0, 0.5), (0.82, 0.85), (0.5, 1.0), (0.3, 1.0), (0, 1.0)]
        p.lathe([(R * r, R * r, hb * z) for r, z in prof], [b, b, b, b, b, b, s["knob"]], sections=12,
                center=(xc, 0, 0))
        p.rod((xc, 0, hb - 0.002), (xc, 0, hb + 0.018), 0.012, s["knob"], sections=8)
        th = 0.014
        arch = [(xc - 0.55 * R, 0.88 * hb), (xc - 0.4 * R, h - th / 2), (xc + 0.4 * R, h - th / 2),
                (xc + 0.55 * R, 0.88 * hb)]
        for (x0, z0), (x1, z1) in zip(arch, arch[1:]):
            p.bar((x0, 0, z0), (x1, 0, z1), 0.02, th, s["handle"])
        p.rod((xc + 0.8 * R, 0, 0.3 * hb), (w / 2 - 0.008, 0, 0.82 * hb), 0.018, b, r1=0.008, sections=8)
    else:
        e = (w - d) / 2
        prof = [(0, 0), (1.0, 0), (1.0, 0.06), (0.96, 0.5), (0.9, 0.95), (0.85, 1.0), (0, 1.0)]
        hb = 0.96 * h
        p.lathe([(R * r, R * r, hb * z) for r, z in prof], [s["knob"], s["knob"], b, b, b, s["knob"]],
                sections=12)
        p.box((-0.3 * R, -0.2 * R, hb - 0.001), (0.1 * R, 0.2 * R, h), s["knob"])
        _handle_c(p, -0.88 * R, -w / 2, 0.9 * hb, 0.2 * hb, 0.022, 0.02, s["handle"])
        p.hull(np.array([[0.8 * R, -0.18 * R, 0.82 * hb], [0.8 * R, 0.18 * R, 0.82 * hb],
                         [0.8 * R, 0, 0.97 * hb], [R + e, 0, 0.97 * hb], [0.8 * R, -0.18 * R, 0.97 * hb],
                         [0.8 * R, 0.18 * R, 0.97 * hb]]), lambda c, n: [b] * len(c))


# ====================================================================== builders: cutlery

def _rounded_rect(x0: float, x1: float, y0: float, y1: float, c: float) -> list[tuple[float, float]]:
    """Chamfered rectangle (8 points, counter-clockwise)."""
    return [(x0 + c, y0), (x1 - c, y0), (x1, y0 + c), (x1, y1 - c), (x1 - c, y1), (x0 + c, y1),
            (x0, y1 - c), (x0, y0 + c)]


@_builder("Knife")
def _knife(p: _Parts, size, s: _Style) -> None:
    """Chef's knife lying flat: thick handle at -x, wide blade tapering to a point at +x."""
    w, d, h = size
    lh = 0.38 * w
    hw = 0.32 * d
    xh = -w / 2 + lh
    p.prism(_rounded_rect(-w / 2, xh, d / 2 - 2 * hw, d / 2, 0.35 * hw), 0, h, s["handle"])
    for fx in (0.25, 0.65):
        x = -w / 2 + fx * lh
        p.box((x - 0.003, d / 2 - hw - 0.003, h - 0.0005), (x + 0.003, d / 2 - hw + 0.003, h), s["rivet"])
    p.box((xh - 0.002, d / 2 - 2.1 * hw, 0.15 * h), (xh + 0.01, d / 2, 0.85 * h), s["blade"])
    lb = w / 2 - xh
    z0 = 0.3 * h
    blade = [(xh, -d / 2), (xh + 0.55 * lb, -d / 2), (xh + 0.85 * lb, -0.25 * d), (w / 2, 0.35 * d),
             (xh + 0.7 * lb, 0.5 * d), (xh, 0.5 * d)]
    p.prism(blade, z0, z0 + 0.0025, s["blade"])


@_builder("ButterKnife")
def _butter_knife(p: _Parts, size, s: _Style) -> None:
    """Table knife lying flat: slim handle, shorter narrow blade with a rounded tip."""
    w, d, h = size
    lh = 0.48 * w
    xh = -w / 2 + lh
    handle = s["handle"] if s.variant == 1 else s["blade"]
    p.prism(_rounded_rect(-w / 2, xh, -d / 2, d / 2, 0.3 * d), 0, h, handle)
    bw = 0.38 * d
    pts = [(xh - 0.005, -bw), (w / 2 - bw, -bw)]
    for a in np.linspace(-np.pi / 2, np.pi / 2, 5)[1:-1]:
        pts.append((w / 2 - bw + bw * math.cos(a), bw * math.sin(a)))
    pts += [(w / 2 - bw, bw), (xh - 0.005, bw)]
    z0 = 0.35 * h
    p.prism(pts, z0, z0 + 0.003, s["blade"])


def _flat_handle(p: _Parts, x0: float, x1: float, w0: float, w1: float, z0: float, z1: float,
                 t: float, color) -> None:
    """A tapered flat handle from x0 (width w0, height z0) to x1 (width w1, height z1)."""
    poly = [(0, -w0 / 2), (1, -w1 / 2), (1, w1 / 2), (0, w0 / 2)]
    L = x1 - x0
    ang = math.atan2(z1 - z0, L)
    c, s_ = math.cos(ang), math.sin(ang)
    R = np.array([[c, 0, -s_], [0, 1, 0], [s_, 0, c]])
    p.prism([(x * math.hypot(L, z1 - z0), y) for x, y in poly], 0, t, color, R=R, center=(x0, 0, z0))


@_builder("Fork")
def _fork(p: _Parts, size, s: _Style) -> None:
    """Fork lying flat: handle resting on the table, neck rising to a four-tine head."""
    w, d, h = size
    t = 0.0035
    xn = -w / 2 + 0.55 * w
    xhd = xn + 0.12 * w
    xt = w / 2 - 0.2 * w
    _flat_handle(p, -w / 2, xn, 0.55 * d, 0.35 * d, 0, 0.45 * (h - t), t, s["handle"])
    p.bar((xn, 0, 0.45 * (h - t) + t / 2), (xhd, 0, 0.8 * (h - t) + t / 2), 0.3 * d, t, s["metal"],
          side=(0, 1, 0))
    p.bar((xhd, 0, 0.8 * (h - t) + t / 2), (xt, 0, 0.9 * (h - t) + t / 2), d, t, s["metal"], extend=0)
    tw = 0.15 * d
    for yc in (-(0.5 * d - tw / 2), -(0.5 * d - tw / 2) / 3, (0.5 * d - tw / 2) / 3, 0.5 * d - tw / 2):
        p.bar((xt, yc, 0.9 * (h - t) + t / 2), (w / 2, yc, h - t / 2), tw, t, s["metal"], extend=0)


@_builder("Spoon")
def _spoon(p: _Parts, size, s: _Style) -> None:
    """Spoon lying flat: oval bowl at +x resting on the table, handle end touching the table."""
    w, d, h = size
    t = 0.0035
    lb = 0.34 * w
    xb = w / 2 - lb / 2
    bd = h
    prof = [(0, 0), (0.55, 0.08), (0.88, 0.45), (1.0, 1.0), (0.9, 1.0), (0.5, 0.4), (0, 0.3)]
    p.lathe([(lb / 2 * r, d / 2 * r, bd * z) for r, z in prof], s["metal"], sections=12, center=(xb, 0, 0))
    xn = w / 2 - lb + 0.004
    _flat_handle(p, -w / 2, xn - 0.03, 0.28 * d, 0.18 * d, 0, 0.55 * h, t, s["handle"])
    p.bar((xn - 0.032, 0, 0.55 * h + t / 2), (xn + 0.004, 0, h - t / 2), 0.16 * d, t, s["metal"])


@_builder("Spatula")
def _spatula(p: _Parts, size, s: _Style) -> None:
    """Slotted turner lying flat: wide head on the table, handle raised at the neck."""
    w, d, h = size
    th = 0.003
    lh = 0.34 * w
    x0 = w / 2 - lh
    head = s["head"]
    p.box((x0, -d / 2, 0), (x0 + 0.18 * lh, d / 2, th), head)
    p.box((w / 2 - 0.1 * lh, -d / 2, 0), (w / 2, d / 2, th), head)
    n = 4
    sw = d / (2 * n - 1)
    for k in range(n):
        y = -d / 2 + 2 * k * sw
        p.box((x0 + 0.18 * lh, y, 0), (w / 2 - 0.1 * lh, y + sw, th), head)
    hd = min(0.014, h * 0.6)
    xn = x0 - 0.06 * w
    p.bar((x0 + 0.01, 0, th / 2), (xn, 0, h - hd / 2), 0.2 * d, th * 1.5, head)
    p.bar((xn, 0, h - hd / 2), (-w / 2 + hd / 2, 0, 0.25 * h), 0.3 * d, hd, s["handle"])


@_builder("Ladle")
def _ladle(p: _Parts, size, s: _Style) -> None:
    """Deep round bowl at +x with a long handle sloping back down to a hooked end."""
    w, d, h = size
    R = d / 2
    xb = w / 2 - R
    t = 0.003
    prof = [(0, 0), (0.5, 0.04), (0.85, 0.3), (1.0, 0.82), (1.0 - t / R, 0.82), (0.82, 0.33), (0.45, 0.09),
            (0, 0.06)]
    bh = 0.82 * h
    p.lathe([(R * r, R * r, h * z) for r, z in prof], s["bowl"], sections=12, center=(xb, 0, 0))
    th = 0.008
    p.bar((xb - R + 0.004, 0, bh - 0.01), (xb - R - 0.02, 0, h - th / 2), 0.016, th, s["handle"])
    p.bar((xb - R - 0.02, 0, h - th / 2), (-w / 2 + 0.02, 0, 0.3 * h), 0.016, th, s["handle"])
    p.bar((-w / 2 + 0.02, 0, 0.3 * h), (-w / 2 + th / 2, 0, th / 2), 0.016, th, s["handle"])


# ====================================================================== builders: kitchen misc

@_builder("DishSponge")
def _dish_sponge(p: _Parts, size, s: _Style) -> None:
    """Soft sponge block with a darker scouring pad on top (variant: plain pillowy sponge)."""
    w, d, h = size
    if s.variant == 1:
        p.blob((0, 0, h / 2), (w / 2, d / 2, h / 2), s["sponge"], power=0.35)
        return
    p.box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.68 * h), s["sponge"])
    p.box((-w / 2 + 0.002, -d / 2 + 0.002, 0.68 * h), (w / 2 - 0.002, d / 2 - 0.002, h), s["scour"])


def _shaker(p: _Parts, size, s: _Style) -> None:
    w, d, h = size
    rx, ry = w / 2, d / 2
    b, c = s["body"], s["cap"]
    if s.variant == 1:  # bulbous
        prof = [(0, 0), (0.8, 0), (1.0, 0.28), (0.82, 0.6), (0.7, 0.66), (0.72, 0.7), (0.7, 0.86),
                (0.45, 0.98), (0, 1.0)]
        cols = [b, b, b, b, c, c, c, c]
        sec = 12
    else:  # straight; variant 2 is eight-sided faceted glass
        prof = [(0, 0), (1.0, 0), (1.0, 0.64), (0.96, 0.68), (0.96, 0.86), (0.6, 0.98), (0, 1.0)]
        cols = [b, b, b, c, c, c]
        sec = 8 if s.variant == 2 else 12
    p.lathe([(rx * r, ry * r, h * z) for r, z in prof], cols, sections=sec)
    hole = _shade(c, 0.35)
    for k in range(3):
        a = 2 * np.pi * k / 3
        x, y = 0.22 * rx * math.cos(a), 0.22 * ry * math.sin(a)
        p.box((x - 0.002, y - 0.002, h * 0.985), (x + 0.002, y + 0.002, h * 0.999), hole)


_BUILDERS["SaltShaker"] = _shaker
_BUILDERS["PepperShaker"] = _shaker


@_builder("WineBottle")
def _wine_bottle(p: _Parts, size, s: _Style) -> None:
    """Tall glass bottle: cylinder, shoulder, long neck, label band, foil capsule."""
    w, d, h = size
    g, lab, foil = s["glass"], s["label"], s["foil"]
    prof = [(0, 0), (1, 0), (1, 0.2), (1, 0.5), (1, 0.62), (0.72, 0.72), (0.36, 0.8), (0.3, 0.86),
            (0.31, 0.88), (0.34, 0.98), (0.3, 1.0), (0, 1.0)]
    cols = [g, g, lab, g, g, g, g, g, foil, foil, foil]
    p.lathe([(w / 2 * r, d / 2 * r, h * z) for r, z in prof], cols, sections=12)


@_builder("SoapBottle")
def _soap_bottle(p: _Parts, size, s: _Style) -> None:
    """Flattened rounded bottle with a pump head and nozzle (variant: flip cap)."""
    w, d, h = size
    rx, ry = w / 2, d / 2
    b, pump = s["body"], s["pump"]
    top = 0.72 if s.variant == 0 else 0.86
    prof = [(0, 0), (0.95, 0), (1, 0.04), (1, top * 0.82), (0.85, top * 0.93), (0.38, top), (0, top)]
    p.lathe([(rx * r, ry * r, h * z) for r, z in prof], b, sections=12, exponent=3.0)
    p.box((-0.35 * rx, ry * 0.97, 0.18 * h), (0.35 * rx, ry, 0.5 * h), s["label"])
    if s.variant == 0:
        p.rod((0, 0, top * h - 0.002), (0, 0, 0.79 * h), 0.3 * ry, pump, sections=8)
        p.rod((0, 0, 0.79 * h), (0, 0, 0.9 * h), 0.09 * ry, pump, sections=6)
        p.box((-0.12 * w, -0.12 * d, 0.9 * h), (0.12 * w, 0.12 * d, h), pump)
        p.box((0.12 * w, -0.04 * d, 0.93 * h), (0.45 * w, 0.04 * d, 0.98 * h), pump)
    else:
        p.lathe([(0, 0, top * h - 0.002), (0.35 * rx, 0.35 * rx, top * h - 0.002), (0.35 * rx, 0.35 * rx, h),
                 (0, 0, h)], pump, sections=8)


@_builder("SprayBottle")
def _spray_bottle(p: _Parts, size, s: _Style) -> None:
    """Round bottle with a trigger head: nozzle toward +x and a lever underneath."""
    w, d, h = size
    R = d / 2
    xc = -w / 2 + R
    b, hd = s["body"], s["head"]
    prof = [(0, 0), (0.95, 0), (1, 0.05), (1, 0.52), (0.8, 0.6), (0.34, 0.64), (0, 0.64)]
    p.lathe([(R * r, R * r, h * z) for r, z in prof], b, sections=12, center=(xc, 0, 0))
    p.rod((xc, 0, 0.63 * h), (xc, 0, 0.72 * h), 0.3 * R, hd, sections=8)
    hy = 0.32 * R
    p.hull(np.array([[xc - 0.45 * R, sy * hy, z] for sy in (-1, 1) for z in (0.72 * h, h)]
                    + [[w / 2 - 0.012, sy * hy * 0.8, z] for sy in (-1, 1) for z in (0.8 * h, 0.9 * h)]),
           lambda c, n: [hd] * len(c))
    p.box((w / 2 - 0.014, -0.006, 0.835 * h), (w / 2, 0.006, 0.865 * h), _shade(hd, 0.6))
    p.bar((xc + 0.75 * R, 0, 0.78 * h), (xc + 1.02 * R, 0, 0.62 * h), 0.6 * hy, 0.008, hd)


@_builder("Vase")
def _vase(p: _Parts, size, s: _Style) -> None:
    """Hollow-necked ceramic vase; three profiles (amphora, cylinder, bulb)."""
    w, d, h = size
    b, a = s["body"], s["accent"]
    profiles = [
        ([(0, 0), (0.55, 0), (0.9, 0.25), (1, 0.45), (0.75, 0.75), (0.45, 0.9), (0.55, 1.0), (0.47, 1.0),
          (0.38, 0.9), (0, 0.86)], [b, b, b, a, b, b, b, b, b]),
        ([(0, 0), (0.9, 0), (1, 0.08), (1, 0.7), (1, 0.8), (1, 1), (0.92, 1), (0.92, 0.92), (0, 0.9)],
         [b, b, b, a, b, b, b, b]),
        ([(0, 0), (0.6, 0), (1, 0.3), (0.9, 0.55), (0.35, 0.75), (0.3, 0.9), (0.45, 1.0), (0.37, 1.0),
          (0.22, 0.9), (0, 0.88)], [b, b, a, b, b, b, b, b, b]),
    ]
    prof, cols = profiles[s.variant]
    p.lathe([(w / 2 * r, d / 2 * r, h * z) for r, z in prof], cols, sections=12)


# ====================================================================== builders: bathroom small

@_builder("SoapBar")
def _soap_bar(p: _Parts, size, s: _Style) -> None:
    """Pillowy rounded bar."""
    w, d, h = size
    p.blob((0, 0, h / 2), (w / 2, d / 2, h / 2), s["soap"], power=0.45)


def _folded(p: _Parts, size, main: RGB, stripe: RGB | None, roll: bool) -> None:
    """A folded textile slab: base layer, top layer, optional fold roll at +y and stripes."""
    w, d, h = size
    r = h / 2
    y1 = d / 2 - (r if roll else 0)
    xs = [-w / 2, w / 2]
    if stripe is not None:
        xs = [-w / 2, -0.36 * w, -0.3 * w, 0.3 * w, 0.36 * w, w / 2]
    p.box((-w / 2, -d / 2, 0), (w / 2, y1, 0.5 * h), main)
    for k, (x0, x1) in enumerate(zip(xs, xs[1:])):
        col = stripe if (stripe is not None and k % 2 == 1) else main
        p.box((x0, -d / 2 + 0.004, 0.5 * h), (x1, y1, h), col)
        if roll:
            p.rod((x0, y1, r), (x1, y1, r), r, col, sections=8)


@_builder("Cloth")
def _cloth(p: _Parts, size, s: _Style) -> None:
    """Thin folded cloth: two layers, a hemmed edge."""
    w, d, h = size
    p.box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.5 * h), s["cloth"])
    p.box((-w / 2, -d / 2, 0.5 * h), (w / 2 - 0.01, 0.15 * d - 0.008, h), s["cloth"])
    p.box((-w / 2, 0.15 * d - 0.008, 0.5 * h), (w / 2 - 0.01, 0.15 * d, h), s["trim"])


@_builder("HandTowel")
def _hand_towel(p: _Parts, size, s: _Style) -> None:
    _folded(p, size, s["towel"], s["stripe"] if s.variant == 1 else None, roll=True)


@_builder("Towel")
def _towel(p: _Parts, size, s: _Style) -> None:
    _folded(p, size, s["towel"], s["stripe"] if s.variant == 1 else None, roll=True)


@_builder("Candle")
def _candle(p: _Parts, size, s: _Style) -> None:
    """Pillar candle with a wick, or a candle in a glass/tin jar."""
    w, d, h = size
    rx, ry = w / 2, d / 2
    if s.variant == 0:
        hw = h * 0.9
        prof = [(0, 0), (1, 0), (1, 0.97), (0.88, 1.0), (0, 0.97)]
        p.lathe([(rx * r, ry * r, hw * z) for r, z in prof], s["wax"], sections=12)
        p.rod((0, 0, 0.95 * hw), (0, 0, h), 0.0015, s["wick"], sections=4)
    else:
        t = 0.003
        jar, lab = s["jar"], _lighten(s["jar"], 0.6)
        prof = [(0, 0), (1, 0), (1, 0.3), (1, 0.6), (1, 0.9), (1 - t / rx, 0.9), (1 - t / rx, 0.84), (0, 0.84)]
        p.lathe([(rx * r, ry * r, h * z) for r, z in prof], [jar, jar, lab, jar, jar, jar, s["wax"]], sections=12)
        p.rod((0, 0, 0.83 * h), (0, 0, h), 0.0015, s["wick"], sections=4)


@_builder("ToiletPaper")
def _toilet_paper(p: _Parts, size, s: _Style) -> None:
    """Standing roll with a brown cardboard core hole."""
    w, d, h = size
    rc = 0.22
    paper, top = s["paper"], _shade(s["paper"], 0.93)
    rings = [(rc * w / 2, rc * d / 2, 0), (w / 2, d / 2, 0), (w / 2, d / 2, h), (rc * w / 2, rc * d / 2, h)]
    p.lathe(rings, [top, paper, top, s["core"]], sections=12, closed_loop=True)


@_builder("Plunger")
def _plunger(p: _Parts, size, s: _Style) -> None:
    """Rubber cup on the floor with a long upright handle."""
    w, d, h = size
    rx, ry = w / 2, d / 2
    hc = min(0.2 * h, 0.1)
    prof = [(0, 0.15), (0.9, 0), (1, 0.05), (0.97, 0.3), (0.72, 0.75), (0.25, 1.0), (0, 1.0)]
    p.lathe([(rx * r, ry * r, hc * z) for r, z in prof], s["cup"], sections=12)
    p.rod((0, 0, 0.95 * hc), (0, 0, h - 0.012), 0.012, s["handle"], sections=8)
    p.lathe([(0, 0, h - 0.014), (0.016, 0.016, h - 0.012), (0.014, 0.014, h), (0, 0, h)], s["handle"],
            sections=8)


@_builder("ScrubBrush")
def _scrub_brush(p: _Parts, size, s: _Style) -> None:
    """Dish/scrub brush lying bristles-down: oval head at +x, handle rising toward -x."""
    w, d, h = size
    lh = 0.42 * w
    xc = w / 2 - lh / 2
    oval = _superellipse(12, 3.0) * (lh / 2, d / 2) + (xc, 0)
    p.prism(oval * (1, 0.92) + (0, 0), 0, 0.4 * h, s["bristles"])
    p.prism(oval, 0.4 * h, 0.62 * h, s["back"])
    th = 0.018
    p.bar((xc - 0.2 * lh, 0, 0.55 * h), (-w / 2 + th / 2, 0, h - th / 2), 0.35 * d, th, s["back"])


@_builder("TissueBox")
def _tissue_box(p: _Parts, size, s: _Style) -> None:
    """Patterned box with a dark slot on top and a white tissue poking out."""
    w, d, h = size
    hb = 0.78 * h
    p.box((-w / 2, -d / 2, 0), (w / 2, d / 2, 0.3 * hb), s["pattern"])
    p.box((-w / 2, -d / 2, 0.3 * hb), (w / 2, d / 2, hb), s["box"])
    slot = _superellipse(8, 2.0) * (0.3 * w, 0.2 * d)
    p.prism(slot, hb - 0.001, hb + 0.001, s["slot"])
    tw = 0.22 * w
    tri = np.array([(-0.12 * d, 0), (0.12 * d, 0), (0.02 * d, h - hb)])
    R = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float)  # prism axis -> x
    p.prism(tri, -tw, tw, s["tissue"], R=R, center=(0, 0, hb - 0.002))


# ====================================================================== builders: fixtures

@_builder("CounterTop")
def _counter_top(p: _Parts, size, s: _Style) -> None:
    """Thin slab with a contrasting front edge and a few flecks (granite variant)."""
    w, d, h = size
    top = s["top"]
    p.box((-w / 2, -d / 2, 0), (w / 2, d / 2 - 0.012, h), top)
    p.box((-w / 2, d / 2 - 0.012, 0), (w / 2, d / 2, h - 0.002), s["edge"])
    p.box((-w / 2, d / 2 - 0.012, h - 0.002), (w / 2, d / 2, h), top)
    if s.variant == 1:
        rng = s.rng()
        for _ in range(int(np.clip(6 * w * d, 3, 16))):
            x, y = rng.uniform(-w / 2 + 0.05, w / 2 - 0.05), rng.uniform(-d / 2 + 0.05, d / 2 - 0.05)
            a, b = rng.uniform(0.01, 0.04, 2)
            p.box((x - a, y - b, h - 0.0005), (x + a, y + b, h), s["fleck"])


@_builder("DiningTable")
def _dining_table(p: _Parts, size, s: _Style) -> None:
    """Rectangular top on four legs with aprons, or an oval top on a pedestal."""
    w, d, h = size
    tt = 0.035
    top, legs = s["top"], s["legs"]
    if s.variant == 0:
        p.box((-w / 2, -d / 2, h - tt), (w / 2, d / 2, h), top, collide=True)
        lw, inset = 0.055, 0.05
        for sx in (-1, 1):
            for sy in (-1, 1):
                x, y = sx * (w / 2 - inset - lw / 2), sy * (d / 2 - inset - lw / 2)
                p.box((x - lw / 2, y - lw / 2, 0), (x + lw / 2, y + lw / 2, h - tt), legs, collide=True)
        ax, ay = w / 2 - inset - lw, d / 2 - inset - lw
        p.box((-ax, -ay, h - tt - 0.08), (ax, -ay + 0.02, h - tt), legs)
        p.box((-ax, ay - 0.02, h - tt - 0.08), (ax, ay, h - tt), legs)
        p.box((-ax, -ay, h - tt - 0.08), (-ax + 0.02, ay, h - tt), legs)
        p.box((ax - 0.02, -ay, h - tt - 0.08), (ax, ay, h - tt), legs)
    else:
        p.lathe([(0, 0, h - tt), (w / 2, d / 2, h - tt), (w / 2, d / 2, h), (0, 0, h)], top, sections=20)
        for fx, fy in ((0.95, 0.3), (0.3, 0.95), (0.75, 0.65)):  # boxes inside the oval top
            p.collide((-fx * w / 2, -fy * d / 2, h - tt), (fx * w / 2, fy * d / 2, h))
        rf = 0.3 * min(w, d)
        p.lathe([(0, 0, 0), (rf, rf, 0), (rf, rf, 0.03), (0.3 * rf, 0.3 * rf, 0.05), (0, 0, 0.05)], legs,
                sections=12)
        p.rod((0, 0, 0.04), (0, 0, h - tt + 0.001), 0.05, legs, sections=8)
        p.collide((-rf, -rf, 0), (rf, rf, 0.05))
        p.collide((-0.05, -0.05, 0.05), (0.05, 0.05, h - tt))


def _basin_dims(size):
    w, d, h = size
    t = min(0.015, 0.05 * min(w, d))
    tb = min(0.02, 0.15 * h)
    return t, tb


@_builder("SinkBasin")
def _sink_basin(p: _Parts, size, s: _Style) -> None:
    """Rounded-rectangle vessel basin that sits on a counter, with a drain."""
    w, d, h = size
    t, tb = _basin_dims(size)
    rx, ry = w / 2, d / 2
    c = s["basin"]
    rings = [(0, 0, 0), (rx - 0.01, ry - 0.01, 0), (rx, ry, 0.02), (rx, ry, h), (rx - t, ry - t, h),
             (rx - t, ry - t, 0.4 * h), (rx - t - 0.02, ry - t - 0.02, tb), (0, 0, tb)]
    p.lathe(rings, [c] * 5 + [_shade(c, 0.95)] * 2, sections=16, exponent=4.0)
    p.lathe([(0, 0, tb), (0.02, 0.02, tb), (0.02, 0.02, tb + 0.001), (0, 0, tb + 0.001)], s["drain"],
            sections=8)
    _vessel(p, 0, 0, rx, ry, tb, h, t)


@_builder("Faucet")
def _faucet(p: _Parts, size, s: _Style) -> None:
    """Round base at the back, a riser, a spout reaching toward +y and a lever."""
    w, d, h = size
    m = s["metal"]
    rb = w / 2
    y0 = -d / 2 + rb
    rs = min(0.012, 0.25 * w)
    p.lathe([(0, 0, 0), (rb, rb, 0), (rb, rb, 0.015), (0.7 * rb, 0.7 * rb, 0.025), (0, 0, 0.025)], m,
            sections=12, center=(0, y0, 0))
    p.rod((0, y0, 0.02), (0, y0, h - rs), 0.45 * rb, m, sections=8)
    p.bar((0, y0, h - rs), (0, d / 2 - rs, h - rs), 2 * rs, 2 * rs, m, side=(1, 0, 0), extend=rs)
    p.rod((0, d / 2 - rs, h - rs), (0, d / 2 - rs, h - 3.5 * rs), 0.8 * rs, m, sections=8)
    p.bar((0, y0, 0.75 * h), (0, -d / 2 + 0.006, 0.88 * h), 0.01, 0.01, m, side=(1, 0, 0))
    p.collide((-rb, y0 - rb, 0), (rb, y0 + rb, 0.025))
    p.collide((-0.45 * rb, y0 - 0.45 * rb, 0.025), (0.45 * rb, y0 + 0.45 * rb, h - 2 * rs))
    p.collide((-rs, y0 - rs, h - 2 * rs), (rs, d / 2, h))


@_builder("StoveBurner")
def _stove_burner(p: _Parts, size, s: _Style) -> None:
    """Flat dark drip plate, a burner head and cap, and a cast grate on top."""
    w, d, h = size
    rx, ry = w / 2, d / 2
    gt = min(0.008, 0.3 * h)
    p.lathe([(0, 0, 0), (rx, ry, 0), (rx, ry, 0.3 * h), (0, 0, 0.3 * h)], s["plate"], sections=16)
    p.lathe([(0, 0, 0.3 * h), (0.3 * rx, 0.3 * ry, 0.3 * h), (0.3 * rx, 0.3 * ry, 0.55 * h),
             (0.22 * rx, 0.22 * ry, 0.62 * h), (0, 0, 0.62 * h)], s["cap"], sections=12)
    g = s["grate"]
    z = h - gt / 2
    p.bar((-rx, 0, z), (rx, 0, z), gt, gt, g, extend=0)
    p.bar((0, -ry, z), (0, ry, z), gt, gt, g, side=(1, 0, 0), extend=0)
    for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        p.bar((sx * 0.62 * rx, 0, z), (0, sy * 0.62 * ry, z), gt, gt, g, side=(0, 0, 1))
        p.rod((sx * 0.62 * rx * 0.7071, sy * 0.62 * ry * 0.7071, 0.3 * h),
              (sx * 0.62 * rx * 0.7071, sy * 0.62 * ry * 0.7071, h - gt), 0.004, g, sections=4)


@_builder("CoffeeMachine")
def _coffee_machine(p: _Parts, size, s: _Style) -> None:
    """Back tower with a water tank, a head over a drip tray where a mug goes."""
    w, d, h = size
    L = _coffee_dims(size)
    body = s["body"]
    yb = L["y_tower"]
    p.box((-w / 2, -d / 2, 0), (w / 2, yb, L["z_tank"]), body, collide=True)
    tank_w = w / 2 if s.variant == 1 else w  # variant 1: a half-width tank beside a body block
    p.box((-w / 2, -d / 2, L["z_tank"]), (-w / 2 + tank_w, yb - 0.01, h - 0.002), s["tank"])
    if s.variant == 1:
        p.box((0, -d / 2, L["z_tank"]), (w / 2, yb - 0.01, h), body)
    p.box((-w / 2, yb - 0.01, L["z_head"]), (w / 2, d / 2 - 0.008, h), body)
    p.collide((-w / 2, -d / 2, L["z_tank"]), (w / 2, d / 2 - 0.008, h))
    for k, x in enumerate((-0.25 * w, 0.0, 0.25 * w)):
        col = s["accent"] if k == 1 else _shade(body, 0.6 if sum(body) > 300 else 2.2)
        p.box((x - 0.012, d / 2 - 0.008, L["z_head"] + 0.35 * (h - L["z_head"])),
              (x + 0.012, d / 2, L["z_head"] + 0.65 * (h - L["z_head"])), col)
    p.box((-w / 2 + 0.01, yb, 0), (w / 2 - 0.01, d / 2, L["z_tray"] - 0.002), s["tray"], collide=True)
    p.box((-w / 2 + 0.02, yb + 0.01, L["z_tray"] - 0.002), (w / 2 - 0.02, d / 2 - 0.01, L["z_tray"]),
          _shade(s["tray"], 0.5))
    ys = L["y_spout"]
    p.rod((0, ys, L["z_head"] + 0.002), (0, ys, L["z_head"] - 0.03), 0.012, _shade(s["tray"], 0.8), sections=8)


def _coffee_dims(size) -> dict:
    w, d, h = size
    y_tower = -d / 2 + 0.42 * d
    return {"y_tower": y_tower, "z_tank": 0.7 * h, "z_head": 0.72 * h, "z_tray": min(0.04, 0.15 * h),
            "y_spout": (y_tower + d / 2) / 2}


@_builder("Toaster")
def _toaster(p: _Parts, size, s: _Style) -> None:
    """Rounded box with two dark slots on top and a lever on the +x side."""
    w, d, h = size
    le = min(0.016, 0.08 * w)
    rx, ry = (w - le) / 2, d / 2
    xc = -le / 2
    b = s["body"]
    rings = [(0, 0, 0), (0.96 * rx, 0.94 * ry, 0), (rx, ry, 0.05 * h), (rx, ry, 0.93 * h),
             (0.97 * rx, 0.95 * ry, h - 0.002), (0, 0, h - 0.002)]
    p.lathe(rings, b, sections=16, exponent=5.0, center=(xc, 0, 0))
    for yc in (-0.22 * d, 0.22 * d):
        p.box((xc - 0.34 * w, yc - 0.06 * d, h - 0.003), (xc + 0.34 * w, yc + 0.06 * d, h), s["slot"])
    p.box((xc + rx - 0.004, -0.018, 0.55 * h), (w / 2, 0.018, 0.66 * h), s["lever"])
    p.box((xc + rx - 0.004, -0.05 * d, 0.2 * h), (xc + rx + 0.004, 0.05 * d, 0.3 * h), s["lever"])


def _shelf_dims(size, variant: int) -> dict:
    w, d, h = size
    t = min(0.02, 0.05 * h)
    kick = min(0.06, 0.1 * h)
    n = 3 if variant == 0 else 4  # boards incl. bottom and top
    z_tops = [kick + t + k * (h - kick - t) / (n - 1) for k in range(n)]
    z_tops[-1] = h
    back = 0.008
    return {"t": t, "kick": kick, "z_tops": z_tops, "back": back}


@_builder("Shelf")
def _shelf(p: _Parts, size, s: _Style) -> None:
    """Floor-standing unit: two sides, a back, a plinth and 3-4 boards."""
    w, d, h = size
    L = _shelf_dims(size, s.variant)
    t, wood = L["t"], s["wood"]
    inner = _shade(wood, 0.9)
    p.box((-w / 2, -d / 2, 0), (-w / 2 + t, d / 2, h), wood, faces={"+x": inner}, collide=True)
    p.box((w / 2 - t, -d / 2, 0), (w / 2, d / 2, h), wood, faces={"-x": inner}, collide=True)
    p.box((-w / 2 + t, -d / 2, 0), (w / 2 - t, -d / 2 + L["back"], h), _shade(wood, 0.8), collide=True)
    p.box((-w / 2 + t, d / 2 - 0.03, 0), (w / 2 - t, d / 2 - 0.01, L["kick"]), _shade(wood, 0.85), collide=True)
    for z in L["z_tops"]:
        p.box((-w / 2 + t, -d / 2 + L["back"], z - t), (w / 2 - t, d / 2, z), wood, collide=True)


def _can_dims(size):
    w, d, h = size
    t = min(0.008, 0.05 * w)
    tb = 0.015
    return t, tb


@_builder("GarbageCan")
def _garbage_can(p: _Parts, size, s: _Style) -> None:
    """Open tapered bin (round, square, or round with a pedal) with a rim band."""
    w, d, h = size
    t, tb = _can_dims(size)
    rx, ry = w / 2, d / 2
    b, rim, ins = s["body"], s["rim"], s["inside"]
    ex = 4.0 if s.variant == 1 else 2.0
    rings = [(0, 0, 0), (0.86 * rx, 0.86 * ry, 0), (0.98 * rx, 0.98 * ry, 0.9 * h), (rx, ry, 0.92 * h),
             (rx, ry, h), (rx - t, ry - t, h), (rx - t, ry - t, 0.92 * h), (0.86 * rx - t, 0.86 * ry - t, tb),
             (0, 0, tb)]
    p.lathe(rings, [b, b, rim, rim, rim, ins, ins, ins], sections=16, exponent=ex)
    if s.variant == 2:
        p.box((-0.06, 0.86 * ry - 0.01, 0.0), (0.06, ry, 0.025), rim)
    _vessel(p, 0, 0, 0.93 * rx, 0.93 * ry, tb, h, t + 0.06 * rx, floor_r=0.86)


def _toilet_dims(size) -> dict:
    w, d, h = size
    td = min(0.2, 0.3 * d)
    seat_top = min(0.43, 0.56 * h)
    bry = (d - td) / 2 + 0.03
    return {"td": td, "seat_top": seat_top, "bry": bry, "brx": w / 2, "yb": d / 2 - bry,
            "tank_w": 0.92 * w, "lid_t": 0.025}


@_builder("Toilet")
def _toilet(p: _Parts, size, s: _Style) -> None:
    """Pedestal bowl with a closed seat lid toward +y and a tank with a lid at the back."""
    w, d, h = size
    L = _toilet_dims(size)
    cer = s["ceramic"]
    rx, ry, yb = L["brx"], L["bry"], L["yb"]
    zr = L["seat_top"] - 0.045
    prof = [(0, 0), (0.42, 0), (0.46, 0.25), (0.62, 0.55), (0.88, 0.82), (1.0, 0.97), (1.0, 1.0),
            (0.82, 1.0), (0.5, 0.6), (0, 0.58)]
    cols = [cer] * 7 + [cer, s["water"]]
    p.lathe([(rx * r, ry * r, zr * z) for r, z in prof], cols, sections=16, center=(0, yb, 0))
    seat = s["seat"]
    p.lathe([(0.66 * rx, 0.66 * ry, zr), (0.98 * rx, 0.98 * ry, zr), (0.98 * rx, 0.98 * ry, zr + 0.022),
             (0.66 * rx, 0.66 * ry, zr + 0.022)], seat, sections=16, closed_loop=True, center=(0, yb, 0))
    p.lathe([(0, 0, zr + 0.022), (0.97 * rx, 0.97 * ry, zr + 0.022), (0.95 * rx, 0.95 * ry, L["seat_top"]),
             (0, 0, L["seat_top"])], seat, sections=16, center=(0, yb, 0))
    tw, td, lt = L["tank_w"], L["td"], L["lid_t"]
    y0 = -d / 2
    if s.variant == 0:
        p.box((-tw / 2 + 0.01, y0, zr - 0.05), (tw / 2 - 0.01, y0 + td - 0.01, h - lt), cer)
        p.box((-tw / 2, y0, h - lt), (tw / 2, y0 + td, h), cer)
        p.box((-tw / 2 + 0.04, y0 + td - 0.01, h - lt - 0.05), (-tw / 2 + 0.09, y0 + td, h - lt - 0.035),
              s["lever"])
    else:  # rounded tank with a push button on top
        p.lathe([(0, 0, zr - 0.05), (tw / 2 - 0.01, td / 2 - 0.005, zr - 0.05), (tw / 2 - 0.01, td / 2 - 0.005, h - lt),
                 (0, 0, h - lt)], cer, sections=16, exponent=4.0, center=(0, y0 + td / 2, 0))
        p.lathe([(0, 0, h - lt), (tw / 2, td / 2, h - lt), (tw / 2, td / 2, h), (0, 0, h)], cer, sections=16,
                exponent=4.0, center=(0, y0 + td / 2, 0))
        p.lathe([(0, 0, h - 0.003), (0.02, 0.02, h - 0.003), (0.02, 0.02, h), (0, 0, h)], s["lever"], sections=8,
                center=(0.05, y0 + td / 2, 0))
    p.collide((-0.44 * rx, yb - 0.44 * ry, 0), (0.44 * rx, yb + 0.44 * ry, 0.3 * zr))
    p.collide((-0.85 * rx, yb - 0.85 * ry, 0.3 * zr), (0.85 * rx, yb + 0.85 * ry, L["seat_top"]))
    p.collide((-tw / 2, y0, zr - 0.05), (tw / 2, y0 + td, h))


def _tub_dims(size) -> dict:
    w, d, h = size
    t = min(0.07, 0.1 * d)
    floor = min(0.09, 0.2 * h)
    return {"t": t, "floor": floor, "fx": w / 2 - t - 0.1, "fy": d / 2 - t - 0.06}


@_builder("BathtubBasin")
def _bathtub(p: _Parts, size, s: _Style) -> None:
    """Rounded-rectangle tub with thick rolled rim, sloped inner walls and a drain."""
    w, d, h = size
    L = _tub_dims(size)
    t, fl = L["t"], L["floor"]
    rx, ry = w / 2, d / 2
    out, en = s["outside"], s["enamel"]
    rings = [(0, 0, 0), (rx - 0.01, ry - 0.01, 0), (rx, ry, 0.03), (rx, ry, h - 0.02), (rx - 0.01, ry - 0.01, h),
             (rx - t, ry - t, h), (rx - t, ry - t, h - 0.06), (L["fx"], L["fy"], fl), (0, 0, fl)]
    p.lathe(rings, [out, out, out, en, en, en, en, en], sections=16, exponent=6.0)
    p.lathe([(0, 0, fl), (0.025, 0.025, fl), (0.025, 0.025, fl + 0.002), (0, 0, fl + 0.002)], s["drain"],
            sections=8, center=(L["fx"] - 0.1, 0, 0))
    p.collide((-rx, -ry, 0), (rx, ry, fl))
    _ring_walls(p, 0, 0, rx, ry, t, 0, h)


def _rack_dims(size, n_rails: int) -> dict:
    w, d, h = size
    r = min(0.007, 0.08 * h)
    ys = list(np.linspace(-d / 2 + 0.2 * d, d / 2 - r, n_rails))
    return {"r": r, "ys": ys}


def _rack(p: _Parts, size, color, n_rails: int, lower_bar: bool) -> None:
    """Wall-mounted towel rack: two brackets with arms, ``n_rails`` top rails along x."""
    w, d, h = size
    L = _rack_dims(size, n_rails)
    r = L["r"]
    for sx in (-1, 1):
        x = sx * (w / 2 - 0.03)
        p.box((x - 0.012, -d / 2, 0), (x + 0.012, -d / 2 + 0.01, h), color)
        p.bar((x, -d / 2 + 0.01, h - r), (x, d / 2 - r, h - r), 0.012, 2 * r, color, side=(1, 0, 0))
        p.bar((x, -d / 2 + 0.01, 0.15 * h), (x, -d / 2 + 0.55 * d, h - r), 0.01, 0.008, color, side=(1, 0, 0))
        if lower_bar:
            p.bar((x, d / 2 - r, h - r), (x, d / 2 - r, 0.3 * h), 0.01, 0.008, color, side=(1, 0, 0))
    for y in L["ys"]:
        p.rod((-w / 2, y, h - r), (w / 2, y, h - r), r, color, sections=8)
    if lower_bar:
        p.rod((-w / 2 + 0.03, d / 2 - r, 0.3 * h), (w / 2 - 0.03, d / 2 - r, 0.3 * h), r, color, sections=8)
    p.collide((-w / 2, L["ys"][0] - r, h - 2 * r), (w / 2, d / 2, h))
    for sx in (-1, 1):
        x = sx * (w / 2 - 0.03)
        p.collide((x - 0.012, -d / 2, 0), (x + 0.012, -d / 2 + 0.01, h))


@_builder("TowelHolder")
def _towel_holder(p: _Parts, size, s: _Style) -> None:
    _rack(p, size, s["metal"], 3, lower_bar=s.variant == 1)


@_builder("HandTowelHolder")
def _hand_towel_holder(p: _Parts, size, s: _Style) -> None:
    _rack(p, size, s["metal"], 2, lower_bar=False)


def _tp_dims(size) -> dict:
    w, d, h = size
    rr = min(0.008, 0.2 * w)
    return {"rr": rr, "arm": 0.012, "y_rod": d / 2 - rr}


@_builder("ToiletPaperHanger")
def _toilet_paper_hanger(p: _Parts, size, s: _Style) -> None:
    """Wall plate with an arm and a vertical rod; a roll slides over the rod and rests on the arm."""
    w, d, h = size
    L = _tp_dims(size)
    m = s["metal"]
    p.lathe([(0, 0, -d / 2), (w / 2, w / 2, -d / 2), (w / 2, w / 2, -d / 2 + 0.012), (0, 0, -d / 2 + 0.012)], m,
            sections=12, R=np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float), center=(0, 0, w / 2))
    p.box((-0.01, -d / 2 + 0.012, 0), (0.01, d / 2 - L["rr"], L["arm"]), m)
    p.rod((0, L["y_rod"], 0), (0, L["y_rod"], h - 0.006), L["rr"], m, sections=8)
    p.lathe([(0, 0, h - 0.008), (L["rr"], L["rr"], h - 0.008), (L["rr"], L["rr"], h), (0, 0, h)], m, sections=8,
            center=(0, L["y_rod"], 0))


@_builder("DeskLamp")
def _desk_lamp(p: _Parts, size, s: _Style) -> None:
    """Table lamp (base, stem, drum shade lit underneath) or an angled reading lamp."""
    w, d, h = size
    rx, ry = w / 2, d / 2
    b = s["body"]
    if s.variant == 0:
        p.lathe([(0, 0, 0), (0.55 * rx, 0.55 * ry, 0), (0.55 * rx, 0.55 * ry, 0.03), (0.15 * rx, 0.15 * ry, 0.05),
                 (0, 0, 0.05)], b, sections=12)
        zs = 0.55 * h
        p.rod((0, 0, 0.04), (0, 0, zs + 0.02), 0.01, b, sections=8)
        p.lathe([(0, 0, zs), (rx, ry, zs), (0.62 * rx, 0.62 * ry, h), (0, 0, h)], [s["glow"], s["shade"], s["shade"]],
                sections=12)
    else:
        rb = 0.5 * rx
        xb = -rx + rb
        p.lathe([(0, 0, 0), (rb, 0.5 * ry, 0), (rb, 0.5 * ry, 0.03), (0, 0, 0.03)], b, sections=12,
                center=(xb, 0, 0))
        rs = 0.45 * d
        j1, j2 = (xb, 0, 0.6 * h), (rx - 1.1 * rs, 0, h - 0.75 * rs)
        p.rod((xb, 0, 0.02), j1, 0.008, b, sections=6)
        p.rod(j1, j2, 0.008, b, sections=6)
        F = _frame(np.array([0.6, 0, -1.0]), (0, 1, 0))
        R = np.column_stack([F[:, 1], F[:, 2], F[:, 0]])
        p.lathe([(0, 0, -0.2 * rs), (0.3 * rs, 0.3 * rs, -0.2 * rs), (rs, rs, 0.8 * rs), (0, 0, 0.8 * rs)],
                [s["shade"], s["shade"], s["glow"]], sections=12, R=R, center=j2)


@_builder("FloorLamp")
def _floor_lamp(p: _Parts, size, s: _Style) -> None:
    """Weighted disc base, a tall pole and a drum shade lit underneath."""
    w, d, h = size
    rx, ry = w / 2, d / 2
    b = s["body"]
    hs = 0.2 * h if s.variant == 0 else 0.14 * h
    top_r = 0.78 if s.variant == 0 else 0.55
    zs = h - hs
    p.lathe([(0, 0, 0), (0.6 * rx, 0.6 * ry, 0), (0.6 * rx, 0.6 * ry, 0.025), (0.2 * rx, 0.2 * ry, 0.04),
             (0, 0, 0.04)], b, sections=12)
    p.rod((0, 0, 0.03), (0, 0, zs + 0.04), 0.013, b, sections=8)
    p.lathe([(0, 0, zs), (rx, ry, zs), (top_r * rx, top_r * ry, h), (0, 0, h)], [s["glow"], s["shade"], s["shade"]],
            sections=16)
    p.collide((-0.6 * rx, -0.6 * ry, 0), (0.6 * rx, 0.6 * ry, 0.04))
    p.collide((-0.013, -0.013, 0.04), (0.013, 0.013, zs))
    p.collide((-rx, -ry, zs), (rx, ry, h))


# ====================================================================== articulated fixtures

@dataclass
class _Art:
    """Layout of an articulated fixture: carcass panels and the moving part (joint frame)."""

    joint: dict
    carcass: _Parts = field(default_factory=_Parts)
    moving: _Parts = field(default_factory=_Parts)
    regions: list = field(default_factory=list)


def _panel(p: _Parts, lo, hi, outer: RGB, inner: RGB, inner_side: str) -> None:
    """A carcass panel (with a collision box); the face toward the interior gets ``inner``."""
    p.box(lo, hi, outer, faces={inner_side: inner}, collide=True)


def _carcass(p: _Parts, w, d, h, yf, t, outer, inner, z_floor: float | None = None) -> None:
    """Open-front box: sides, top, bottom (up to ``z_floor``), back; front plane at y = yf."""
    zf = t if z_floor is None else z_floor
    _panel(p, (-w / 2, -d / 2, 0), (-w / 2 + t, yf, h), outer, inner, "+x")
    _panel(p, (w / 2 - t, -d / 2, 0), (w / 2, yf, h), outer, inner, "-x")
    _panel(p, (-w / 2 + t, -d / 2, 0), (w / 2 - t, yf, zf), outer, inner, "+z")
    _panel(p, (-w / 2 + t, -d / 2, h - t), (w / 2 - t, yf, h), outer, inner, "-z")
    _panel(p, (-w / 2 + t, -d / 2, zf), (w / 2 - t, -d / 2 + t, h - t), outer, inner, "+y")


def _bar_handle(p: _Parts, x: float, z0: float, z1: float, y0: float, hp: float, color, vertical=True,
                x1: float | None = None) -> None:
    """Door/drawer pull: a bar hp in front of the face at y0 on two standoffs (with collision)."""
    b = min(0.012, 0.5 * hp)
    if vertical:
        p.box((x - b / 2, y0 + hp - b, z0), (x + b / 2, y0 + hp, z1), color)
        for z in (z0 + 0.01, z1 - 0.01):
            p.box((x - b / 3, y0, z - b / 3), (x + b / 3, y0 + hp - b, z + b / 3), color)
        p.collide((x - b / 2, y0, z0), (x + b / 2, y0 + hp, z1))
    else:
        xa, xb = x, x1
        zc = (z0 + z1) / 2
        p.box((xa, y0 + hp - b, zc - b / 2), (xb, y0 + hp, zc + b / 2), color)
        for xx in (xa + 0.01, xb - 0.01):
            p.box((xx - b / 3, y0, zc - b / 3), (xx + b / 3, y0 + hp - b, zc + b / 3), color)
        p.collide((xa, y0, zc - b / 2), (xb, y0 + hp, zc + b / 2))


def _door_joint(w, yf, hinge: str, upper: float) -> tuple[dict, float]:
    """Revolute joint at the front edge on the ``hinge`` side ("-x" | "+x"); the axis sign makes
    positive angles swing the door outward (+y). Returns the joint and sgn (+1: door extends to +x)."""
    sgn = 1.0 if hinge == "-x" else -1.0
    joint = {"type": "revolute", "axis": [0.0, 0.0, sgn], "origin": [-sgn * w / 2, yf, 0.0],
             "lower": 0.0, "upper": upper}
    return joint, sgn


def _cabinet(size, s: _Style) -> _Art:
    """Carcass with a hinged full-overlay door (shaker panel variant) and a mid shelf if tall."""
    w, d, h = size
    t = min(0.018, 0.08 * min(w, d, h))
    tf, hp = min(0.02, 0.08 * d), min(0.025, 0.08 * d)
    yf = d / 2 - tf - hp
    joint, sgn = _door_joint(w, yf, s.hinge, 1.7)
    a = _Art(joint)
    body, inner = s["body"], s["inside"]
    _carcass(a.carcass, w, d, h, yf, t, body, inner)
    levels = [t]
    if h - 2 * t > 0.5:
        zs = h / 2
        _panel(a.carcass, (-w / 2 + t, -d / 2 + t, zs - t / 2), (w / 2 - t, yf - 0.02, zs + t / 2), inner, inner, "+z")
        levels.append(zs + t / 2)
    tops = levels[1:] + [h - t]
    yin = (-d / 2 + t + yf - (0.02 if len(levels) > 1 else 0)) / 2
    hyin = (yf - (-d / 2 + t)) / 2 - (0.01 if len(levels) > 1 else 0)
    for k, z in enumerate(levels):
        top = tops[k] - (t / 2 if k < len(levels) - 1 else 0)
        a.regions.append(_region((0, yin, z), (_margin((w - 2 * t) / 2), _margin(hyin)), top - z, inside=True))
    m = a.moving
    x0, x1 = sorted((0.0, sgn * w))
    m.box((x0, 0, 0), (x1, tf, h), body, collide=True)
    if s.variant == 1:  # recessed-look shaker panel
        bx = min(0.06, 0.15 * w)
        m.box((x0 + bx, tf, bx), (x1 - bx, tf + 0.003, h - bx), _shade(body, 0.93))
    hl = min(0.1, 0.2 * h)  # pulls sit near the top of base cabinets, near the bottom of wall ones
    zc = max(hl + 0.04, 0.25 * h) if s.wall_mounted else min(h - hl - 0.04, 0.75 * h)
    _bar_handle(m, sgn * (w - 0.045), zc - hl, zc + hl, tf, hp, s["handle"])
    return a


def _drawer(size, s: _Style) -> _Art:
    """Slot carcass with a sliding tray (bottom, 3 low walls + front panel with a pull)."""
    w, d, h = size
    t = min(0.015, 0.08 * min(w, h))
    tf, hp = min(0.02, 0.08 * d), min(0.025, 0.08 * d)
    yf = d / 2 - tf - hp
    joint = {"type": "prismatic", "axis": [0.0, 1.0, 0.0], "origin": [0.0, yf, 0.0], "lower": 0.0,
             "upper": round(0.7 * d, 6)}
    a = _Art(joint)
    body, inner = s["body"], s["inside"]
    _carcass(a.carcass, w, d, h, yf, t, body, inner)
    g = 0.004
    tx = w / 2 - t - g
    ty0 = -d / 2 + t - yf + g  # tray back in the joint frame
    tz0 = t + g
    th = 0.75 * (h - 2 * t - 2 * g)
    tb, tw = 0.008, 0.01
    m = a.moving
    m.box((-tx, ty0, tz0), (tx, 0, tz0 + tb), inner, collide=True)
    m.box((-tx, ty0, tz0 + tb), (-tx + tw, 0, tz0 + th), inner, collide=True)
    m.box((tx - tw, ty0, tz0 + tb), (tx, 0, tz0 + th), inner, collide=True)
    m.box((-tx + tw, ty0, tz0 + tb), (tx - tw, ty0 + tw, tz0 + th), inner, collide=True)
    m.box((-w / 2, 0, 0), (w / 2, tf, h), body, faces={"-y": inner}, collide=True)
    if s.variant == 1:
        bx = min(0.04, 0.15 * h)
        m.box((-w / 2 + bx, tf, bx), (w / 2 - bx, tf + 0.003, h - bx), _shade(body, 0.93))
    hl = min(0.12, 0.3 * w)
    _bar_handle(m, -hl, 0.5 * h - 0.006, 0.5 * h + 0.006, tf, hp, s["handle"], vertical=False, x1=hl)
    a.regions.append(_region((0, (ty0 + tw) / 2, tz0 + tb), (_margin(tx - tw), _margin((-ty0 - tw) / 2)),
                             h - t - (tz0 + tb) - g, inside=True, link="moving"))
    return a


def _fridge(size, s: _Style) -> _Art:
    """Tall insulated carcass with 2-3 glass shelves, a kick grille and one hinged door."""
    w, d, h = size
    t, tf, hp = 0.04, 0.06, 0.04
    kick = 0.08
    zfl = kick + 0.03
    yf = d / 2 - tf - hp
    joint, sgn = _door_joint(w, yf, s.hinge, 1.75)
    a = _Art(joint)
    body, inner = s["body"], s["inside"]
    _carcass(a.carcass, w, d, h, yf, t, body, inner, z_floor=zfl)
    a.carcass.box((-w / 2, yf, 0), (w / 2, yf + tf, kick - 0.005), s["grille"])
    n = 2 + s.variant
    st = 0.012
    H = h - t - zfl
    levels = [zfl] + [zfl + k * H / (n + 1) + st / 2 for k in range(1, n + 1)]
    for z in levels[1:]:
        a.carcass.box((-w / 2 + t, -d / 2 + t, z - st), (w / 2 - t, yf - 0.03, z), s["shelf"], collide=True)
    tops = [z - st for z in levels[1:]] + [h - t]
    yin = (-d / 2 + t + yf - 0.03) / 2
    hyin = (yf - 0.03 - (-d / 2 + t)) / 2
    for z, top in zip(levels, tops):
        a.regions.append(_region((0, yin, z), (_margin((w - 2 * t) / 2), _margin(hyin)), top - z, inside=True))
    m = a.moving
    x0, x1 = sorted((0.0, sgn * w))
    m.box((x0, 0, kick), (x1, tf, h), body, faces={"-y": inner}, collide=True)
    m.box((x0, tf, kick), (x1, tf + 0.002, kick + 0.01), _shade(body, 0.8))
    if s.variant == 1:
        m.box((x0, tf, 0.7 * h), (x1, tf + 0.002, 0.7 * h + 0.008), _shade(body, 0.8))
    _bar_handle(m, sgn * (w - 0.05), 0.35 * h, 0.75 * h, tf, hp, s["handle"])
    return a


def _microwave(size, s: _Style) -> _Art:
    """Box with a cavity behind a windowed door hinged at +x (the viewer's left) and a
    control panel at -x."""
    w, d, h = size
    t = 0.012
    tf, hp = min(0.025, 0.08 * d), min(0.02, 0.06 * d)
    yf = d / 2 - tf - hp
    wd = 0.72 * w
    xp = w / 2 - wd  # partition between the control box (-x) and the cavity (+x)
    joint, _ = _door_joint(w, yf, "+x", 1.65)
    a = _Art(joint)
    body, inner = s["body"], s["inside"]
    c = a.carcass
    _carcass(c, w, d, h, yf, t, body, inner)
    _panel(c, (xp - t, -d / 2 + t, t), (xp, yf, h - t), inner, inner, "+x")
    panel = s["panel"]
    c.box((-w / 2, yf, 0), (xp, yf + tf, h), panel, collide=True)
    lit = _lighten(panel, 0.5) if sum(panel) < 300 else _shade(panel, 0.5)
    c.box((-w / 2 + 0.02, yf + tf, 0.75 * h), (xp - 0.02, yf + tf + 0.003, 0.88 * h), s["window"])
    bw = (xp + w / 2 - 0.06) / 2
    for row in range(3):
        for col in range(2):
            x = -w / 2 + 0.025 + col * (bw + 0.01)
            z = 0.35 * h + row * 0.11 * h
            c.box((x, yf + tf, z), (x + bw, yf + tf + 0.003, z + 0.06 * h), lit)
    cx, cy = (xp + w / 2 - t) / 2, (-d / 2 + t + yf) / 2
    hx, hy = (w / 2 - t - xp) / 2, (yf - (-d / 2 + t)) / 2
    rp = 0.85 * min(hx, hy)
    c.lathe([(0, 0, t), (rp, rp, t), (rp, rp, t + 0.005), (0, 0, t + 0.005)], _shade(inner, 0.85), sections=16,
            center=(cx, cy, 0))
    c.collide((cx - hx, cy - hy, t), (cx + hx, cy + hy, t + 0.005))
    a.regions.append(_region((cx, cy, t + 0.005), (_margin(hx), _margin(hy)), h - 2 * t - 0.005, inside=True))
    m = a.moving
    m.box((-wd, 0, 0), (0, tf, h), body, collide=True)
    m.box((-0.78 * wd, tf, 0.18 * h), (-0.08 * wd, tf + 0.002, 0.82 * h), s["window"])
    _bar_handle(m, -wd + 0.03, 0.2 * h, 0.8 * h, tf, hp, s["handle"])
    return a


_ART_BUILDERS: dict[str, Callable[[list[float], _Style], _Art]] = {
    "Fridge": _fridge, "Cabinet": _cabinet, "Drawer": _drawer, "Microwave": _microwave,
}


# ====================================================================== receptacle regions

def _regions_simple(cls: str, size, s: _Style) -> list[dict]:
    return _fixture_regions(cls, size, s) or _movable_regions(cls, size, s)


def _fixture_regions(cls: str, size, s: _Style) -> list[dict]:
    w, d, h = size
    if cls in ("CounterTop",):
        return [_region((0, 0, h), (_margin(w / 2), _margin(d / 2)))]
    if cls == "DiningTable":
        f = 1.0 if s.variant == 0 else 0.7
        return [_region((0, 0, h), (_margin(f * w / 2, 0.04), _margin(f * d / 2, 0.04)))]
    if cls == "SinkBasin":
        t, tb = _basin_dims(size)
        return [_region((0, 0, tb), (_margin(w / 2 - t - 0.02), _margin(d / 2 - t - 0.02)), inside=True)]
    if cls == "StoveBurner":
        return [_region((0, 0, h), (w / 2 * 0.7, d / 2 * 0.7))]
    if cls == "Shelf":
        L = _shelf_dims(size, s.variant)
        tops = L["z_tops"]
        out = []
        for k, z in enumerate(tops):
            mh = (tops[k + 1] - L["t"] - z) if k + 1 < len(tops) else 0.5
            out.append(_region((0, L["back"] / 2, z), (_margin(w / 2 - L["t"]), _margin((d - L["back"]) / 2)), mh))
        return out
    if cls == "GarbageCan":
        t, tb = _can_dims(size)
        return [_region((0, 0, tb), (_margin(0.86 * w / 2 * 0.75, 0.01), _margin(0.86 * d / 2 * 0.75, 0.01)),
                        inside=True)]
    if cls == "CoffeeMachine":
        L = _coffee_dims(size)
        return [_region((0, L["y_spout"], L["z_tray"]), (min(0.06, _margin(w / 2)), min(0.06, (d / 2 - L["y_tower"]) / 2)),
                        L["z_head"] - 0.035 - L["z_tray"])]
    if cls == "Toilet":
        L = _toilet_dims(size)
        return [_region((0, -d / 2 + L["td"] / 2, h), (_margin(L["tank_w"] / 2), _margin(L["td"] / 2, 0.015))),
                _region((0, L["yb"], L["seat_top"]), (0.45 * L["brx"], 0.45 * L["bry"]))]
    if cls == "BathtubBasin":
        L = _tub_dims(size)
        return [_region((0, 0, L["floor"]), (_margin(L["fx"] * 0.95), _margin(L["fy"] * 0.9)), inside=True)]
    if cls in ("TowelHolder", "HandTowelHolder"):
        L = _rack_dims(size, 3 if cls == "TowelHolder" else 2)
        # centred on the rack (not the rails) so a folded towel as deep as the rack clears the wall
        return [_region((0, 0, h), (_margin(w / 2, 0.03), min(0.3 * d, d / 2 - L["r"])), hang=True)]
    if cls == "ToiletPaperHanger":
        L = _tp_dims(size)
        return [_region((0, L["y_rod"], L["arm"]), (0.003, 0.003), h, hang=True)]
    return []


def _movable_regions(cls: str, size, s: _Style) -> list[dict]:
    w, d, h = size
    if cls == "Mug":
        L = _mug_dims(size)
        qx, qy = 0.7 * (L["rx"] - L["t"]), 0.7 * (L["ry"] - L["t"])
        return [_region((L["xc"], 0, L["tb"]), (_margin(qx, 0.01), _margin(qy, 0.01)), inside=True)]
    if cls == "Cup":
        zf = 0.08 * h + 0.008 if s.variant == 1 else 0.008
        q = 0.9 * min(w, d) / 2 * 0.62
        return [_region((0, 0, zf), (_margin(q, 0.01), _margin(q, 0.01)), inside=True)]
    if cls == "Bowl":
        return [_region((0, 0, 0.012), (_margin(0.5 * w / 2, 0.01), _margin(0.5 * d / 2, 0.01)), inside=True)]
    if cls == "Plate":
        q = 0.64 * 0.7  # the flat well (radius 0.64 r), inscribed square
        return [_region((0, 0, 0.55 * h), (_margin(q * w / 2, 0.01), _margin(q * d / 2, 0.01)))]
    if cls == "Pan":
        rx, ry = _body_radii(w, d, 0.08)
        return [_region((-w / 2 + rx, 0, 0.006), (_margin(0.59 * rx, 0.01), _margin(0.59 * ry, 0.01)),
                        inside=True)]
    if cls == "Pot":
        rx, ry = _body_radii(w, d, 0.03)
        return [_region((0, 0, 0.008), (_margin(0.7 * (rx - 0.005)), _margin(0.7 * (ry - 0.005))), inside=True)]
    return []


# ====================================================================== public build API

def _check_size(cls: str, size) -> list[float]:
    try:
        out = [float(x) for x in size]
    except (TypeError, ValueError):
        raise ValueError(f"{cls}: size must be [w, d, h] numbers, got {size!r}") from None
    if len(out) != 3 or not all(math.isfinite(x) and x > 0 for x in out):
        raise ValueError(f"{cls}: size must be three positive finite numbers, got {size!r}")
    return out


def _fit(parts: _Parts, size: list[float]) -> MeshAsset:
    """Scale/translate ``parts`` so the vertex bounding box is exactly ``size`` at the bottom centre."""
    v, f, c = parts.arrays()
    lo, hi = v.min(axis=0), v.max(axis=0)
    scale = np.asarray(size) / np.maximum(hi - lo, 1e-9)
    off = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    v = (v - off) * scale
    boxes = None
    if parts.boxes:
        boxes = tuple((tuple((np.asarray(ctr) - off) * scale), tuple(np.asarray(half) * scale))
                      for ctr, half in parts.boxes)
    return MeshAsset(v, f, c, boxes)


def _raw(cls: str, size, style) -> _Parts:
    """The builder's unfitted parts (for tests: how far the fit has to stretch)."""
    s = _Style(cls, style)
    p = _Parts()
    _BUILDERS[cls](p, size, s)
    return p


def make_mesh(cls: str, size: list[float], style: dict) -> MeshAsset:
    """Build the mesh of a non-articulated class; its bounding box equals ``size``.

    Raises ValueError (naming the class) for unknown/articulated classes or bad input.
    """
    _check_class(cls)
    if cls in ARTICULATED:
        raise ValueError(f"{cls} is articulated: use make_articulated()")
    size = _check_size(cls, size)
    return _fit(_raw(cls, size, style), size)


def articulation(cls: str, size, style) -> dict | None:
    """The joint of an articulated fixture (or None): type, axis, origin (fixture frame), lower, upper.

    Doors hinge about a vertical axis at a front edge and open outward (+y) for
    positive angles; drawers slide along +y. Joint value 0 is closed.
    """
    _check_class(cls)
    if cls not in ARTICULATED:
        return None
    size = _check_size(cls, size)
    j = _ART_BUILDERS[cls](size, _Style(cls, style)).joint
    return {"type": j["type"], "axis": [float(x) for x in j["axis"]],
            "origin": [float(x) for x in j["origin"]], "lower": float(j["lower"]), "upper": float(j["upper"])}


def _exact(parts: _Parts) -> MeshAsset:
    v, f, c = parts.arrays()
    return MeshAsset(v, f, c, tuple(parts.boxes) if parts.boxes else None)


def make_articulated(cls: str, size, style) -> tuple[MeshAsset, MeshAsset]:
    """(carcass in the fixture frame, moving part in the joint frame at joint value 0)."""
    _check_class(cls)
    if cls not in ARTICULATED:
        raise ValueError(f"{cls} is not articulated: use make_mesh()")
    size = _check_size(cls, size)
    a = _ART_BUILDERS[cls](size, _Style(cls, style))
    return _exact(a.carcass), _exact(a.moving)


def receptacle_regions(cls: str, size, style) -> list[dict]:
    """Where things can be put on/in ``cls`` (local frame; drawer regions in the joint frame).

    Each region: center (z = the supporting surface), half_extents [hx, hy]
    (usable area), max_height (free height; 0.5 for open tops), inside (enclosed),
    link ("base" | "moving") and hang (object hangs statically with its bottom
    centre at ``center``).
    """
    _check_class(cls)
    if not CATALOG[cls].receptacle:
        return []
    size = _check_size(cls, size)
    s = _Style(cls, style)
    if cls in ARTICULATED:
        return _ART_BUILDERS[cls](size, s).regions
    return _regions_simple(cls, size, s)


def slice_layout(cls: str, size) -> list[dict]:
    """What slicing ``cls`` makes: [{"cls", "size", "offset", "yaw"}, ...].

    ``offset`` is each piece's bottom centre relative to the whole object's
    bottom centre; ``yaw`` (degrees about z) rotates the piece's mesh (built with
    make_mesh(piece["cls"], piece["size"], parent_style)) about its bottom centre.
    Returns [] for classes that are not sliceable.
    """
    _check_class(cls)
    c = CATALOG[cls]
    if not c.sliceable:
        return []
    w, d, h = _check_size(cls, size)
    sc = c.slices_into
    out: list[dict] = []

    def piece(sz, off, yaw=0.0):
        out.append({"cls": sc, "size": [round(float(x), 5) for x in sz],
                    "offset": [round(float(x), 5) for x in off], "yaw": float(yaw)})

    if cls == "Apple":
        hb = 0.85 * h
        for k, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
            sz = (w / 2, d / 2, hb) if k % 2 == 0 else (d / 2, w / 2, hb)
            piece(sz, (sx * w / 4, sy * d / 4, 0), 90.0 * k)
        return out
    n = {"Bread": int(np.clip(round(w / 0.04), 5, 7)), "Tomato": 4, "Potato": int(np.clip(round(w / 0.025), 4, 5)),
         "Lettuce": 3}[cls]
    t = w / n
    for k in range(n):
        xc = -w / 2 + t * (k + 0.5)
        if cls == "Bread":
            f = 0.9 if k in (0, n - 1) else 1.0
        elif cls == "Lettuce":
            f = 0.85 if k in (0, n - 1) else 1.0
        else:
            f = max(0.55, math.sqrt(max(0.0, 1 - (xc / (w / 2)) ** 2)))
        piece((t, d * f, h * f * (0.9 if cls == "Tomato" else 1.0)), (xc, 0, 0))
    return out


# ====================================================================== OBJ export

def default_cache_dir() -> Path:
    """``$ECL_SIM_CACHE`` or ``~/.cache/ecl_sim/meshes``."""
    env = os.environ.get("ECL_SIM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "ecl_sim" / "meshes"


_CELL = 8  # palette texel block size (pixels), so filtering never blends neighbours


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)


def _palette_png(palette: np.ndarray) -> bytes:
    import cv2

    k = len(palette)
    width = 1 << max(3, int(math.ceil(math.log2(k * _CELL))))
    img = np.zeros((_CELL, width, 3), np.uint8)
    for i, c in enumerate(palette):
        img[:, i * _CELL:(i + 1) * _CELL] = c
    img[:, k * _CELL:] = palette[-1]
    ok, buf = cv2.imencode(".png", img[:, :, ::-1])
    if not ok:
        raise RuntimeError("could not encode palette PNG")
    return buf.tobytes()


def write_obj(asset: MeshAsset, cache_dir: str | Path) -> Path:
    """Write ``<sha>.obj/.mtl/.png`` (content-addressed, atomic) into ``cache_dir``; return the .obj path.

    Colours are a palette texture (one 8x8 block per distinct face colour, a
    single row so a flipped v still hits it); each face's texture coordinates
    point at its block's centre. The .mtl uses ``Kd 1 1 1`` so a later
    ``changeVisualShape(rgbaColor=...)`` tints multiplicatively. Flat normals.
    """
    cache_dir = Path(cache_dir)
    cache_dir.mkdir(parents=True, exist_ok=True)
    sha = asset.digest
    obj = cache_dir / f"{sha}.obj"
    if obj.exists():
        return obj
    palette, inv = np.unique(asset.face_colors, axis=0, return_inverse=True)
    inv = np.asarray(inv).reshape(-1)
    width = 1 << max(3, int(math.ceil(math.log2(len(palette) * _CELL))))
    _atomic_write(cache_dir / f"{sha}.png", _palette_png(palette))
    _atomic_write(cache_dir / f"{sha}.mtl",
                  (f"newmtl palette\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd {sha}.png\n").encode())
    v, f = asset.vertices, asset.faces
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    lines = [f"# ecl_sim.meshes {sha}", f"mtllib {sha}.mtl", "o mesh"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"vt {(i * _CELL + _CELL / 2) / width:.6f} 0.5" for i in range(len(palette))]
    lines += [f"vn {x:.5f} {y:.5f} {z:.5f}" for x, y, z in n]
    lines.append("usemtl palette")
    for i, (a, b, c) in enumerate(f):
        t = inv[i] + 1
        lines.append(f"f {a + 1}/{t}/{i + 1} {b + 1}/{t}/{i + 1} {c + 1}/{t}/{i + 1}")
    _atomic_write(obj, ("\n".join(lines) + "\n").encode())
    return obj
