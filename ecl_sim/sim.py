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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from ecl_sim import meshes
from ecl_sim.actions import (HORIZON_MAX, HORIZON_MIN, INTERACT_DISTANCE, LOOK_STEP, MOVE_STEP,
                             NAVIGATION, ROTATE_STEP, ActionError, action_name)
from ecl_sim.builder import Builder, World, object_mass, settle_world
from ecl_sim.camera import HAND_OFFSET, CameraPose, Renderer, camera_to_world, intrinsics
from ecl_sim.catalog import CATALOG, KNIVES
from ecl_sim.fit import OVERHANG, footprint_at, free_spots, room_for, spot_distance
from ecl_sim.geometry import point_rect_distance
from ecl_sim.navgrid import AGENT_HEIGHT, AGENT_RADIUS, NavGrid, navgrid_of
from ecl_sim.spec import FixtureSpec, ObjectSpec, Pose, SceneSpec
from ecl_sim.states import (OPEN_THRESHOLD, RegionCache, ThingState, apply_rules, container_of,
                            contents, tint, world_regions)

PUT_SETTLE_STEPS = 60
WATER_RGBA = [0.35, 0.6, 0.95, 1.0]


@dataclass
class ActionResult:
    action: str
    success: bool
    error: str | None = None  # the failure reason, e.g. "blocked", "too far"
    target: str | None = None  # scene id of the interaction target


@dataclass
class Observation:
    rgb: np.ndarray  # [H, W, 3] uint8
    depth: np.ndarray  # [H, W] float32 metres (z-depth)
    instance: np.ndarray  # [H, W] int32 instance ids, 0 = room shell / nothing


@dataclass
class AgentState:
    x: float
    y: float
    yaw: float
    horizon: float

    def camera(self) -> CameraPose:
        return CameraPose(self.x, self.y, self.yaw, self.horizon)


