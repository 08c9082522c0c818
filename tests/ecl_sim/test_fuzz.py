"""Fuzz: thousands of random actions with random masks; the world stays sane."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from ecl_sim.actions import ACTIONS
from ecl_sim.env import HouseholdEnv
from ecl_sim.geometry import polygon_bounds

SIZE = 64
SCENES = ("kitchen_0001_p0", "bathroom_0002_p0", "kitchen_1003_p0")


def _random_mask(rng, obs) -> np.ndarray:
    kind = rng.integers(4)
    if kind == 0:  # one instance's pixels: a plausible agent
        ids = np.unique(obs["instance"])
        return obs["instance"] == rng.choice(ids)
    if kind == 1:  # a box
        y0, x0 = rng.integers(0, SIZE, 2)
        return _box(y0, x0, rng.integers(1, SIZE // 2, 2))
    if kind == 2:  # noise
        return rng.random((SIZE, SIZE)) < rng.random()
    return np.zeros((SIZE, SIZE), bool)


def _box(y0, x0, hw):
    m = np.zeros((SIZE, SIZE), bool)
    m[y0:y0 + hw[0], x0:x0 + hw[1]] = True
    return m


def _check_invariants(env: HouseholdEnv) -> None:
    sim = env.sim
    x0, y0, x1, y1 = polygon_bounds(sim.spec.footprint)
    held = [i for i, s in sim.states.items() if s.held]
    assert len(held) <= 1 and (held == [sim.held] if held else sim.held is None)
    for thing_id, s in sim.states.items():
        if s.sliced:
            assert thing_id not in sim.world.bodies
            continue
        pos, _ = sim.object_pose(thing_id)
        if s.held:  # carried in front of the camera; it may reach through a wall
            reach = np.hypot(pos[0] - sim.agent.x, pos[1] - sim.agent.y)
            assert reach < 0.6, f"held {thing_id} is {reach:.2f} m from the agent"
            continue
        assert pos[2] > -0.02, f"{thing_id} fell through the floor: {pos}"
        assert x0 - 0.05 <= pos[0] <= x1 + 0.05 and y0 - 0.05 <= pos[1] <= y1 + 0.05, \
            f"{thing_id} left the room: {pos}"
        if s.parent is not None:
            assert s.parent in sim.states and s.parent != thing_id


@pytest.mark.parametrize("scene", SCENES)
def test_random_actions_keep_world_invariants(scene):
    rng = np.random.default_rng(zlib.crc32(scene.encode()))  # str hash() is salted
    env = HouseholdEnv(scene=scene, width=SIZE, height=SIZE, max_steps=10**6,
                       max_failures=10**6)
    obs, _ = env.reset(seed=0)
    interact = [a for a in ACTIONS if a.endswith("Object") or a.startswith("Toggle")]
    counts = {"ok": 0, "failed": 0}
    try:
        for step in range(700):
            if rng.random() < 0.5:
                action = {"action": str(rng.choice(interact)), "mask": _random_mask(rng, obs)}
            else:
                action = {"action": str(rng.choice(ACTIONS[:5]))}
            obs, _, terminated, truncated, info = env.step(action)
            counts["ok" if info["success"] else "failed"] += 1
            assert not (terminated or truncated)
            if step % 25 == 0:
                _check_invariants(env)
        _check_invariants(env)
    finally:
        env.close()
    assert counts["ok"] > 100  # the walk really moved and interacted
