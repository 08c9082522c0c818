import dataclasses

import numpy as np
import pytest
import torch

from ecl_agent import concept_propagation as cp
from ecl_agent import concept_recipe_paper as rp
from ecl_agent import concept_recipe_propagated as rprop
from ecl_agent.checkpoint import load
from ecl_agent.concept_instances import cached_instances, extract_instances
from ecl_agent.concept_model import FEATURE_DIM, ConceptModel, ProjectionMLP
from ecl_agent.concept_recipe_paper import PaperConfig, train_concepts
from ecl_agent.concept_recipe_propagated import Demonstrations, PropagatedConfig, \
    train_propagated
from ecl_agent.concept_space import fit_scale, holdout_split, trajectory_holdout
from ecl_agent.concept_words import PHRASES, phrase, vocabulary
from ecl_agent.proposals import Proposals
from ecl_sim.catalog import CATALOG, UnknownClassError


@pytest.fixture(autouse=True)
def one_thread():
    """Training here runs on one torch thread, whatever the machine's default."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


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
    words = rp.mine_samples(traj(highs, plan))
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
    assert rp.mine_samples(traj([0] * 6, plan), classes=["Fridge"]) == {}


def test_balanced_weights_favour_rare_words():
    samples = [{"words": ["Apple"]}] * 9 + [{"words": ["Fridge"]}]
    w = rp.sample_weights(samples)
    assert w.sum() == pytest.approx(1.0) and w[-1] == pytest.approx(9 * w[0])


def synthetic_set(classes, n_frames=60, seed=0):
    """Frames with 3 proposals (one per random class; feature = class prototype + noise)
    paired with the word of one of them: the matcher must find which."""
    rng = np.random.default_rng(seed)
    protos = rng.normal(size=(len(classes), FEATURE_DIM)).astype(np.float32)
    feats, offsets, samples = [], [0], []
    for f in range(n_frames):
        ks = rng.choice(len(classes), 3, replace=False)
        feats.append(protos[ks] + 0.1 * rng.normal(size=(3, FEATURE_DIM)))
        offsets.append(offsets[-1] + 3)
        samples.append({"traj_dir": "none", "frame": f, "words": [classes[ks[0]]]})
    cache = {"features": torch.tensor(np.concatenate(feats)).half(),
             "offsets": torch.tensor(offsets)}
    return protos, cache, samples


def test_concept_loss_decreases_and_grounds_catalog_classes(tmp_path):
    classes = vocabulary()[:6]
    protos, cache, samples = synthetic_set(classes)
    summary = train_concepts(None, tmp_path, PaperConfig(steps=60, batch_size=8, lr=1e-3),
                             proposals_dir=None, progress=False, samples=samples, cache=cache,
                             checkpoint_every=30)
    hist = load(tmp_path / "concepts.pt")["history"]
    assert np.mean(hist[-10:]) < 0.7 * np.mean(hist[:10])
    model = ConceptModel.load(tmp_path)
    assert model.classes == vocabulary() and summary["steps"] == 60
    assert model.config["recipe_config"]["steps"] == 60 and model.config["recipe"] == "paper"
    props = Proposals(np.zeros((6, 4, 4), bool), np.ones(6, np.float32), protos)
    idx, prob = model.ground(props)
    assert idx.dtype == np.int64 and prob.dtype == np.float32
    assert all(model.classes[i] in CATALOG for i in idx)
    p = model.probabilities(protos)
    assert p.shape == (6, len(CATALOG)) and np.allclose(p.sum(1), 1, atol=1e-5)
    assert np.allclose(prob, p.max(1))
    assert model.probability_mode == "paper"            # one trajectory: nothing held out


def test_paper_recipe_continues_to_more_steps_and_refuses_other_settings(tmp_path):
    _, cache, samples = synthetic_set(vocabulary()[:4], n_frames=12)
    kw = dict(proposals_dir=None, progress=False, samples=samples, cache=cache)
    train_concepts(None, tmp_path, PaperConfig(steps=3, batch_size=4), **kw)
    more = train_concepts(None, tmp_path, PaperConfig(steps=5, batch_size=4), **kw)
    assert more["resumed_from"] == 3 and load(tmp_path / "concepts.pt")["step"] == 5
    with pytest.raises(ValueError, match=r"other settings \(lr 0.0005 -> 0.001\)"):
        train_concepts(None, tmp_path, PaperConfig(steps=5, batch_size=4, lr=1e-3), **kw)


def test_paper_recipe_reads_the_settings_of_older_checkpoints():
    old = {"config": {"variant": "words", "steps": 1500, "seed": 0, "batch_size": 32,
                      "lr": 5e-4, "language_model": "all-MiniLM-L6-v2", "holdout": 0.1,
                      "objective": "mse", "anchored": False, "samples": 10}}
    assert rp.stored_config(old) == PaperConfig()
    rp.check_resumable(old, PaperConfig(steps=2000), {"kind": "pooled"}, "concepts.pt")
    with pytest.raises(ValueError, match=r"removed option \(objective='ce', anchored=True\)"):
        rp.check_resumable({"config": dict(old["config"], objective="ce", anchored=True)},
                           PaperConfig(), {"kind": "pooled"}, "concepts.pt")
    with pytest.raises(ValueError, match="not a checkpoint of the paper recipe"):
        rp.check_resumable({"config": dict(old["config"], recipe="propagated")},
                           PaperConfig(), {"kind": "pooled"}, "concepts.pt")


def test_bad_arguments_name_the_culprit():
    model = ConceptModel(ProjectionMLP(d_out=8), torch.randn(3, 8), ["Apple", "Mug", "Cup"])
    with pytest.raises(ValueError, match="features"):
        model.probabilities(np.zeros((2, 10), np.float32))
    assert model.probabilities(np.zeros((0, 1024), np.float32)).shape == (0, 3)
    with pytest.raises(ValueError, match="self_train_steps: expected >= 1"):
        PropagatedConfig(self_train_steps=0)
    with pytest.raises(ValueError, match="holdout"):
        PropagatedConfig(holdout=1.0)


def test_geometry_is_read_back_from_proposal_features():
    from ecl_agent import proposal_net as pn
    from ecl_agent.proposals import ProposalModel
    model = ProposalModel(pn.build_net())
    rgb = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    inst = np.zeros((64, 64), np.int32)
    inst[8:24, 32:64] = 1            # a wide box in the upper right
    inst[40:64, 0:16] = 2
    p = model.oracle(rgb, inst)
    geo = pn.feature_geometry(torch.from_numpy(p.features).half())
    want = pn.label_geometry(torch.from_numpy(inst).long(), 2)
    assert torch.allclose(geo, want, atol=2e-2)


def test_fit_scale_recovers_the_generating_scale():
    g = torch.Generator().manual_seed(0)
    d2 = torch.rand(4000, 5, generator=g) * 2
    labels = torch.multinomial(torch.softmax(-3.0 * d2, 1), 1, generator=g)[:, 0]
    fit = fit_scale(d2, labels)
    assert fit["scale"] == pytest.approx(3.0, rel=0.15) and fit["pairs"] == 4000
    assert 0 < fit["mean_max_prob"] < 1 and fit_scale(d2[:0], labels[:0])["pairs"] == 0


def test_holdout_splits_by_trajectory():
    samples = [{"traj_dir": f"/d/t{t}", "frame": f, "words": ["Apple"]}
               for t in range(40) for f in range(3)]
    tr, held = holdout_split(samples, 0.2)
    assert len(tr) + len(held) == len(samples) and held
    assert not {s["traj_dir"] for s in tr} & {s["traj_dir"] for s in held}
    assert holdout_split(samples, 0.0) == (samples, [])


def test_matching_pairs_each_word_with_its_closest_proposal():
    d2 = torch.tensor([[[0.9, 0.1], [0.2, 0.8], [0.5, 0.5]]])     # [B=1, K=3, C=2]
    words = torch.tensor([[0, 1]])
    ok = torch.ones(1, 3, dtype=torch.bool), torch.ones(1, 2, dtype=torch.bool)
    bi, ri, ci = rp.matched_rows(d2, ok[0], words, ok[1])
    assert dict(zip(ci.tolist(), ri.tolist())) == {0: 1, 1: 0}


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
    assert cp.mine_anchors(td) == {0: {"Apple": [3, 4]}, 2: {"Fridge": [5, 2]}}


def test_model_without_a_fitted_scale_uses_the_papers_rule():
    model = ConceptModel(ProjectionMLP(d_out=8), torch.randn(3, 8), ["Apple", "Mug", "Cup"])
    assert model.probability_mode == "paper"
    with pytest.raises(ValueError, match="scale"):
        ConceptModel(ProjectionMLP(d_out=8), torch.randn(3, 8), ["Apple", "Mug", "Cup"],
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
    protos = rng.normal(size=(len(classes), FEATURE_DIM)).astype(np.float32)
    feats, traj, inst, anchors = [], [], [], {}
    for t in range(n_traj):
        for k in range(len(classes)):
            for v in range(views):
                feats.append(protos[k] + 0.3 * rng.normal(size=FEATURE_DIM))
                traj.append(t)
                inst.append(k + 1)
        anchors[t] = {1 + (t % len(classes)): classes[t % len(classes)],
                      1 + ((t + 1) % len(classes)): classes[(t + 1) % len(classes)]}
    n = len(traj)
    cache = {"features": torch.tensor(np.stack(feats)).half(), "traj": torch.tensor(traj),
             "frame": torch.zeros(n, dtype=torch.long), "instance": torch.tensor(inst),
             "area": torch.full((n,), 0.05), "dirs": [f"t{t}" for t in range(n_traj)]}
    return protos, cache, anchors


def demos(cache, anchors, opened=None, openable=()) -> Demonstrations:
    """In-memory inputs of the propagated recipe: each trajectory its own scene."""
    return Demonstrations(cache, anchors, list(cache["dirs"]), opened or {}, list(openable))


def test_train_propagated_writes_a_standard_calibrated_checkpoint(tmp_path):
    classes = vocabulary()[:4]
    protos, cache, anchors = instance_cache(classes, n_traj=12)
    config = PropagatedConfig(steps=60, batch_size=32, lr=2e-3, holdout=0.25,
                              self_train_steps=20, self_train_threshold=0.5)
    summary = train_propagated(None, tmp_path, config, proposals_dir=None, progress=False,
                               demonstrations=demos(cache, anchors))
    assert summary["pairs"] > 0 and summary["holdout_pairs"] > 0 and summary["steps"] == 80
    assert summary["self_train_rounds"] and summary["self_train_rounds"][0]["pseudo_rows"] > 0
    model = ConceptModel.load(tmp_path)                  # the agent's loader
    assert model.probability_mode == "calibrated" and model.config["recipe"] == "propagated"
    assert model.config["recipe_config"] == dataclasses.asdict(config)
    assert sorted(model.config["word_counts"]) == sorted(classes)
    p = model.probabilities(protos)
    assert p.shape == (4, len(CATALOG)) and np.allclose(p.sum(1), 1, atol=1e-5)
    assert [model.classes[i] for i in p.argmax(1)] == classes


def test_train_propagated_needs_anchors(tmp_path):
    classes = vocabulary()[:3]
    _, cache, _ = instance_cache(classes, n_traj=2)
    with pytest.raises(ValueError, match="no propagated"):
        train_propagated(None, tmp_path, PropagatedConfig(steps=2), proposals_dir=None,
                         progress=False, demonstrations=demos(cache, {0: {}, 1: {}}))


def test_holdout_by_scene_keeps_whole_scenes_out():
    held = trajectory_holdout(["a", "b", "c", "d"], 0.5, groups=["s", "s", "t", "t"])
    assert held in ({0, 1}, {2, 3})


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
    config = PropagatedConfig(steps=60, batch_size=32, lr=2e-3, holdout=0.25,
                              self_train_steps=10, self_train_threshold=0.99)
    summary = train_propagated(None, tmp_path, config, proposals_dir=None, progress=False,
                               demonstrations=demos(cache, anchors, opened,
                                                    [classes[0], classes[2]]))
    rows = summary["self_train_rounds"][0]["pseudo_rows"]
    assert rows > 0
    only_confident = train_propagated(None, tmp_path / "none", config, proposals_dir=None,
                                      progress=False, demonstrations=demos(cache, anchors))
    assert only_confident["self_train_rounds"][0]["pseudo_rows"] < rows


TINY = PropagatedConfig(steps=5, batch_size=8, holdout=0.0, self_train=0)


def finished_run(out) -> dict:
    """Train a tiny propagated run into ``out``; returns its keyword arguments."""
    _, cache, anchors = instance_cache(vocabulary()[:3], n_traj=4)
    kw = dict(proposals_dir=None, progress=False, demonstrations=demos(cache, anchors))
    train_propagated(None, out, TINY, **kw)
    return kw


def test_train_propagated_leaves_a_finished_run_alone(tmp_path):
    kw = finished_run(tmp_path)
    before = (tmp_path / "concepts.pt").stat().st_mtime_ns
    again = train_propagated(None, tmp_path, TINY, **kw)
    assert again["resumed_from"] == 5 and (tmp_path / "concepts.pt").stat().st_mtime_ns == before


def test_a_stopped_propagated_run_resumes_to_the_uninterrupted_result(tmp_path, monkeypatch):
    classes = vocabulary()[:4]
    _, cache, anchors = instance_cache(classes, n_traj=12)
    # the stop falls after the self-training round (step 30): its pseudo-labels and the
    # sampler's state must come back from the checkpoint
    config = PropagatedConfig(steps=30, batch_size=16, lr=2e-3, holdout=0.25,
                              self_train_steps=20, self_train_threshold=0.5)
    kw = dict(proposals_dir=None, progress=False, demonstrations=demos(cache, anchors),
              checkpoint_every=10)
    whole = tmp_path / "whole"
    train_propagated(None, whole, config, **kw)

    real_save = rprop._save

    def save_then_stop(out, learner, step, *args, **kwargs):
        real_save(out, learner, step, *args, **kwargs)
        if step == 40:
            raise KeyboardInterrupt

    stopped = tmp_path / "stopped"
    monkeypatch.setattr(rprop, "_save", save_then_stop)
    with pytest.raises(KeyboardInterrupt):
        train_propagated(None, stopped, config, **kw)
    monkeypatch.setattr(rprop, "_save", real_save)
    assert load(stopped / "concepts.pt")["step"] == 40
    summary = train_propagated(None, stopped, config, **kw)
    assert summary["resumed_from"] == 40 and summary["steps"] == 50
    assert summary["self_train_rounds"] == train_propagated(None, whole, config, **kw)[
        "self_train_rounds"]
    a, b = load(whole / "concepts.pt"), load(stopped / "concepts.pt")
    assert a["step"] == b["step"] == 50 and "resume" not in b
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    assert torch.equal(a["targets"], b["targets"]) and a["history"] == b["history"]


def test_a_run_of_other_settings_or_features_is_refused_by_name(tmp_path):
    kw = finished_run(tmp_path)
    assert not ConceptModel.load(tmp_path).metric_cues
    with pytest.raises(ValueError, match=r"other settings \(steps 5 -> 6\)"):
        train_propagated(None, tmp_path, dataclasses.replace(TINY, steps=6), **kw)
    with pytest.raises(ValueError, match="other features"):
        train_propagated(None, tmp_path, TINY, depth_dir="runs/models/depth", **kw)
    paper = tmp_path / "paper"
    _, cache, samples = synthetic_set(vocabulary()[:4], n_frames=8)
    train_concepts(None, paper, PaperConfig(steps=1, batch_size=2), proposals_dir=None,
                   progress=False, samples=samples, cache=cache)
    with pytest.raises(ValueError, match="not a checkpoint of the propagated recipe"):
        train_propagated(None, paper, TINY, **kw)


def test_propagated_recipe_reads_the_settings_of_older_checkpoints():
    # before the config, ``steps`` held the total and ``base_steps`` the steps
    old = {"config": {"recipe": "propagated", "variant": "words", "steps": 1000,
                      "base_steps": 500, "seed": 0, "batch_size": 128, "lr": 5e-4,
                      "language_model": "all-MiniLM-L6-v2", "stride": 1, "min_area": 0.002,
                      "balance": 0.5, "self_train": 1, "self_train_steps": 500,
                      "self_train_threshold": 0.9, "holdout": 0.1, "share_scenes": False,
                      "openings": True, "holdout_scenes": True, "metric_cues": True}}
    assert rprop.stored_config(old) == PropagatedConfig()
    inputs = {"metric_cues": True, "descriptor": {"kind": "pooled"}}
    rprop.check_previous(old, PropagatedConfig(), inputs, "concepts.pt")
    with pytest.raises(ValueError, match="removed option \\(share_scenes=True\\)"):
        rprop.check_previous({"config": dict(old["config"], share_scenes=True)},
                             PropagatedConfig(), inputs, "concepts.pt")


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
        feats = np.stack([np.resize(rgb[m].mean(0), FEATURE_DIM) for m in masks])
        return Proposals(masks, np.ones(len(ids), np.float32), feats.astype(np.float32))


def test_instance_extraction_resumes_where_it_stopped(tmp_path):
    from tests.tools.test_evaluate_perception import write_split
    write_split(tmp_path / "data", split="train", n_traj=5, n_frames=2)
    full = extract_instances(tmp_path / "data", "train", _Oracle(), progress=False)
    partial = tmp_path / "part.pt"
    with pytest.raises(KeyboardInterrupt):                 # stopped in trajectory 4
        extract_instances(tmp_path / "data", "train", _Oracle(stop_after=7),
                             progress=False, partial=partial, save_every=2)
    assert partial.exists()
    rest = _Oracle()
    resumed = extract_instances(tmp_path / "data", "train", rest, progress=False,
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
    first = cached_instances(data, "train", props, progress=False)
    again = cached_instances(data, "train", props, progress=False)
    assert len(models) == 1 and list(again["dirs"]) == list(first["dirs"])  # cache hit
    write_split(data, split="train", n_traj=1, n_frames=2, start=3)
    grown = cached_instances(data, "train", props, progress=False)
    assert len(models) == 2 and len(grown["dirs"]) == 4 and grown["traj"].max() == 3
