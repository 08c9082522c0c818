"""Regression tests for tasks the scripted expert used to reject on test_unseen."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_sim.env import HouseholdEnv
from ecl_sim.expert import (FALLBACK_REACH, Expert, _sees_free_spot, interactable, plan_to,
                            run_expert)
from ecl_sim.fit import fits_in_spec
from ecl_sim.splits import load_scene
from ecl_sim.tasks import feasible_tasks, validate_task

SIZE = 224  # the generation default: visibility thresholds scale with the image


@pytest.fixture
def env():
    e = HouseholdEnv(width=SIZE, height=SIZE)
    yield e
    e.close()


def _task(**kw) -> dict:
    return validate_task(kw)


def _start(env, scene_id: str, seed: int, **task):
    """Reset ``env`` in ``scene_id`` with ``seed`` and the task ``task``; returns
    (task, simulator, a fresh expert for it)."""
    task = _task(**task)
    env.reset(seed=seed, options={"spec": load_scene(scene_id), "task": task})
    sim = env.unwrapped.sim
    return task, sim, Expert(sim, task)


def _step(env, action: dict) -> dict:
    _, _, _, _, info = env.step(action)
    assert info["success"], (action["action"], info["error"])
    return info


def _drive(env, gen) -> None:
    """Run one of the expert's action generators to its end."""
    try:
        action = next(gen)
        while True:
            action = gen.send(_step(env, action))
    except StopIteration:
        pass


TOILET_PAPER_TWO = {"task_type": "pick_two_obj_and_place", "object_target": "ToiletPaper",
                    "parent_target": "CounterTop"}


def test_object_deep_in_a_low_drawer_is_reached(env):
    """bathroom_2004_p0, seed 1235463137 (test_unseen episode 89): the second roll of
    toilet paper lies at the bottom of a low drawer. With the camera 1.5 m up no cell is
    within PLANNING_REACH of it, but some are within the interaction range."""
    task, sim, expert = _start(env, "bathroom_2004_p0", 1235463137, **TOILET_PAPER_TWO)
    _drive(env, expert._goto("Drawer_0"))
    _step(env, {"action": "OpenObject", "mask": expert._mask("Drawer_0")})
    assert sim.states["ToiletPaper_1"].parent == "Drawer_0"
    assert plan_to(sim, "ToiletPaper_1") is None  # the case the fallback is for
    assert plan_to(sim, "ToiletPaper_1", reach=FALLBACK_REACH) is not None

    task, _, _ = _start(env, "bathroom_2004_p0", 1235463137, **TOILET_PAPER_TWO)
    result = run_expert(env, task)
    assert result["success"], result


def test_put_in_the_fridge_leaves_the_object_in_reach(env):
    """kitchen_2006_p0, seed 124247817 (test_unseen episode 52): from where the fridge is
    opened no free spot is in view and reach, so the put used to drop the slice on the
    bottom shelf, out of reach. The expert now moves to see a free spot first."""
    _, sim, expert = _start(env, "kitchen_2006_p0", 124247817,
                            task_type="pick_cool_then_place_in_recep", object_target="Apple",
                            parent_target="CounterTop")
    apple = expert._pick_candidates("Apple")[0]
    _drive(env, expert._pickup(apple))
    fridge = expert._receptacle("Fridge")
    _drive(env, expert._goto(fridge))
    _step(env, {"action": "OpenObject", "mask": expert._mask(fridge)})
    sees_spot = _sees_free_spot(sim, fridge)
    here = (sim.agent.camera(), sim.last_view)
    assert not sees_spot(*here)  # the case _goto_put is for: putting here went wrong
    _drive(env, expert._goto_put(fridge))
    assert sees_spot(sim.agent.camera(), sim.last_view)
    _step(env, {"action": "PutObject", "mask": expert._mask(fridge)})
    assert sim.states[apple].parent == fridge
    assert interactable(sim, apple)


