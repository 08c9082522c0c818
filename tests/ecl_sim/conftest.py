"""Shared helpers for simulator tests: scenes with given contents, and a tiny driver."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_sim.env import HouseholdEnv
from ecl_sim.expert import plan_to
from ecl_sim.splits import list_scenes, load_scene

SIZE = 160  # small images keep the suite fast; semantics do not depend on size


def find_scene(split: str = "train", fixtures=(), objects=()) -> str:
    """The first scene of ``split`` with all the given fixture classes and with each
    object class lying in the open (not behind a door or in a drawer)."""
    from ecl_sim.catalog import CATALOG
    for scene_id in list_scenes(split):
        spec = load_scene(scene_id)
        holders = {f.id: f.cls for f in spec.fixtures}
        fx = set(holders.values())
        ob = {o.cls for o in spec.objects
              if not CATALOG[holders.get(o.receptacle, "CounterTop")].openable}
        if set(fixtures) <= fx and set(objects) <= ob:
            return scene_id
    raise LookupError(f"no {split} scene has fixtures {fixtures} and objects {objects}")


class Driver:
    """Walks to things with the expert's planner and acts on them by mask."""

    def __init__(self, env: HouseholdEnv):
        self.env = env
        self.sim = env.sim

    def first(self, cls: str, where=None) -> str:
        ids = [i for i, s in self.sim.states.items() if s.cls == cls and not s.sliced
               and (where is None or where(i))]
        if not ids:
            raise LookupError(f"no {cls} in {self.sim.spec.scene_id}")
        return ids[0]

    def goto(self, thing_id: str) -> None:
        plan = plan_to(self.sim, thing_id)
        assert plan is not None, f"cannot reach {thing_id}"
        for action in plan:
            _, _, _, _, info = self.env.step({"action": action})
            assert info["success"], (action, info["error"])

    def mask(self, thing_id: str) -> np.ndarray:
        return self.sim._last_instance == self.sim.instance_ids.index(thing_id)

    def act(self, action: str, thing_id: str, goto: bool = True) -> dict:
        if goto:
            self.goto(thing_id)
        _, _, _, _, info = self.env.step({"action": action, "mask": self.mask(thing_id)})
        return info

    def state(self, thing_id: str) -> dict:
        return self.sim.snapshot()["objects"][thing_id]


@pytest.fixture
def make_env():
    envs = []

    def make(scene: str, **kw) -> tuple[HouseholdEnv, Driver]:
        env = HouseholdEnv(scene=scene, width=kw.pop("width", SIZE),
                           height=kw.pop("height", SIZE), **kw)
        env.reset(seed=0)
        envs.append(env)
        return env, Driver(env)

    yield make
    for env in envs:
        env.close()
