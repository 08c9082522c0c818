"""Behaviour cloning of the policy on demonstrations, resumable.

Each step draws ``batch`` whole demonstrations, runs the CNN on all their frames, the
policy (causal transformer or Seq2Seq decoder) over each, and minimises the cross-entropy
of the demonstrated action at every time step plus ``mask_weight`` times the pointer's
loss at interaction steps: ``-log`` of the probability mass on the cells the
demonstration's mask covers (so any cell inside the target is right). A policy with a
progress monitor (``seq2seq``) adds ``progress_weight`` times the MSE of its predicted
share of the demonstration done, ``(t + 1) / T``. AdamW, linear warm-up then cosine
decay. A step's batch, augmentation and dropout are seeded by ``(seed, step)``, so a
run resumed from a checkpoint gives the weights of an uninterrupted one.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from ecl_baselines.bc import checkpoint as ckpt
from ecl_baselines.bc.config import BCConfig
from ecl_baselines.bc.demos import Demo, load_demos
from ecl_baselines.bc.frames import to_tensor
from ecl_baselines.bc.language import InstructionTokens
from ecl_baselines.bc.model import build_policy

WARMUP = 0.05  # share of the steps spent warming the learning rate up
FINAL_LR = 0.05  # the cosine's floor, share of the peak
RESUMABLE = ("steps", "checkpoint_every")  # fields a resumed run may change


def lr_factor(step: int, steps: int) -> float:
    """The learning rate at ``step`` as a share of the peak."""
    warm = max(1, int(WARMUP * steps))
    if step < warm:
        return (step + 1) / warm
    t = (step - warm) / max(1, steps - warm)
    return FINAL_LR + (1 - FINAL_LR) * 0.5 * (1 + math.cos(math.pi * min(1.0, t)))


def _window(n: int, max_frames: int, rng: np.random.Generator) -> tuple[int, int]:
    if n <= max_frames:
        return 0, n
    start = int(rng.integers(0, n - max_frames + 1))
    return start, start + max_frames


def _jitter(x: torch.Tensor, amount: float, rng: np.random.Generator) -> torch.Tensor:
    """Per-demonstration colour gain and brightness shift on frames in [-1, 1]."""
    if amount <= 0:
        return x
    gain = torch.from_numpy(rng.uniform(1 - amount, 1 + amount, 3).astype(np.float32))
    shift = float(rng.uniform(-amount, amount))
    return (x * gain.view(3, 1, 1) + shift).clamp(-1, 1)


def make_batch(demos: list[Demo], tokens: list[np.ndarray], picks, cfg: BCConfig,
               rng: np.random.Generator) -> dict:
    """Padded tensors for the demonstrations ``picks`` (indices into ``demos``)."""
    frames, prev, actions, spans, masks, lang, done = [], [], [], [], [], [], []
    for b, k in enumerate(picks):
        d = demos[k]
        lo, hi = _window(len(d.actions), cfg.max_frames, rng)
        frames.append(_jitter(to_tensor(d.frames[lo:hi]), cfg.jitter, rng))
        prev.append(torch.from_numpy(d.prev_actions[lo:hi]))
        actions.append(torch.from_numpy(d.actions[lo:hi]))
        spans.append(hi - lo)
        n = len(d.actions)
        done.append(torch.arange(lo + 1, hi + 1, dtype=torch.float32) / n)
        for i, cells in zip(d.mask_frames, d.mask_cells):
            if lo <= i < hi:
                masks.append((b, int(i) - lo, torch.from_numpy(cells.reshape(-1))))
        lang.append(torch.from_numpy(tokens[k]))
    b, t_max, l_max = len(picks), max(spans), max(len(x) for x in lang)
    time_pad = torch.ones(b, t_max, dtype=torch.bool)
    lang_pad = torch.ones(b, l_max, dtype=torch.bool)
    lang_t = torch.zeros(b, l_max, lang[0].shape[1])
    prev_t = torch.zeros(b, t_max, dtype=torch.long)
    act_t = torch.full((b, t_max), -100, dtype=torch.long)
    done_t = torch.zeros(b, t_max)
    for j in range(b):
        n = spans[j]
        time_pad[j, :n] = False
        prev_t[j, :n], act_t[j, :n], done_t[j, :n] = prev[j], actions[j], done[j]
        lang_t[j, :len(lang[j])] = lang[j]
        lang_pad[j, :len(lang[j])] = False
    return {"frames": torch.cat(frames), "spans": spans, "time_pad": time_pad,
            "prev": prev_t, "actions": act_t, "lang": lang_t, "lang_pad": lang_pad,
            "masks": masks, "progress": done_t}


def batch_losses(model, batch: dict) -> dict:
    """Action and pointer losses (and the action accuracy) of one batch, and the
    progress monitor's where the model has one."""
    vecs, skips = model.frames(batch["frames"])
    b, t_max = batch["time_pad"].shape
    frame_vecs = vecs.new_zeros(b, t_max, vecs.shape[1])
    starts = np.concatenate([[0], np.cumsum(batch["spans"])[:-1]])
    for j, (s, n) in enumerate(zip(starts, batch["spans"])):
        frame_vecs[j, :n] = vecs[s:s + n]
    hidden = model(batch["lang"], batch["lang_pad"], frame_vecs, batch["prev"],
                   batch["time_pad"])
    logits = model.action_logits(hidden)
    target = batch["actions"]
    loss_action = F.cross_entropy(logits.flatten(0, 1), target.flatten(), ignore_index=-100)
    valid = target >= 0
    acc = (logits.argmax(-1) == target)[valid].float().mean()
    out = {"action": loss_action, "accuracy": acc.detach()}
    if hasattr(model, "progress"):
        out["progress"] = F.mse_loss(model.progress(hidden)[valid], batch["progress"][valid])
    if batch["masks"]:
        rows = torch.tensor([int(starts[j]) + i for j, i, _ in batch["masks"]])
        feats = model.frames.pointer_features(tuple(s[rows] for s in skips))
        h = torch.stack([hidden[j, i] for j, i, _ in batch["masks"]])
        cells = torch.stack([c for _, _, c in batch["masks"]])
        ptr = model.pointer_logits(h, feats)
        inside = ptr.masked_fill(~cells, float("-inf")).logsumexp(-1)
        out["pointer"] = (ptr.logsumexp(-1) - inside).mean()
        out["pointer_accuracy"] = cells[torch.arange(len(cells)), ptr.argmax(-1)].float().mean()
    else:
        out["pointer"] = loss_action.new_zeros(())
        out["pointer_accuracy"] = loss_action.new_zeros(())
    return out


