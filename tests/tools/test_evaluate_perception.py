import json
import shutil

import numpy as np
import pytest
import torch

from ecl_agent.concept_recipe_paper import PaperConfig, train_concepts
from ecl_agent.concept_words import vocabulary
from ecl_agent.proposals import ProposalConfig, train_proposals
from ecl_sim import dataset as ds
from tests.ecl_agent.test_concepts import synthetic_set
from tests.ecl_agent.test_proposals import synthetic_frame, tiny_cache
from tools import evaluate_perception

torch.set_num_threads(1)
KEYS = ("grounding_acc", "grounding_acc_small", "grounding_acc_large", "depth_absrel",
        "depth_rmse", "depth_delta1", "sigma_error_spearman")


def commit_frames(split_dir, traj_data: dict, frames) -> None:
    """Write and commit one trajectory of (rgb, instance) frames, depth 1 m, poses and
    odometry 0."""
    tmp, entry = ds.write_trajectory(
        split_dir, traj_data,
        [(rgb, np.ones((64, 64), np.float32), inst) for rgb, inst in frames],
        {"pose": [[0, 0, 0, 0]] * len(frames), "odometry": [[0, 0, 0, 0]] * len(frames)})
    ds.commit_trajectory(tmp, entry)


def write_split(root, split="valid_unseen", n_traj=2, n_frames=3, start=0):
    split_dir = root / split
    for t in range(start, start + n_traj):
        frames = [synthetic_frame(10 * t + i) for i in range(n_frames)]
        traj_data = {
            "task_id": f"t{t}", "task_type": "pick_and_place_simple", "pddl_params": {},
            "scene": {}, "turk_annotations": {"anns": [{"task_desc": "", "high_descs": []}]},
            "plan": {"high_pddl": [], "low_actions": []}, "frames": n_frames,
            "images": [{"low_idx": i, "high_idx": 0} for i in range(n_frames)],
            "image_size": {"height": 64, "width": 64},
            "instance_table": {"1": ["Apple_0", "Apple"], "2": ["Fridge_0", "Fridge"],
                               "3": ["Mug_0", "Mug"]}}
        commit_frames(split_dir, traj_data, frames)


@pytest.fixture()
def tiny_models(tmp_path):
    models = tmp_path / "models"
    train_proposals(None, models / "proposals", ProposalConfig(steps=2, batch_size=2),
                    progress=False, cache=tiny_cache())
    _, cache, samples = synthetic_set(vocabulary()[:4], n_frames=8)
    train_concepts(None, models / "concepts", PaperConfig(steps=2, batch_size=4),
                   proposals_dir=None, progress=False, samples=samples, cache=cache)
    return models


