"""The embodied environment: every action's success and failure paths and every state change."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import ecl_sim  # noqa: F401  (registers the env)
from ecl_sim.actions import ActionError
from ecl_sim.env import HouseholdEnv

from .conftest import SIZE, find_scene


def test_gym_make_and_check_env():
    from gymnasium.utils.env_checker import check_env
    env = gym.make("ECLSim/Household-v0", scene=find_scene(), width=64, height=64)
    try:
        check_env(env.unwrapped, skip_render_check=False)
    finally:
        env.close()


def test_observation_contents(make_env):
    env, drv = make_env(find_scene())
    obs = env._obs
    assert obs["rgb"].shape == (SIZE, SIZE, 3) and obs["rgb"].dtype == np.uint8
    assert obs["depth"].dtype == np.float32 and 0.05 < obs["depth"].min() < obs["depth"].max() < 12
    ids = set(np.unique(obs["instance"])) - {0}
    table = env._info(None, env.sim.snapshot())["privileged"]["instances"]
    assert ids and ids <= set(table)  # instance ids are scene ids, not body ids
    assert all(isinstance(table[i][0], str) for i in ids)


def test_move_rotate_look_and_odometry(make_env):
    env, drv = make_env(find_scene())
    for _ in range(4):  # turn until the way ahead is free
        a = env.sim.agent
        x, y, yaw = a.x, a.y, a.yaw
        _, _, _, _, info = env.step("MoveAhead")
        if info["success"]:
            break
        env.step("RotateLeft")
    assert info["success"]
    a = env.sim.agent
    assert a.x - x == pytest.approx(0.25 * math.cos(math.radians(yaw)), abs=1e-6)
    assert a.y - y == pytest.approx(0.25 * math.sin(math.radians(yaw)), abs=1e-6)
    assert env._obs["odometry"][:2] == pytest.approx([0.25, 0.0], abs=1e-6)
    env.step("RotateLeft")
    assert env.sim.agent.yaw == (yaw + 90) % 360
    assert env._obs["odometry"][2] == pytest.approx(math.pi / 2)
    env.step("LookDown")
    assert env._obs["odometry"][3] == pytest.approx(math.radians(15))


def test_move_into_wall_is_blocked_and_changes_nothing(make_env):
    env, drv = make_env(find_scene())
    for _ in range(60):
        before = env.sim.agent_pose()
        _, _, _, _, info = env.step("MoveAhead")
        if not info["success"]:
            assert info["error"] == "blocked"
            assert env.sim.agent_pose() == before
            assert not env._obs["odometry"].any()
            return
    pytest.fail("never blocked")


def test_look_limits(make_env):
    env, _ = make_env(find_scene())
    assert env.sim.agent.horizon == 30
    for _ in range(2):
        assert env.step("LookDown")[4]["success"]
    _, _, _, _, info = env.step("LookDown")
    assert env.sim.agent.horizon == 60 and info["error"] == "horizon limit"
    for _ in range(6):
        assert env.step("LookUp")[4]["success"]
    _, _, _, _, info = env.step("LookUp")
    assert env.sim.agent.horizon == -30 and info["error"] == "horizon limit"


def test_pickup_and_put_on_counter(make_env):
    env, drv = make_env(find_scene(objects=("Apple",)))
    apple = drv.first("Apple", where=lambda i: drv.state(i)["parent"] is not None and
                      env.sim.states[drv.state(i)["parent"]].cls == "CounterTop")
    info = drv.act("PickupObject", apple)
    assert info["success"], info["error"]
    st = drv.state(apple)
    assert st["held"] and st["parent"] is None and env.sim.held == apple
    assert (env._obs["instance"] == env.sim.instance_ids.index(apple)).sum() > 50  # in view
    # Walking carries it along.
    env.step("RotateLeft")
    assert (env._obs["instance"] == env.sim.instance_ids.index(apple)).any()
    counter = drv.first("CounterTop")
    info = drv.act("PutObject", counter)
    assert info["success"], info["error"]
    assert drv.state(apple)["parent"] == counter and env.sim.held is None
    pos, _ = env.sim.object_pose(apple)
    lo, hi = env.sim.world.aabb(counter)
    assert lo[0] - 0.01 <= pos[0] <= hi[0] + 0.01 and abs(pos[2] - hi[2]) < 0.03


def test_pickup_failures(make_env):
    env, drv = make_env(find_scene(objects=("Apple", "Mug")))
    counter = drv.first("CounterTop")
    info = drv.act("PickupObject", counter)
    assert not info["success"] and info["error"] == "not pickupable"
    apple = drv.first("Apple", where=lambda i: not _inside_closed(env, i))
    assert drv.act("PickupObject", apple)["success"]
    mug = drv.first("Mug", where=lambda i: not _inside_closed(env, i))
    before = env.sim.snapshot()
    info = drv.act("PickupObject", mug)
    assert info["error"] == "hands full" and env.sim.snapshot() == before


def _inside_closed(env, thing_id):
    parent = env.sim.states[thing_id].parent
    return parent is not None and env.sim.states[parent].cls in ("Fridge", "Cabinet", "Drawer",
                                                                 "Microwave")


def test_mask_errors(make_env):
    env, _ = make_env(find_scene())
    _, _, _, _, info = env.step({"action": "PickupObject", "mask": np.zeros((SIZE, SIZE), bool)})
    assert info["error"] == "empty mask"
    with pytest.raises(ActionError, match="mask shape"):
        env.step({"action": "PickupObject", "mask": np.ones((3, 3), bool)})
    with pytest.raises(ActionError, match="unknown action 'Fly'"):
        env.step({"action": "Fly"})
    with pytest.raises(ActionError, match="out of range"):
        env.step(99)
    # A mask over a far-away thing: too far (the room shell is never a target).
    far = env._obs["depth"] > 3.0
    if (env._obs["instance"][far] > 0).any():
        mask = far & (env._obs["instance"] > 0)
        _, _, _, _, info = env.step({"action": "PickupObject", "mask": mask})
        assert info["error"] in ("too far", "not pickupable")


def test_open_close_fridge_and_put_inside_cools(make_env):
    env, drv = make_env(find_scene(fixtures=("Fridge",), objects=("Apple",)))
    fridge = drv.first("Fridge")
    apple = drv.first("Apple", where=lambda i: not _inside_closed(env, i))
    assert drv.act("PickupObject", apple)["success"]
    info = drv.act("PutObject", fridge)
    assert info["error"] == "receptacle closed" and env.sim.held == apple
    info = drv.act("OpenObject", fridge)
    assert info["success"] and drv.state(fridge)["open"]
    assert env.sim.world.joint(fridge) > 1.0  # the door turned on its hinge
    assert drv.act("OpenObject", fridge)["error"] == "already open"
    info = drv.act("PutObject", fridge)
    assert info["success"], info["error"]
    assert drv.state(apple)["parent"] == fridge and not drv.state(apple)["cold"]
    assert drv.act("CloseObject", fridge)["success"]
    assert drv.state(apple)["cold"] and not drv.state(fridge)["open"]


def test_drawer_contents_ride_with_the_drawer(make_env):
    scene = _scene_with_object_in("Drawer")
    env, drv = make_env(scene)
    obj = next(i for i, s in env.sim.states.items() if s.parent is not None
               and env.sim.states[s.parent].cls == "Drawer")
    drawer = env.sim.states[obj].parent
    before, _ = env.sim.object_pose(obj)
    info = drv.act("OpenObject", drawer)
    assert info["success"], info["error"]
    after, _ = env.sim.object_pose(obj)
    assert np.linalg.norm(after - before) > 0.2
    assert drv.state(obj)["parent"] == drawer


def _scene_with_object_in(cls):
    from ecl_sim.splits import list_scenes, load_scene
    for scene_id in list_scenes("train"):
        spec = load_scene(scene_id)
        holders = {f.id for f in spec.fixtures if f.cls == cls}
        if any(o.receptacle in holders for o in spec.objects):
            return scene_id
    raise LookupError(cls)


def test_microwave_heats_and_glows(make_env):
    env, drv = make_env(find_scene(fixtures=("Microwave",), objects=("Potato",)))
    mw = drv.first("Microwave")
    potato = drv.first("Potato", where=lambda i: not _inside_closed(env, i))
    assert drv.act("PickupObject", potato)["success"]
    assert drv.act("OpenObject", mw)["success"]
    assert drv.act("PutObject", mw)["success"]
    assert drv.act("CloseObject", mw)["success"]
    pix = drv.mask(mw)
    before = env._obs["rgb"][pix].mean(axis=0)
    info = drv.act("ToggleObjectOn", mw)
    assert info["success"] and drv.state(mw)["on"]
    assert drv.state(potato)["hot"]
    after = env._obs["rgb"][drv.mask(mw)].mean(axis=0)
    assert np.abs(after - before).sum() > 10  # a lit microwave looks different
    assert drv.act("ToggleObjectOn", mw)["error"] == "already on"
    assert drv.act("ToggleObjectOff", mw)["success"] and not drv.state(mw)["on"]


def test_faucet_cleans_what_is_in_the_basin(make_env):
    scene = find_scene(fixtures=("SinkBasin", "Faucet"), objects=("Mug",))
    env, drv = make_env(scene)
    mug = drv.first("Mug", where=lambda i: not _inside_closed(env, i))
    basin = drv.first("SinkBasin")
    faucet = next(f for f, b in env.sim._faucet_basin.items() if b == basin)
    env.sim.states[mug].dirty = True  # start dirty to see the tint go
    env.sim._apply_tint(mug)
    assert drv.act("PickupObject", mug)["success"]
    assert drv.act("PutObject", basin)["success"]
    assert drv.state(mug)["parent"] == basin and drv.state(mug)["dirty"]
    info = drv.act("ToggleObjectOn", faucet)
    assert info["success"], info["error"]
    assert drv.state(mug)["clean"] and not drv.state(mug)["dirty"]
    assert faucet in env.sim._water  # a running faucet shows water
    assert drv.act("ToggleObjectOff", faucet)["success"] and faucet not in env.sim._water


def test_stove_burner_heats_pan(make_env):
    env, drv = make_env(find_scene(fixtures=("StoveBurner",), objects=("Pan",)))
    pan = drv.first("Pan", where=lambda i: not _inside_closed(env, i))
    assert drv.act("PickupObject", pan)["success"]
    burner = drv.first("StoveBurner")
    info = drv.act("PutObject", burner)
    assert info["success"], info["error"]
    assert drv.act("ToggleObjectOn", burner)["success"]
    assert drv.state(pan)["hot"]


def test_slice_needs_a_knife_and_makes_visible_slices(make_env):
    env, drv = make_env(find_scene(objects=("Apple", "Knife")))
    apple = drv.first("Apple", where=lambda i: not _inside_closed(env, i))
    info = drv.act("SliceObject", apple)
    assert info["error"] == "no knife held"
    knife = drv.first("Knife", where=lambda i: not _inside_closed(env, i))
    assert drv.act("PickupObject", knife)["success"]
    info = drv.act("SliceObject", apple)
    assert info["success"], info["error"]
    st = env.sim.snapshot()["objects"]
    assert st[apple]["sliced"]
    slices = [i for i, s in st.items() if s["slice_of"] == apple]
    assert len(slices) >= 3 and all(st[i]["cls"] == "AppleSliced" for i in slices)
    visible = {env.sim.instance_ids[i] for i in np.unique(env._obs["instance"]) if i}
    assert visible & set(slices) and apple not in visible


def test_lamp_toggles_and_looks_different(make_env):
    env, drv = make_env(find_scene(fixtures=("FloorLamp",)))
    lamp = drv.first("FloorLamp")
    drv.goto(lamp)
    before = env._obs["rgb"][drv.mask(lamp)].mean(axis=0)
    assert drv.act("ToggleObjectOn", lamp, goto=False)["success"]
    after = env._obs["rgb"][drv.mask(lamp)].mean(axis=0)
    assert (after - before).sum() > 20


def test_not_openable_not_toggleable(make_env):
    env, drv = make_env(find_scene())
    counter = drv.first("CounterTop")
    assert drv.act("OpenObject", counter)["error"] == "not openable"
    assert drv.act("ToggleObjectOn", counter, goto=False)["error"] == "not toggleable"
    assert drv.act("PutObject", counter, goto=False)["error"] == "hands empty"


def test_stop_ends_episode_and_later_actions_fail(make_env):
    env, _ = make_env(find_scene())
    _, _, terminated, _, _ = env.step("Stop")
    assert terminated
    pose = env.sim.agent_pose()
    _, _, terminated, _, info = env.step("MoveAhead")
    assert terminated and not info["success"] and "episode over" in info["error"]
    assert env.sim.agent_pose() == pose


def test_failure_limit_truncates(make_env):
    env, _ = make_env(find_scene(), max_failures=3)
    for _ in range(3):
        _, _, terminated, truncated, _ = env.step({"action": "PickupObject",
                                                   "mask": np.zeros((SIZE, SIZE), bool)})
    assert truncated and not terminated


def test_same_seed_same_actions_same_observations():
    scene = find_scene(objects=("Apple",))
    rng = np.random.default_rng(3)
    actions = [int(a) for a in rng.integers(0, 5, size=12)]
    runs = []
    for _ in range(2):
        env = HouseholdEnv(scene=scene, width=64, height=64)
        obs, _ = env.reset(seed=1)
        frames = [obs["rgb"].copy()]
        for a in actions:
            obs, *_ = env.step(a)
            frames.append(obs["rgb"].copy())
        runs.append(np.stack(frames))
        env.close()
    assert np.array_equal(runs[0], runs[1])


def test_remaining_failure_reasons_change_nothing(make_env):
    env, drv = make_env(find_scene(fixtures=("Fridge", "CoffeeMachine"), objects=("Apple", "Knife")))
    fridge = drv.first("Fridge")
    before = env.sim.snapshot()
    assert drv.act("CloseObject", fridge)["error"] == "already closed"
    assert drv.act("ToggleObjectOff", drv.first("CoffeeMachine"))["error"] == "already off"
    assert env.sim.snapshot() == before
    knife = drv.first("Knife", where=lambda i: not _inside_closed(env, i))
    assert drv.act("PickupObject", knife)["success"]
    assert drv.act("SliceObject", fridge)["error"] == "not sliceable"
    machine = drv.first("CoffeeMachine")
    info = drv.act("PutObject", machine)
    assert info["error"] == "CoffeeMachine does not accept Knife" and env.sim.held == knife


def test_in_image_agrees_with_projecting_each_point(make_env):
    """The planner's cheap view test (``in_image``) is the vectorised ``_project``."""
    from ecl_sim.camera import CameraPose
    env, _ = make_env(find_scene())
    sim = env.sim
    rng = np.random.default_rng(0)
    points = rng.uniform([0, 0, 0], [6, 6, 2.5], size=(500, 3))
    for _ in range(8):
        pose = CameraPose(*rng.uniform(0, 6, 2), 90.0 * int(rng.integers(4)),
                          float(rng.choice([-30, 0, 30, 60])))
        expected = [sim._project(q, pose) is not None for q in points]
        assert sim.in_image(points, pose).tolist() == expected


