import numpy as np
import pytest
import torch

from ecl_agent import concepts as cc
from ecl_agent import concept_propagation as cp
from ecl_agent.checkpoint import load
from ecl_agent.concept_words import PHRASES, phrase, vocabulary
from ecl_agent.proposals import Proposals
from ecl_sim.catalog import CATALOG, UnknownClassError


def step(action, args, i):
    return {"high_idx": i, "discrete_action": {"action": action, "args": args}}


def traj(highs, plan):
    """``highs``: every frame's subgoal; ALFRED's ``images`` list all but the final frame
    (which belongs to the terminal NoOp, the last entry of ``plan``)."""
    assert highs[-1] == len(plan) - 1
    return {"images": [{"high_idx": h} for h in highs[:-1]], "plan": {"high_pddl": plan}}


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


def test_geometry_is_read_back_from_proposal_features():
    from ecl_agent import proposal_net as pn
    from ecl_agent.proposals import ProposalModel
    model = ProposalModel(pn.build_net())
    rgb = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    inst = np.zeros((64, 64), np.int32)
    inst[8:24, 32:64] = 1            # a wide box in the upper right
    inst[40:64, 0:16] = 2
    p = model.oracle(rgb, inst)
    geo = cc.proposal_geometry(torch.from_numpy(p.features).half())
    want = pn.label_geometry(torch.from_numpy(inst).long(), 2)
    assert torch.allclose(geo, want, atol=2e-2)
    prior = cc.proposal_prior(torch.stack([want[0], want[0]]))
    assert prior[0] == prior[1]
    central = want[0].clone()
    central[6:8] = 0.5
    assert cc.proposal_prior(central) > cc.proposal_prior(want[0])


def test_fit_scale_recovers_the_generating_scale():
    g = torch.Generator().manual_seed(0)
    d2 = torch.rand(4000, 5, generator=g) * 2
    labels = torch.multinomial(torch.softmax(-3.0 * d2, 1), 1, generator=g)[:, 0]
    fit = cc.fit_scale(d2, labels)
    assert fit["scale"] == pytest.approx(3.0, rel=0.15) and fit["pairs"] == 4000
    assert 0 < fit["mean_max_prob"] < 1 and cc.fit_scale(d2[:0], labels[:0])["pairs"] == 0


def test_holdout_splits_by_trajectory():
    samples = [{"traj_dir": f"/d/t{t}", "frame": f, "words": ["Apple"]}
               for t in range(40) for f in range(3)]
    tr, held = cc.holdout_split(samples, 0.2)
    assert len(tr) + len(held) == len(samples) and held
    assert not {s["traj_dir"] for s in tr} & {s["traj_dir"] for s in held}
    assert cc.holdout_split(samples, 0.0) == (samples, [])


def test_anchor_forces_the_match_and_prior_breaks_ties():
    d2 = torch.zeros(1, 3, 2)
    words = torch.tensor([[0, 1]])
    geo = torch.zeros(1, 3, 9)
    geo[..., 0] = torch.tensor([0.01, 0.3, 0.01])           # proposal 1 is large
    geo[..., 6:8] = 0.5
    cost = cc.frame_costs(d2, words, geo, objective="mse", scale=5.0, prior=1.0)
    assert cost[0, 1, 0] < cost[0, 0, 0]
    anchors = torch.tensor([[-1, 2]])
    cost = cc.frame_costs(d2, words, geo, objective="ce", scale=5.0, prior=0.0,
                          anchors=anchors)
    rows, cols = cc.match_costs(cost, torch.ones(1, 3, dtype=torch.bool),
                                torch.ones(1, 2, dtype=torch.bool))[0]
    assert dict(zip(cols.tolist(), rows.tolist()))[1] == 2


