"""The `ecl` command tree routes each subcommand to its handler."""

from __future__ import annotations

import pytest

from tools import train, train_depth, train_perception
from tools.cli import build_parser


def test_train_subcommands_route_to_their_modules():
    ap = build_parser()
    a = ap.parse_args(["train", "depth", "--data", "D", "--out", "O", "--supervised"])
    assert a.train.__wrapped__ is train_depth.run and a.supervised
    a = ap.parse_args(["train", "concepts", "--data", "D", "--out", "O",
                       "--proposals-dir", "P", "--seed", "3"])
    assert a.train.__wrapped__ is train_perception.run_concepts and a.seed == 3 and not a.no_progress
    a = ap.parse_args(["train", "all", "--data", "D", "--out", "O"])
    assert a.train is train.run_all and a.scale == 1.0
    a = ap.parse_args(["evaluate", "--agent", "expert", "--split", "valid_seen",
                       "--split", "test_unseen", "--out", "O"])
    assert a.split == ["valid_seen", "test_unseen"] and a.fusion == "bayes"
    a = ap.parse_args(["evaluate", "--agent", "noop", "--out", "O"])
    assert a.split is None  # tools.evaluate.DEFAULT_SPLITS: the valid splits


def test_train_child_entry_points_a_mistyped_call_to_ecl_train():
    # `python -m tools.train concepts --recipe ...` once failed on "propagated": the
    # child entry took --recipe for its summary file
    with pytest.raises(SystemExit, match="ecl train MODULE"):
        train.main(["concepts", "--recipe", "propagated"])
