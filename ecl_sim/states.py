"""Object states, simulated from the physical configuration of the world.

Containment is geometry, not bookkeeping: an object is *in* a receptacle when its
base lies inside one of that receptacle's regions (:func:`ecl_sim.meshes.receptacle_regions`)
placed at the receptacle's current pose — for a drawer, at its current joint
value. The state rules then read that configuration after every action:

* a Microwave that is on with its door closed heats what is inside it;
* a Fridge with its door closed cools what is inside it;
* a Faucet that is on cleans what lies in the nearest SinkBasin;
* a StoveBurner that is on heats the Pan, Pot or Kettle on it and their contents.

States show where a camera can see them (:func:`tint`): dirty things are tinted
brown until cleaned, cooked food is darker, a lit lamp, microwave or burner glows,
and a running faucet shows a water stream (the simulator adds that body).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ecl_sim import meshes
from ecl_sim.catalog import CATALOG, FOOD, SLICES

OPEN_THRESHOLD = 0.05  # joint value above which a door or drawer counts as open
_COOKABLE = set(FOOD) | set(SLICES)


@dataclass
class ThingState:
    """Mutable per-thing state the simulator keeps (what ALFRED's metadata holds)."""

    cls: str
    hot: bool = False
    cold: bool = False
    clean: bool = False
    dirty: bool = False
    on: bool = False
    sliced: bool = False
    slice_of: str | None = None
    held: bool = False
    parent: str | None = None


@dataclass(frozen=True)
class Region:
    """A receptacle region in the world: a box above a supporting surface."""

    holder: str
    center: tuple[float, float, float]  # world; z = surface height
    yaw: float  # degrees
    half: tuple[float, float]
    height: float
    hang: bool = False

    def contains(self, point: np.ndarray, tol: float = 0.02) -> bool:
        dx, dy = point[0] - self.center[0], point[1] - self.center[1]
        c, s = math.cos(math.radians(-self.yaw)), math.sin(math.radians(-self.yaw))
        lx, ly = c * dx - s * dy, s * dx + c * dy
        dz = point[2] - self.center[2]
        if self.hang:
            return abs(lx) <= self.half[0] + 0.05 and abs(ly) <= 0.1 and abs(dz) <= 0.1
        return (abs(lx) <= self.half[0] + tol and abs(ly) <= self.half[1] + tol
                and -0.03 <= dz <= self.height)


@dataclass
class RegionCache:
    """Local receptacle regions of every thing, computed once per scene."""

    local: dict[str, list[dict]] = field(default_factory=dict)

    def of(self, thing) -> list[dict]:
        if thing.id not in self.local:
            self.local[thing.id] = meshes.receptacle_regions(thing.cls, thing.size, thing.style)
        return self.local[thing.id]


def world_regions(thing, pos, yaw: float, joint_value: float, local: list[dict]) -> list[Region]:
    """Regions of one receptacle at its current pose (and joint value, for drawers)."""
    out = []
    for r in local:
        cx, cy, cz = r["center"]
        if r.get("link") == "moving":
            ox, oy, oz = thing.joint["origin"]
            ax = thing.joint["axis"]
            q = joint_value if thing.joint["type"] == "prismatic" else 0.0
            cx, cy, cz = cx + ox + q * ax[0], cy + oy + q * ax[1], cz + oz + q * ax[2]
        c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        wx, wy = pos[0] + c * cx - s * cy, pos[1] + s * cx + c * cy
        out.append(Region(holder=thing.id, center=(wx, wy, pos[2] + cz), yaw=yaw,
                          half=tuple(r["half_extents"]), height=float(r["max_height"]),
                          hang=bool(r.get("hang"))))
    return out


def container_of(point: np.ndarray, regions: list[Region], exclude: str) -> str | None:
    """The receptacle whose region holds ``point``: the highest surface wins."""
    best, best_z = None, -1e9
    for r in regions:
        if r.holder != exclude and r.contains(point) and r.center[2] > best_z:
            best, best_z = r.holder, r.center[2]
    return best


def contents(states: dict[str, ThingState], holder: str, deep: bool = True) -> list[str]:
    """Ids of the objects in ``holder`` (and, if deep, in what those hold)."""
    direct = [i for i, s in states.items() if s.parent == holder and not s.sliced]
    if not deep:
        return direct
    out = list(direct)
    for i in direct:
        out.extend(contents(states, i, deep=True))
    return out


def _heat(states, ids) -> None:
    for i in ids:
        s = states[i]
        if CATALOG[s.cls].heatable or CATALOG[s.cls].kind == "slice":
            s.hot, s.cold = True, False


def _cool(states, ids) -> None:
    for i in ids:
        s = states[i]
        if CATALOG[s.cls].coolable or CATALOG[s.cls].kind == "slice":
            s.cold, s.hot = True, False


def _clean(states, ids) -> None:
    for i in ids:
        s = states[i]
        s.dirty = False
        if CATALOG[s.cls].cleanable:
            s.clean = True


def apply_rules(states: dict[str, ThingState], is_open, faucet_basin: dict[str, str]) -> None:
    """Apply the heat / cool / clean rules to the current configuration.

    ``is_open(fixture_id) -> bool``; ``faucet_basin`` maps each Faucet to its SinkBasin.
    """
    for fid, s in states.items():
        if s.cls == "Microwave" and s.on and not is_open(fid):
            _heat(states, contents(states, fid))
        elif s.cls == "Fridge" and not is_open(fid):
            _cool(states, contents(states, fid))
        elif s.cls == "Faucet" and s.on and fid in faucet_basin:
            _clean(states, contents(states, faucet_basin[fid]))
        elif s.cls == "StoveBurner" and s.on:
            for i in contents(states, fid, deep=False):
                if states[i].cls in ("Pan", "Pot", "Kettle"):
                    states[i].hot, states[i].cold = True, False  # cookware heats up itself
                    _heat(states, contents(states, i))


DIRTY_TINT = (0.62, 0.5, 0.36)
COOKED_TINT = (0.58, 0.42, 0.3)
GLOW = {"DeskLamp": (1.0, 1.0, 0.8), "FloorLamp": (1.0, 1.0, 0.8),
        "Microwave": (1.0, 0.88, 0.5), "StoveBurner": (1.0, 0.4, 0.25),
        "CoffeeMachine": (1.0, 0.9, 0.75), "Toaster": (1.0, 0.75, 0.55)}
OFF = {"DeskLamp": (0.6, 0.6, 0.6), "FloorLamp": (0.6, 0.6, 0.6)}


def tint(s: ThingState) -> tuple[float, float, float]:
    """The colour multiplier that shows a thing's state."""
    if s.dirty:
        return DIRTY_TINT
    if s.hot and s.cls in _COOKABLE:
        return COOKED_TINT
    if CATALOG[s.cls].toggleable and s.cls in GLOW:
        return GLOW[s.cls] if s.on else OFF.get(s.cls, (1.0, 1.0, 1.0))
    return (1.0, 1.0, 1.0)
