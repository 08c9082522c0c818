"""The container prior: where hidden objects were found in the demonstrations."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_agent.container_prior import OPENABLE, ContainerPrior, pairs_from_actions
from ecl_sim.catalog import CATALOG


def _act(name, oid):
    return {"api_action": {"action": name, "objectId": oid}}


def test_pairs_count_only_pickups_right_after_an_open():
    low = [_act("OpenObject", "Fridge_0"), _act("PickupObject", "Egg_1"),
           _act("CloseObject", "Fridge_0"),
           _act("OpenObject", "Drawer_3"), _act("CloseObject", "Drawer_3"),
           _act("PickupObject", "Knife_0"),  # the drawer was closed again: not from it
           _act("OpenObject", "Cabinet_2"), _act("PutObject", "Cabinet_2"),
           _act("PickupObject", "Cup_0")]  # a put came between: not from it
    assert pairs_from_actions(low) == [("Egg", "Fridge")]


def test_order_ranks_counts_then_affordances():
    trajs = [{"plan": {"low_actions": [_act("OpenObject", "Microwave_0"),
                                       _act("PickupObject", "Egg_0")]}}] * 2
    trajs.append({"plan": {"low_actions": [_act("OpenObject", "Cabinet_0"),
                                           _act("PickupObject", "Egg_0")]}})
    prior = ContainerPrior.from_trajectories(trajs)
    assert prior.trajectories == 3
    order = prior.order("Egg")
    assert order[:2] == ["Microwave", "Cabinet"]
    assert "Fridge" in order[2:]  # accepts eggs, never seen holding one
    assert ContainerPrior().order("Egg") == [c for c in OPENABLE if "Egg" in CATALOG[c].accepts]
    assert ContainerPrior().order("Sink") == []
    w = prior.weights("Egg")
    assert sum(w.values()) == pytest.approx(1.0)
    assert w["Microwave"] == pytest.approx(5 * w["Fridge"])  # 2 + 0.5 pseudo vs 0.5


def test_look_inside_spreads_a_class_over_its_instances():
    """A pot was found once in a cabinet and once in a fridge: of seven cabinets and one
    fridge, the fridge is opened first (then the nearest cabinet)."""
    from ecl_agent.executor import Executor
    from ecl_agent.semantic_map import BEVGrid

    def inst(x, y):
        return {"cells": np.array([[int(x / 0.05), int(y / 0.05)]]), "centroid": (x, y, 0.4),
                "bbox": (x - 0.2, y - 0.2, 0.0, x + 0.2, y + 0.2, 0.8)}

    class Map:
        grid = BEVGrid(0.0, 0.0, 0.05, (200, 200))

        def instances(self, cls, min_prob=0.5):
            return {"Cabinet": [inst(1.0 + k, 1.0) for k in range(7)],
                    "Fridge": [inst(8.0, 8.0)]}.get(cls, [])

    class World:
        map, pose = Map(), (1.0, 1.5, 0.0, 30.0)

        def containers(self, cls):
            return ContainerPrior({"Pot": {"Cabinet": 1, "Fridge": 1}}).weights(cls)

    ex = Executor(World(), [])
    recep, where = ex._next_to_search("Pot")
    assert recep == "Fridge"
    ex.searched.append(where["centroid"])
    recep, where = ex._next_to_search("Pot")
    assert recep == "Cabinet" and where["centroid"][:2] == (1.0, 1.0)


def test_save_load_round_trip_and_corrupt_file(tmp_path):
    prior = ContainerPrior({"Egg": {"Fridge": 3}}, trajectories=5)
    path = prior.save(tmp_path)
    back = ContainerPrior.load(tmp_path)
    assert back.counts == prior.counts and back.trajectories == 5
    path.write_text("{not json")
    with pytest.raises(ValueError, match="container_prior.json"):
        ContainerPrior.load(tmp_path)
