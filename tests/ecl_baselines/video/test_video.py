"""The video QA baseline: it learns from clips and questions, resumes exactly, and refuses
bad checkpoints by name."""

from __future__ import annotations

import pytest
import torch

from ecl_baselines.video import checkpoint
from ecl_baselines.video.config import VideoConfig
from ecl_baselines.video.data import clip_indices, label
from ecl_baselines.video.predict import VideoAnswerer
from ecl_baselines.video.train import fit


def tiny_config(**kw) -> VideoConfig:
    base = dict(image_size=16, frames=4, widths=(8, 8, 16, 16), hidden=32, dropout=0.0,
                steps=60, batch=16, lr=3e-3, checkpoint_every=1000)
    return VideoConfig(**{**base, **kw})


def synthetic_data(n_scenes: int = 8) -> dict:
    """Scene s is bright iff s is even; the exist answer is "is it bright", the count
    answer the scene's index mod 4 drawn as that many bright frames."""
    g = torch.Generator().manual_seed(0)
    clips = torch.randint(0, 40, (n_scenes, 4, 3, 16, 16), generator=g, dtype=torch.uint8)
    rows, kinds, labels = [], [], []
    for s in range(n_scenes):
        if s % 2 == 0:
            clips[s, :, 0] = 250
        clips[s, :s % 4, 1] = 250
        rows += [s, s]
        kinds += [0, 1]
        labels += [label("exist", "yes" if s % 2 == 0 else "no"), s % 4]
    q = torch.zeros(len(rows), 8)
    q[torch.tensor(kinds) == 1, 0] = 1.0
    return {"clips": clips, "scene": torch.tensor(rows), "kind": torch.tensor(kinds),
            "label": torch.tensor(labels), "question": q, "scenes": n_scenes}


def test_training_loss_decreases(tmp_path):
    torch.set_num_threads(1)
    out = fit(synthetic_data(), tmp_path / "video", tiny_config(), "test-encoder",
              progress=False)
    assert out["steps"] == 60
    assert out["loss_last"] < 0.6 * out["loss_first"]
    payload, cfg = checkpoint.load(tmp_path / "video")
    assert payload["step"] == 60 and cfg == tiny_config()


def test_a_resumed_run_equals_an_uninterrupted_one(tmp_path):
    torch.set_num_threads(1)
    data = synthetic_data()
    fit(data, tmp_path / "a", tiny_config(steps=20), "enc", progress=False)
    fit(data, tmp_path / "b", tiny_config(steps=20), "enc", progress=False, until=10)
    assert checkpoint.load(tmp_path / "b")[0]["step"] == 10
    fit(data, tmp_path / "b", tiny_config(steps=20), "enc", progress=False)
    a, _ = checkpoint.load(tmp_path / "a")
    b, _ = checkpoint.load(tmp_path / "b")
    for k in a["model"]:
        assert torch.allclose(a["model"][k].float(), b["model"][k].float(), atol=1e-5), k


def test_resuming_with_other_settings_is_refused(tmp_path):
    data = synthetic_data()
    fit(data, tmp_path, tiny_config(steps=2), "enc", progress=False)
    with pytest.raises(ValueError, match="hidden 32 -> 64"):
        fit(data, tmp_path, tiny_config(steps=4, hidden=64), "enc", progress=False)


def test_bad_checkpoints_are_refused_naming_the_file(tmp_path):
    with pytest.raises(checkpoint.CheckpointError, match="no such checkpoint"):
        checkpoint.load(tmp_path)
    path = checkpoint.checkpoint_path(tmp_path)
    path.write_bytes(b"garbage")
    with pytest.raises(checkpoint.CheckpointError, match="video.pt: not a readable"):
        checkpoint.load(tmp_path)
    torch.save({"format": "ecl-bc-policy", "version": 1}, path)
    with pytest.raises(checkpoint.CheckpointError, match="not a video QA model"):
        checkpoint.load(tmp_path)
    torch.save({"format": checkpoint.FORMAT, "version": 99}, path)
    with pytest.raises(checkpoint.CheckpointError, match="version 99"):
        checkpoint.load(tmp_path)
    fit(synthetic_data(), tmp_path / "ok", tiny_config(steps=1), "enc", progress=False)
    payload = torch.load(checkpoint.checkpoint_path(tmp_path / "ok"), weights_only=True)
    del payload["model"]
    torch.save(payload, path)
    with pytest.raises(checkpoint.CheckpointError, match="lacks 'model'"):
        checkpoint.load(tmp_path)


def test_the_answerer_reads_the_checkpoint_and_answers_each_kind(tmp_path):
    from types import SimpleNamespace

    import numpy as np
    fit(synthetic_data(), tmp_path, tiny_config(steps=1), "enc", progress=False)

    class Embed:
        def __call__(self, texts):
            return torch.zeros(len(texts), 8)
    answerer = VideoAnswerer.load(tmp_path, embedder=Embed())
    exploration = SimpleNamespace(rgb=np.zeros((9, 20, 20, 3), np.uint8))
    qs = [SimpleNamespace(kind="exist", text="a"), SimpleNamespace(kind="count", text="b")]
    a, b = answerer.answer(exploration, qs)
    assert a in ("no", "yes") and b in ("0", "1", "2", "3+")


def test_bad_settings_and_answers_are_named():
    with pytest.raises(ValueError, match="image_size"):
        VideoConfig(image_size=20)
    with pytest.raises(ValueError, match="unknown fields"):
        VideoConfig.from_dict({"colour": 1})
    with pytest.raises(ValueError, match="maybe"):
        label("exist", "maybe")
    assert clip_indices(5, 3).tolist() == [0, 2, 4]