def test_sampler_leaves_slack_for_the_live_free_space(env):
    """bathroom_2008_p0, seed 740020553 (test_unseen episode 57): by the spec's exact boxes
    a toilet-paper roll fits on the toilet seat with 0.05 mm to spare; in the live world
    (PyBullet's AABBs) it does not, and the expert found no room."""
    spec = load_scene("bathroom_2008_p0")
    roll = next(o for o in spec.objects if o.cls == "ToiletPaper")
    assert fits_in_spec(spec, [roll.size], "Toilet_0")  # exact boxes: "fits"
    task = _task(task_type="pick_and_place_simple", object_target="ToiletPaper",
                 parent_target="Toilet")
    assert task not in feasible_tasks(spec, "pick_and_place_simple")
    env.reset(seed=740020553, options={"spec": spec})
    assert env.unwrapped.sim.put_spots("Toilet_0", size=roll.size, exclude=(roll.id,)) == []


def test_put_in_a_fridge_behind_its_door_finds_a_view_of_a_free_spot(env):
    """kitchen_2005_p0, seed 1541128958: the open fridge door stands between the agent
    and the cells that see a free shelf spot. The 40 poses nearest the agent all look at
    the door, so the planner's render budget ran out before it reached them; the mug
    went onto the bottom shelf, out of reach ("not visible" when fetching it)."""
    task, sim, expert = _start(env, "kitchen_2005_p0", 1541128958,
                               task_type="pick_cool_then_place_in_recep",
                               object_target="Mug", parent_target="SinkBasin")
    _drive(env, expert._pickup(expert._pick_candidates("Mug")[0]))
    fridge = expert._receptacle("Fridge")
    _drive(env, expert._goto(fridge))
    _step(env, {"action": "OpenObject", "mask": expert._mask(fridge)})
    assert plan_to(sim, fridge, accept=_sees_free_spot(sim, fridge)) is not None

    task, _, _ = _start(env, "kitchen_2005_p0", 1541128958, **task)
    assert run_expert(env, task)["success"]


def test_two_breads_go_on_two_shelves(env):
    """kitchen_2000_p0, seed 1430821507 (test_unseen episode 20): two loaves fit in the
    fridge, on two shelves or side by side, but the old room test (spots at least one
    loaf-length apart in x or y, shelves ignored) found room for one: "no room"."""
    task, sim, _ = _start(env, "kitchen_2000_p0", 1430821507, task_type="pick_two_obj_and_place",
                          object_target="Bread", parent_target="Fridge")
    assert sim.has_room("Fridge_0", [sim.spec_of("Bread_0").size,
                                     sim.spec_of("Bread_1").size],
                        exclude=("Bread_0", "Bread_1"))
    assert run_expert(env, task)["success"]


def test_two_candles_fit_in_a_small_bin(env):
    """bathroom_2004_p0, seed 346396148 (test_unseen episode 49): two candles fit in the
    bin only side by side. Its bottom is more than 1.5 m from the camera, so every spot
    counted as out of reach and the first candle went to the middle, leaving no room for
    the second; reach is now measured to the candle's box, as interactions measure it."""
    task, sim, _ = _start(env, "bathroom_2004_p0", 346396148,
                          task_type="pick_two_obj_and_place", object_target="Candle",
                          parent_target="GarbageCan")
    sizes = [sim.spec_of(c).size for c in ("Candle_0", "Candle_1")]
    assert sim.has_room("GarbageCan_0", sizes, exclude=("Candle_0", "Candle_1"))
    assert run_expert(env, task)["success"]


def test_first_of_two_leaves_room_for_the_second(env):
    """bathroom_2003_p0, seed 411131415 (test_unseen episode 127 after the fixes above):
    no pose sees the bin's bottom, so every spot is awkward and PutObject took the
    middle one first, where the first soap bottle left no room for the second
    ("receptacle full"). Spots that leave room for one more now come first."""
    task, sim, _ = _start(env, "bathroom_2003_p0", 411131415,
                          task_type="pick_two_obj_and_place", object_target="SoapBottle",
                          parent_target="GarbageCan")
    assert run_expert(env, task)["success"]
    bin_ = sim.states["SoapBottle_0"].parent
    assert sim.states["SoapBottle_1"].parent == bin_ and sim.states[bin_].cls == "GarbageCan"