# --- render_mode, the default task, the privileged record ----------------------------------

def test_render_follows_render_mode():
    assert HouseholdEnv.metadata["render_modes"] == ["rgb_array"]
    with pytest.raises(ValueError, match="render_mode"):
        HouseholdEnv(render_mode="human")
    scene = find_scene()
    quiet = HouseholdEnv(scene=scene, width=64, height=64)
    frames = HouseholdEnv(scene=scene, width=64, height=64, render_mode="rgb_array")
    try:
        assert frames.render() is None  # nothing to show before reset
        obs, _ = frames.reset(seed=0)
        assert np.array_equal(frames.render(), obs["rgb"])
        obs, *_ = frames.step("RotateLeft")
        assert np.array_equal(frames.render(), obs["rgb"])
        quiet.reset(seed=0)
        assert quiet.render() is None
    finally:
        quiet.close()
        frames.close()


def test_reset_without_a_task_option_samples_one_from_the_seed():
    from ecl_sim.splits import load_scene
    from ecl_sim.tasks import sample_task
    scene = find_scene()
    spec = load_scene(scene)
    env = HouseholdEnv(scene=scene, width=64, height=64)
    try:
        for seed in (0, 1, 2):  # the first computes the scene's feasible tasks, then cached
            _, info = env.reset(seed=seed)
            task = info["privileged"]["task"]
            assert task == sample_task(spec, np.random.default_rng(seed)), seed
            assert info["privileged"]["goal_conditions"][1] > 0  # reward can move
        assert env.reset(seed=1, options={"task": "sample"})[1]["privileged"]["task"] == \
            sample_task(spec, np.random.default_rng(1))
        _, info = env.reset(seed=1, options={"task": None})  # explicitly none
        assert info["privileged"]["task"] is None
        assert info["privileged"]["goal_conditions"] == [0, 0]
        assert env.step("RotateLeft")[1] == 0.0
        with pytest.raises(ValueError, match=r"options\['task'\].*'smaple'"):
            env.reset(seed=0, options={"task": "smaple"})
        with pytest.raises(TypeError, match=r"options\['task'\].*int"):
            env.reset(seed=0, options={"task": 3})
        with pytest.raises(ValueError, match="task.task_type"):
            env.reset(seed=0, options={"task": {"object_target": "Apple"}})
    finally:
        env.close()


