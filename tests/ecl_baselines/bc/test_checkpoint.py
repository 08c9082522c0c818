"""Checkpoints: config + format version stored; bad files, other formats, other versions
and unknown architectures are refused naming the file, and so is one architecture's
checkpoint read as the other's; a resumed run equals an uninterrupted one (each arch)."""

from __future__ import annotations

import pytest
import torch

from ecl_baselines.bc import checkpoint as ckpt
from ecl_baselines.bc.config import BCConfig
from ecl_baselines.bc.demos import load_demos
from ecl_baselines.bc.train import train_bc

from .conftest import tiny_config


def _payload(cfg: BCConfig) -> dict:
    from ecl_baselines.bc.model import build_policy
    return {"arch": cfg.arch, "config": cfg.to_dict(), "model": build_policy(cfg).state_dict(),
            "optimizer": {}, "step": 0}


def test_round_trip_keeps_config_and_version(tmp_path):
    cfg = tiny_config()
    ckpt.save(tmp_path, _payload(cfg))
    payload, loaded = ckpt.load(tmp_path)
    assert loaded == cfg and payload["format"] == ckpt.FORMAT and payload["version"] == ckpt.VERSION
    model, cfg2, step = ckpt.load_policy(tmp_path)
    assert cfg2 == cfg and step == 0 and not model.training


def test_missing_checkpoint_names_the_file_and_the_command(tmp_path):
    with pytest.raises(ckpt.CheckpointError, match=r"policy\.pt: no such checkpoint.*ecl train bc"):
        ckpt.load(tmp_path)


def test_garbage_file_is_refused(tmp_path):
    (tmp_path / ckpt.FILE).write_bytes(b"not a torch file")
    with pytest.raises(ckpt.CheckpointError, match=r"policy\.pt: not a readable checkpoint"):
        ckpt.load(tmp_path)


@pytest.mark.parametrize("change, message", [
    ({"format": "ecl-concepts"}, "not a behaviour-cloning policy"),
    ({"version": 99}, "format version 99"),
    ({"arch": "lstm9000"}, "unknown architecture 'lstm9000'"),
])
def test_other_formats_versions_and_architectures_are_refused(tmp_path, change, message):
    payload = {**_payload(tiny_config()), "format": ckpt.FORMAT, "version": ckpt.VERSION,
               **change}
    torch.save(payload, tmp_path / ckpt.FILE)
    with pytest.raises(ckpt.CheckpointError, match=message):
        ckpt.load(tmp_path)


def test_weights_of_another_shape_are_refused(tmp_path):
    payload = _payload(tiny_config())
    payload["config"] = tiny_config(d_model=32).to_dict()
    ckpt.save(tmp_path, payload)
    with pytest.raises(ckpt.CheckpointError, match="weights do not fit the et architecture"):
        ckpt.load_policy(tmp_path)


def test_one_archs_weights_are_refused_as_the_others(tmp_path):
    payload = _payload(tiny_config(arch="et"))
    payload["arch"], payload["config"] = "seq2seq", tiny_config(arch="seq2seq").to_dict()
    ckpt.save(tmp_path, payload)
    with pytest.raises(ckpt.CheckpointError, match="weights do not fit the seq2seq architecture"):
        ckpt.load_policy(tmp_path)
    payload = _payload(tiny_config(arch="seq2seq"))
    payload["arch"], payload["config"] = "et", tiny_config(arch="et").to_dict()
    ckpt.save(tmp_path, payload)
    with pytest.raises(ckpt.CheckpointError, match="weights do not fit the et architecture"):
        ckpt.load_policy(tmp_path)


def test_an_agent_refuses_a_policy_of_the_other_arch(tmp_path):
    from ecl_agent.registry import make_agent
    ckpt.save(tmp_path / "bc_seq2seq", _payload(tiny_config(arch="et")))
    with pytest.raises(ckpt.CheckpointError, match=r"bc_seq2seq/policy\.pt: holds a policy of "
                       r"arch 'et', but agent 'bc-seq2seq' runs 'seq2seq' policies"):
        make_agent("bc-seq2seq", tmp_path)
    ckpt.save(tmp_path / "bc_seq2seq", _payload(tiny_config(arch="seq2seq")))
    assert make_agent("bc-seq2seq", tmp_path).cfg.arch == "seq2seq"


def test_unknown_arch_and_bad_settings_in_the_config():
    with pytest.raises(ValueError, match="unknown arch 'rnn'"):
        BCConfig(arch="rnn")
    with pytest.raises(ValueError, match="image_size must be a multiple of 16"):
        BCConfig(image_size=50)
    with pytest.raises(ValueError, match=r"unknown fields \['colour'\]"):
        BCConfig.from_dict({"colour": 1})
    with pytest.raises(ValueError, match="seq2seq needs an even d_model"):
        BCConfig(arch="seq2seq", d_model=63, heads=1)


@pytest.mark.parametrize("arch", ["et", "seq2seq"])
def test_resumed_training_equals_an_uninterrupted_run(one_demo, tmp_path, arch):
    torch.set_num_threads(1)
    cfg = tiny_config(arch=arch, steps=6, dropout=0.1, jitter=0.1, checkpoint_every=2)
    demos = load_demos(one_demo, cfg.image_size, cfg.grid)
    train_bc(one_demo, tmp_path / "whole", cfg, progress=False, demos=demos)
    first = train_bc(one_demo, tmp_path / "split", cfg, progress=False, demos=demos,
                     stop_after=3)
    second = train_bc(one_demo, tmp_path / "split", cfg, progress=False, demos=demos)
    assert first["step"] == 3 and second["resumed_at"] == 3 and second["step"] == 6
    a, _ = ckpt.load(tmp_path / "whole")
    b, _ = ckpt.load(tmp_path / "split")
    for k, v in a["model"].items():
        assert torch.equal(v, b["model"][k]), k
    assert train_bc(one_demo, tmp_path / "split", cfg, progress=False,
                    demos=demos)["already_done"]


def test_resuming_with_other_settings_is_refused(one_demo, tmp_path):
    cfg = tiny_config(steps=2)
    demos = load_demos(one_demo, cfg.image_size, cfg.grid)
    train_bc(one_demo, tmp_path, cfg, progress=False, demos=demos)
    with pytest.raises(ckpt.CheckpointError, match=r"other settings: d_model 64 != 32"):
        train_bc(one_demo, tmp_path, tiny_config(steps=4, d_model=32), progress=False,
                 demos=demos)
    with pytest.raises(ckpt.CheckpointError, match=r"other settings: arch 'et' != 'seq2seq'"):
        train_bc(one_demo, tmp_path, tiny_config(steps=4, arch="seq2seq"), progress=False,
                 demos=demos)
