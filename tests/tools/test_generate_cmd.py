"""``ecl generate`` and ``ecl bench generate``: their flags and defaults, what they print,
and run-time failures as one line with exit status 2. The env-free SyntheticProducer
stands in for the expert (the real one runs in tests/ecl_sim/)."""

from __future__ import annotations

import json
import sys

import pytest

from ecl_sim import dataset as ds
from ecl_sim.generate import SyntheticProducer
from tools import generate_cmd
from tools.cli import build_parser, main


@pytest.fixture
def synthetic(monkeypatch):
    """``ecl generate`` with the synthetic producer (keyword ``producer`` passed through)."""
    real = generate_cmd.generate

    def use(**producer_kw):
        monkeypatch.setattr(generate_cmd, "generate", lambda *a, **k: real(
            *a, **{**k, "producer": SyntheticProducer(**producer_kw)}))
    return use


def test_generate_flags_and_defaults():
    a = build_parser().parse_args(["generate", "--split", "valid_seen", "--episodes", "3",
                                   "--out", "D"])
    assert a.func is generate_cmd.run_generate
    assert (a.split, a.episodes, a.out) == ("valid_seen", 3, "D")
    assert (a.workers, a.seed, a.executor, a.width, a.height) == (2, 0, "local", 300, 300)
    assert (a.rgb_format, a.max_attempts) == ("png", 10)
    assert not (a.record or a.json or a.egl or a.no_progress)
    b = build_parser().parse_args(["bench", "generate"])
    assert b.func is generate_cmd.cmd_bench_generate
    assert (b.split, b.episodes, b.width, b.height, b.seed, b.json) == \
        ("train", 16, 300, 300, 0, False)


def test_generate_rejects_an_unknown_split(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["generate", "--split", "training", "--episodes", "1",
                                   "--out", "D"])
    assert "--split: invalid choice: 'training'" in capsys.readouterr().err


def test_generate_json_prints_the_whole_summary(tmp_path, capsys, synthetic):
    synthetic()
    assert main(["generate", "--split", "train", "--episodes", "2", "--workers", "0",
                 "--out", str(tmp_path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(generate_cmd.SUMMARY_KEYS) <= set(summary)
    assert summary["accepted"] == 2 and summary["complete"] and summary["crashed"] == 0
    assert len(ds.trajectory_dirs(tmp_path, "train")) == 2


def test_generate_text_names_each_crashed_episode(tmp_path, capsys, synthetic):
    synthetic(raise_on=(1,))
    argv = ["--split", "train", "--episodes", "3", "--workers", "0", "--out", str(tmp_path),
            "--no-progress"]
    assert generate_cmd.main(argv) == 1  # python -m tools.generate_cmd: a crash is exit 1
    out = capsys.readouterr().out
    assert main(["generate", *argv]) == 1      # and so is `ecl generate` (it exited 0)
    assert "crashed episode 1 (" in capsys.readouterr().out
    lines = {line.split()[0]: line.split(None, 1)[1] for line in out.splitlines()
             if not line.startswith("crashed episode")}
    assert list(lines)[:len(generate_cmd.SUMMARY_KEYS)] == list(generate_cmd.SUMMARY_KEYS)
    assert lines["accepted"] == "2" and lines["crashed"] == "1"
    assert "crashed episode 1 (" in out


def test_ray_missing_is_one_line_with_status_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if not installed
    assert main(["generate", "--split", "train", "--episodes", "1", "--out", str(tmp_path),
                 "--executor", "ray"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ecl: error: ") and "needs Ray" in err and err.count("\n") == 1
    with pytest.raises(ValueError, match="needs Ray"):  # what `ecl` turns into that line
        generate_cmd.cmd_generate(build_parser().parse_args(
            ["generate", "--split", "train", "--episodes", "1", "--out", str(tmp_path),
             "--executor", "ray"]))
