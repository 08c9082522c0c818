"""``ecl evaluate-reasoning`` end to end on a tiny budget: JSON lines, resumable records,
calibration on a valid split only, and the video answerer skipped without a model."""

from __future__ import annotations

import contextlib
import io
import json

import pytest

from tools.cli import main

TINY = ["evaluate-reasoning", "--split", "valid_seen", "--questions", "4", "--steps", "8",
        "--size", "48",
        "--agent", "random", "--agent", "ecl-oracle", "--no-progress", "--json"]


def lines(capsys) -> list[dict]:
    return [json.loads(s) for s in capsys.readouterr().out.splitlines() if s.startswith("{")]


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    """A calibrated run into a fresh directory, made by the fixture itself: under
    ``pytest -n`` the tests of this module may land on different workers, each of which
    builds its own fixture."""
    out = tmp_path_factory.mktemp("reasoning")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(TINY + ["--out", str(out), "--calibrate"]) == 0
    (out / "stdout.txt").write_text(printed.getvalue())
    return out


def test_one_json_line_per_agent_with_the_figures(first_run):
    printed = (first_run / "stdout.txt").read_text().splitlines()
    got = {r["agent"]: r for r in (json.loads(s) for s in printed if s.startswith("{"))}
    assert set(got) == {"random", "ecl-oracle"}
    for r in got.values():
        assert r["split"] == "valid_seen" and r["n_exist"] == 2 and r["n_count"] == 2
        assert 0.0 <= r["exist_acc"] <= 1.0 and 0.0 <= r["count_acc"] <= 1.0
    assert got["ecl-oracle"]["thresholds"]["source"].startswith("valid_seen")
    stored = json.loads((first_run / "calibration.json").read_text())
    assert "ecl-oracle" in stored and "grid" in stored["ecl-oracle"]
    assert len(list((first_run / "ecl-oracle" / "valid_seen").glob("*.json"))) == 4


def test_a_rerun_reuses_the_records_and_frames(first_run, capsys):
    rec = first_run / "ecl-oracle" / "valid_seen" / "0000.json"
    frames = sorted((first_run / "frames").glob("valid_seen_*/*.npz"))
    assert frames
    stamps = [p.stat().st_mtime_ns for p in [rec, *frames]]
    assert main(TINY + ["--out", str(first_run)]) == 0
    assert [p.stat().st_mtime_ns for p in [rec, *frames]] == stamps
    assert {r["agent"] for r in lines(capsys)} == {"random", "ecl-oracle"}


def test_records_of_another_run_are_refused_naming_the_file(first_run, capsys):
    assert main(TINY + ["--steps", "9", "--out", str(first_run)]) == 2
    assert "0000.json" in capsys.readouterr().err


def test_calibrating_on_a_test_split_is_refused(tmp_path, capsys):
    argv = ["--split", "test_seen", "--questions", "2", "--agent", "random", "--calibrate",
            "--out", str(tmp_path), "--no-progress"]
    assert main(["evaluate-reasoning", *argv]) == 2
    assert "valid split" in capsys.readouterr().err


def test_video_is_skipped_with_a_message_without_a_model(tmp_path, capsys):
    argv = ["--split", "valid_seen", "--questions", "2", "--steps", "4", "--size", "32",
            "--agent", "video", "--agent", "random", "--models", str(tmp_path / "none"),
            "--out", str(tmp_path), "--no-progress", "--json"]
    assert main(["evaluate-reasoning", *argv]) == 0
    out = capsys.readouterr()
    assert "skipping video" in out.err and "ecl train video" in out.err
    assert [json.loads(s)["agent"] for s in out.out.splitlines()] == ["random"]


def test_video_answers_and_a_retrained_model_is_not_mistaken_for_the_old(tmp_path, capsys):
    import torch

    from ecl_baselines.video.config import VideoConfig
    from ecl_baselines.video.train import fit
    cfg = VideoConfig(image_size=16, frames=4, widths=(8, 8, 16, 16), hidden=16, steps=2,
                      batch=4, checkpoint_every=1000)
    data = {"clips": torch.zeros(2, 4, 3, 16, 16, dtype=torch.uint8),
            "scene": torch.tensor([0, 1]), "kind": torch.tensor([0, 1]),
            "label": torch.tensor([1, 2]), "question": torch.randn(2, 384), "scenes": 2}
    models = tmp_path / "models"
    fit(data, models / "video", cfg, "test", progress=False, until=1)
    argv = ["evaluate-reasoning", "--split", "valid_seen", "--questions", "2", "--steps", "4",
            "--size", "32", "--agent", "video", "--models", str(models),
            "--out", str(tmp_path / "out"), "--no-progress", "--json"]
    assert main(argv) == 0
    [line] = [json.loads(s) for s in capsys.readouterr().out.splitlines()]
    assert line["agent"] == "video" and line["n_exist"] + line["n_count"] == 2
    fit(data, models / "video", cfg, "test", progress=False)  # one more step: other weights
    assert main(argv) == 2
    assert "models" in capsys.readouterr().err