def test_mine_anchors_takes_the_subgoal_argument_of_the_mask():
    td = {"plan": {"high_pddl": [step("PickupObject", ["Apple"], 0),
                                 step("PutObject", ["Apple", "Fridge"], 1),
                                 step("CleanObject", ["Mug"], 2)],
                   "low_actions": [
                       {"high_idx": 0, "api_action": {"action": "PickupObject"},
                        "discrete_action": {"args": {"mask": [3, 4]}}},
                       {"high_idx": 1, "api_action": {"action": "MoveAhead"},
                        "discrete_action": {"args": {"mask": None}}},
                       {"high_idx": 1, "api_action": {"action": "PutObject"},
                        "discrete_action": {"args": {"mask": [5, 2]}}},
                       {"high_idx": 2, "api_action": {"action": "ToggleObjectOn"},
                        "discrete_action": {"args": {"mask": [1, 1]}}}]}}
    assert cc.mine_anchors(td) == {0: {"Apple": [3, 4]}, 2: {"Fridge": [5, 2]}}


def with_geometry(cache, named_every=3):
    """Write label-free mask geometry into synthetic proposal features (the way the
    proposal network's lift carries it): the named proposal of each frame (its first)
    large and central, the others small and off-centre, as a subgoal's object is."""
    def geometry(area, cx, cy):
        return [area, np.log(area) / 10, cx - 0.1, cy - 0.1, cx + 0.1, cy + 0.1, cx, cy, 0.8]
    lift = cc._lift_matrix()[-9:].float()                     # orthonormal rows
    f = cache["features"].float()
    g = torch.tensor([geometry(0.2, 0.5, 0.5) if r % named_every == 0
                      else geometry(0.01, 0.15, 0.8) for r in range(len(f))],
                     dtype=torch.float32)
    cache = dict(cache, features=(f + (g - f @ lift.T) @ lift).half())
    assert torch.allclose(cc.proposal_geometry(cache["features"]), g, atol=5e-3)
    return cache


def ce_set():
    classes = vocabulary()[:6]
    protos, cache, samples = synthetic_set(classes, n_frames=120)
    for i, s in enumerate(samples):
        s["traj_dir"] = f"t{i // 4}"
    return classes, protos, with_geometry(cache), samples


def train_ce(out, samples, cache, steps=80):
    return cc.train_concepts(None, out, proposals_dir=None, variant="learned", steps=steps,
                             batch_size=8, lr=2e-3, progress=False, samples=samples,
                             cache=cache, objective="ce", prior=0.5, negatives=0.2,
                             curriculum=0.2, holdout=0.2)


def test_ce_objective_with_prior_negatives_and_calibration(tmp_path):
    classes, protos, cache, samples = ce_set()
    summary = train_ce(tmp_path, samples, cache)
    assert summary["holdout_samples"] > 0 and summary["calibration"]["sq"]["pairs"] > 0
    hist = cc.checkpoint.load(tmp_path / "concepts.pt")["history"]
    # a free projection grew its norm until every batch was ~0 or a spike (last 10 steps
    # 0.006 .. 23 over seeds, and hanging on the thread count); on the unit sphere the
    # loss falls ~200x for every seed tried (0.5-0.9 -> 0.002-0.004)
    assert np.mean(hist[-10:]) < 0.1 * np.mean(hist[:10])
    model = cc.ConceptModel.load(tmp_path)
    assert model.config["unit_output"] and model.mlp.unit
    with torch.no_grad():
        norms = model.mlp(torch.from_numpy(protos)).norm(dim=1)
    assert torch.allclose(norms, torch.ones(len(protos)), atol=1e-5)
    # which proposal of a frame is the word's was never given: each class is grounded
    assert [model.classes[i] for i in model.distances(protos).argmin(1)] == classes
    assert model.probability_mode == "calibrated" and model.scale > 0
    paper = cc.ConceptModel.load(tmp_path, probability_mode="paper")
    pc, pp = model.probabilities(protos), paper.probabilities(protos)
    assert np.allclose(pc.sum(1), 1, atol=1e-5) and np.allclose(pp.sum(1), 1, atol=1e-5)
    assert (pc.argmax(1) == pp.argmax(1)).all() and pc.max(1).mean() > pp.max(1).mean()
    with pytest.raises(ValueError, match="negatives"):
        cc.train_concepts(None, tmp_path / "x", proposals_dir=None, steps=1, negatives=1.0,
                          samples=samples, cache=cache)
    with pytest.raises(ValueError, match="unit_output"):   # not resumed as another geometry
        cc.train_concepts(None, tmp_path, proposals_dir=None, steps=100, variant="learned",
                          samples=samples, cache=cache)


