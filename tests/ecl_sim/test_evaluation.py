"""The evaluation harness: episodes, the agent protocol, records, sweeps and reports."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ecl_sim import error_modes, report
from ecl_sim.actions import ActionError
from ecl_sim.agent import agent_view, check_agent
from ecl_sim.env import HouseholdEnv
from ecl_sim.evaluation import (evaluate, load_records, make_episode, run_episode,
                                start_frame_to_world, summarize_records)
from ecl_sim.expert_agent import ExpertAgent

SIZE = 64


@pytest.fixture(scope="module")
def env():
    e = HouseholdEnv(width=SIZE, height=SIZE)
    yield e
    e.close()


class Spinner:
    """A sensors-only agent that turns a few times, then stops."""

    access = "sensors"

    def __init__(self, turns=3, bad=False):
        self.turns, self.bad, self.seen = turns, bad, []

    def reset(self, start):
        self.n = 0
        self.start = start

    def act(self, observation):
        self.seen.append(sorted(observation))
        self.n += 1
        if self.bad:
            return {"action": "PickupObject"}  # no mask: an agent bug
        return {"action": "RotateLeft" if self.n <= self.turns else "Stop"}


def test_episodes_are_deterministic_and_solved_by_the_expert(env):
    a, b = make_episode(env, "valid_unseen", 3), make_episode(env, "valid_unseen", 3)
    assert a == b
    assert a.expert_steps >= 2 and a.goal_total >= 1 and a.instruction
    assert make_episode(env, "valid_unseen", 4).seed != a.seed


def test_expert_through_the_protocol_succeeds_with_path_weight_one(env):
    ep = make_episode(env, "valid_seen", 0)
    rec = run_episode(env, ExpertAgent(), ep)
    assert rec["success"] and rec["strict_success"] and rec["error_mode"] is None
    assert rec["agent_steps"] == ep.expert_steps
    s = summarize_records([rec])
    assert s["SR"] == s["PLWSR"] == s["GC"] == 1.0


def test_sensor_agents_see_no_privileged_data(env):
    agent = Spinner()
    rec = run_episode(env, agent, make_episode(env, "valid_seen", 1))
    assert all(keys == ["last_action_success", "odometry", "rgb"] for keys in agent.seen)
    assert agent.start.privileged is None and agent.start.width == SIZE
    assert rec["agent_steps"] == 4 and rec["end_reason"] == "stop" and not rec["success"]
    assert rec["error_mode"] == "others"


def test_oracle_view_has_ground_truth_but_no_info():
    obs = {"rgb": np.zeros((2, 2, 3), np.uint8), "odometry": np.zeros(4),
           "depth": np.ones((2, 2)), "instance": np.zeros((2, 2), int)}
    info = {"success": True, "privileged": {"instances": {3: ("Apple_0", "Apple")}}}
    view = agent_view("oracle", obs, info)
    assert view["instance_classes"] == {3: "Apple"} and "info" not in view
    with pytest.raises(TypeError, match="access"):
        check_agent(type("A", (), {"access": "god", "reset": lambda s, x: 0,
                                   "act": lambda s, o: 0})())


def test_an_agent_returning_a_bad_action_gets_a_clear_error(env):
    with pytest.raises(ActionError, match="PickupObject needs a boolean mask"):
        run_episode(env, Spinner(bad=True), make_episode(env, "valid_seen", 1))


def _rec(success, actions, events=(), end="stop", met=None):
    return {"success": success, "actions": list(actions), "agent_events": list(events),
            "end_reason": end, "task_type": "pick_and_place_simple",
            "goal_met": 1 if success else (met or 0), "goal_total": 1,
            "strict_success": success, "agent_steps": len(actions) or 1, "expert_steps": 5}


def test_error_modes_from_hand_made_logs():
    blocked = {"action": "MoveAhead", "success": False, "error": "blocked"}
    far = {"action": "PickupObject", "success": False, "error": "too far"}
    nothing = {"action": "PickupObject", "success": False, "error": "no object under mask"}
    wrong = {"action": "PickupObject", "success": True, "intent": "Apple",
             "target_class": "Tomato"}
    assert error_modes.classify(_rec(True, [blocked])) is None
    assert error_modes.classify(_rec(False, [], [{"event": "target_not_found"}])) == "grounding"
    assert error_modes.classify(_rec(False, [wrong])) == "grounding"
    assert error_modes.classify(_rec(False, [blocked] * 7 + [far] * 3, end="max_failures")) \
        == "collision"
    assert error_modes.classify(_rec(False, [blocked, far, far], end="max_failures")) == "blocking"
    assert error_modes.classify(_rec(False, [blocked, nothing])) == "interaction"
    assert error_modes.classify(_rec(False, [blocked])) == "collision"
    assert error_modes.classify(_rec(False, [{"action": "LookUp", "success": False}])) == "others"
    counts = error_modes.count_modes([_rec(False, [blocked]), _rec(True, [])])
    assert counts["collision"] == 1 and sum(counts.values()) == 1


def test_sweep_resumes_and_reports(tmp_path):
    out = tmp_path / "expert"
    s1 = evaluate(ExpertAgent, "valid_seen", 2, out, workers=0, progress=False, width=SIZE,
                  height=SIZE)
    assert s1["episodes"] == 2 and s1["SR"] == 1.0 and s1["complete"]
    first = (out / "valid_seen" / "0000.json").read_text()
    s2 = evaluate(ExpertAgent, "valid_seen", 3, out, workers=0, progress=False, width=SIZE,
                  height=SIZE)
    assert s2["episodes"] == 3 and (out / "valid_seen" / "0000.json").read_text() == first
    results = report.merge_results(tmp_path / "results.json", "expert", "valid_seen", s2)
    table = report.table1(results)
    assert "expert | 100.00 | 100.00 | 100.00 | 100.00 | – " in table
    assert table.splitlines()[2].split(" | ")[-3] == "–"     # no unseen split: no gap
    both = {"a": {"valid_seen": {"SR": 0.5, "episodes": 4},
                  "valid_unseen": {"SR": 0.75, "episodes": 4,
                                   "provenance": {"run": {"training": "GT masks"}}}}}
    assert "| -25.00 | 4 / 4 | GT masks" in report.table1(both)
    assert report.plot(results, tmp_path / "plots")[0].stat().st_size > 1000
    (out / "valid_seen" / "0001.json").write_text("{truncated")
    with pytest.raises(ValueError, match="0001.json"):
        load_records(out, "valid_seen")


def test_layers_move_from_the_start_frame_into_the_world():
    class Start:
        x, y, yaw = 1.0, 2.0, 90.0
    obst = np.zeros((4, 6), bool)
    obst[0, 5] = True  # row = y index 0, column = x index 5: ahead of the start
    out = start_frame_to_world({"nav_goal": (1.0, 0.0), "bev_obstacle": obst,
                                "bev_frame": (0.0, 0.0, 0.5)}, Start)
    assert np.allclose(out["nav_goal"], (1.0, 3.0))  # ahead = +y in the world at yaw 90
    r, c = np.argwhere(out["bev_obstacle"])[0]
    x0, y0, cell = out["bev_frame"]
    assert np.allclose((x0 + c * cell, y0 + r * cell), (1.0, 2.0 + 2.5))


def test_records_are_plain_json(tmp_path, env):
    rec = run_episode(env, Spinner(1), make_episode(env, "valid_seen", 2))
    assert json.loads(json.dumps(rec)) == rec