def test_same_seed_same_scene_and_task_from_the_split():
    env = HouseholdEnv(width=64, height=64)
    try:
        picks = [(p["scene_id"], p["task"]) for p in
                 (env.reset(seed=s)[1]["privileged"] for s in (7, 8, 7))]
    finally:
        env.close()
    assert picks[0] == picks[2] and picks[0][1] is not None


def test_privileged_record_reads_like_a_dict_pickles_and_compares():
    import pickle

    from ecl_sim.env import Privileged
    env = HouseholdEnv(scene=find_scene(), width=64, height=64)
    try:
        _, info = env.reset(seed=0)
    finally:
        env.close()
    priv = info["privileged"]
    assert isinstance(priv, Privileged) and not isinstance(priv, dict)
    assert set(priv) == {"scene_id", "agent", "target", "instances", "state", "task",
                         "goal_conditions", "navigable"}
    nav = priv["navigable"]
    assert nav["free"].dtype == bool and nav["free"].any() and priv.get("target") is None
    copy = pickle.loads(pickle.dumps(priv))
    assert copy == priv and dict(copy).keys() == priv.keys()
    copy["navigable"]["free"][0, 0] = not copy["navigable"]["free"][0, 0]
    assert copy != priv
    with pytest.raises(TypeError):
        priv["task"] = None  # read-only
    off = HouseholdEnv(scene=find_scene(), width=64, height=64, privileged=False)
    try:
        _, info = off.reset(seed=0, options={"task": None})
        assert "privileged" not in info and "privileged" not in off.step("RotateLeft")[4]
    finally:
        off.close()
    with pytest.raises(TypeError, match="privileged"):
        HouseholdEnv(privileged="no")