def test_json_keys_tables_and_png(tmp_path, tiny_models, capsys):
    write_split(tmp_path / "data")
    out = tmp_path / "eval"
    assert evaluate_perception.main(["--models", str(tiny_models), "--data",
                                     str(tmp_path / "data"), "--json", "--out", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    for k in KEYS:
        assert k in result
    assert 0.0 <= result["grounding_acc"] <= 1.0
    assert result["oracle_grounding_acc"] is not None and result["frames"] == 6
    assert result["depth_absrel"] is None and any("depth" in n for n in result["notes"])
    assert (out / "confusion_predicted.png").read_bytes()[:4] == b"\x89PNG"
    assert (out / "confusion_oracle.png").exists()
    assert "### large objects" in (out / "grounding.md").read_text()
    assert json.loads((out / "perception.json").read_text())["split"] == "valid_unseen"  # default
    # the tiny concept model trained on words Apple..: learnable classes and calibration
    assert "grounding_acc_learnable" in result and "Fridge" in result["unlearnable_classes"]
    assert result["calibration"]["n"] >= 0 and result["probability_mode"] in ("calibrated", "paper")


def test_paper_probabilities_option(tmp_path, tiny_models, capsys):
    write_split(tmp_path / "data", n_traj=1, n_frames=2)
    evaluate_perception.main(["--models", str(tiny_models), "--data", str(tmp_path / "data"),
                              "--json", "--probabilities", "paper", "--out", str(tmp_path / "e")])
    result = json.loads(capsys.readouterr().out)
    assert result["probability_mode"] == "paper"


def test_missing_models_give_nulls_with_notes(tmp_path, capsys):
    write_split(tmp_path / "data", n_traj=1, n_frames=1)
    (tmp_path / "empty").mkdir()
    evaluate_perception.main(["--models", str(tmp_path / "empty"), "--data",
                              str(tmp_path / "data"), "--json"])
    result = json.loads(capsys.readouterr().out)
    assert all(result[k] is None for k in KEYS)
    assert len(result["notes"]) == 2


def write_demos(root, split="train", n_traj=4, n_frames=3):
    """Demonstrations whose only supervision is PickupObject(Apple) with its interaction
    mask on instance 1 (and an instance table deliberately naming it a Mug: training
    must never read it)."""
    split_dir = root / split
    for t in range(n_traj):
        frames = [synthetic_frame(10 * t + i) for i in range(n_frames)]
        mask = ds.encode_mask(frames[0][1] == 1)
        traj_data = {
            "task_id": f"d{t}", "task_type": "pick_and_place_simple", "pddl_params": {},
            "scene": {}, "turk_annotations": {"anns": [{"task_desc": "", "high_descs": []}]},
            "plan": {"high_pddl": [{"high_idx": 0, "discrete_action":
                                    {"action": "PickupObject", "args": ["Apple"]}}],
                     "low_actions": [{"high_idx": 0, "api_action": {"action": "PickupObject"},
                                      "discrete_action": {"args": {"mask": mask}}}]},
            "frames": n_frames,
            "images": [{"low_idx": i, "high_idx": 0} for i in range(n_frames)],
            "image_size": {"height": 64, "width": 64},
            "instance_table": {"1": ["Mug_0", "Mug"], "2": ["Fridge_0", "Fridge"],
                               "3": ["Mug_1", "Mug"]}}
        commit_frames(split_dir, traj_data, frames)


def test_propagated_recipe_end_to_end_through_the_cli(tmp_path, tiny_models, capsys):
    from ecl_agent import concept_model as cc
    from tools import train_perception
    data = tmp_path / "data"
    write_demos(data)
    write_split(data)
    out = tmp_path / "prop"
    assert train_perception.main([
        "concepts", "--recipe", "propagated",
        "--data", str(data), "--proposals-dir", str(tiny_models / "proposals"),
        "--out", str(out), "--steps", "4", "--self-train", "1", "--self-train-steps", "2",
        "--batch-size", "8", "--holdout", "0", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["recipe"] == "propagated" and summary["pairs"] > 0
    model = cc.ConceptModel.load(out)
    # the word comes from the program (Apple), not from the instance table (Mug)
    assert model.config["word_counts"] == {"Apple": 4}
    assert evaluate_perception.main(["--models", str(tiny_models), "--data", str(data),
                                     "--concepts", str(out), "--json",
                                     "--out", str(tmp_path / "eval")]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["concepts"] == str(out) and "precision" in result
    assert set(result["precision"]) == {"0", "0.5", "0.8"}


def test_metric_cue_concepts_train_and_evaluate_through_the_cli(tmp_path, tiny_models, capsys):
    """--depth-dir: the concept features carry metric cues from that depth model; the
    model says so, and evaluate-perception computes them with the models' depth/."""
    from ecl_agent import checkpoint
    from ecl_agent import concept_model as cc
    from ecl_agent.depth_net import DepthNet
    from tests.ecl_agent.test_depth import TINY, TINY_NET
    from tools import train_perception
    checkpoint.save(tiny_models / "depth" / "depth.pt",
                    {"model": DepthNet(TINY_NET).state_dict(), "config": TINY.to_dict(),
                     "step": 0})
    data = tmp_path / "data"
    write_demos(data)
    write_split(data)
    out = tiny_models / "concepts"
    shutil.rmtree(out)                     # the fixture's paper-recipe run is not resumed
    assert train_perception.main([
        "concepts", "--recipe", "propagated", "--data", str(data),
        "--proposals-dir", str(tiny_models / "proposals"), "--depth-dir",
        str(tiny_models / "depth"), "--out", str(out), "--steps", "4", "--self-train", "0",
        "--batch-size", "8", "--holdout", "0", "--no-progress"]) == 0
    capsys.readouterr()
    model = cc.ConceptModel.load(out)
    assert model.metric_cues and model.config["depth_dir"] == str(tiny_models / "depth")
    cached = list((tiny_models / "proposals" / "feature_cache").glob("instances_train_*.pt"))
    feats = checkpoint.load(cached[0])["model"]["features"].float().numpy()
    from ecl_agent.metric_cues import read_cues
    assert np.abs(read_cues(feats)).sum(1).min() > 0       # every view carries its cues
    assert evaluate_perception.main(["--models", str(tiny_models), "--data", str(data),
                                     "--json", "--out", str(tmp_path / "eval")]) == 0
    assert json.loads(capsys.readouterr().out)["grounding_acc"] is not None
    with pytest.raises(SystemExit, match="propagated"):
        train_perception.main(["concepts", "--data", str(data), "--proposals-dir",
                               str(tiny_models / "proposals"), "--depth-dir",
                               str(tiny_models / "depth"), "--out", str(tmp_path / "x")])


def test_grounding_by_area_in_json_and_text(tmp_path, tiny_models, capsys):
    """Every visible instance lands in one area bin: the bins' counts add up to all
    instances of the frames, at least the trials of the headline figure (>= 0.5 %)."""
    write_split(tmp_path / "data", n_traj=1, n_frames=2)
    args = ["--models", str(tiny_models), "--data", str(tmp_path / "data"),
            "--out", str(tmp_path / "e")]
    assert evaluate_perception.main(args + ["--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    by_area = result["grounding_acc_by_area"]
    assert list(by_area) == ["<0.5%", "0.5-2%", ">2%"]
    upper = by_area["0.5-2%"]["n"] + by_area[">2%"]["n"]
    assert upper == result["trials"] and sum(r["n"] for r in by_area.values()) >= upper
    counted = [r for r in by_area.values() if r["n"]]
    assert counted and all(0.0 <= r["acc"] <= 1.0 for r in counted)
    assert set(result["oracle_grounding_acc_by_area"]) == set(by_area)
    assert evaluate_perception.main(args) == 0
    text = capsys.readouterr().out
    assert "grounding_acc_by_area: <0.5%: " in text and "of " in text
    assert "{" not in text.split("grounding_acc_by_area:")[1].splitlines()[0]
