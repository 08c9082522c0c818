"""Tests for ecl_sim.metrics against hand-computed values."""

import pytest

from ecl_sim.metrics import by_task_type, path_weight, summarize


def ep(task_type, met, total, agent, expert, strict=None):
    success = met == total
    return {"task_type": task_type, "goal_met": met, "goal_total": total, "success": success,
            "strict_success": success if strict is None else strict,
            "agent_steps": agent, "expert_steps": expert}


SIMPLE, HEAT = "pick_and_place_simple", "pick_heat_then_place_in_recep"
TWO, MOVE = "pick_two_obj_and_place", "pick_and_place_with_movable_recep"

LOG = [
    ep(SIMPLE, 1, 1, agent=10, expert=10),              # w = 1
    ep(HEAT, 2, 3, agent=30, expert=15),                # L > L*: w = 0.5
    ep(TWO, 0, 2, agent=0, expert=5),                   # L = 0: w = 1
    ep(MOVE, 3, 3, agent=8, expert=20, strict=False),   # L < L*: w = 1; door left open
    ep(SIMPLE, 1, 1, agent=40, expert=10),              # w = 0.25
]


def test_summarize_hand_computed():
    got = summarize(LOG)
    # sum L* = 10 + 15 + 5 + 20 + 10 = 60
    assert got == pytest.approx({
        "SR": 3 / 5,
        "strict_SR": 2 / 5,
        "GC": (1 + 2 + 0 + 3 + 1) / (1 + 3 + 2 + 3 + 1),             # 0.7 pooled
        "PLWSR": (1 * 10 + 0 + 0 + 1 * 20 + 0.25 * 10) / 60,          # 32.5 / 60
        "PLWGC": (1 * 10 + (2 / 3) * 0.5 * 15 + 0 + 1 * 20 + 0.25 * 10) / 60,  # 37.5 / 60
        "episodes": 5,
    })
    mean_of_ratios = (1 + 2 / 3 + 0 + 1 + 1) / 5
    assert got["GC"] != pytest.approx(mean_of_ratios)


def test_gc_is_pooled_not_mean_of_ratios():
    got = summarize([ep(SIMPLE, 1, 1, 5, 5), ep(HEAT, 0, 3, 5, 5)])
    assert got["GC"] == pytest.approx(1 / 4)  # mean of ratios would be 0.5


@pytest.mark.parametrize("agent,expert,plw", [
    (5, 10, 1.0),     # L < L*: weight capped at 1
    (10, 10, 1.0),
    (20, 10, 0.5),    # L > L*
    (0, 10, 1.0),     # L = 0 guard
])
def test_path_length_weight(agent, expert, plw):
    assert path_weight(agent, expert) == pytest.approx(plw)
    got = summarize([ep(SIMPLE, 1, 1, agent, expert)])
    assert got["PLWSR"] == pytest.approx(plw)
    assert got["PLWGC"] == pytest.approx(plw)


def test_plw_weights_by_expert_length():
    # A long expert demo counts more: (1 * 1 * 30 + 0.5 * 0.5 * 10) / 40
    got = summarize([ep(SIMPLE, 1, 1, 30, 30), ep(TWO, 1, 2, 20, 10)])
    assert got["PLWSR"] == pytest.approx(30 / 40)
    assert got["PLWGC"] == pytest.approx((30 + 2.5) / 40)


def test_by_task_type():
    got = by_task_type(LOG)
    assert list(got) == [SIMPLE, TWO, HEAT, MOVE]  # TASK_TYPES order
    assert got[SIMPLE] == pytest.approx({"SR": 1.0, "strict_SR": 1.0, "GC": 1.0,
                                         "PLWSR": (10 + 2.5) / 20, "PLWGC": (10 + 2.5) / 20,
                                         "episodes": 2})
    assert got[HEAT] == pytest.approx({"SR": 0.0, "strict_SR": 0.0, "GC": 2 / 3, "PLWSR": 0.0,
                                       "PLWGC": (2 / 3) * 0.5 * 15 / 15, "episodes": 1})
    assert got[MOVE]["strict_SR"] == 0.0 and got[MOVE]["SR"] == 1.0


def _drop(key):
    e = dict(LOG[0])
    del e[key]
    return e


@pytest.mark.parametrize("episodes,msg", [
    ([], "episodes: empty list"),
    ("log", "episodes: expected a list"),
    ([LOG[0], "x"], "episodes[1]: expected a dict"),
    ([LOG[0], _drop("expert_steps")], "episodes[1].expert_steps: missing key"),
    ([_drop("goal_met")], "episodes[0].goal_met: missing key"),
    ([{**LOG[0], "task_type": "dance"}], "episodes[0].task_type: unknown task type"),
    ([{**LOG[0], "goal_total": 0, "goal_met": 0}], "episodes[0].goal_total: expected at least 1"),
    ([{**LOG[1], "goal_met": 4}], "episodes[0].goal_met: 4 exceeds goal_total 3"),
    ([{**LOG[0], "expert_steps": 0}], "episodes[0].expert_steps: expected at least 1"),
    ([{**LOG[0], "agent_steps": -1}], "episodes[0].agent_steps: expected at least 0"),
    ([{**LOG[0], "agent_steps": 2.5}], "episodes[0].agent_steps: expected an integer"),
    ([{**LOG[0], "goal_met": True}], "episodes[0].goal_met: expected an integer"),
    ([{**LOG[0], "success": 1}], "episodes[0].success: expected true or false"),
    ([{**LOG[1], "success": True}], "episodes[0].success: True disagrees"),
    ([{**LOG[1], "strict_success": True}], "episodes[0].strict_success: true while success"),
])
def test_malformed_records(episodes, msg):
    for fn in (summarize, by_task_type):
        with pytest.raises(ValueError) as err:
            fn(episodes)
        assert msg in str(err.value)
