"""The baseline behind the agent protocol and the registry: ``sensors`` access, frames of
any size resized inside the agent, masks at the frame's size, clear errors for missing
models; ``ecl train bc`` builds its flags from BCConfig and writes OUT/bc_<arch>."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ecl_agent.registry import make_agent, model_dirs, require_models
from ecl_baselines.bc import checkpoint as ckpt
from ecl_baselines.bc.config import BCConfig
from ecl_baselines.bc.model import build_policy
from ecl_sim.actions import ACTION_INDEX
from ecl_sim.agent import EpisodeStart, check_agent

from .conftest import tiny_config


def _save_policy(model_dir, favour: str | None = None, arch: str = "et"):
    cfg = tiny_config(arch=arch)
    model = build_policy(cfg)
    if favour:  # make the untrained policy always choose this action
        with torch.no_grad():
            model.action_head.bias[ACTION_INDEX[favour]] = 100.0
    ckpt.save(model_dir, {"arch": cfg.arch, "config": cfg.to_dict(),
                          "model": model.state_dict(), "optimizer": {}, "step": 0})


@pytest.mark.parametrize("size, arch", [(64, "et"), (160, "et"), (96, "et"), (96, "seq2seq")])
def test_agent_acts_on_frames_of_any_size(tmp_path, size, arch):
    _save_policy(tmp_path / f"bc_{arch}", favour="PickupObject", arch=arch)
    agent = make_agent(f"bc-{arch}", tmp_path)
    assert check_agent(agent) == "sensors"
    agent.reset(EpisodeStart("put a mug in the sink", ["go to the mug"], size, size))
    rng = np.random.default_rng(0)
    for _ in range(3):
        rgb = rng.integers(0, 255, (size, size, 3), dtype=np.uint8)
        action = agent.act({"rgb": rgb, "odometry": np.zeros(4), "last_action_success": True})
        assert action["action"] == "PickupObject"
        assert action["mask"].shape == (size, size) and action["mask"].dtype == bool
        assert action["mask"].any()


def test_navigation_actions_carry_no_mask(tmp_path):
    _save_policy(tmp_path / "bc_et", favour="MoveAhead")
    agent = make_agent("bc-et", tmp_path)
    agent.reset(EpisodeStart("go", [], 64, 64))
    action = agent.act({"rgb": np.zeros((64, 64, 3), np.uint8)})
    assert action == {"action": "MoveAhead"}


def test_act_before_reset_is_an_error(tmp_path):
    _save_policy(tmp_path / "bc_et")
    with pytest.raises(RuntimeError, match="before reset"):
        make_agent("bc-et", tmp_path).act({"rgb": np.zeros((64, 64, 3), np.uint8)})


def test_registry_names_the_missing_directory_and_the_command(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"bc_et: missing; train it with `ecl train bc"):
        require_models("bc-et", tmp_path)
    (tmp_path / "bc_et").mkdir()
    assert model_dirs("bc-et", tmp_path) == {"bc_et": tmp_path / "bc_et"}
    with pytest.raises(ckpt.CheckpointError, match="no such checkpoint"):
        make_agent("bc-et", tmp_path)


def test_train_bc_flags_are_the_config_fields():
    from dataclasses import fields

    from tools.cli import build_parser
    from tools.train_bc import config_of
    args = build_parser().parse_args(["train", "bc", "--data", "D", "--out", "M"])
    assert config_of(args) == BCConfig()
    for f in fields(BCConfig):
        assert hasattr(args, f.name), f.name
    args = build_parser().parse_args(["train", "bc", "--data", "D", "--out", "M",
                                      "--widths", "8", "16", "32", "64", "--steps", "7"])
    assert config_of(args).widths == (8, 16, 32, 64) and config_of(args).steps == 7
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "bc", "--data", "D", "--out", "M", "--arch", "rnn"])


@pytest.mark.parametrize("arch", ["et", "seq2seq"])
def test_ecl_train_bc_writes_the_policy_and_its_provenance(one_demo, tmp_path, arch):
    from tools.cli import main
    tiny = ["--widths", "8", "16", "32", "64", "--d-model", "64", "--layers", "1",
            "--ff-dim", "64", "--batch", "1", "--steps", "2"]
    assert main(["train", "bc", "--data", str(one_demo), "--out", str(tmp_path),
                 "--arch", arch, "--no-progress", *tiny]) == 0
    assert (tmp_path / f"bc_{arch}" / "policy.pt").is_file()
    assert (tmp_path / f"bc_{arch}" / "provenance.json").is_file()
    assert ckpt.load(tmp_path / f"bc_{arch}")[1].arch == arch
    assert not (tmp_path / "provenance.json").exists()


def test_a_blocked_move_becomes_the_policys_likelier_turn(tmp_path):
    _save_policy(tmp_path / "bc_et", favour="MoveAhead")
    agent = make_agent("bc-et", tmp_path)
    agent.reset(EpisodeStart("go", [], 64, 64))
    frame = np.zeros((64, 64, 3), np.uint8)
    assert agent.act({"rgb": frame, "last_action_success": True}) == {"action": "MoveAhead"}
    turned = agent.act({"rgb": frame, "last_action_success": False})["action"]
    assert turned in ("RotateLeft", "RotateRight")
    agent.turn_when_blocked = False
    assert agent.act({"rgb": frame, "last_action_success": False}) == {"action": "MoveAhead"}
