"""The proposal network's input size: a setting stored in the checkpoint, used at
inference, and 128 for checkpoints from before it was a setting."""

import numpy as np
import pytest
import torch

from ecl_agent import checkpoint
from ecl_agent import proposal_net as pn
from ecl_agent.proposals import ProposalConfig, ProposalModel, stored_config, train_proposals


def frames(n: int, size: int) -> dict:
    """A cache of ``n`` frames at network input ``size`` (grid ``size // 2``): a grey room
    with one coloured block each."""
    rng = np.random.default_rng(0)
    rgb = rng.normal(110, 8, (n, size, size, 3)).clip(0, 255).astype(np.uint8)
    inst = np.zeros((n, size // 2, size // 2), np.int16)
    for k in range(n):
        y, x = rng.integers(0, size // 2, 2)
        rgb[k, y:y + size // 4, x:x + size // 4] = rng.integers(0, 255, 3)
        inst[k, y // 2:(y + size // 4) // 2, x // 2:(x + size // 4) // 2] = 1
    return {"rgb": rgb, "instance": inst}


def scene(h: int, w: int) -> np.ndarray:
    rng = np.random.default_rng(1)
    rgb = rng.normal(120, 10, (h, w, 3)).clip(0, 255).astype(np.uint8)
    rgb[h // 4:h // 2, w // 4:w // 2] = (200, 40, 30)
    return rgb


def test_input_size_is_a_checked_setting():
    assert ProposalConfig().input_size == pn.INPUT_SIZE == 128
    assert pn.grid_of(256) == 128 and pn.grid_of(128) == pn.GRID
    for bad in (100, 16, 0, 128.0, True):
        with pytest.raises(ValueError, match="input_size"):
            ProposalConfig(input_size=bad)


def test_input_size_round_trips_through_the_checkpoint(tmp_path):
    cfg = ProposalConfig(steps=2, batch_size=1, input_size=64)
    train_proposals(None, tmp_path, cfg, progress=False, cache=frames(2, 64))
    ckpt = checkpoint.load(tmp_path / "proposals.pt")
    assert ckpt["proposal_config"]["input_size"] == 64 and ckpt["config"]["grid"] == 32
    assert stored_config(ckpt) == cfg
    model = ProposalModel.load(tmp_path)
    assert (model.input_size, model.grid) == (64, 32)
    assert ProposalModel.load(tmp_path, input_size=96).input_size == 96
    with pytest.raises(ValueError, match=r"other settings \(input_size 64 -> 128\)"):
        train_proposals(None, tmp_path, ProposalConfig(steps=2, batch_size=1),
                        progress=False, cache=frames(2, 64))


def test_a_checkpoint_from_before_the_setting_loads_at_128_with_the_same_proposals(tmp_path):
    """A checkpoint written before ``input_size`` existed (its ``proposal_config`` lacks
    the key; older still: no ``proposal_config`` at all) is run at 128, exactly as the
    network it was trained as."""
    torch.manual_seed(0)
    net = pn.build_net()
    with torch.no_grad():                    # a net whose heads fire: some proposals
        net.head[1].bias.copy_(torch.tensor([3.0, 0.0, 0.0, 0.0]))
    old_config = {"steps": 800, "batch_size": 16, "lr": 2e-3, "frame_stride": 2,
                  "max_frames": 8000, "seed": 0}
    facts = {"data": "D", "split": "train", **old_config, "input_size": 128, "grid": 64,
             "feature_dim": 1024}
    for name, extra in (("v1", {"proposal_config": old_config}), ("v0", {})):
        checkpoint.save(tmp_path / name / "proposals.pt",
                        {"model": net.state_dict(), "step": 800, "config": facts, **extra})
    rgb = scene(300, 300)
    reference = ProposalModel(pn.build_net(), input_size=128)
    reference.net.load_state_dict(net.state_dict())
    want = reference(rgb)
    assert len(want) > 0
    for name in ("v1", "v0"):
        model = ProposalModel.load(tmp_path / name)
        assert model.input_size == 128
        got = model(rgb)
        assert np.array_equal(got.masks, want.masks)
        assert np.array_equal(got.scores, want.scores)
        assert np.array_equal(got.features, want.features)


@pytest.mark.parametrize("size", [64, 96, 256])
def test_inference_at_another_size_gives_masks_at_the_frame_resolution(size):
    torch.manual_seed(0)
    model = ProposalModel(pn.build_net(), input_size=size)
    with torch.no_grad():
        model.net.head[1].bias.copy_(torch.tensor([3.0, 0.0, 0.0, 0.0]))
    seen = {}
    real = model.net.forward

    def spy(x):
        seen["input"] = tuple(x.shape[-2:])
        out = real(x)
        seen["grid"] = tuple(out["fg"].shape[-2:])
        return out
    model.net.forward = spy
    for h, w in ((300, 300), (120, 160)):
        p = model(scene(h, w))
        assert seen["input"] == (size, size) and seen["grid"] == (size // 2, size // 2)
        assert p.masks.shape[1:] == (h, w) and p.masks.dtype == bool
        assert p.features.shape == (len(p), pn.FEATURE_DIM) and np.isfinite(p.features).all()
        o = model.oracle(scene(h, w), np.pad(np.ones((h // 2, w // 2), np.int32),
                                             ((0, h - h // 2), (0, w - w // 2))))
        assert o.masks.shape == (1, h, w) and o.features.shape == (1, pn.FEATURE_DIM)


def test_a_crop_keeps_the_whole_frames_targets():
    """A training window holds the whole frame's targets, cut: an object the window cuts
    keeps its own centre, and its offsets still point at it (in the whole grid's units,
    as inference reads them)."""
    from ecl_agent.proposals import make_batch
    cache = frames(1, 64)
    whole_x, whole = make_batch(cache, np.array([0]), np.array([False]))
    x, cut = make_batch(cache, np.array([0]), np.array([False]), np.array([[4, 6]]), 32)
    assert x.shape == (1, 3, 32, 32) and cut["fg"].shape == (1, 16, 16)
    assert torch.equal(x[0], whole_x[0, :, 8:40, 12:44])
    for k in ("fg", "center", "weight"):
        assert torch.equal(cut[k][0], whole[k][0, 4:20, 6:22]), k
    assert torch.equal(cut["offset"][0], whole["offset"][0, :, 4:20, 6:22])
    for bad in (128, 40, 144):
        with pytest.raises(ValueError, match="train_crop"):
            ProposalConfig(input_size=128, train_crop=bad)


def test_training_on_crops_is_deterministic_and_infers_on_whole_frames(tmp_path):
    cache = frames(3, 64)
    cfg = ProposalConfig(steps=3, batch_size=2, input_size=64, train_crop=32)
    for run in ("a", "b"):
        train_proposals(None, tmp_path / run, cfg, progress=False, cache=cache)
    wa, wb = (checkpoint.load(tmp_path / r / "proposals.pt") for r in ("a", "b"))
    assert wa["proposal_config"]["train_crop"] == 32
    for k, v in wa["model"].items():
        assert torch.equal(v, wb["model"][k]), k
    model = ProposalModel.load(tmp_path / "a")
    assert model.input_size == 64                        # inference sees the whole frame
    assert model(scene(90, 90)).masks.shape[1:] == (90, 90)


def test_pixels_are_grouped_at_least_at_the_input_size():
    """A 128 network groups at 160 per side as before; a larger input groups at its own
    side, so a 300 x 300 frame keeps the detail the network resolved."""
    assert ProposalModel(pn.build_net()).work_size == 160
    assert ProposalModel(pn.build_net(), input_size=256).work_size == 256
    assert ProposalModel(pn.build_net(), input_size=256, work_size=300).work_size == 300
    with pytest.raises(ValueError, match="work_size"):
        ProposalModel(pn.build_net(), work_size=0)


def test_inference_settings_stored_with_a_trained_network(tmp_path):
    from ecl_agent.proposals import tune_inference
    cfg = ProposalConfig(steps=1, batch_size=1, input_size=64)
    train_proposals(None, tmp_path / "a", cfg, progress=False, cache=frames(2, 64))
    tune_inference(tmp_path / "a", tmp_path / "b", work_size=300)
    tuned = ProposalModel.load(tmp_path / "b")
    assert (tuned.input_size, tuned.work_size) == (64, 300)
    plain = ProposalModel.load(tmp_path / "a")
    assert (plain.input_size, plain.work_size) == (64, 160)
    for k, v in plain.net.state_dict().items():
        assert torch.equal(v, tuned.net.state_dict()[k]), k
    assert ProposalModel.load(tmp_path / "b", work_size=200).work_size == 200
    tune_inference(tmp_path / "b", tmp_path / "c", input_size=96)          # adds to them
    assert (ProposalModel.load(tmp_path / "c").input_size,
            ProposalModel.load(tmp_path / "c").work_size) == (96, 300)
    with pytest.raises(ValueError, match="unknown inference settings"):
        tune_inference(tmp_path / "a", tmp_path / "d", grid=3)
    with pytest.raises(ValueError, match="work_size"):
        tune_inference(tmp_path / "a", tmp_path / "d", work_size=-1)
