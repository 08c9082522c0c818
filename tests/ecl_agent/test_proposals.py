import numpy as np
import pytest
import torch

from ecl_agent import checkpoint
from ecl_agent import proposal_net as pn
from ecl_agent.proposals import (
    ProposalConfig,
    ProposalModel,
    Proposals,
    colour_regions,
    make_batch,
    snap_to_regions,
    train_proposals,
)


def synthetic_frame(seed: int, size: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """A noisy grey room with 2-3 coloured rectangles; instance ids 1.. (0 = shell)."""
    rng = np.random.default_rng(seed)
    rgb = (rng.normal(110, 8, (size, size, 3))).clip(0, 255).astype(np.uint8)
    inst = np.zeros((size, size), np.int32)
    for k in range(1, 2 + seed % 2 + 1):
        h, w = rng.integers(size // 6, size // 2, 2)
        y, x = rng.integers(0, size - h), rng.integers(0, size - w)
        rgb[y:y + h, x:x + w] = rng.integers(0, 255, 3)
        inst[y:y + h, x:x + w] = k
    return rgb, inst


def tiny_cache(n: int = 4, size: int = 64) -> dict:
    """Training frames at a reduced network input (64 px, grid 32) to keep tests fast."""
    frames = [synthetic_frame(s, size) for s in range(n)]
    return {"rgb": np.stack([f[0] for f in frames]),
            "instance": np.stack([pn.downsample_instance(f[1], size // 2)
                                  for f in frames]).astype(np.int16)}


def test_targets_put_centres_on_objects_and_offsets_towards_them():
    inst = np.zeros((pn.GRID, pn.GRID), np.int64)
    inst[10:20, 10:30] = 1
    inst[40:44, 50:54] = 2
    t = pn.make_targets(inst)
    assert t["fg"].sum() == 200 + 16
    peaks = np.argwhere(t["center"] == 1.0)
    assert len(peaks) == 2 and all(inst[y, x] > 0 for y, x in peaks)
    # every foreground cell's offset lands on its own peak
    for y, x in np.argwhere(inst > 0):
        cy, cx = y + t["offset"][1, y, x] * pn.GRID, x + t["offset"][0, y, x] * pn.GRID
        assert t["center"][int(round(cy)), int(round(cx))] == 1.0
        assert inst[int(round(cy)), int(round(cx))] == inst[y, x]
    assert t["weight"][inst > 0].mean() == pytest.approx(1.0)
    assert t["weight"][42, 52] > t["weight"][15, 20]         # small objects weigh more


def test_make_targets_rejects_non_square():
    with pytest.raises(ValueError, match="square"):
        pn.make_targets(np.zeros((4, 5), np.int64))


def test_label_geometry_of_a_rectangle():
    labels = torch.zeros(20, 40, dtype=torch.long)
    labels[5:15, 10:30] = 1
    g = pn.label_geometry(labels, 1)[0]
    assert g[0] == pytest.approx(200 / 800)
    assert g[2:6].tolist() == pytest.approx([10 / 40, 5 / 20, 30 / 40, 15 / 20])
    assert g[6:8].tolist() == pytest.approx([19.5 / 40, 9.5 / 20])
    assert g[8] == pytest.approx(1.0)
    frac = pn.cell_fractions(labels, 1, grid=8)
    assert frac.sum() * (800 / 64) == pytest.approx(200)


def test_losses_decrease_on_a_tiny_set():
    torch.manual_seed(0)
    net = pn.build_net()
    cache = tiny_cache()
    opt = torch.optim.Adam(net.parameters(), 3e-3)
    x, tgt = make_batch(cache, np.arange(4), np.zeros(4, bool))
    first = None
    for _ in range(12):
        parts = pn.losses(net(x), tgt)
        loss = pn.total_loss(parts)
        first = first if first is not None else {k: float(v.detach()) for k, v in parts.items()}
        opt.zero_grad()
        loss.backward()
        opt.step()
    last = {k: float(v.detach()) for k, v in pn.losses(net(x), tgt).items()}
    for k in first:
        assert last[k] < first[k], (k, first[k], last[k])


@pytest.mark.parametrize("size", [(64, 64), (96, 80)])
def test_model_outputs_plain_proposals(size):
    model = ProposalModel(pn.build_net())
    rgb = np.random.default_rng(0).integers(0, 255, size + (3,)).astype(np.uint8)
    p = model(rgb)
    assert isinstance(p, Proposals)
    assert p.masks.dtype == bool and p.masks.shape[1:] == size
    assert p.scores.dtype == np.float32 and p.scores.shape == (len(p),)
    assert p.features.dtype == np.float32 and p.features.shape == (len(p), 1024)
    assert not (p.masks.sum(0) > 1).any()                   # proposals are disjoint


def test_oracle_uses_instance_masks_without_background():
    rgb, inst = synthetic_frame(1)
    p = ProposalModel(pn.build_net()).oracle(rgb, inst)
    ids = [i for i in np.unique(inst) if i > 0]
    assert len(p) == len(ids)
    for m, i in zip(p.masks, ids):
        assert np.array_equal(m, inst == i)
    assert p.features.shape == (len(ids), 1024) and np.isfinite(p.features).all()


def test_bad_input_names_the_culprit():
    model = ProposalModel(pn.build_net())
    with pytest.raises(ValueError, match="rgb"):
        model(np.zeros((8, 8), np.uint8))
    with pytest.raises(ValueError, match="instance"):
        model.oracle(np.zeros((8, 8, 3), np.uint8), np.zeros((4, 4), np.int32))


def test_training_resumes_and_is_deterministic(tmp_path, monkeypatch):
    cache = tiny_cache()
    a, b = tmp_path / "a", tmp_path / "b"
    kw = dict(checkpoint_every=2, progress=False, cache=cache)
    cfg = ProposalConfig(steps=4, batch_size=1)
    train_proposals(None, a, cfg, **kw)
    calls = {"n": 0}
    real = pn.losses

    def interrupted(out, tgt):          # the run is killed during its third step
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(out, tgt)
    monkeypatch.setattr(pn, "losses", interrupted)
    with pytest.raises(KeyboardInterrupt):
        train_proposals(None, b, cfg, **kw)
    monkeypatch.setattr(pn, "losses", real)
    assert checkpoint.load(b / "proposals.pt")["step"] == 2
    resumed = train_proposals(None, b, cfg, **kw)
    assert resumed["resumed_from"] == 2
    wa, wb = checkpoint.load(a / "proposals.pt"), checkpoint.load(b / "proposals.pt")
    assert wa["step"] == wb["step"] == 4
    for k, v in wa["model"].items():
        assert torch.equal(v, wb["model"][k]), k
    assert ProposalModel.load(a).config["steps"] == 4
    assert wa["proposal_config"] == {"steps": 4, "batch_size": 1, "lr": 2e-3, "frame_stride": 2,
                                     "max_frames": 8000, "seed": 0, "input_size": 128,
                                     "train_crop": 0}


def test_training_refuses_a_checkpoint_of_other_settings(tmp_path):
    cache = tiny_cache()
    train_proposals(None, tmp_path, ProposalConfig(steps=2, batch_size=1), progress=False,
                    cache=cache)
    with pytest.raises(ValueError, match=r"other settings \(steps 2 -> 3, lr 0.002 -> 0.001\)"):
        train_proposals(None, tmp_path, ProposalConfig(steps=3, batch_size=1, lr=1e-3),
                        progress=False, cache=cache)
    with pytest.raises(ValueError, match="batch_size: expected >= 1"):
        ProposalConfig(batch_size=0)


def test_settings_of_a_checkpoint_before_the_config_are_read_back(tmp_path):
    from ecl_agent.proposals import stored_config
    old = {"config": {"data": "D", "split": "train", "steps": 800, "batch_size": 16, "seed": 0,
                      "lr": 2e-3, "frame_stride": 2, "max_frames": 8000, "input_size": 128}}
    assert stored_config(old) == ProposalConfig(steps=800)


def test_snapping_makes_a_split_surface_whole_and_follows_its_edges():
    """A flat counter front on a noisy wall: the network's votes split it between two
    labels and leak onto the wall; snapped, it is one label exactly over the counter."""
    rng = np.random.default_rng(0)
    rgb = rng.normal(120, 12, (40, 40, 3)).clip(0, 255).astype(np.uint8)   # textured wall
    rgb[10:30, 5:35] = (200, 60, 40)                                     # the counter
    rgb[15:20, 12:18] = (30, 140, 220)                                   # a cup on it
    votes = np.zeros((40, 40), np.int64)
    votes[8:32, 5:22] = 1          # a fragment, spilling 2 rows onto the wall each side
    votes[10:30, 22:35] = 2        # the other fragment
    votes[15:20, 12:18] = 3        # the cup, right
    regions = colour_regions(rgb)
    snapped = snap_to_regions(votes, regions)
    counter = np.zeros((40, 40), bool)
    counter[10:30, 5:35] = True
    counter[15:20, 12:18] = False
    inside = counter & (regions > 0)       # its edge pixels keep their own votes
    assert inside.sum() > 0.7 * counter.sum()
    assert (snapped[inside] == 1).all()    # the whole surface, to the majority vote
    assert (snapped[15:20, 12:18] == 3).all()                             # the cup stays
    wall = np.ones((40, 40), bool)
    wall[8:32, 3:37] = False      # away from the counter's edge pixels
    assert (snapped[wall] == 0).all()


def test_colour_regions_separate_colours_and_mark_edges():
    rgb = np.zeros((10, 10, 3), np.uint8)
    rgb[:, 5:] = 100
    regions = colour_regions(rgb)
    assert (regions[:, 4:6] == 0).all()                     # edge pixels on both sides
    assert len(np.unique(regions[:, :4])) == 1 and len(np.unique(regions[:, 6:])) == 1
    assert regions[0, 0] != regions[0, 9]
