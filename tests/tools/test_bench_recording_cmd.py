"""``python -m tools.bench_recording_cmd``: its arguments reach the benchmark, whose
figures it prints as JSON."""

from __future__ import annotations

import json

import pytest

from tools import bench_recording_cmd


def test_defaults():
    import argparse
    ap = argparse.ArgumentParser()
    bench_recording_cmd.add_arguments(ap)
    a = ap.parse_args([])
    assert (a.scene, a.steps, a.size, a.depth_format) == ("kitchen_0000_p0", 60, 300, "u16")
    with pytest.raises(SystemExit):
        ap.parse_args(["--depth-format", "f16"])


def test_a_short_run_prints_its_figures(tmp_path, capsys):
    pytest.importorskip("rerun")
    out = tmp_path / "bench.rrd"
    result = bench_recording_cmd.main(["--steps", "3", "--size", "32", "--out", str(out),
                                       "--depth-format", "f32"])
    printed = json.loads(capsys.readouterr().out.split("\n", 1)[1])  # after the summary line
    assert printed == result
    assert (result["steps"], result["width"], result["height"]) == (3, 32, 32)
    assert result["depth_format"] == "f32" and result["frames"] == 4
    assert result["file_bytes"] == out.stat().st_size > 0