def test_first_of_two_leaves_room_for_a_smaller_second(env):
    """bathroom_0007_p0, seed 2085531247 (train episode 15): no spot of the bin leaves
    room for a second candle as large as the first, but the smaller second one fits next
    to it if the first stands aside; it used to stand in the middle. Spots are now
    judged by the room they leave for the smallest other thing of the held one's class."""
    task, _, _ = _start(env, "bathroom_0007_p0", 2085531247,
                        task_type="pick_two_obj_and_place", object_target="Candle",
                        parent_target="GarbageCan")
    assert run_expert(env, task)["success"]


def test_a_lone_knife_still_goes_to_the_middle_of_the_basin(env):
    """kitchen_1007_p0, seed 18209383 (valid_unseen episode 34): nothing else like the
    knife could share the sink, so its spot keeps the plain order (the basin's middle);
    pushed into a corner it hid behind the rim and could not be fetched again."""
    task, _, _ = _start(env, "kitchen_1007_p0", 18209383,
                        task_type="pick_clean_then_place_in_recep", object_target="Knife",
                        parent_target="DiningTable")
    assert run_expert(env, task)["success"]


def test_expert_is_deterministic(env):
    runs = []
    for _ in range(2):
        task, _, _ = _start(env, "bathroom_2004_p0", 1235463137, **TOILET_PAPER_TWO)
        actions = []
        run_expert(env, task, on_step=lambda a, o, i, sg: actions.append(
            (a["action"], None if "mask" not in a else int(np.flatnonzero(a["mask"]).sum()))))
        runs.append(actions)
    assert runs[0] == runs[1]


def test_two_slices_are_two_different_slices(env):
    """kitchen_2008_p0, seed 1955542348: the second PickupObject of a sliced two_obj task
    must not take the slice just delivered (the goal needs two slices there)."""
    task, _, _ = _start(env, "kitchen_2008_p0", 1955542348, task_type="pick_two_obj_and_place",
                        object_target="Potato", parent_target="CounterTop", object_sliced=True)
    picked = []
    result = run_expert(env, task, on_step=lambda a, o, i, sg: picked.append(
        i["privileged"]["target"]) if a["action"] == "PickupObject" else None)
    slices = [p for p in picked if p.startswith("PotatoSliced")]
    assert len(slices) == 2 and slices[0] != slices[1]
    assert result["success"], result


def test_what_the_expert_reads_from_the_simulator(env):
    """The simulator's public view for the expert: the last observation (instances and
    depth) and each thing's mask in it, the specs of things, which faucets fill a basin."""
    from ecl_sim.camera import FAR
    obs, _ = env.reset(seed=0, options={"scene": "bathroom_0001_p0"})
    sim = env.sim
    instance, depth = sim.last_view
    assert np.array_equal(instance, obs["instance"])
    assert np.array_equal(np.clip(depth, 0.0, FAR), obs["depth"])
    idx = int(np.unique(instance[instance > 0])[0])
    thing = sim.instance_ids[idx]
    mask = sim.instance_mask(thing)
    assert mask.dtype == bool and mask.any() and np.array_equal(mask, instance == idx)
    assert sim.spec_of(thing).id == thing
    basins = [f.id for f in sim.spec.fixtures if f.cls == "SinkBasin"]
    faucets = sorted(f.id for f in sim.spec.fixtures if f.cls == "Faucet")
    assert len(basins) == len(faucets) == 2
    assert sorted(f for b in basins for f in sim.faucets_of(b)) == faucets  # one basin each

    def gap(a: str, b: str) -> float:
        pa, pb = sim.spec_of(a).pose, sim.spec_of(b).pose
        return float(np.hypot(pa.x - pb.x, pa.y - pb.y))
    for b in basins:
        for f in sim.faucets_of(b):
            assert gap(f, b) == min(gap(f, other) for other in basins)  # the nearest
