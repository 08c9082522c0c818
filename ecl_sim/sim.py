"""The simulator core: one agent acting in one built scene.

:class:`Simulator` owns the PyBullet world of a :class:`~ecl_sim.spec.SceneSpec`,
the agent's pose and what it holds, and the per-thing states. ``act`` executes
one ALFRED action and returns an :class:`ActionResult`; a failed action names
its reason and changes nothing (risky edits run under a PyBullet state snapshot
and are rolled back). ``observe`` renders RGB, metric depth and instance ids.

Instance ids are small stable integers: 1..N in spec order (fixtures, then
objects), then slices in the order they are made; 0 is the room shell. The
table ``instance_ids`` maps them back to scene ids. Gymnasium's API is layered
on top in :mod:`ecl_sim.env`.

The class is in three modules: this one (loading, observing, privileged state,
navigation, targets, holding), :mod:`ecl_sim.sim_placement` (putting, visibility) and
:mod:`ecl_sim.sim_state_changes` (opening, toggling, slicing, containment and tints);
its plain data is in :mod:`ecl_sim.sim_types` (re-exported here).
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from ecl_sim.actions import (HORIZON_MAX, HORIZON_MIN, INTERACT_DISTANCE, LOOK_STEP, MOVE_STEP,
                             NAVIGATION, ROTATE_STEP, ActionError, action_name)
from ecl_sim.builder import Builder, World, object_mass
from ecl_sim.camera import HAND_OFFSET, Renderer
from ecl_sim.catalog import CATALOG
from ecl_sim.geometry import point_rect_distance
from ecl_sim.navgrid import AGENT_HEIGHT, AGENT_RADIUS, NavGrid, navgrid_of
from ecl_sim.sim_placement import Placement
from ecl_sim.sim_state_changes import WATER_RGBA, StateChanges  # noqa: F401
from ecl_sim.sim_types import (PUT_SETTLE_STEPS, ActionResult, AgentState,  # noqa: F401
                               Observation, rot_z)
from ecl_sim.spec import FixtureSpec, ObjectSpec, SceneSpec
from ecl_sim.states import OPEN_THRESHOLD, RegionCache, ThingState, apply_rules, contents


class Simulator(Placement, StateChanges):
    """One agent acting in one built scene (see the module docstring); putting and
    visibility come from :class:`~ecl_sim.sim_placement.Placement`, opening, toggling,
    slicing and derived state from :class:`~ecl_sim.sim_state_changes.StateChanges`."""

    def __init__(self, width: int = 300, height: int = 300, egl: bool = False,
                 cache_dir=None):
        self.width, self.height = width, height
        self.builder = Builder(cache_dir=cache_dir)
        self.renderer = Renderer(self.builder.client, egl=egl)
        self.world: World | None = None

    def close(self) -> None:
        self.builder.close()

    # --- loading ------------------------------------------------------------------------
    def load(self, spec: SceneSpec) -> None:
        self.spec = spec
        self.world = self.builder.build(spec)
        self.grid: NavGrid = navgrid_of(spec)
        a = spec.agent_start
        self.agent = AgentState(a.x, a.y, a.yaw % 360, a.horizon)
        self.held: str | None = None
        self._held_offset: list[tuple[str, np.ndarray, float]] = []
        self._thing_spec = {t.id: t for t in spec.things()}
        self.states = {t.id: ThingState(cls=t.cls, dirty=bool(getattr(t, "states", {}).get("dirty")))
                       for t in spec.things()}
        self.instance_ids: list[str | None] = [None] + [t.id for t in spec.things()]
        self._regions = RegionCache()
        self._water: dict[str, int] = {}
        self._faucet_basin = self._pair_faucets()
        self._slice_count = 0
        self._rebuild_lut()
        self._update_containment()
        for thing_id in self.states:
            self._apply_tint(thing_id)

    def _pair_faucets(self) -> dict[str, str]:
        basins = [f for f in self.spec.fixtures if f.cls == "SinkBasin"]
        out = {}
        for f in self.spec.fixtures:
            if f.cls == "Faucet" and basins:
                nearest = min(basins, key=lambda b: math.hypot(b.pose.x - f.pose.x,
                                                               b.pose.y - f.pose.y))
                out[f.id] = nearest.id
        return out

    def _rebuild_lut(self) -> None:
        bodies = self.world.bodies
        size = max([*bodies.values(), *self._water.values(), 0]) + 2
        lut = np.zeros(size, dtype=np.int32)
        for idx, thing_id in enumerate(self.instance_ids):
            if thing_id is not None and thing_id in bodies:
                lut[bodies[thing_id]] = idx
        for faucet, body in self._water.items():
            lut[body] = self.instance_ids.index(faucet)
        self._lut = lut

    # --- observation --------------------------------------------------------------------
    def observe(self) -> Observation:
        rgb, depth, seg = self.renderer.render(self.agent.camera(), self.width, self.height)
        self._last_instance = self._instances(seg).astype(np.int32)
        self._last_depth = depth
        return Observation(rgb=rgb, depth=depth, instance=self._last_instance)

    @property
    def last_view(self) -> tuple[np.ndarray, np.ndarray]:
        """(instance ids, depth) of the last observation, as :meth:`sees_point` takes a view."""
        return self._last_instance, self._last_depth

    def instance_mask(self, thing_id: str) -> np.ndarray:
        """Where ``thing_id`` shows in the last observation (bool [H, W])."""
        return self._last_instance == self.instance_ids.index(thing_id)

    # --- privileged state ---------------------------------------------------------------
    def spec_of(self, thing_id: str) -> FixtureSpec | ObjectSpec:
        """The spec of a fixture or object, or of a slice made since the load."""
        return self._thing_spec[thing_id]

    def faucets_of(self, basin: str) -> list[str]:
        """The faucets that fill ``basin`` (each faucet fills its nearest sink basin)."""
        return [f for f, b in self._faucet_basin.items() if b == basin]

    def is_open(self, fixture_id: str) -> bool:
        t = self._thing_spec[fixture_id]
        return t.joint is not None and self.world.joint(fixture_id) > OPEN_THRESHOLD

    def snapshot(self) -> dict:
        """The world state as plain data (the schema :mod:`ecl_sim.tasks` reads)."""
        objects = {}
        for i, s in self.states.items():
            objects[i] = {"cls": s.cls, "parent": s.parent, "held": s.held, "sliced": s.sliced,
                          "slice_of": s.slice_of, "hot": s.hot, "cold": s.cold,
                          "clean": s.clean, "dirty": s.dirty, "on": s.on,
                          "open": self.is_open(i) if CATALOG[s.cls].openable else False}
        return {"objects": objects, "held": self.held}

    def agent_pose(self) -> dict:
        a = self.agent
        return {"x": a.x, "y": a.y, "yaw": a.yaw, "horizon": a.horizon}

    def object_pose(self, thing_id: str) -> tuple[np.ndarray, float]:
        pos, orn = p.getBasePositionAndOrientation(self.world.body(thing_id),
                                                   physicsClientId=self.world.client)
        return np.array(pos), math.degrees(p.getEulerFromQuaternion(orn)[2])

    # --- acting -------------------------------------------------------------------------
    def act(self, action, mask: np.ndarray | None = None,
            object_id: str | None = None) -> ActionResult:
        name = action_name(action)
        if name in NAVIGATION:
            return getattr(self, f"_{name}")()
        if name == "Stop":
            return ActionResult(name, True)
        target, error = self._resolve_target(name, mask, object_id)
        if error:
            return ActionResult(name, False, error, target)
        result = getattr(self, f"_{name}")(target)
        if result.success:
            self._update_containment()
            apply_rules(self.states, self.is_open, self._faucet_basin)
            for thing_id in self.states:
                self._apply_tint(thing_id)
        return result

    # navigation
    def _MoveAhead(self) -> ActionResult:
        a = self.agent
        nx = round(a.x + MOVE_STEP * math.cos(math.radians(a.yaw)), 4)
        ny = round(a.y + MOVE_STEP * math.sin(math.radians(a.yaw)), 4)
        if not self.grid.is_free(nx, ny) or self.door_blocks(nx, ny):
            return ActionResult("MoveAhead", False, "blocked")
        a.x, a.y = nx, ny
        self._carry_held()
        return ActionResult("MoveAhead", True)

    def door_rects(self) -> list[tuple[float, float, float, float]]:
        """Floor rectangles, grown by the agent's radius, of open doors and drawers low
        enough to stop the agent's body."""
        rects = []
        for f in self.spec.fixtures:
            if f.joint is None or not self.is_open(f.id):
                continue
            lo, hi = p.getAABB(self.world.body(f.id), 0, physicsClientId=self.world.client)
            if lo[2] < AGENT_HEIGHT:
                r = AGENT_RADIUS
                rects.append((lo[0] - r, lo[1] - r, hi[0] + r, hi[1] + r))
        return rects

    def door_blocks(self, x: float, y: float, rects=None) -> bool:
        """Do open doors and drawers stop the agent's body at (x, y)? ``rects``: those of
        :meth:`door_rects`, when the caller tests many points."""
        rects = self.door_rects() if rects is None else rects
        return any(x0 < x < x1 and y0 < y < y1 for x0, y0, x1, y1 in rects)

    def _rotate(self, name: str, delta: float) -> ActionResult:
        self.agent.yaw = (self.agent.yaw + delta) % 360
        self._carry_held()
        return ActionResult(name, True)

    def _RotateLeft(self) -> ActionResult:
        return self._rotate("RotateLeft", ROTATE_STEP)

    def _RotateRight(self) -> ActionResult:
        return self._rotate("RotateRight", -ROTATE_STEP)

    def _look(self, name: str, delta: float) -> ActionResult:
        h = self.agent.horizon + delta
        if h < HORIZON_MIN - 1e-6 or h > HORIZON_MAX + 1e-6:
            return ActionResult(name, False, "horizon limit")
        self.agent.horizon = h
        self._carry_held()
        return ActionResult(name, True)

    def _LookUp(self) -> ActionResult:
        return self._look("LookUp", -LOOK_STEP)

    def _LookDown(self) -> ActionResult:
        return self._look("LookDown", LOOK_STEP)

    # --- targets ------------------------------------------------------------------------
    def distance_to(self, thing_id: str) -> float:
        lo, hi = self.world.aabb(thing_id)
        cam = self.agent.camera().position
        return point_rect_distance(cam[0], cam[1], cam[2], lo, hi)

    def _visible_ids(self) -> dict[str, int]:
        """Scene id -> pixel count in the last observation."""
        if not hasattr(self, "_last_instance"):
            self.observe()
        ids, counts = np.unique(self._last_instance, return_counts=True)
        return {self.instance_ids[i]: int(c) for i, c in zip(ids, counts) if i > 0}

    def _resolve_target(self, name: str, mask, object_id) -> tuple[str | None, str | None]:
        if object_id is not None:
            if object_id not in self.states or self.states[object_id].sliced:
                return None, f"unknown object {object_id!r}"
            if object_id not in self._visible_ids():
                return object_id, "not visible"
            if self.distance_to(object_id) > INTERACT_DISTANCE:
                return object_id, "too far"
            return object_id, None
        if mask is None:
            return None, "no target: give a mask or an object id"
        mask = np.asarray(mask)
        if mask.shape != (self.height, self.width):
            raise ActionError(f"mask shape {mask.shape} does not match the image "
                              f"({self.height}, {self.width})")
        mask = mask.astype(bool)
        if not mask.any():
            return None, "empty mask"
        if not hasattr(self, "_last_instance"):
            self.observe()
        seen_far = None
        for idx, _ in rank_by_iou(self._last_instance, mask):
            thing = self.instance_ids[idx]
            if thing == self.held:
                continue
            if self.distance_to(thing) <= INTERACT_DISTANCE:
                return thing, None
            seen_far = seen_far or thing
        if seen_far:
            return seen_far, "too far"
        return None, "no object under mask"

    # --- holding ------------------------------------------------------------------------
    def _hand_point(self) -> np.ndarray:
        cam = self.agent.camera()
        fwd, up = cam.forward(), cam.up()
        right = np.cross(fwd, up)
        f, d, r = HAND_OFFSET
        return cam.position + f * fwd + d * up + r * right

    def _carry_held(self) -> None:
        if self.held is None:
            return
        c = self.world.client
        anchor = self._hand_point()
        for thing_id, offset, dyaw in self._held_offset:
            yaw = self.agent.yaw + dyaw
            rot = rot_z(self.agent.yaw)
            pos = anchor + rot @ offset
            p.resetBasePositionAndOrientation(self.world.body(thing_id), pos.tolist(),
                                              p.getQuaternionFromEuler([0, 0, math.radians(yaw)]),
                                              physicsClientId=c)

    def _set_physical(self, thing_id: str, dynamic: bool) -> None:
        """Held things neither collide nor fall; released ones become dynamic again."""
        c = self.world.client
        b = self.world.body(thing_id)
        if dynamic:
            p.changeDynamics(b, -1, mass=object_mass(self._thing_spec[thing_id]), physicsClientId=c)
            p.setCollisionFilterGroupMask(b, -1, 1, 0xFFFF, physicsClientId=c)
            p.resetBaseVelocity(b, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        else:
            p.changeDynamics(b, -1, mass=0.0, physicsClientId=c)
            p.setCollisionFilterGroupMask(b, -1, 0, 0, physicsClientId=c)

    def _PickupObject(self, target: str) -> ActionResult:
        cls = CATALOG[self.states[target].cls]
        if not cls.pickupable:
            return ActionResult("PickupObject", False, "not pickupable", target)
        if self.held is not None:
            return ActionResult("PickupObject", False, "hands full", target)
        parent = self.states[target].parent
        if parent is not None and CATALOG[self.states[parent].cls].openable \
                and not self.is_open(parent):
            return ActionResult("PickupObject", False, "receptacle closed", target)
        riders = [target, *contents(self.states, target)]
        base, _ = self.object_pose(target)
        rot_inv = rot_z(-self.agent.yaw)
        self._held_offset = []
        for thing_id in riders:
            pos, yaw = self.object_pose(thing_id)
            lift = pos - base + np.array([0, 0, -self._thing_spec[target].size[2] / 2])
            self._held_offset.append((thing_id, rot_inv @ lift, yaw - self.agent.yaw))
            self._set_physical(thing_id, dynamic=False)
        self.held = target
        for thing_id in riders:
            self.states[thing_id].held = thing_id == target
        self.states[target].parent = None
        self._carry_held()
        return ActionResult("PickupObject", True, target=target)


def rank_by_iou(instance: np.ndarray, mask: np.ndarray) -> list[tuple[int, float]]:
    """ALFRED's interaction rule, its ranking half: the instances under ``mask`` (ids of
    the ``instance`` frame, the room shell 0 left out) with their IoU against the mask,
    best first (ties: the lower id). The caller keeps the first that is interactable --
    not held, within :data:`~ecl_sim.actions.INTERACT_DISTANCE` -- as ALFRED's
    ``va_interact`` keeps the first visible one. Ranking by IoU, not by pixels under the
    mask, means a mask that bleeds from a small object onto the counter beneath picks
    the small object."""
    ids, inter = np.unique(instance[mask], return_counts=True)
    areas = np.bincount(instance.ravel(), minlength=int(ids.max()) + 1)
    n_mask = int(mask.sum())
    ranked = [(int(i), float(c) / float(areas[i] + n_mask - c))
              for i, c in zip(ids, inter) if i > 0]
    return sorted(ranked, key=lambda t: (-t[1], t[0]))
