"""The actions that change a thing's state, a part of :class:`ecl_sim.sim.Simulator`:
opening and closing (articulated doors and drawers), toggling (faucets run water),
slicing (pieces replace the object), and the derived state every action leaves
behind: containment and the visible tints."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from ecl_sim import meshes
from ecl_sim.builder import settle_world
from ecl_sim.catalog import CATALOG, KNIVES
from ecl_sim.sim_types import PUT_SETTLE_STEPS, ActionResult, rot_z
from ecl_sim.spec import ObjectSpec, Pose
from ecl_sim.states import ThingState, container_of, contents, tint

WATER_RGBA = [0.35, 0.6, 0.95, 1.0]


class StateChanges:
    """Opening, toggling, slicing and derived state (mixed into
    :class:`ecl_sim.sim.Simulator`, whose attributes it uses)."""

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
            world_shift = rot_z(t.pose.yaw) @ shift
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
            off = rot_z(yaw) @ np.array(piece["offset"], dtype=float)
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
