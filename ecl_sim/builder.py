"""The builder: ``SceneSpec -> PyBullet world``.

The room shell (floor, walls, ceiling) is made of textured boxes; every fixture
and object becomes one body whose visual mesh comes from :mod:`ecl_sim.meshes`,
written to an ``.obj`` under a content-hashed name (PyBullet caches meshes by
file name, and its EGL renderer only takes meshes from files). Fridge, cabinet
and microwave doors are revolute joints and drawers prismatic joints of a
two-link body whose carcass is fixed. Small objects are dynamic; fixtures and
objects hanging on holders are static.

The :class:`World` returned keeps the mapping between scene ids and PyBullet
body ids; nothing outside the simulator should see body ids.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pybullet as p

from ecl_sim import meshes
from ecl_sim.geometry import polygon_bounds, polygon_edges
from ecl_sim.materials import texture_file
from ecl_sim.spec import FixtureSpec, ObjectSpec, SceneSpec

TIME_STEP = 1.0 / 240.0
SOLVER_ITERATIONS = 50
WALL_THICKNESS = 0.1
SETTLE_STEPS = 240
HANGING_HOLDERS = ("TowelHolder", "HandTowelHolder", "ToiletPaperHanger")


@dataclass
class World:
    """A built scene: the PyBullet client and the id maps."""

    client: int
    spec: SceneSpec
    bodies: dict[str, int] = field(default_factory=dict)  # thing id -> body id
    things: dict[int, str] = field(default_factory=dict)  # body id -> thing id
    structure: dict[str, int] = field(default_factory=dict)  # Floor, Ceiling, Wall_i -> body
    triangles: int = 0

    def body(self, thing_id: str) -> int:
        try:
            return self.bodies[thing_id]
        except KeyError:
            raise KeyError(f"scene {self.spec.scene_id} has no body for {thing_id!r}") from None

    def position(self, thing_id: str) -> np.ndarray:
        pos, _ = p.getBasePositionAndOrientation(self.body(thing_id), physicsClientId=self.client)
        return np.array(pos)

    def aabb(self, thing_id: str) -> tuple[np.ndarray, np.ndarray]:
        """World AABB of a thing over all its links."""
        b = self.body(thing_id)
        lo, hi = p.getAABB(b, -1, physicsClientId=self.client)
        lo, hi = np.array(lo), np.array(hi)
        for link in range(p.getNumJoints(b, physicsClientId=self.client)):
            l2, h2 = p.getAABB(b, link, physicsClientId=self.client)
            lo, hi = np.minimum(lo, l2), np.maximum(hi, h2)
        return lo, hi

    def set_joint(self, fixture_id: str, value: float) -> None:
        b = self.body(fixture_id)
        p.resetJointState(b, 0, value, physicsClientId=self.client)
        p.setJointMotorControl2(b, 0, p.POSITION_CONTROL, targetPosition=value, force=1e4,
                                physicsClientId=self.client)

    def joint(self, fixture_id: str) -> float:
        return p.getJointState(self.body(fixture_id), 0, physicsClientId=self.client)[0]


def connect() -> int:
    """A headless PyBullet client."""
    return p.connect(p.DIRECT)


def _quat(yaw_deg: float) -> list[float]:
    return list(p.getQuaternionFromEuler([0.0, 0.0, math.radians(yaw_deg)]))


@lru_cache(maxsize=4096)
def _asset(cls: str, size_json: str, style_json: str, articulated: bool):
    size, style = json.loads(size_json), json.loads(style_json)
    if articulated:
        return meshes.make_articulated(cls, size, style)
    return meshes.make_mesh(cls, size, style)


def assets_for(thing: FixtureSpec | ObjectSpec):
    """Mesh asset(s) for a thing: one MeshAsset, or (carcass, moving) if articulated."""
    articulated = isinstance(thing, FixtureSpec) and thing.joint is not None
    return _asset(thing.cls, json.dumps(thing.size), json.dumps(thing.style, sort_keys=True),
                  articulated)


class Builder:
    """Builds scenes into one PyBullet client; reuse it across resets."""

    def __init__(self, client: int | None = None, cache_dir: str | Path | None = None):
        self.client = connect() if client is None else client
        self.cache_dir = Path(cache_dir) if cache_dir else meshes.default_cache_dir()

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)

    # --- public -----------------------------------------------------------------------
    def build(self, spec: SceneSpec, settle: bool = True) -> World:
        c = self.client
        p.resetSimulation(physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=TIME_STEP, numSolverIterations=SOLVER_ITERATIONS,
                                    deterministicOverlappingPairs=1, physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        world = World(client=c, spec=spec)
        self._shell(world)
        for fx in spec.fixtures:
            self._thing(world, fx, dynamic=False)
        holders = {f.id: f.cls for f in spec.fixtures}
        for obj in spec.objects:
            self._thing(world, obj, dynamic=holders.get(obj.receptacle) not in HANGING_HOLDERS)
        if settle:
            settle_world(world)
        return world

    # --- shell ------------------------------------------------------------------------
    def _box(self, world: World, name: str, center, half, material: dict, tex_size) -> None:
        c = self.client
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        body = p.createMultiBody(0, col, vis, basePosition=center, physicsClientId=c)
        tex = p.loadTexture(str(texture_file(material, *tex_size, self.cache_dir)),
                            physicsClientId=c)
        p.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1],
                            physicsClientId=c)
        world.structure[name] = body
        world.triangles += 12

    def _shell(self, world: World) -> None:
        spec = world.spec
        x0, y0, x1, y1 = polygon_bounds(spec.footprint)
        t = WALL_THICKNESS
        w, d = x1 - x0 + 2 * t, y1 - y0 + 2 * t
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        mats = spec.materials
        self._box(world, "Floor", [cx, cy, -t / 2], [w / 2, d / 2, t / 2], mats["floor"], (w, d))
        self._box(world, "Ceiling", [cx, cy, spec.wall_height + t / 2], [w / 2, d / 2, t / 2],
                  mats["ceiling"], (w, d))
        for i, (a, b, n) in enumerate(polygon_edges(spec.footprint)):
            length = math.hypot(b[0] - a[0], b[1] - a[1])
            mx, my = (a[0] + b[0]) / 2 - n[0] * t / 2, (a[1] + b[1]) / 2 - n[1] * t / 2
            along_x = abs(b[0] - a[0]) > abs(b[1] - a[1])
            hx = (length / 2 + t) if along_x else t / 2
            hy = t / 2 if along_x else (length / 2 + t)
            self._box(world, f"Wall_{i}", [mx, my, spec.wall_height / 2],
                      [hx, hy, spec.wall_height / 2], mats["wall"],
                      (length + 2 * t, spec.wall_height))

    # --- things -----------------------------------------------------------------------
    def _collision(self, asset) -> int:
        c = self.client
        if asset.collision_boxes:
            centers = [list(map(float, b[0])) for b in asset.collision_boxes]
            halves = [list(map(float, b[1])) for b in asset.collision_boxes]
            return p.createCollisionShapeArray([p.GEOM_BOX] * len(centers), halfExtents=halves,
                                               collisionFramePositions=centers,
                                               physicsClientId=c)
        # The convex hull comes from the cached .obj: PyBullet reuses meshes it loaded from a
        # file, whereas hulls passed as vertex lists leak across resetSimulation.
        return p.createCollisionShape(p.GEOM_MESH, fileName=str(meshes.write_obj(asset, self.cache_dir)),
                                      physicsClientId=c)

    def _visual(self, asset) -> int:
        path = meshes.write_obj(asset, self.cache_dir)
        return p.createVisualShape(p.GEOM_MESH, fileName=str(path), physicsClientId=self.client)

    def _thing(self, world: World, thing, dynamic: bool) -> None:
        c = self.client
        pos = [thing.pose.x, thing.pose.y, thing.pose.z]
        orn = _quat(thing.pose.yaw)
        if isinstance(thing, FixtureSpec) and thing.joint is not None:
            carcass, moving = assets_for(thing)
            j = thing.joint
            jtype = p.JOINT_REVOLUTE if j["type"] == "revolute" else p.JOINT_PRISMATIC
            body = p.createMultiBody(
                baseMass=0, baseCollisionShapeIndex=self._collision(carcass),
                baseVisualShapeIndex=self._visual(carcass), basePosition=pos, baseOrientation=orn,
                linkMasses=[1.0], linkCollisionShapeIndices=[self._collision(moving)],
                linkVisualShapeIndices=[self._visual(moving)],
                linkPositions=[list(map(float, j["origin"]))], linkOrientations=[[0, 0, 0, 1]],
                linkInertialFramePositions=[[0, 0, 0]],
                linkInertialFrameOrientations=[[0, 0, 0, 1]], linkParentIndices=[0],
                linkJointTypes=[jtype], linkJointAxis=[list(map(float, j["axis"]))],
                physicsClientId=c)
            world.triangles += carcass.triangles + moving.triangles
            world.bodies[thing.id] = body
            world.things[body] = thing.id
            world.set_joint(thing.id, 0.0)
            return
        asset = assets_for(thing)
        mass = object_mass(thing) if dynamic else 0.0
        body = p.createMultiBody(baseMass=mass, baseCollisionShapeIndex=self._collision(asset),
                                 baseVisualShapeIndex=self._visual(asset), basePosition=pos,
                                 baseOrientation=orn, physicsClientId=c)
        if dynamic:
            p.changeDynamics(body, -1, lateralFriction=0.9, rollingFriction=0.003,
                             spinningFriction=0.003, linearDamping=0.2, angularDamping=0.4,
                             physicsClientId=c)
        world.triangles += asset.triangles
        world.bodies[thing.id] = body
        world.things[body] = thing.id


def object_mass(obj: ObjectSpec) -> float:
    """A plausible mass from the bounding box (half-filled, water density)."""
    w, d, h = obj.size
    return float(np.clip(0.5 * 1000.0 * w * d * h, 0.03, 3.0))


def settle_world(world: World, steps: int = SETTLE_STEPS) -> None:
    for _ in range(steps):
        p.stepSimulation(physicsClientId=world.client)
