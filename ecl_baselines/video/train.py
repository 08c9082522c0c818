"""Supervised training of the video baseline: questions about the train split's scenes,
answered by the simulator (:func:`ecl_sim.questions.training_questions`), asked of each
scene's fixed exploration (:mod:`ecl_sim.exploration`, cached and shared with
evaluation).

Each step draws ``batch`` questions, each from an (answer kind, answer) group chosen
uniformly, so yes / no and the four count bins weigh the same whatever the scenes hold
(the evaluation's questions are balanced too); clips are flipped left-right at random.
The loss is the cross-entropy of the question's head. AdamW with 5 % warm-up, then
cosine. Each step is seeded by (seed, step), and a checkpoint holds the model, the
optimiser and the step, so a resumed run equals an uninterrupted one.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from ecl_baselines.video import checkpoint
from ecl_baselines.video.config import VideoConfig
from ecl_baselines.video.data import KIND_INDEX, QuestionEmbedder, clip, label
from ecl_baselines.video.model import VideoQA

LOSS_WINDOW = 50  # steps per recorded mean loss


def training_set(frames_root, config: VideoConfig, embedder: QuestionEmbedder,
                 progress=None) -> dict:
    """Clips uint8 [S, T, 3, s, s] of the first ``config.scenes`` train scenes, and their
    questions: ``scene`` (row of clips), ``kind`` (0 exist, 1 count), ``label``,
    ``question`` (embeddings [N, E])."""
    from ecl_sim import exploration as ex
    from ecl_sim.questions import training_questions
    from ecl_sim.splits import list_scenes, load_scene
    scenes = list_scenes("train")[:config.scenes]
    paths = ex.ensure(frames_root, "train", scenes, progress=progress)
    clips, rows, kinds, labels, texts = [], [], [], [], []
    for s, (scene_id, path) in enumerate(zip(scenes, paths)):
        clips.append(clip(ex.load(path).rgb, config.frames, config.image_size))
        for q in training_questions(load_scene(scene_id), "train", config.variants):
            rows.append(s)
            kinds.append(KIND_INDEX[q.kind])
            labels.append(label(q.kind, q.answer))
            texts.append(q.text)
    return {"clips": torch.stack(clips), "scene": torch.tensor(rows),
            "kind": torch.tensor(kinds), "label": torch.tensor(labels),
            "question": embedder(texts), "scenes": len(scenes)}


def _groups(data: dict) -> list[np.ndarray]:
    key = (data["kind"] * 4 + data["label"]).numpy()
    return [np.flatnonzero(key == g) for g in np.unique(key)]


def _batch(data: dict, groups, config: VideoConfig, step: int):
    rng = np.random.default_rng([config.seed, step])
    picks = np.array([groups[g][rng.integers(len(groups[g]))]
                      for g in rng.integers(len(groups), size=config.batch)])
    frames = data["clips"][data["scene"][picks]]
    flip = torch.from_numpy(rng.random(len(picks)) < 0.5)
    frames = torch.where(flip.view(-1, 1, 1, 1, 1), frames.flip(-1), frames)
    return frames, data["question"][picks], data["kind"][picks], data["label"][picks]


def loss_of(model: VideoQA, frames, question, kind, target) -> torch.Tensor:
    """Mean cross-entropy of each question's head (exist or count)."""
    e, c = model(frames, question)
    loss = frames.new_zeros((), dtype=torch.float32)
    for k, logits in ((0, e), (1, c)):
        sel = kind == k
        if sel.any():
            loss = loss + F.cross_entropy(logits[sel], target[sel], reduction="sum")
    return loss / len(kind)


def _lr(config: VideoConfig, step: int) -> float:
    warm = max(1, int(0.05 * config.steps))
    if step < warm:
        return config.lr * (step + 1) / warm
    t = (step - warm) / max(1, config.steps - warm)
    return config.lr * 0.5 * (1 + math.cos(math.pi * min(1.0, t)))


def fit(data: dict, out_dir, config: VideoConfig, encoder_name: str,
        progress: bool = True, until: int | None = None) -> dict:
    """Train (or resume) on ``data`` (:func:`training_set`'s form) into ``out_dir``;
    ``until``: stop (with a checkpoint) after that step, as a kill after a checkpoint
    would (the learning-rate schedule is always ``config.steps`` long)."""
    torch.manual_seed(config.seed)
    model = VideoQA(config, question_dim=int(data["question"].shape[1]))
    opt = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    step, losses = 0, []
    if checkpoint.checkpoint_path(out_dir).is_file():
        payload, old = checkpoint.load(out_dir)
        diff = old.changes(config)
        if diff:
            raise ValueError(f"{checkpoint.checkpoint_path(out_dir)}: trained with other "
                             f"settings ({', '.join(diff)}); train into a new --out")
        model.load_state_dict(payload["model"])
        opt.load_state_dict(payload["optimizer"])
        step, losses = int(payload["step"]), list(payload.get("losses", []))
    groups = _groups(data)
    t0, window = time.time(), []

    def save():
        checkpoint.save(out_dir, {"config": config.to_dict(), "model": model.state_dict(),
                                  "optimizer": opt.state_dict(), "step": step,
                                  "losses": losses, "encoder": encoder_name,
                                  "question_dim": int(data["question"].shape[1])})
    model.train()
    last = config.steps if until is None else min(config.steps, int(until))
    while step < last:
        torch.manual_seed(config.seed * 1_000_003 + step)  # dropout: seeded per step
        for g in opt.param_groups:
            g["lr"] = _lr(config, step)
        loss = loss_of(model, *_batch(data, groups, config, step))
        opt.zero_grad()
        loss.backward()
        opt.step()
        window.append(float(loss.detach()))
        step += 1
        if len(window) == LOSS_WINDOW or step == config.steps:
            losses.append(round(sum(window) / len(window), 5))
            window = []
            if progress:
                print(f"video step {step}/{config.steps} loss {losses[-1]:.4f} "
                      f"({time.time() - t0:.0f} s)", flush=True)
        if step % config.checkpoint_every == 0 or step == last:
            save()
    if not checkpoint.checkpoint_path(out_dir).is_file():
        save()
    return {"steps": step, "loss_first": losses[0] if losses else None,
            "loss_last": losses[-1] if losses else None, "questions": int(len(data["kind"])),
            "scenes": int(data.get("scenes", len(data["clips"]))), "out": str(out_dir)}


def train_video(frames_root, out_dir, config: VideoConfig, progress: bool = True) -> dict:
    """Record (or reuse) the train scenes' explorations under ``frames_root``, then fit."""
    embedder = QuestionEmbedder()
    say = (lambda k, n, s: print(f"exploring train {k + 1}/{n} {s}", flush=True)) \
        if progress else None
    data = training_set(frames_root, config, embedder, progress=say)
    return fit(data, Path(out_dir), config, embedder.name, progress=progress)