def _check_resume(saved: BCConfig, cfg: BCConfig, path: Path) -> None:
    a, b = saved.to_dict(), cfg.to_dict()
    diff = sorted(k for k in a if k not in RESUMABLE and a[k] != b[k])
    if diff:
        raise ckpt.CheckpointError(path, "was trained with other settings: " + ", ".join(
            f"{k} {a[k]!r} != {b[k]!r}" for k in diff) + "; train into a new --out directory")


def _optimizer(model, cfg: BCConfig) -> torch.optim.Optimizer:
    return torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)


def train_bc(data: str | Path, model_dir: str | Path, cfg: BCConfig, progress: bool = True,
             limit: int | None = None, demos: list[Demo] | None = None,
             stop_after: int | None = None) -> dict:
    """Train (or resume) the policy of ``cfg`` on ``data``'s train split into
    ``model_dir/policy.pt``; ``limit``: the first demonstrations only; ``demos``: already
    loaded ones; ``stop_after``: end (checkpointed) after that many steps in total, as
    an interruption would. Returns a summary (steps, time, final losses)."""
    model_dir = Path(model_dir)
    torch.manual_seed(cfg.seed)
    model, step = build_policy(cfg), 0
    opt = _optimizer(model, cfg)
    if ckpt.checkpoint_path(model_dir).exists():
        payload, saved = ckpt.load(model_dir)
        _check_resume(saved, cfg, ckpt.checkpoint_path(model_dir))
        model.load_state_dict(payload["model"])
        opt.load_state_dict(payload["optimizer"])
        step = int(payload["step"])
    end = min(cfg.steps, stop_after) if stop_after is not None else cfg.steps
    summary = {"dir": str(model_dir), "arch": cfg.arch, "steps": cfg.steps, "resumed_at": step}
    if step >= end:
        return {**summary, "step": step, "seconds": 0.0, "already_done": True}
    t0 = time.time()
    demos = demos if demos is not None else load_demos(data, cfg.image_size, cfg.grid,
                                                        limit=limit, progress=progress)
    tokens = InstructionTokens(cfg.max_tokens).states([d.text for d in demos])
    model.train()
    bar = range(step, end)
    if progress:
        from tqdm import tqdm
        bar = tqdm(bar, initial=step, total=end, desc=f"train bc ({cfg.arch})", unit="step")
    recent: dict[str, list[float]] = {}
    for step in bar:
        rng = np.random.default_rng([cfg.seed, step])
        torch.manual_seed(cfg.seed * 1_000_003 + step)
        picks = rng.choice(len(demos), cfg.batch, replace=len(demos) < cfg.batch)
        losses = batch_losses(model, make_batch(demos, tokens, picks, cfg, rng))
        loss = losses["action"] + cfg.mask_weight * losses["pointer"]
        if "progress" in losses:
            loss = loss + cfg.progress_weight * losses["progress"]
        for group in opt.param_groups:
            group["lr"] = cfg.lr * lr_factor(step, cfg.steps)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        for k, v in losses.items():
            recent.setdefault(k, []).append(float(v.detach()))
            recent[k] = recent[k][-50:]
        if progress:
            bar.set_postfix(act=f"{np.mean(recent['action']):.3f}",
                            ptr=f"{np.mean(recent['pointer']):.3f}")
        done = step + 1
        if done % cfg.checkpoint_every == 0 or done == end:
            _save(model_dir, model, opt, cfg, done, recent)
    means = {k: round(float(np.mean(v)), 4) for k, v in recent.items()}
    return {**summary, "step": end, "seconds": round(time.time() - t0, 1),
            "demos": len(demos), "frames": int(sum(len(d.actions) for d in demos)), **means}


def _save(model_dir: Path, model, opt, cfg: BCConfig, step: int, recent: dict) -> None:
    ckpt.save(model_dir, {"arch": cfg.arch, "config": cfg.to_dict(),
                          "model": model.state_dict(), "optimizer": opt.state_dict(),
                          "step": step,
                          "losses": {k: float(np.mean(v)) for k, v in recent.items()}})