def test_ce_training_does_not_hang_on_the_thread_count(tmp_path):
    _, _, cache, samples = ce_set()
    before, hists = torch.get_num_threads(), []
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            train_ce(tmp_path / str(threads), samples, cache, steps=30)
            hists.append(cc.checkpoint.load(tmp_path / str(threads) / "concepts.pt")["history"])
    finally:
        torch.set_num_threads(before)
    # float sums split over 2 threads round differently; the run must not amplify that
    # (with a free projection the two runs parted by > 1e-3 from step 18; now < 1e-5)
    np.testing.assert_allclose(hists[0], hists[1], rtol=1e-3, atol=1e-4)


def test_model_without_a_fitted_scale_uses_the_papers_rule():
    model = cc.ConceptModel(cc.ProjectionMLP(d_out=8), torch.randn(3, 8), ["Apple", "Mug", "Cup"])
    assert model.probability_mode == "paper"
    with pytest.raises(ValueError, match="scale"):
        cc.ConceptModel(cc.ProjectionMLP(d_out=8), torch.randn(3, 8), ["Apple", "Mug", "Cup"],
                        probability_mode="calibrated")


# ---------------------------------------------------------------- propagated recipe

def low(high_idx, action, mask):
    return {"high_idx": high_idx, "api_action": {"action": action},
            "discrete_action": {"args": {"mask": mask}}}


def test_mine_location_anchors_names_the_receptacle_gone_to():
    td = {"plan": {"high_pddl": [step("GotoLocation", ["Fridge"], 0),
                                 step("CoolObject", ["Apple"], 1),
                                 step("GotoLocation", ["SinkBasin"], 2),
                                 step("CleanObject", ["Apple"], 3),
                                 step("GotoLocation", ["Apple"], 4),
                                 step("PickupObject", ["Apple"], 5)],
                   "low_actions": [low(1, "OpenObject", [1, 2]), low(1, "PickupObject", [3, 1]),
                                   low(3, "PutObject", [4, 1]), low(3, "ToggleObjectOn", [5, 1]),
                                   low(5, "OpenObject", [6, 1])]}}
    # toggles in CleanObject are the faucet (not the sink); a Goto to the object itself
    # names no receptacle; PickupObject's own mask is mine_anchors' business
    assert cp.mine_location_anchors(td) == {0: {"Fridge": [1, 2]}, 2: {"SinkBasin": [4, 1]}}


def fake_demo(monkeypatch, frames: dict, lows, highs):
    """A demonstration held in memory: ``frames`` {index: instance map}."""
    from ecl_sim import dataset as ds
    monkeypatch.setattr(ds, "load_frame", lambda d, i: {"instance": frames[i]})
    return {"plan": {"high_pddl": highs, "low_actions": lows}}


def test_anchor_instances_identifies_the_instance_under_the_mask(monkeypatch):
    from ecl_sim import dataset as ds
    inst = np.zeros((8, 8), np.int32)
    inst[:4, :4], inst[4:, 4:] = 7, 9
    m_apple = ds.encode_mask(inst == 7)
    m_fridge = (inst == 9).copy()
    m_fridge[7, 7] = False                              # masks need not be exact
    m_fridge = ds.encode_mask(m_fridge)
    td = fake_demo(monkeypatch, {0: inst, 1: inst},
                   [low(0, "PickupObject", m_apple), low(1, "PutObject", m_fridge)],
                   [step("PickupObject", ["Apple"], 0), step("PutObject", ["Apple", "Fridge"], 1)])
    # no instance_table in the demonstration: nothing class-like can be read
    assert cp.anchor_instances("demo", td) == {7: "Apple", 9: "Fridge"}
    # a mask hitting no instance well (IoU < 0.5) anchors nothing
    weak = np.zeros((8, 8), bool)
    weak[0, 0] = True
    td2 = fake_demo(monkeypatch, {0: inst}, [low(0, "PickupObject", ds.encode_mask(weak))],
                    [step("PickupObject", ["Apple"], 0)])
    assert cp.anchor_instances("demo", td2) == {}


