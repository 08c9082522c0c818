import numpy as np
import pytest
import torch

from ecl_agent import checkpoint
from ecl_agent import metric_cues as mc
from ecl_agent import object_encoder as oe
from ecl_agent import proposal_net as pn
from ecl_agent.proposal_net import feature_geometry as proposal_geometry
from ecl_agent.proposals import ProposalModel, descriptor_identity, load_for

SMALL = oe.EncoderConfig(crop=16, widths=(8, 16), embed_dim=16, head_dim=8, batch=8,
                         steps=6, lr=3e-3)


def square_mask(size=64, box=(10, 20, 30, 28)) -> np.ndarray:
    x0, y0, x1, y1 = box
    m = np.zeros((1, size, size), bool)
    m[0, y0:y1, x0:x1] = True
    return m


def test_a_crop_frames_its_mask_with_the_context_margin():
    m = square_mask()                                   # 20 wide, 8 high, centre (20, 24)
    rgb = np.zeros((64, 64, 3), np.uint8)
    rgb[m[0]] = (255, 0, 0)
    crop = oe.proposal_crops(rgb, m, oe.EncoderConfig(crop=30, margin=0.25))
    assert crop.shape == (1, 4, 30, 30)
    # the window is 20 * 1.5 = 30 px: one frame pixel per crop pixel, mask rows 11-18
    mask = crop[0, 3] > 0.5
    rows = np.flatnonzero(mask.any(1).numpy())
    cols = np.flatnonzero(mask.any(0).numpy())
    assert (rows[0], rows[-1], cols[0], cols[-1]) == (11, 18, 5, 24)
    assert torch.allclose(crop[0, 0][mask], torch.ones(1)) and crop[0, 1].max() == 0


def test_the_embedding_takes_only_directions_the_pooled_descriptor_and_cues_leave_free():
    enc = oe.build_encoder(SMALL).eval()
    rgb = np.full((64, 64, 3), 90, np.uint8)
    masks = np.concatenate([square_mask(), square_mask(box=(40, 40, 60, 62))])
    feats = oe.describe(enc, rgb, masks)
    assert feats.shape == (2, 1024)
    widths = pn.ENCODER_WIDTHS + (pn.DECODER_WIDTHS[-1],)
    pooled = pn.orthonormal_lift(pn.descriptor_dim(widths), 1024)
    assert torch.allclose(torch.from_numpy(feats) @ pooled.T, torch.zeros(2, len(pooled)),
                          atol=1e-5)
    assert np.allclose(mc.read_cues(feats), 0, atol=1e-5)
    cues = np.arange(2 * mc.CUE_DIM, dtype=np.float32).reshape(2, mc.CUE_DIM)
    with_cues = mc.with_cues(feats, cues)
    assert np.allclose(mc.read_cues(with_cues), cues, atol=1e-4)
    embed = torch.from_numpy(with_cues) @ enc.lift.T        # the embedding is untouched
    assert torch.allclose(embed, enc(oe.proposal_crops(rgb, masks, SMALL)), atol=1e-5)
    with pytest.raises(ValueError, match="directions of the feature are free"):
        oe.feature_lift(700)


def views_of_coloured_objects(n_keys=12, views=3, seed=0) -> dict:
    """Stored views as :func:`load_views` makes them: each key is one object of its
    own colour and shape, seen ``views`` times at shifted positions."""
    rng = np.random.default_rng(seed)
    crops, keys = [], []
    for k in range(n_keys):
        colour = rng.integers(0, 255, 3)
        w, h = rng.integers(4, 15, 2)
        for _ in range(views):
            rgb = rng.normal(100, 10, (40, 40, 3)).clip(0, 255).astype(np.uint8)
            y, x = rng.integers(2, 40 - h - 2), rng.integers(2, 40 - w - 2)
            rgb[y:y + h, x:x + w] = colour
            m = np.zeros((1, 40, 40), bool)
            m[0, y:y + h, x:x + w] = True
            crops.append(oe.proposal_crops(rgb, m, SMALL, oe.TRAIN_SCALE))
            keys.append(k)
    c = torch.cat(crops)
    return {"crops": (c * 255).round().to(torch.uint8), "key": torch.tensor(keys)}


