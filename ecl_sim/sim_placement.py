"""Putting the held object down, a part of :class:`ecl_sim.sim.Simulator`: whether
a receptacle has room (free-spot search, :mod:`ecl_sim.fit`), the ranked spots, trying
each under a PyBullet snapshot, and what the agent sees of a point or a thing (the
visibility a put and the expert check)."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from ecl_sim.actions import INTERACT_DISTANCE
from ecl_sim.builder import settle_world
from ecl_sim.camera import CameraPose, camera_to_world, intrinsics
from ecl_sim.catalog import CATALOG
from ecl_sim.fit import OVERHANG, footprint_at, free_spots, room_for, spot_distance
from ecl_sim.sim_types import PUT_SETTLE_STEPS, ActionResult, rot_z
from ecl_sim.states import container_of, world_regions


class Placement:
    """Putting and visibility (mixed into :class:`ecl_sim.sim.Simulator`, whose
    attributes it uses)."""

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
            rel = rot_z(yaw - base_dyaw) @ (offset - base_offset)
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