def test_propagation_labels_every_view_of_the_same_instance_only():
    wi = {c: i for i, c in enumerate(vocabulary())}
    cache = {"traj": torch.tensor([0, 0, 0, 0, 1, 1]),
             "instance": torch.tensor([5, 3, 5, 5, 5, 3])}
    lab = cp.propagate_labels(cache, {0: {5: "Apple"}, 1: {3: "Fridge"}}, wi)
    assert lab.tolist() == [wi["Apple"], -1, wi["Apple"], wi["Apple"], -1, wi["Fridge"]]


def test_pseudo_labels_vote_over_an_instances_views():
    # instance (0, 1): 4 confident views of class 2; (0, 2): 4 ambiguous views;
    # (0, 3): 1 confident view (< min_views)
    cache = {"traj": torch.zeros(9, dtype=torch.long),
             "instance": torch.tensor([1, 1, 1, 1, 2, 2, 2, 2, 3])}
    d2 = torch.full((9, 4), 10.0)
    d2[:4, 2] = 0.0
    d2[4:8, :2] = 0.0
    d2[8, 1] = 0.0
    allowed = torch.ones(4, dtype=torch.bool)
    rows = torch.ones(9, dtype=torch.bool)
    rows[0] = False                                      # an anchored row is left as is
    pl = cp.pseudo_labels(d2, cache, rows, 5.0, allowed, threshold=0.9, min_views=2)
    assert pl.tolist() == [-1, 2, 2, 2, -1, -1, -1, -1, -1]
    allowed[2] = False                                   # classes without words: never
    assert (cp.pseudo_labels(d2, cache, rows, 5.0, allowed, 0.9, 2) == -1).all()


def instance_cache(classes, n_traj=10, views=6, seed=0):
    """Per trajectory one instance per class, each seen in ``views`` frames (feature =
    class prototype + noise); returns protos, cache, anchors (class of instance 1 and 2)."""
    rng = np.random.default_rng(seed)
    protos = rng.normal(size=(len(classes), cc.FEATURE_DIM)).astype(np.float32)
    feats, traj, inst, anchors = [], [], [], {}
    for t in range(n_traj):
        for k in range(len(classes)):
            for v in range(views):
                feats.append(protos[k] + 0.3 * rng.normal(size=cc.FEATURE_DIM))
                traj.append(t)
                inst.append(k + 1)
        anchors[t] = {1 + (t % len(classes)): classes[t % len(classes)],
                      1 + ((t + 1) % len(classes)): classes[(t + 1) % len(classes)]}
    n = len(traj)
    cache = {"features": torch.tensor(np.stack(feats)).half(), "traj": torch.tensor(traj),
             "frame": torch.zeros(n, dtype=torch.long), "instance": torch.tensor(inst),
             "area": torch.full((n,), 0.05), "dirs": [f"t{t}" for t in range(n_traj)]}
    return protos, cache, anchors


@pytest.mark.parametrize("variant", ["words", "learned"])
def test_train_propagated_writes_a_standard_calibrated_checkpoint(tmp_path, variant):
    classes = vocabulary()[:4]
    protos, cache, anchors = instance_cache(classes, n_traj=12)
    summary = cp.train_propagated(None, tmp_path, proposals_dir=None, variant=variant,
                                  steps=60, batch_size=32, lr=2e-3, progress=False,
                                  holdout=0.25, self_train=1, self_train_steps=20,
                                  self_train_threshold=0.5, cache=cache, anchors=anchors)
    assert summary["pairs"] > 0 and summary["holdout_pairs"] > 0
    assert summary["self_train_rounds"] and summary["self_train_rounds"][0]["pseudo_rows"] > 0
    model = cc.ConceptModel.load(tmp_path)               # the agent's loader, unchanged
    assert model.probability_mode == "calibrated" and model.config["recipe"] == "propagated"
    assert sorted(model.config["word_counts"]) == sorted(classes)
    p = model.probabilities(protos)
    assert p.shape == (4, len(CATALOG)) and np.allclose(p.sum(1), 1, atol=1e-5)
    assert [model.classes[i] for i in p.argmax(1)] == classes


def test_train_propagated_needs_anchors(tmp_path):
    classes = vocabulary()[:3]
    _, cache, _ = instance_cache(classes, n_traj=2)
    with pytest.raises(ValueError, match="no propagated"):
        cp.train_propagated(None, tmp_path, proposals_dir=None, steps=2, progress=False,
                            cache=cache, anchors={0: {}, 1: {}})


