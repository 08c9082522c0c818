import numpy as np
import pytest
import torch

from ecl_agent import concepts as cc
from ecl_agent.concept_words import PHRASES, phrase, vocabulary
from ecl_agent.proposals import Proposals
from ecl_sim.catalog import CATALOG, UnknownClassError

torch.set_num_threads(1)


def step(action, args, i):
    return {"high_idx": i, "discrete_action": {"action": action, "args": args}}


def traj(highs, plan):
    return {"images": [{"high_idx": h} for h in highs], "plan": {"high_pddl": plan}}


def test_every_catalog_class_has_a_distinct_phrase():
    assert set(PHRASES) == set(CATALOG) and len(set(PHRASES.values())) == len(CATALOG)
    assert phrase("SinkBasin") == "sink" and phrase("StoveBurner") == "stove burner"
    with pytest.raises(UnknownClassError, match="Unicorn"):
        phrase("Unicorn")


def test_mining_windows_and_held_frames():
    # frames 0-9 go to the apple, 10 picks it up, 11-19 go to the fridge, 20 puts it
    highs = [0] * 10 + [1] + [2] * 9 + [3] + [4]
    plan = [step("GotoLocation", ["Apple"], 0), step("PickupObject", ["Apple"], 1),
            step("GotoLocation", ["Fridge"], 2), step("PutObject", ["Apple", "Fridge"], 3),
            step("NoOp", [], 4)]
    words = cc.mine_samples(traj(highs, plan))
    # goto apple completes at frame 10: frames 6..11; pickup completes at 11: 7..12
    assert all("Apple" in words[f] for f in range(6, 13))
    # goto fridge completes at 20: 16..21; put completes at 21: 17..22 -> clipped to 21
    assert all("Fridge" in words[f] for f in range(16, 22))
    assert 22 not in words and 5 not in words
    # held from 11 (after the pickup) until the put completes, every 3rd frame
    assert all("Apple" in words[f] for f in (11, 14, 17, 20))
    assert words[14] == ["Apple"] and words[16] == ["Fridge"]


def test_mining_skips_words_outside_the_vocabulary():
    plan = [step("GotoLocation", ["Apple"], 0)]
    assert cc.mine_samples(traj([0] * 6, plan), classes=["Fridge"]) == {}


def test_balanced_weights_favour_rare_words():
    samples = [{"words": ["Apple"]}] * 9 + [{"words": ["Fridge"]}]
    w = cc.sample_weights(samples)
    assert w.sum() == pytest.approx(1.0) and w[-1] == pytest.approx(9 * w[0])


def synthetic_set(classes, n_frames=60, seed=0):
    """Frames with 3 proposals (one per random class; feature = class prototype + noise)
    paired with the word of one of them: the matcher must find which."""
    rng = np.random.default_rng(seed)
    protos = rng.normal(size=(len(classes), cc.FEATURE_DIM)).astype(np.float32)
    feats, offsets, samples = [], [0], []
    for f in range(n_frames):
        ks = rng.choice(len(classes), 3, replace=False)
        feats.append(protos[ks] + 0.1 * rng.normal(size=(3, cc.FEATURE_DIM)))
        offsets.append(offsets[-1] + 3)
        samples.append({"traj_dir": "none", "frame": f, "words": [classes[ks[0]]]})
    cache = {"features": torch.tensor(np.concatenate(feats)).half(),
             "offsets": torch.tensor(offsets)}
    return protos, cache, samples


@pytest.mark.parametrize("variant", ["words", "learned"])
def test_concept_loss_decreases_and_grounds_catalog_classes(tmp_path, variant):
    classes = vocabulary()[:6]
    protos, cache, samples = synthetic_set(classes)
    kw = dict(proposals_dir=None, variant=variant, steps=60, batch_size=8, lr=1e-3,
              progress=False, samples=samples, cache=cache, checkpoint_every=30)
    summary = cc.train_concepts(None, tmp_path, **kw)
    hist = cc.checkpoint.load(tmp_path / "concepts.pt")["history"]
    assert np.mean(hist[-10:]) < 0.7 * np.mean(hist[:10])
    model = cc.ConceptModel.load(tmp_path)
    assert model.classes == vocabulary() and summary["steps"] == 60
    props = Proposals(np.zeros((6, 4, 4), bool), np.ones(6, np.float32), protos)
    idx, prob = model.ground(props)
    assert idx.dtype == np.int64 and prob.dtype == np.float32
    assert all(model.classes[i] in CATALOG for i in idx)
    p = model.probabilities(protos)
    assert p.shape == (6, len(CATALOG)) and np.allclose(p.sum(1), 1, atol=1e-5)
    assert np.allclose(prob, p.max(1))


def test_learned_encodings_stay_unit_norm_and_apart():
    enc = cc.LearnedEncoding(10, 16)
    opt = torch.optim.Adam(enc.parameters(), 0.05)
    for _ in range(50):          # a collapsing pull towards one point, against uniformity
        z = enc()
        loss = (z - z.mean(0)).pow(2).sum(1).mean() + 5 * cc.uniformity_loss(z)
        opt.zero_grad()
        loss.backward()
        opt.step()
    z = enc().detach()
    assert torch.allclose(z.norm(dim=1), torch.ones(10))
    assert torch.cdist(z, z)[~torch.eye(10, dtype=bool)].min() > 0.3


def test_bad_arguments_name_the_culprit(tmp_path):
    with pytest.raises(ValueError, match="variant"):
        cc.train_concepts(None, tmp_path, proposals_dir=None, variant="nope", steps=1)
    model = cc.ConceptModel(cc.ProjectionMLP(d_out=8), torch.randn(3, 8), ["Apple", "Mug", "Cup"])
    with pytest.raises(ValueError, match="features"):
        model.probabilities(np.zeros((2, 10), np.float32))
    assert model.probabilities(np.zeros((0, 1024), np.float32)).shape == (0, 3)