class Simulator:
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
            rot = _rot_z(self.agent.yaw)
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
        rot_inv = _rot_z(-self.agent.yaw)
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

    # --- putting ------------------------------------------------------------------------
    def _PutObject(self, target: str) -> ActionResult:
        if self.held is None:
            return ActionResult("PutObject", False, "hands empty", target)
        held_cls = self.states[self.held].cls
        tcls = CATALOG[self.states[target].cls]
        if not tcls.receptacle:
            return ActionResult("PutObject", False, "not a receptacle", target)
        if held_cls not in tcls.accepts:
            return ActionResult("PutObject", False, f"{tcls.name} does not accept {held_cls}",
                                target)
        if tcls.openable and not self.is_open(target):
            return ActionResult("PutObject", False, "receptacle closed", target)
        c = self.world.client
        state_id = p.saveState(physicsClientId=c)
        try:
            for pose in self._put_candidates(target):
                if self._try_put(target, pose):
                    self._release()
                    return ActionResult("PutObject", True, target=target)
                p.restoreState(state_id, physicsClientId=c)
                self._carry_held()
        finally:
            p.removeState(state_id, physicsClientId=c)
        self._carry_held()
        return ActionResult("PutObject", False, "receptacle full", target)

    def _release(self) -> None:
        for thing_id, _, _ in self._held_offset:
            self.states[thing_id].held = False
        self.held = None
        self._held_offset = []

    def _regions_of(self, thing_id: str):
        t = self._thing_spec[thing_id]
        pos, yaw = self.object_pose(thing_id)
        q = self.world.joint(thing_id) if getattr(t, "joint", None) else 0.0
        return world_regions(t, pos, yaw, q, self._regions.of(t))

    def _obstacles(self, exclude: set[str]):
        """Footprints and height ranges of every body but ``exclude`` (for free-spot search)."""
        c = self.world.client
        out = []
        bodies = [(t, b) for t, b in self.world.bodies.items() if t not in exclude]
        bodies += [(name, b) for name, b in self.world.structure.items()
                   if name.startswith("Wall")]
        for _, b in bodies:
            for link in range(-1, p.getNumJoints(b, physicsClientId=c)):
                lo, hi = p.getAABB(b, link, physicsClientId=c)
                out.append(((lo[0], lo[1], hi[0], hi[1]), lo[2], hi[2]))
        return out

    def held_size(self) -> list[float]:
        """The held object's box; a movable receptacle with contents: its loaded height."""
        size = list(self._thing_spec[self.held].size)
        if len(self._held_offset) > 1:
            lo, hi = self._held_bounds()
            size[2] = float(hi[2] - lo[2])
        return size

    def has_room(self, target: str, sizes, exclude=()) -> bool:
        """Could objects of ``sizes`` (one or two) be put in ``target`` together now
        (ignoring the things in ``exclude`` and what the agent holds)?"""
        riders = {t for t, _, _ in self._held_offset}
        obstacles = self._obstacles(riders | {target} | set(exclude))
        return room_for(self._regions_of(target), sizes, obstacles,
                        overhang=self.states[target].cls in OVERHANG)

    def put_spots(self, target: str, size=None, exclude=()) -> list:
        """Free spots in ``target`` for the held object (and what rides on it), or for an
        object of ``size`` (ignoring the things in ``exclude``): (pos, yaw), best first."""
        return [(pos, yaw) for _, pos, yaw, _ in self._ranked_spots(target, size, exclude)]

    def _ranked_spots(self, target: str, size=None, exclude=()) -> list:
        """(awkward, pos, yaw, region) of the free spots, best first (see
        :meth:`put_spots`)."""
        riders = {t for t, _, _ in self._held_offset}
        size = self.held_size() if size is None else size
        obstacles = self._obstacles(riders | {target} | set(exclude))
        cam = self.agent.camera().position
        spots = []
        for r in self._regions_of(target):
            for x, y, yaw in free_spots(r, size, obstacles,
                                        overhang=self.states[target].cls in OVERHANG):
                pos = (x, y, r.center[2] + 0.003)
                # Prefer spots the agent sees and could reach again from where it stands:
                # the spot, or at least the top of the object put there, is in view (in a
                # deep basin the near side hides behind the rim).
                # Reach is measured as interactions measure it: to the nearest point of
                # the object's box (the top of one standing at a bin's bottom).
                top = (x, y, pos[2] + 0.8 * float(size[2]))
                awkward = (not (self.sees_point(target, pos) or self._unoccluded(top))
                           or spot_distance(cam, pos, yaw, size) > INTERACT_DISTANCE)
                # Awkward spots: the region's middle first (the most likely to come into
                # view from elsewhere; the near side of a deep basin hides behind its rim).
                rank = (math.hypot(x - r.center[0], y - r.center[1]) if awkward
                        else math.hypot(x - cam[0], y - cam[1]))
                spots.append((awkward, rank, pos, yaw, r))
        spots.sort(key=lambda c: (c[0], c[1], c[3]))
        return [(awkward, pos, yaw, r) for awkward, _, pos, yaw, r in spots]

    def _put_candidates(self, target: str, limit: int = 12) -> list:
        """The spots PutObject tries: :meth:`put_spots`' order, except that among equally
        good spots (both seen and in reach, or both not) those that leave room for one
        more thing like the held one (the smallest other of its class) come first.
        Nobody puts the first of two mugs in the middle of a small basin."""
        ranked = self._ranked_spots(target)
        size, like = self.held_size(), self._like_held()
        regions = self._regions_of(target)
        obstacles = self._obstacles({t for t, _, _ in self._held_offset} | {target})
        overhang = self.states[target].cls in OVERHANG
        out = []
        for group in ([s for s in ranked if not s[0]], [s for s in ranked if s[0]]):
            roomy, tight = [], []
            for _, pos, yaw, _ in group:
                if len(out) + len(roomy) >= limit:
                    break
                taken = (footprint_at(pos[0], pos[1], yaw, size), pos[2], pos[2] + size[2])
                fits = room_for(regions, [like], [*obstacles, taken], overhang=overhang)
                (roomy if fits else tight).append((pos, yaw))
            out += roomy + tight
        return out[:limit]

    def _like_held(self) -> list[float]:
        """The size of the smallest other thing of the held one's class (its own if none)."""
        cls = self.states[self.held].cls
        others = [list(self._thing_spec[i].size) for i, s in self.states.items()
                  if s.cls == cls and i != self.held and not s.sliced]
        return min(others, key=lambda z: (z[0] * z[1], z), default=self.held_size())

    def sees_point(self, thing_id: str, point, pose: CameraPose | None = None,
                    view: tuple | None = None) -> bool:
        """Is ``point``, on ``thing_id``'s surface, itself in view (not hidden behind another
        part of it)? ``view`` = (instance, depth) seen from ``pose``; default: the last
        observation."""
        if view is None:
            if not hasattr(self, "_last_instance"):
                return False
            pose, view = self.agent.camera(), (self._last_instance, self._last_depth)
        instance, depth = view
        px = self._project(point, pose)
        if px is None:
            return False
        u, v, z = px
        return (instance[v, u] == self.instance_ids.index(thing_id)
                and abs(float(depth[v, u]) - z) < 0.03)

    def _unoccluded(self, point) -> bool:
        """Is ``point`` in the last observation's view with nothing in front of it?"""
        if not hasattr(self, "_last_depth"):
            return False
        px = self._project(point, self.agent.camera())
        return px is not None and float(self._last_depth[px[1], px[0]]) > px[2] - 0.01

    def _project(self, point, pose: CameraPose) -> tuple[int, int, float] | None:
        """(u, v, z-depth) of a world point in the image from ``pose``; None off-image."""
        T = camera_to_world(pose)
        pc = T[:3, :3].T @ (np.asarray(point) - T[:3, 3])
        if pc[2] <= 0.05:
            return None
        K = intrinsics(self.width, self.height)
        u, v = int(K[0, 0] * pc[0] / pc[2] + K[0, 2]), int(K[1, 1] * pc[1] / pc[2] + K[1, 2])
        if not (0 <= u < self.width and 0 <= v < self.height):
            return None
        return u, v, float(pc[2])

    def in_image(self, points, pose: CameraPose) -> np.ndarray:
        """Which world points project into the image from ``pose`` (bool per point; the
        vectorised test of :meth:`_project`)."""
        T = camera_to_world(pose)
        pc = (np.asarray(points, dtype=float).reshape(-1, 3) - T[:3, 3]) @ T[:3, :3]
        K = intrinsics(self.width, self.height)
        z = np.where(pc[:, 2] > 0.05, pc[:, 2], np.inf)
        u = np.trunc(K[0, 0] * pc[:, 0] / z + K[0, 2])
        v = np.trunc(K[1, 1] * pc[:, 1] / z + K[1, 2])
        return (pc[:, 2] > 0.05) & (u >= 0) & (u < self.width) & (v >= 0) & (v < self.height)

    def view_from(self, pose: CameraPose) -> tuple[np.ndarray, np.ndarray]:
        """(instance ids, depth) seen from ``pose``: a privileged what-if render."""
        _, depth, seg = self.renderer.render(pose, self.width, self.height)
        return self._instances(seg), depth

    def _held_bounds(self):
        c = self.world.client
        boxes = [p.getAABB(self.world.body(t), -1, physicsClientId=c) for t, _, _ in self._held_offset]
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    def _try_put(self, target: str, pose) -> bool:
        (x, y, z), yaw = pose
        c = self.world.client
        b = self.world.body(self.held)
        quat = p.getQuaternionFromEuler([0, 0, math.radians(yaw)])
        p.resetBasePositionAndOrientation(b, [x, y, z], quat, physicsClientId=c)
        riders = self._held_offset
        # Offsets are in the agent's frame; the held thing turns from its carried yaw to
        # ``yaw``, and what rides on it turns with it.
        base_offset, base_dyaw = riders[0][1], riders[0][2]
        for thing_id, offset, dyaw in riders[1:]:
            rel = _rot_z(yaw - base_dyaw) @ (offset - base_offset)
            q = p.getQuaternionFromEuler([0, 0, math.radians(yaw + dyaw - base_dyaw)])
            p.resetBasePositionAndOrientation(self.world.body(thing_id),
                                              [x + rel[0], y + rel[1], z + rel[2]],
                                              q, physicsClientId=c)
        if self._overlaps_others(self.held, target):
            return False
        static_hold = self.states[target].cls in ("TowelHolder", "HandTowelHolder",
                                                  "ToiletPaperHanger")
        for thing_id, _, _ in riders:
            if not static_hold or thing_id != self.held:
                self._set_physical(thing_id, dynamic=True)
        if static_hold:
            p.setCollisionFilterGroupMask(b, -1, 2, 0xFFFF, physicsClientId=c)
        settle_world(self.world, PUT_SETTLE_STEPS)
        regions = self._regions_of(target)
        pos, _ = self.object_pose(self.held)
        return container_of(pos, regions, exclude=self.held) == target

    def _visible_pixels(self, thing_id: str, pose: CameraPose | None = None) -> int:
        """Pixels of ``thing_id`` in a fresh render from ``pose`` (default: the agent's)."""
        inst, _ = self.view_from(pose or self.agent.camera())
        return int((inst == self.instance_ids.index(thing_id)).sum())

    def _instances(self, seg: np.ndarray) -> np.ndarray:
        """PyBullet segmentation (body ids) -> instance ids."""
        seg = np.where(seg < 0, 0, seg & ((1 << 24) - 1))
        return self._lut[np.clip(seg, 0, len(self._lut) - 1)]

    def _overlaps_others(self, thing_id: str, target: str) -> bool:
        c = self.world.client
        lo, hi = p.getAABB(self.world.body(thing_id), -1, physicsClientId=c)
        shrink = 0.004
        lo = [lo[0] + shrink, lo[1] + shrink, lo[2] + 0.006]
        hi = [hi[0] - shrink, hi[1] - shrink, hi[2] - shrink]
        riders = {t for t, _, _ in self._held_offset}
        target_body = self.world.body(target)
        for body, link in p.getOverlappingObjects(lo, hi, physicsClientId=c) or []:
            other = self.world.things.get(body)
            if body == target_body or other in riders:
                continue
            if other is None and body not in self.world.structure.values():
                continue
            # Broad-phase AABBs overlap; confirm with an exact distance query.
            if p.getClosestPoints(self.world.body(thing_id), body, 0.0, physicsClientId=c):
                return True
        return False

    # --- articulation -------------------------------------------------------------------
    def _set_open(self, name: str, target: str, open_: bool) -> ActionResult:
        t = self._thing_spec[target]
        if not CATALOG[t.cls].openable:
            return ActionResult(name, False, "not openable", target)
        if self.is_open(target) == open_:
            return ActionResult(name, False, "already open" if open_ else "already closed",
                                target)
        value = float(t.joint["upper"]) if open_ else 0.0
        before = self.world.joint(target)
        riders = contents(self.states, target) if t.joint["type"] == "prismatic" else []
        self.world.set_joint(target, value)
        if riders:
            shift = (value - before) * np.array(t.joint["axis"], dtype=float)
            world_shift = _rot_z(t.pose.yaw) @ shift
            for thing_id in riders:
                pos, yaw = self.object_pose(thing_id)
                p.resetBasePositionAndOrientation(
                    self.world.body(thing_id), (pos + world_shift).tolist(),
                    p.getQuaternionFromEuler([0, 0, math.radians(yaw)]),
                    physicsClientId=self.world.client)
        return ActionResult(name, True, target=target)

    def _OpenObject(self, target: str) -> ActionResult:
        return self._set_open("OpenObject", target, True)

    def _CloseObject(self, target: str) -> ActionResult:
        return self._set_open("CloseObject", target, False)

    # --- toggling -----------------------------------------------------------------------
    def _toggle(self, name: str, target: str, on: bool) -> ActionResult:
        s = self.states[target]
        if not CATALOG[s.cls].toggleable:
            return ActionResult(name, False, "not toggleable", target)
        if s.on == on:
            return ActionResult(name, False, "already on" if on else "already off", target)
        s.on = on
        if s.cls == "Faucet":
            self._set_water(target, on)
        return ActionResult(name, True, target=target)

    def _ToggleObjectOn(self, target: str) -> ActionResult:
        return self._toggle("ToggleObjectOn", target, True)

    def _ToggleObjectOff(self, target: str) -> ActionResult:
        return self._toggle("ToggleObjectOff", target, False)

    def _set_water(self, faucet: str, on: bool) -> None:
        """A running faucet shows a stream of water down into its basin."""
        c = self.world.client
        if not on:
            body = self._water.pop(faucet, None)
            if body is not None:
                p.removeBody(body, physicsClientId=c)
            return
        f = self._thing_spec[faucet]
        basin = self._thing_spec.get(self._faucet_basin.get(faucet, ""), None)
        top = f.pose.z + f.size[2] * 0.85
        bottom = basin.pose.z + 0.02 if basin else f.pose.z
        # The spout reaches forward (+y local) over the basin.
        dx, dy = -math.sin(math.radians(f.pose.yaw)), math.cos(math.radians(f.pose.yaw))
        reach = f.size[1] * 0.8
        x, y = f.pose.x + dx * reach, f.pose.y + dy * reach
        length = max(top - bottom, 0.05)
        vis = p.createVisualShape(p.GEOM_CYLINDER, radius=0.012, length=length,
                                  rgbaColor=WATER_RGBA, physicsClientId=c)
        self._water[faucet] = p.createMultiBody(0, -1, vis, [x, y, bottom + length / 2],
                                                physicsClientId=c)
        self._rebuild_lut()

    # --- slicing ------------------------------------------------------------------------
    def _SliceObject(self, target: str) -> ActionResult:
        s = self.states[target]
        if not CATALOG[s.cls].sliceable:
            return ActionResult("SliceObject", False, "not sliceable", target)
        if self.held is None or self.states[self.held].cls not in KNIVES:
            return ActionResult("SliceObject", False, "no knife held", target)
        if s.held or target == self.held:
            return ActionResult("SliceObject", False, "cannot slice a held object", target)
        spec = self._thing_spec[target]
        pos, yaw = self.object_pose(target)
        c = self.world.client
        p.removeBody(self.world.body(target), physicsClientId=c)
        body = self.world.bodies.pop(target)
        self.world.things.pop(body)
        s.sliced = True
        parent = s.parent
        s.parent = None
        for piece in meshes.slice_layout(spec.cls, spec.size):
            off = _rot_z(yaw) @ np.array(piece["offset"], dtype=float)
            style = {**spec.style, "seed": int(spec.style.get("seed", 0)) + self._slice_count + 1}
            sid = f"{piece['cls']}_{self._slice_count}"
            self._slice_count += 1
            obj = ObjectSpec(id=sid, cls=piece["cls"],
                             pose=Pose(float(pos[0] + off[0]), float(pos[1] + off[1]),
                                       float(pos[2] + off[2]), float(yaw + piece.get("yaw", 0.0))),
                             size=list(piece["size"]), style=style, receptacle=parent)
            self.builder._thing(self.world, obj, dynamic=True)
            self._thing_spec[sid] = obj
            self.states[sid] = ThingState(cls=piece["cls"], slice_of=target, parent=parent,
                                          hot=s.hot, cold=s.cold, clean=s.clean)
            self.instance_ids.append(sid)
        settle_world(self.world, PUT_SETTLE_STEPS)
        self._rebuild_lut()
        return ActionResult("SliceObject", True, target=target)

    # --- derived state ------------------------------------------------------------------
    def _update_containment(self) -> None:
        regions = []
        for thing_id, s in self.states.items():
            if s.sliced or s.held or not CATALOG[s.cls].receptacle:
                continue
            regions.extend(self._regions_of(thing_id))
        base_z = {}
        for thing_id, s in self.states.items():
            if not (s.sliced or CATALOG[s.cls].kind == "fixture"):
                base_z[thing_id] = self.object_pose(thing_id)[0][2]
        riders = {t for t, _, _ in self._held_offset}
        for thing_id, s in self.states.items():
            if s.sliced or s.held or CATALOG[s.cls].kind == "fixture" or thing_id in riders:
                continue
            pos = np.array(self.object_pose(thing_id)[0])
            # An object can only be inside a movable receptacle whose base is lower than its
            # own: two plates side by side never contain each other.
            usable = [r for r in regions if r.holder not in base_z
                      or base_z[r.holder] < pos[2] - 0.005]
            s.parent = container_of(pos, usable, exclude=thing_id)

    def _apply_tint(self, thing_id: str) -> None:
        s = self.states[thing_id]
        if s.sliced:
            return
        r, g, b = tint(s)
        body = self.world.body(thing_id)
        c = self.world.client
        for link in range(-1, p.getNumJoints(body, physicsClientId=c)):
            p.changeVisualShape(body, link, rgbaColor=[r, g, b, 1.0], physicsClientId=c)


def _rot_z(yaw_deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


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