def test_share_anchors_pools_a_scenes_demonstrations():
    anchors = {0: {5: "Drawer"}, 1: {7: "Apple"}, 2: {5: "Cabinet"}, 3: {5: "Mug"}}
    shared = cp.share_anchors(anchors, ["kitchen_1", "kitchen_1", "bath_2", "kitchen_1"])
    # id 5 in kitchen_1: Drawer vs Mug is a tie -> dropped; other scenes untouched
    assert shared[0] == shared[1] == shared[3] == {7: "Apple"}
    assert shared[2] == {5: "Cabinet"}
    held = cp.trajectory_holdout(["a", "b", "c", "d"], 0.5, groups=["s", "s", "t", "t"])
    assert held in ({0, 1}, {2, 3})                      # whole scenes held out


def test_opened_instances_and_openable_words(monkeypatch):
    from ecl_sim import dataset as ds
    inst = np.zeros((8, 8), np.int32)
    inst[:4, :4], inst[4:, 4:] = 7, 9
    td = fake_demo(monkeypatch, {0: inst, 1: inst},
                   [low(0, "OpenObject", ds.encode_mask(inst == 9)),
                    low(1, "PickupObject", ds.encode_mask(inst == 7))],
                   [step("PickupObject", ["Knife"], 0), step("PickupObject", ["Knife"], 1)])
    assert cp.opened_instances("demo", td) == {9}


def test_openings_pseudo_label_only_openable_words(tmp_path):
    classes = vocabulary()[:4]
    protos, cache, anchors = instance_cache(classes, n_traj=12)
    # instance 3 of every demonstration is opened without a word: it may only take
    # an openable word (here classes[2], its true one, or classes[0])
    opened = {t: {3} for t in range(12)}
    anchors = {t: {i: w for i, w in a.items() if i != 3} for t, a in anchors.items()}
    summary = cp.train_propagated(None, tmp_path, proposals_dir=None, variant="words",
                                  steps=60, batch_size=32, lr=2e-3, progress=False,
                                  holdout=0.25, self_train=1, self_train_steps=10,
                                  self_train_threshold=0.99, cache=cache, anchors=anchors,
                                  openings=True, opened=opened,
                                  openable=[classes[0], classes[2]])
    assert summary["self_train_rounds"][0]["pseudo_rows"] > 0
    assert cc.ConceptModel.load(tmp_path).config["openings"] is True


def finished_run(out) -> dict:
    """Train a tiny propagated run into ``out``; returns its keyword arguments."""
    _, cache, anchors = instance_cache(vocabulary()[:3], n_traj=4)
    kw = dict(proposals_dir=None, variant="learned", steps=5, batch_size=8, progress=False,
              holdout=0.0, cache=cache, anchors=anchors)
    cp.train_propagated(None, out, **kw)
    return kw


def test_train_propagated_leaves_a_finished_run_alone(tmp_path):
    kw = finished_run(tmp_path)
    before = (tmp_path / "concepts.pt").stat().st_mtime_ns
    again = cp.train_propagated(None, tmp_path, **kw)
    assert again["resumed_from"] == 5 and (tmp_path / "concepts.pt").stat().st_mtime_ns == before


def test_a_stopped_propagated_run_resumes_to_the_uninterrupted_result(tmp_path, monkeypatch):
    classes = vocabulary()[:4]
    _, cache, anchors = instance_cache(classes, n_traj=12)
    # the stop falls after the self-training round (step 30): its pseudo-labels and the
    # sampler's state must come back from the checkpoint
    kw = dict(proposals_dir=None, variant="learned", steps=30, batch_size=16, lr=2e-3,
              progress=False, holdout=0.25, self_train=1, self_train_steps=20,
              self_train_threshold=0.5, cache=cache, anchors=anchors, checkpoint_every=10)
    whole = tmp_path / "whole"
    cp.train_propagated(None, whole, **kw)

    real_save, saves = cp._save_propagated, []

    def save_then_stop(*args, **kwargs):
        real_save(*args, **kwargs)
        saves.append(args[6])
        if args[6] == 40:
            raise KeyboardInterrupt

    stopped = tmp_path / "stopped"
    monkeypatch.setattr(cp, "_save_propagated", save_then_stop)
    with pytest.raises(KeyboardInterrupt):
        cp.train_propagated(None, stopped, **kw)
    monkeypatch.setattr(cp, "_save_propagated", real_save)
    assert load(stopped / "concepts.pt")["step"] == 40
    summary = cp.train_propagated(None, stopped, **kw)
    assert summary["resumed_from"] == 40 and summary["steps"] == 50
    assert summary["self_train_rounds"] == cp.train_propagated(None, whole, **kw)[
        "self_train_rounds"]
    a, b = load(whole / "concepts.pt"), load(stopped / "concepts.pt")
    assert a["step"] == b["step"] == 50 and "resume" not in b
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    assert torch.equal(a["targets"], b["targets"]) and a["history"] == b["history"]


