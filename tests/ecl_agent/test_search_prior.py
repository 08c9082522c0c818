"""The semantic search prior and frontier exploration."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_agent.perception import CLASS_INDEX, CLASSES
from ecl_agent.search_prior import SearchPrior, frontier_goal
from ecl_agent.semantic_map import BEVGrid


def _grid():
    return BEVGrid(-2.0, -2.0, 0.05, (80, 80))


def test_frontier_is_the_nearest_edge_of_a_big_unknown_region():
    g = _grid()
    explored = np.zeros(g.shape, bool)
    explored[20:60, 20:60] = True  # a 2 m square seen around the start
    obstacle = np.zeros(g.shape, bool)
    obstacle[20:60, 20:22] = True  # a wall on one side
    explored[40, 40] = False  # a hole: not a frontier
    goal = frontier_goal((0.0, 0.0), g, explored, obstacle)
    assert goal is not None and max(abs(goal[0]), abs(goal[1])) > 0.9
    again = frontier_goal((0.0, 0.0), g, explored, obstacle, visited=[goal])
    assert again is not None and np.hypot(again[0] - goal[0], again[1] - goal[1]) >= 0.75
    assert frontier_goal((0.0, 0.0), g, np.ones(g.shape, bool), obstacle) is None


def test_prior_samples_where_the_class_was_and_round_trips(tmp_path):
    g = _grid()
    maps = np.zeros((len(CLASSES),) + g.shape, np.float32)
    maps[CLASS_INDEX["Fridge"], 70:75, 40:45] = 1.0  # 1.5 m ahead of every start
    prior = SearchPrior.empty()
    prior.add(maps, g)
    prior.add(maps, g)
    explored = np.zeros(g.shape, bool)
    rng = np.random.default_rng(0)
    goals = [prior.sample("Fridge", g, explored, explored, rng) for _ in range(20)]
    assert all(1.2 <= x <= 1.9 and -0.3 <= y <= 0.6 for x, y in goals)
    assert prior.sample("Apple", g, explored, explored, rng) is None
    explored[60:, :] = True  # already looked there: nothing left to sample
    assert prior.sample("Fridge", g, explored, np.zeros_like(explored), rng) is None
    loaded = SearchPrior.load(prior.save(tmp_path).parent)
    assert loaded.count == 2 and np.array_equal(loaded.maps, prior.maps)
    (tmp_path / "search_prior.npz").write_bytes(b"junk")
    with pytest.raises(ValueError, match="search_prior.npz"):
        SearchPrior.load(tmp_path)


class _TiltChecked:
    """Oracle perception that, like a concept model trained with metric cues, needs the
    camera tilt; records the tilts it was given."""

    def __init__(self):
        from ecl_agent.perception import OraclePerception
        self.oracle = OraclePerception()
        self.tilts = []

    def perceive(self, observation, horizon=None):
        if horizon is None:
            raise ValueError("no horizon")
        self.tilts.append(horizon)
        return self.oracle.perceive(observation, horizon)


def test_prior_from_demonstrations_maps_them_with_the_camera_tilt(tmp_path):
    from ecl_agent.search_prior import prior_from_demonstrations
    from ecl_sim import dataset as ds
    from ecl_sim.generate import generate
    generate("train", 1, tmp_path, workers=0, width=64, height=64, progress=False)
    perception = _TiltChecked()
    prior = prior_from_demonstrations(tmp_path, perception, max_trajectories=1, stride=1,
                                      progress=False)
    td = ds.load_trajectory(ds.trajectory_dirs(tmp_path, "train")[0], verify=False)
    assert prior.count == 1
    # the tilt is integrated from odometry (radians), so it matches to float precision
    assert perception.tilts == pytest.approx([p[3] for p in td["poses"]["pose"]], abs=1e-4)
    assert prior.maps.sum() > 0