def test_contrast_between_views_separates_instances(tmp_path):
    views = views_of_coloured_objects()
    cfg = oe.EncoderConfig(**{**SMALL.__dict__, "steps": 60})
    summary = oe.train_encoder(None, tmp_path / "enc", cfg, progress=False, views=views)
    hist = checkpoint.load(tmp_path / "enc" / "encoder.pt")["history"]
    assert np.mean(hist[-10:]) < 0.8 * np.mean(hist[:10])
    enc = oe.load_encoder(tmp_path / "enc")
    with torch.no_grad():
        z = enc(views["crops"][:, :, 2:-2, 2:-2].float() / 255)    # the central crop
    sim = z @ z.T
    sim.fill_diagonal_(-2)
    same = views["key"][sim.argmax(1)] == views["key"]
    assert same.float().mean() > 0.6                   # chance: 2 of 35 others
    assert summary["instances"] == 12 and summary["views"] == 36


def test_training_resumes_to_the_same_weights_and_refuses_another_config(tmp_path,
                                                                        monkeypatch):
    views = views_of_coloured_objects(n_keys=6, views=2)
    kw = dict(progress=False, views=views, checkpoint_every=2)
    oe.train_encoder(None, tmp_path / "a", SMALL, **kw)
    calls = {"n": 0}
    real = oe.info_nce

    def interrupted(*args):                 # killed during its fifth step
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt
        return real(*args)
    monkeypatch.setattr(oe, "info_nce", interrupted)
    with pytest.raises(KeyboardInterrupt):
        oe.train_encoder(None, tmp_path / "b", SMALL, **kw)
    monkeypatch.setattr(oe, "info_nce", real)
    assert oe.train_encoder(None, tmp_path / "b", SMALL, **kw)["resumed_from"] == 4
    wa = checkpoint.load(tmp_path / "a" / "encoder.pt")["model"]
    wb = checkpoint.load(tmp_path / "b" / "encoder.pt")["model"]
    for k, v in wa.items():
        assert torch.equal(v, wb[k]), k
    other = oe.EncoderConfig(**{**SMALL.__dict__, "temperature": 0.2})
    with pytest.raises(ValueError, match="another config"):
        oe.train_encoder(None, tmp_path / "b", other, **kw)


def test_a_proposal_model_with_an_encoder_describes_with_it(tmp_path):
    views = views_of_coloured_objects(n_keys=4, views=2)
    oe.train_encoder(None, tmp_path / "enc", SMALL, progress=False, views=views)
    net = pn.build_net()
    checkpoint.save(tmp_path / "props" / "proposals.pt", {"model": net.state_dict(),
                                                          "step": 1, "config": {}})
    rgb = np.full((64, 64, 3), 90, np.uint8)
    inst = square_mask()[0].astype(np.int32) * 3
    pooled = ProposalModel.load(tmp_path / "props").oracle(rgb, inst)
    crop = ProposalModel.load(tmp_path / "props", tmp_path / "enc").oracle(rgb, inst)
    want = pooled.features + oe.describe(oe.load_encoder(tmp_path / "enc"), rgb, inst[None] == 3)
    assert np.allclose(crop.features, want, atol=1e-6)        # pooled + the crop embedding
    geo = proposal_geometry(torch.from_numpy(crop.features))  # the geometry reads back
    assert torch.allclose(geo, proposal_geometry(torch.from_numpy(pooled.features)), atol=1e-5)
    ident = descriptor_identity(tmp_path / "enc")
    assert ident["kind"] == "pooled+encoder" and len(ident["sha256"]) == 64
    assert load_for(ident, tmp_path / "props", tmp_path / "enc").encoder is not None
    assert load_for({"kind": "pooled"}, tmp_path / "props", tmp_path / "enc").encoder is None
    with pytest.raises(ValueError, match="retrain the concepts"):
        load_for({"kind": "encoder", "sha256": "0" * 64}, tmp_path / "props", tmp_path / "enc")
    with pytest.raises(FileNotFoundError, match="no encoder directory"):
        load_for(ident, tmp_path / "props", tmp_path / "missing")


def test_bad_input_names_the_culprit(tmp_path):
    with pytest.raises(ValueError, match="masks"):
        oe.proposal_crops(np.zeros((8, 8, 3), np.uint8), np.zeros((1, 4, 4), bool), SMALL)
    with pytest.raises(ValueError, match="unknown fields"):
        oe.EncoderConfig.from_dict({"crop": 8, "colour": 1})
    checkpoint.save(tmp_path / "encoder.pt", {"model": {}, "step": 1})
    with pytest.raises(ValueError, match="not an object-encoder checkpoint"):
        oe.load_encoder(tmp_path)
    assert oe.describe(oe.build_encoder(SMALL), np.zeros((8, 8, 3), np.uint8),
                       np.zeros((0, 8, 8), bool)).shape == (0, 1024)
