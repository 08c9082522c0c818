"""``ecl replay``: a dataset root, a split folder or trajectories; one line per mismatch
or unreadable trajectory, a count, and exit status 2 unless every trajectory replayed."""

from __future__ import annotations

import json
import shutil

import pytest

from ecl_sim import dataset as ds
from ecl_sim.generate import SyntheticProducer, generate
from ecl_sim.splits import SCENES_DIR, list_scenes, scene_path
from tools import replay_cmd
from tools.cli import build_parser, main

SIZE = 48


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """One real expert demonstration in ``train`` (a shipped scene) and one synthetic
    trajectory, which cannot be replayed, in ``valid_seen``."""
    scene = list_scenes("train")[0]
    if not scene_path("train", scene).exists():
        pytest.skip(f"the benchmark scene {scene} is not in {SCENES_DIR}")
    root = tmp_path_factory.mktemp("replay_cmd")
    s = generate("train", 1, root, workers=0, width=SIZE, height=SIZE, scenes=[scene],
                 progress=False)
    assert s["accepted"] == 1, s
    s = generate("valid_seen", 1, root, workers=0, progress=False,
                 producer=SyntheticProducer(steps=4))
    assert s["accepted"] == 1, s
    return root, ds.trajectory_dirs(root, "train")[0]


def test_replay_flags():
    a = build_parser().parse_args(["replay", "A", "B", "--json"])
    assert a.func is replay_cmd.cmd_replay and a.dirs == ["A", "B"] and a.json
    with pytest.raises(SystemExit):
        build_parser().parse_args(["replay"])  # at least one TRAJ_DIR


def test_a_matching_trajectory_prints_its_result(dataset, capsys):
    root, traj = dataset
    assert main(["replay", str(traj), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result == {"checked": 1, "matched": 1, "mismatched": [], "errors": []}
    assert main(["replay", str(root / "train")]) == 0  # a split folder expands
    assert capsys.readouterr().out == "1 of 1 trajectories replay exactly\n"


def test_a_dataset_root_counts_what_does_not_replay(dataset, tmp_path, capsys):
    root, _ = dataset
    missing = tmp_path / "gone"
    assert main(["replay", str(root), str(missing)]) == 2  # both splits, and no such folder
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert len(lines) == 3
    assert lines[0].startswith(f"MISMATCH {root / 'valid_seen'}")  # synthetic: no scene
    assert "a synthetic trajectory cannot be replayed" in lines[0]
    assert lines[1].startswith(f"ERROR    {missing}: DatasetError")
    assert lines[2] == "1 of 3 trajectories replay exactly"
    assert captured.err == "ecl: error: 2 of 3 trajectories did not replay exactly\n"


def test_a_missing_frame_is_named(dataset, tmp_path, capsys):
    _, traj = dataset
    bad = tmp_path / "train" / traj.parent.name / traj.name
    shutil.copytree(traj, bad)
    ds.append_manifest(bad.parent.parent, ds.read_manifest(traj.parent.parent)[traj.name])
    (bad / ds.frame_names(2)["rgb"]).unlink()
    assert replay_cmd.main([str(bad)]) == 1  # python -m tools.replay_cmd: exit 1
    captured = capsys.readouterr()
    assert captured.out.startswith(f"ERROR    {bad}: DatasetError: ")
    assert "raw_images/000000002.png: missing file" in captured.out
    assert captured.err == "error: 1 of 1 trajectories did not replay exactly\n"
