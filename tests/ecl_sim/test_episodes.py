"""One definition of an episode: the seed streams, preparing and solving an attempt, and
benchmark episodes pinned to the values they had when generation and evaluation each
defined their own (a refactor that changes them changes the benchmark)."""

from __future__ import annotations

import dataclasses
import hashlib

import pytest

from ecl_sim import episodes
from ecl_sim.env import HouseholdEnv
from ecl_sim.episodes import (EVALUATION, NO_FEASIBLE_TASK, EpisodeUnavailable, Rejected,
                              generation_rule, make_episode, prepare, scene_for, solve)
from ecl_sim.splits import list_scenes, load_scene


def _sha31(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") & 0x7FFFFFFF


@pytest.fixture(scope="module")
def env():
    e = HouseholdEnv(width=64, height=64)
    yield e
    e.close()


def test_the_seed_streams_are_the_ones_each_path_always_used():
    assert generation_rule(0).attempt_seed("train", 5, 2) == _sha31("ecl-sim/train/0/5/2")
    assert generation_rule(7).attempt_seed("valid_seen", 0, 0) == _sha31("ecl-sim/valid_seen/7/0/0")
    assert EVALUATION.attempt_seed("valid_unseen", 3, 1) == _sha31("ecl-sim-eval/valid_unseen/3/1")
    assert episodes.episode_seed("valid_seen", 0, 0) == 1415599296  # benchmark v2, episode 0
    assert EVALUATION.language_stream == 2 and generation_rule().language_stream == 1
    assert EVALUATION.reject_met_at_start and not generation_rule().reject_met_at_start


def test_scene_for_cycles_through_the_split_and_names_an_empty_list():
    scenes = list_scenes("valid_seen")
    assert scene_for("valid_seen", len(scenes) + 1) == scenes[1]
    assert scene_for("train", 3, ["a", "b"]) == "b"
    with pytest.raises(ValueError, match="'train' has no scenes"):
        scene_for("train", 0, [])


def test_prepare_is_deterministic_and_the_language_follows_the_rule():
    spec = load_scene(scene_for("valid_seen", 0))
    a = prepare(spec, "valid_seen", 1415599296, EVALUATION)
    assert a == prepare(spec, "valid_seen", 1415599296, EVALUATION)
    assert a.task["task_type"] == "pick_and_place_with_movable_recep"
    assert a.language["task_desc"] and len(a.language["high_descs"]) == len(a.program)
    b = prepare(spec, "valid_seen", 1415599296, generation_rule())
    assert (b.task, b.program) == (a.task, a.program)  # the stream only draws words


def test_a_scene_without_objects_has_no_feasible_task():
    spec = dataclasses.replace(load_scene(scene_for("valid_seen", 0)), objects=[])
    with pytest.raises(Rejected, match=NO_FEASIBLE_TASK) as e:
        prepare(spec, "valid_seen", 1, EVALUATION)
    assert not e.value.expert_ran


class _SolvedAtStart:
    """An env whose settled start already meets one goal condition."""

    def reset(self, seed=None, options=None):
        return {}, {"privileged": {"goal_conditions": (1, 2)}}


def test_solve_rejects_a_start_that_meets_a_goal_when_the_rule_says_so():
    spec = load_scene(scene_for("valid_seen", 0))
    prepared = prepare(spec, "valid_seen", 1415599296, EVALUATION)
    with pytest.raises(Rejected, match="a goal condition met at the start"):
        solve(_SolvedAtStart(), spec, prepared, EVALUATION)


def test_benchmark_episode_zero_is_the_one_it_always_was(env):
    ep = make_episode(env, "valid_seen", 0)
    assert (ep.scene_id, ep.seed, ep.goal_total) == ("kitchen_0000_p1", 1415599296, 3)
    assert ep.task == {"task_type": "pick_and_place_with_movable_recep",
                       "object_target": "Tomato", "mrecep_target": "Plate",
                       "parent_target": "CounterTop", "toggle_target": None,
                       "object_sliced": False}


def test_solve_runs_the_expert_and_reports_what_it_met(env):
    spec = load_scene(scene_for("valid_seen", 0))
    prepared = prepare(spec, "valid_seen", 1415599296, EVALUATION)
    starts, steps = [], []
    result = solve(env, spec, prepared, EVALUATION, on_reset=lambda o, i: starts.append(i),
                   on_step=lambda *a: steps.append(a[0]["action"]))
    assert len(starts) == 1 and steps[-1] == "Stop" and len(steps) == result["steps"]
    assert result["success"] and result["goal_met"] == result["goal_total"] == 3


def test_an_episode_with_no_solvable_task_is_unavailable(env, monkeypatch):
    def never(*args):
        raise Rejected("goal not met")

    monkeypatch.setattr(episodes, "prepare", never)
    with pytest.raises(EpisodeUnavailable, match=r"valid_seen episode 2 .*goal not met"):
        make_episode(env, "valid_seen", 2)
