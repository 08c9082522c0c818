"""Gymnasium vector envs over ``ECLSim/Household-v0`` (sync and async)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ecl_sim  # noqa: F401  (registers the env)
from ecl_sim.actions import ACTIONS, NAVIGATION

SIZE = 64
STEPS = 100
STOP_AT = 50  # sub-env 0 stops here: the vector env resets it on its next step


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_runs_two_envs_in_scenes_of_different_sizes(mode):
    envs = gym.make_vec("ECLSim/Household-v0", num_envs=2, vectorization_mode=mode,
                        width=SIZE, height=SIZE, max_failures=STEPS + 1,
                        render_mode="rgb_array")
    try:
        obs, infos = envs.reset(seed=0)
        assert obs["rgb"].shape == (2, SIZE, SIZE, 3) and obs["depth"].shape == (2, SIZE, SIZE)
        assert obs in envs.observation_space
        first = list(infos["privileged"])
        assert infos["_privileged"].all()
        # What broke batching before: the two scenes' navigable grids differ in shape.
        assert first[0]["scene_id"] != first[1]["scene_id"]
        assert first[0]["navigable"]["free"].shape != first[1]["navigable"]["free"].shape
        assert all(p["task"] is not None and p["goal_conditions"][1] > 0 for p in first)
        frames = envs.render()
        assert len(frames) == 2 and np.array_equal(frames[1], obs["rgb"][1])

        rng = np.random.default_rng(0)
        nav = [ACTIONS.index(a) for a in NAVIGATION]
        ends, successes = np.zeros(2, int), 0
        for k in range(STEPS):
            action = rng.choice(nav, size=2)
            if k == STOP_AT:
                action[0] = ACTIONS.index("Stop")
            obs, reward, terminated, truncated, infos = envs.step(
                {"action": action, "mask": np.zeros((2, SIZE, SIZE), bool)})
            ends += terminated | truncated
            successes += int(infos["success"].sum())
            assert reward.shape == (2,) and obs in envs.observation_space
            if k == STOP_AT:
                assert terminated[0] and not truncated[0]
            if k == STOP_AT + 1:  # the autoreset: a fresh episode with a sampled task
                assert infos["steps"][0] == 0 and infos["privileged"][0]["task"] is not None
        assert ends.tolist() == [1, 0]
        assert successes > STEPS  # most navigation actions succeed in both sub-envs
        last = infos["privileged"]
        assert last[1]["scene_id"] == first[1]["scene_id"] and infos["steps"][1] == STEPS
        print(f"{mode}: scenes {[p['scene_id'] for p in first]} "
              f"-> {[p['scene_id'] for p in last]}, grids "
              f"{[p['navigable']['free'].shape for p in first]}, {successes} successful "
              f"actions of {2 * STEPS}")
    finally:
        envs.close()


def test_make_vec_without_privileged_info():
    envs = gym.make_vec("ECLSim/Household-v0", num_envs=2, vectorization_mode="sync",
                        width=SIZE, height=SIZE, privileged=False)
    try:
        _, infos = envs.reset(seed=0)
        assert "privileged" not in infos and infos["success"].all()
        _, _, _, _, infos = envs.step({"action": np.array([0, 1]),
                                       "mask": np.zeros((2, SIZE, SIZE), bool)})
        assert "privileged" not in infos and infos["steps"].tolist() == [1, 1]
        assert envs.render() == (None, None)  # no render_mode asked for
    finally:
        envs.close()
