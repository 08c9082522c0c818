"""The learned search policy: its ground-truth examples, training, goals and checkpoints."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from scipy import ndimage

from ecl_agent import search_policy_train as T
from ecl_agent.checkpoint import CheckpointError
from ecl_agent.perception import CLASS_INDEX
from ecl_agent.search_policy import (POLICY_FILE, SearchPolicy, SearchPolicyConfig,
                                     read_checkpoint)
from ecl_agent.search_policy_data import make_example, scene_truth, to_start_frame
from ecl_agent.semantic_map import BEVGrid
from ecl_sim.splits import load_scene

SCENE = "kitchen_0001_p0"
TINY = SearchPolicyConfig(width=8, embed=8, steps=40, batch=8, lr=5e-3, scenes=1,
                          checkpoint_every=10)


def _train(tmp_path, config=TINY):
    summary = T.train_search_policy(tmp_path, config, progress=False, eval_split=None,
                                    scenes=(SCENE,))
    return summary, SearchPolicy.load(tmp_path)


def _map_grid():
    return BEVGrid(-8.0, -8.0, 0.05, (320, 320))  # the agent's map (MapConfig defaults)


def test_ground_truth_lies_in_the_start_frame_and_examples_aim_at_unseen_instances():
    spec = load_scene(SCENE)
    truth = scene_truth(spec, TINY.window)
    assert truth.inside[truth.start_cell]  # the agent starts inside its room
    a = spec.agent_start  # a point one metre ahead of the start is at (1, 0)
    ahead = [a.x + np.cos(np.radians(a.yaw)), a.y + np.sin(np.radians(a.yaw))]
    assert np.allclose(to_start_frame(spec, np.array([ahead])), [[1.0, 0.0]])
    fridge = [f for f in spec.fixtures if f.cls == "Fridge"][0]
    cell = TINY.window.cells_of(to_start_frame(spec, np.array([[fridge.pose.x,
                                                                fridge.pose.y]])))[0]
    fridges = [cells for c, cells, _ in truth.instances if c == CLASS_INDEX["Fridge"]]
    assert any(cells[cell[0], cell[1]] for cells in fridges)
    rng = np.random.default_rng(0)
    for _ in range(10):
        ex = make_example(truth, rng)
        assert ex is not None and np.isclose(ex.goal.sum(), 1.0)
        assert not ex.goal[~ex.valid].any()  # mass only where the map has not looked
        assert (ex.maps[-2] > 0).sum() == (~ex.valid).sum()


def test_training_loss_decreases_and_a_resumed_run_equals_an_uninterrupted_one(
        tmp_path, monkeypatch):
    summary, _ = _train(tmp_path / "straight")
    losses = torch.load(tmp_path / "straight" / POLICY_FILE, weights_only=True)["history"]
    assert len(losses) == 40 and summary["step"] == 40
    assert np.mean(losses[-10:]) < np.mean(losses[:10]) - 0.3

    real, calls = T.batch_of, {"n": 0}

    def interrupted(*args):
        calls["n"] += 1
        if calls["n"] == 26:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(T, "batch_of", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _train(tmp_path / "resumed")
    assert torch.load(tmp_path / "resumed" / POLICY_FILE, weights_only=True)["step"] == 20
    monkeypatch.setattr(T, "batch_of", real)
    _train(tmp_path / "resumed")
    a = torch.load(tmp_path / "straight" / POLICY_FILE, weights_only=True)
    b = torch.load(tmp_path / "resumed" / POLICY_FILE, weights_only=True)
    assert a["history"] == b["history"]
    assert all(torch.equal(a["model"][k], b["model"][k]) for k in a["model"])


def test_goals_fall_inside_the_room_on_unexplored_free_cells(tmp_path):
    _, policy = _train(tmp_path, dataclasses.replace(TINY, steps=150))
    spec = load_scene(SCENE)
    grid = _map_grid()
    xs, ys = grid.centres
    explored = np.hypot(xs, ys) < 1.5  # what the start view showed
    obstacle = explored & (xs > 1.2)
    obstacle[200:210, :] = True  # a blocked band, unexplored: never a goal
    semantic = np.full(grid.shape, -1, np.int16)
    rng = np.random.default_rng(0)
    goals = [policy.sample("Fridge", grid, explored, obstacle, rng, semantic) for _ in range(40)]
    assert all(g is not None for g in goals)
    cells = np.array([grid.world_to_cell(x, y) for x, y in goals])
    assert all(grid.inside(i, j) for i, j in cells)
    assert not explored[cells[:, 0], cells[:, 1]].any()
    assert not obstacle[cells[:, 0], cells[:, 1]].any()
    # in the room, or within half a metre of its walls (a fridge's front is at the wall)
    near = ndimage.binary_dilation(scene_truth(spec).fine_inside, iterations=10)
    f = np.floor((np.array(goals) + 8.0) / 0.05).astype(int)
    assert near[f[:, 0], f[:, 1]].mean() >= 0.85
    assert policy.sample("NotAClass", grid, explored, obstacle, rng) is None
    assert policy.sample("Fridge", grid, np.ones(grid.shape, bool), obstacle, rng) is None


def test_bad_checkpoints_are_refused_by_name(tmp_path):
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        SearchPolicy.load(tmp_path)
    path = tmp_path / POLICY_FILE
    path.write_bytes(b"junk")
    with pytest.raises(CheckpointError, match=str(path)):
        SearchPolicy.load(tmp_path)
    _train(tmp_path / "ok", dataclasses.replace(TINY, steps=2))
    good = torch.load(tmp_path / "ok" / POLICY_FILE, weights_only=True)
    for change, message in (({"format": "ecl-depth"}, "not a search policy"),
                            ({"version": 99}, "format version 99"),
                            ({"classes": ["Apple"]}, "another class list"),
                            ({"config": {"cell": 0.5, "bogus": 1}}, "unknown settings")):
        torch.save({**good, **change}, path)
        with pytest.raises(CheckpointError, match=message):
            SearchPolicy.load(tmp_path)
    with pytest.raises(ValueError, match="width 8 -> 16"):
        read_checkpoint(tmp_path / "ok" / POLICY_FILE, dataclasses.replace(TINY, width=16))
    with pytest.raises(ValueError, match="batch must be >= 1"):
        SearchPolicyConfig(batch=0)


def test_policy_twins_load_their_base_agent_with_the_policy(tmp_path, monkeypatch):
    from ecl_agent import parser as P
    from ecl_agent.registry import make_agent, model_dirs, require_models
    (tmp_path / "parser").mkdir()
    with pytest.raises(FileNotFoundError, match="ecl train search-policy"):
        require_models("ecl-oracle-policy", tmp_path)
    _train(tmp_path / "search_policy", dataclasses.replace(TINY, steps=2))
    monkeypatch.setattr(P.ParserModel, "load", classmethod(lambda cls, path: object()))
    agent = make_agent("ecl-oracle-policy", tmp_path)
    assert isinstance(agent.prior, SearchPolicy) and agent.access == "oracle"
    assert agent.name == "ecl-oracle-policy"
    assert set(model_dirs("ecl-oracle-policy", tmp_path)) == {"parser", "search_policy"}
    with pytest.raises(FileNotFoundError, match="depth_supervised: missing"):
        require_models("ecl-depth-policy", tmp_path)
    for sub in ("depth_supervised", "proposals", "concepts"):
        (tmp_path / sub).mkdir()
    assert set(model_dirs("ecl-depth-policy", tmp_path)) == {
        "parser", "depth_supervised", "proposals", "concepts", "search_policy"}


def test_an_oracle_agent_with_the_policy_completes_an_episode(tmp_path):
    from ecl_agent.agent import ECLAgent
    from ecl_agent.perception import OraclePerception
    from ecl_sim.env import HouseholdEnv
    from ecl_sim.evaluation import make_episode, run_episode
    from tests.ecl_agent.test_executor import ProgramOf
    _, policy = _train(tmp_path, dataclasses.replace(TINY, steps=2))
    env = HouseholdEnv(width=160, height=160)
    try:
        parser = ProgramOf()
        agent = ECLAgent(parser, OraclePerception(), access="oracle", prior=policy,
                         name="ecl-oracle-policy")
        ep = make_episode(env, "valid_unseen", 1)
        parser.task = ep.task
        rec = run_episode(env, agent, ep)
    finally:
        env.close()
    assert rec["success"], rec["agent_events"]


def test_offline_scoring_tells_a_goal_at_the_instance_from_a_uniform_one():
    from ecl_agent.search_policy_eval import Uniform, instance_points, score
    from ecl_sim.splits import list_scenes
    points = instance_points(load_scene(list_scenes("valid_unseen")[0]))

    class AtTheInstance:
        def sample(self, cls, grid, explored, obstacle, rng, semantic=None):
            return tuple(points[cls][0])

    result = score({"cheat": AtTheInstance(), "uniform": Uniform()}, "valid_unseen",
                   draws=2, scenes=1)
    assert result["cheat"]["near"] == 1.0 and result["cheat"]["mean_distance"] == 0.0
    assert result["uniform"]["near"] < 0.5 and result["uniform"]["goals"] > 0
