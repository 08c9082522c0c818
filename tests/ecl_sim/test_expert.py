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


def test_object_deep_in_a_low_drawer_is_reached(env):
    """bathroom_2004_p0, seed 1235463137 (test_unseen episode 89): the second roll of
    toilet paper lies at the bottom of a low drawer. With the camera 1.5 m up no cell is
    within PLANNING_REACH of it, but some are within the interaction range."""
    task = _task(task_type="pick_two_obj_and_place", object_target="ToiletPaper",
                 parent_target="CounterTop")
    spec = load_scene("bathroom_2004_p0")
    env.reset(seed=1235463137, options={"spec": spec, "task": task})
    sim = env.unwrapped.sim
    expert = Expert(sim, task)
    _drive(env, expert._goto("Drawer_0"))
    _step(env, {"action": "OpenObject", "mask": expert._mask("Drawer_0")})
    assert sim.states["ToiletPaper_1"].parent == "Drawer_0"
    assert plan_to(sim, "ToiletPaper_1") is None  # the case the fallback is for
    assert plan_to(sim, "ToiletPaper_1", reach=FALLBACK_REACH) is not None

    env.reset(seed=1235463137, options={"spec": spec, "task": task})
    result = run_expert(env, task)
    assert result["success"], result


def test_put_in_the_fridge_leaves_the_object_in_reach(env):
    """kitchen_2006_p0, seed 124247817 (test_unseen episode 52): from where the fridge is
    opened no free spot is in view and reach, so the put used to drop the slice on the
    bottom shelf, out of reach. The expert now moves to see a free spot first."""
    task = _task(task_type="pick_cool_then_place_in_recep", object_target="Apple",
                 parent_target="CounterTop")
    spec = load_scene("kitchen_2006_p0")
    env.reset(seed=124247817, options={"spec": spec, "task": task})
    sim = env.unwrapped.sim
    expert = Expert(sim, task)
    apple = expert._pick_candidates("Apple")[0]
    _drive(env, expert._pickup(apple))
    fridge = expert._receptacle("Fridge")
    _drive(env, expert._goto(fridge))
    _step(env, {"action": "OpenObject", "mask": expert._mask(fridge)})
    sees_spot = _sees_free_spot(sim, fridge)
    here = (sim.agent.camera(), (sim._last_instance, sim._last_depth))
    assert not sees_spot(*here)  # the case _goto_put is for: putting here went wrong
    _drive(env, expert._goto_put(fridge))
    assert sees_spot(sim.agent.camera(), (sim._last_instance, sim._last_depth))
    _step(env, {"action": "PutObject", "mask": expert._mask(fridge)})
    assert sim.states[apple].parent == fridge
    assert interactable(sim, apple)


def test_sampler_leaves_slack_for_the_live_free_space(env):
    """bathroom_2008_p0, seed 740020553 (test_unseen episode 57): by the spec's exact boxes
    a toilet-paper roll fits on the toilet seat with 0.05 mm to spare; in the live world
    (PyBullet's AABBs) it does not, and the expert found no room."""
    spec = load_scene("bathroom_2008_p0")
    roll = next(o for o in spec.objects if o.cls == "ToiletPaper")
    assert fits_in_spec(spec, roll.size, "Toilet_0")  # exact boxes: "fits"
    task = _task(task_type="pick_and_place_simple", object_target="ToiletPaper",
                 parent_target="Toilet")
    assert task not in feasible_tasks(spec, "pick_and_place_simple")
    env.reset(seed=740020553, options={"spec": spec})
    assert env.unwrapped.sim.put_spots("Toilet_0", size=roll.size, exclude=(roll.id,)) == []


def test_expert_is_deterministic(env):
    task = _task(task_type="pick_two_obj_and_place", object_target="ToiletPaper",
                 parent_target="CounterTop")
    spec = load_scene("bathroom_2004_p0")
    runs = []
    for _ in range(2):
        env.reset(seed=1235463137, options={"spec": spec, "task": task})
        actions = []
        run_expert(env, task, on_step=lambda a, o, i, sg: actions.append(
            (a["action"], None if "mask" not in a else int(np.flatnonzero(a["mask"]).sum()))))
        runs.append(actions)
    assert runs[0] == runs[1]


def test_two_slices_are_two_different_slices(env):
    """kitchen_2008_p0, seed 1955542348: the second PickupObject of a sliced two_obj task
    must not take the slice just delivered (the goal needs two slices there)."""
    task = _task(task_type="pick_two_obj_and_place", object_target="Potato",
                 parent_target="CounterTop", object_sliced=True)
    env.reset(seed=1955542348, options={"spec": load_scene("kitchen_2008_p0"), "task": task})
    picked = []
    result = run_expert(env, task, on_step=lambda a, o, i, sg: picked.append(
        i["privileged"]["target"]) if a["action"] == "PickupObject" else None)
    slices = [p for p in picked if p.startswith("PotatoSliced")]
    assert len(slices) == 2 and slices[0] != slices[1]
    assert result["success"], result
