"""The key check of the baseline: a policy overfit on ONE demonstration, evaluated
through the benchmark harness in that demonstration's scene and task, takes the same
actions and its masks act on the same objects (so the episode succeeds). It exercises
the model, the pointer-to-mask choice and the harness wiring together, for each
architecture."""

from __future__ import annotations

import pytest
import torch

from ecl_baselines.bc.agent import load_agent
from ecl_baselines.bc.train import train_bc
from ecl_sim import dataset as ds
from ecl_sim.env import HouseholdEnv
from ecl_sim.evaluation import Episode, run_episode

from .conftest import SIZE, tiny_config


def _episode(data: dict) -> Episode:
    ann = data["turk_annotations"]["anns"][0]
    return Episode("train", 0, data["scene"]["scene_id"], int(data["seed"]), data["task"],
                   ann["task_desc"], tuple(ann["high_descs"]), int(data["expert_steps"]),
                   int(data["goal_conditions"][1]))


@pytest.mark.parametrize("arch", ["et", "seq2seq"])
def test_overfit_policy_replays_its_demonstration(one_demo, tmp_path, arch):
    torch.set_num_threads(1)
    summary = train_bc(one_demo, tmp_path / f"bc_{arch}", tiny_config(arch=arch),
                       progress=False)
    assert summary["accuracy"] == 1.0 and summary["pointer_accuracy"] == 1.0
    data = ds.load_trajectory(ds.trajectory_dirs(one_demo, "train")[0])
    agent = load_agent(tmp_path / f"bc_{arch}", name=f"bc-{arch}")
    env = HouseholdEnv(width=SIZE, height=SIZE)
    try:
        record = run_episode(env, agent, _episode(data))
    finally:
        env.close()
    want = [a["api_action"]["action"] for a in data["plan"]["low_actions"]] + ["Stop"]
    assert [a["action"] for a in record["actions"]] == want
    assert [a for a in record["actions"] if not a["success"]] == []
    assert record["success"], record["goal_met"]
