"""``ecl diagnose same-actions`` on small hand-written evaluation directories."""

from __future__ import annotations

import json

import pytest

from tools.cli import main
from tools.diagnose_actions import compare, first_difference, load_actions


def step(action, success=True, target=None):
    entry = {"action": action, "success": success, "error": None if success else "blocked"}
    if target is not None:
        entry["target_class"] = entry["intent"] = target
    return entry


WALK = [step("RotateLeft"), step("MoveAhead"), step("PickupObject", target="Apple"),
        step("Stop")]


def write_run(root, episodes):
    """An ``ecl evaluate --out`` directory: ``{(agent, split, index): actions}``; actions
    None writes a crashed episode's record (no action log)."""
    for (agent, split, index), actions in episodes.items():
        d = root / agent / split
        d.mkdir(parents=True, exist_ok=True)
        record = {"episode": index, "split": split, "success": False}
        if actions is None:
            record["status"] = "crashed"
        else:
            record["actions"] = actions
        (d / f"{index:04d}.json").write_text(json.dumps(record))
    (root / "results.json").write_text("{}")  # files beside the agents are not records
    return root


def test_identical_runs_pass(tmp_path, capsys):
    episodes = {("ecl", "valid_seen", 0): WALK, ("ecl", "valid_unseen", 0): WALK[:2],
                ("ecl-oracle", "valid_seen", 3): WALK}
    a = write_run(tmp_path / "a", episodes)
    b = write_run(tmp_path / "b", episodes)
    assert main(["diagnose", "same-actions", str(a), str(b)]) == 0
    assert capsys.readouterr().out.splitlines() == ["3 of 3 episodes have identical actions"]


def test_a_different_step_is_named_and_fails(tmp_path, capsys):
    other = [*WALK[:2], step("PickupObject", success=False, target="Tomato"), step("Stop")]
    a = write_run(tmp_path / "a", {("ecl", "valid_seen", 0): WALK,
                                   ("ecl", "valid_seen", 1): WALK})
    b = write_run(tmp_path / "b", {("ecl", "valid_seen", 0): WALK,
                                   ("ecl", "valid_seen", 1): other})
    assert main(["diagnose", "same-actions", str(a), str(b)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "1 of 2 episodes have identical actions"
    assert len(lines) == 2 and "ecl valid_seen 0001" in lines[1]
    assert "first differing step 2" in lines[1]
    assert "PickupObject Apple ok" in lines[1] and "PickupObject Tomato failed" in lines[1]


def test_same_actions_but_a_different_outcome_differ(tmp_path):
    """Every logged field counts: the same action failing on one side differs."""
    failed = [*WALK[:1], step("MoveAhead", success=False), *WALK[2:]]
    a = write_run(tmp_path / "a", {("ecl", "valid_seen", 0): WALK})
    b = write_run(tmp_path / "b", {("ecl", "valid_seen", 0): failed})
    c = compare(load_actions(a), load_actions(b))
    assert c["identical"] == 0 and c["differ"][0]["step"] == 1


def test_a_longer_log_differs_at_the_first_extra_step():
    assert first_difference(WALK, WALK[:3]) == {"step": 3, "a": WALK[3], "b": None}
    assert first_difference(WALK[:3], WALK) == {"step": 3, "a": None, "b": WALK[3]}
    assert first_difference(WALK, list(WALK)) is None
    assert first_difference(None, None)["step"] is None  # crashed on both: not shown equal


def test_an_episode_missing_on_one_side_fails(tmp_path, capsys):
    a = write_run(tmp_path / "a", {("ecl", "valid_seen", 0): WALK,
                                   ("ecl", "valid_unseen", 4): WALK})
    b = write_run(tmp_path / "b", {("ecl", "valid_seen", 0): WALK,
                                   ("ecl-oracle", "valid_seen", 0): WALK})
    assert main(["diagnose", "same-actions", str(a), str(b), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["identical"] == 1 and out["episodes"] == 3
    assert out["only_a"] == [{"agent": "ecl", "split": "valid_unseen", "episode": 4}]
    assert out["only_b"] == [{"agent": "ecl-oracle", "split": "valid_seen", "episode": 0}]


def test_a_crashed_episode_is_not_identical(tmp_path, capsys):
    a = write_run(tmp_path / "a", {("ecl", "valid_seen", 0): WALK})
    b = write_run(tmp_path / "b", {("ecl", "valid_seen", 0): None})
    assert main(["diagnose", "same-actions", str(a), str(b)]) == 1
    assert "no action log" in capsys.readouterr().out


def test_bad_input_names_the_culprit(tmp_path, capsys):
    good = write_run(tmp_path / "good", {("ecl", "valid_seen", 0): WALK})
    assert main(["diagnose", "same-actions", str(good), str(tmp_path / "nowhere")]) == 2
    assert "nowhere: not a directory" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["diagnose", "same-actions", str(good), str(tmp_path / "empty")]) == 2
    assert "empty: no episode records" in capsys.readouterr().err
    broken = write_run(tmp_path / "broken", {("ecl", "valid_seen", 0): WALK})
    (broken / "ecl" / "valid_seen" / "0000.json").write_text("{not json")
    with pytest.raises(ValueError, match="0000.json: not a valid episode record"):
        load_actions(broken)