def test_a_finished_run_without_cues_is_not_taken_for_one_with(tmp_path):
    kw = finished_run(tmp_path)
    assert not cc.ConceptModel.load(tmp_path).metric_cues
    again = cp.train_propagated(None, tmp_path, depth_dir="runs/models/depth", **kw)
    assert again["resumed_from"] == 0
    assert cc.ConceptModel.load(tmp_path).metric_cues


class _Oracle:
    """Proposal-model double: instance masks with features from the frame's pixels;
    raises after ``stop_after`` frames (a killed extraction)."""

    def __init__(self, stop_after=None):
        self.calls, self.stop_after = 0, stop_after

    def oracle(self, rgb, inst):
        self.calls += 1
        if self.stop_after is not None and self.calls > self.stop_after:
            raise KeyboardInterrupt
        ids = [i for i in np.unique(inst) if i > 0]
        masks = np.stack([inst == i for i in ids])
        feats = np.stack([np.resize(rgb[m].mean(0), cc.FEATURE_DIM) for m in masks])
        return Proposals(masks, np.ones(len(ids), np.float32), feats.astype(np.float32))


def test_instance_extraction_resumes_where_it_stopped(tmp_path):
    from tests.tools.test_evaluate_perception import write_split
    write_split(tmp_path / "data", split="train", n_traj=5, n_frames=2)
    full = cp.extract_instances(tmp_path / "data", "train", _Oracle(), progress=False)
    partial = tmp_path / "part.pt"
    with pytest.raises(KeyboardInterrupt):                 # stopped in trajectory 4
        cp.extract_instances(tmp_path / "data", "train", _Oracle(stop_after=7),
                             progress=False, partial=partial, save_every=2)
    assert partial.exists()
    rest = _Oracle()
    resumed = cp.extract_instances(tmp_path / "data", "train", rest, progress=False,
                                   partial=partial, save_every=2)
    assert rest.calls == 2 * 5 - 2 * 2                     # trajectories 0-1 not redone
    assert resumed["dirs"] == full["dirs"]
    for k in ("features", "traj", "frame", "instance", "area"):
        assert torch.equal(resumed[k], full[k]), k
    assert full["traj"].tolist()[:1] == [0] and full["traj"].max() == 4


def test_instance_cache_is_not_reused_for_a_split_that_grew(tmp_path, monkeypatch):
    # a generation resumed with more episodes adds trajectories under the same split:
    # the cached features of the smaller split must not be served for it
    from ecl_agent import proposals as pr
    from tests.tools.test_evaluate_perception import write_split
    data, props = tmp_path / "data", tmp_path / "proposals"
    props.mkdir()
    (props / f"{pr.CHECKPOINT}.pt").write_bytes(b"weights")
    models = []
    monkeypatch.setattr(pr.ProposalModel, "load", lambda d, encoder_dir=None: models.append(_Oracle()) or models[-1])
    write_split(data, split="train", n_traj=3, n_frames=2)
    first = cp.cached_instances(data, "train", props, progress=False)
    again = cp.cached_instances(data, "train", props, progress=False)
    assert len(models) == 1 and list(again["dirs"]) == list(first["dirs"])  # cache hit
    write_split(data, split="train", n_traj=1, n_frames=2, start=3)
    grown = cp.cached_instances(data, "train", props, progress=False)
    assert len(models) == 2 and len(grown["dirs"]) == 4 and grown["traj"].max() == 3
