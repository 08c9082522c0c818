"""Training the search policy on train scenes' ground-truth maps (privileged supervision).

Each step draws ``batch`` examples (:func:`ecl_agent.search_policy_data.make_example`)
from the train scenes with a generator seeded by ``(seed, step)``, and minimises the
cross-entropy between each example's target distribution and the policy over the
unexplored cells (Adam, cosine decay). A checkpoint every ``checkpoint_every`` steps
holds the weights, optimiser and step, so a resumed run draws the same examples as an
uninterrupted one. The summary reports the held-out cross-entropy on fixed examples of
the valid_unseen scenes beside a uniform distribution's.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from ecl_agent.search_policy import (POLICY_FILE, SearchPolicyConfig, build_net,
                                     policy_loss, read_checkpoint, write_checkpoint)
from ecl_agent.search_policy_data import SceneTruth, make_example, scene_truth


def scene_truths(split: str, config: SearchPolicyConfig, limit: int = 0,
                 only: tuple[str, ...] = ()) -> list[SceneTruth]:
    """Ground truth of ``split``'s scenes (the first ``limit``; 0: all), or of the
    scenes ``only`` names."""
    from ecl_sim.splits import list_scenes, load_scene
    ids = list(only) or list_scenes(split)
    ids = ids[:limit] if limit else ids
    if not ids:
        raise ValueError(f"split {split!r} has no scenes")
    return [scene_truth(load_scene(s), config.window) for s in ids]


def batch_of(truths: list[SceneTruth], config: SearchPolicyConfig,
             rng: np.random.Generator) -> dict[str, torch.Tensor]:
    """``config.batch`` examples from random scenes of ``truths`` as tensors."""
    examples = []
    for _ in range(50 * config.batch):
        if len(examples) == config.batch:
            break
        ex = make_example(truths[int(rng.integers(len(truths)))], rng, config.sigma,
                          config.max_stops)
        if ex is not None:
            examples.append(ex)
    if not examples:
        raise ValueError("no training example: the scenes hold no class a partial map misses")
    return {"maps": torch.from_numpy(np.stack([e.maps for e in examples])),
            "target": torch.tensor([e.target for e in examples]),
            "goal": torch.from_numpy(np.stack([e.goal for e in examples])),
            "valid": torch.from_numpy(np.stack([e.valid for e in examples]))}


def learning_rate(config: SearchPolicyConfig, step: int) -> float:
    """Cosine decay from ``lr`` to 0.05 ``lr`` over ``steps``."""
    t = min(step / max(config.steps, 1), 1.0)
    return config.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * t)))


def held_out(net, batches: list[dict]) -> dict[str, float]:
    """Mean cross-entropy of the policy and of a uniform distribution over the same
    valid cells, on fixed batches."""
    net.eval()
    ce = uniform = 0.0
    with torch.no_grad():
        for b in batches:
            ce += float(policy_loss(net(b["maps"], b["target"]), b["goal"], b["valid"]))
            uniform += float(torch.log(b["valid"].flatten(1).sum(1).float()).mean())
    net.train()
    return {"held_out_ce": round(ce / len(batches), 4),
            "uniform_ce": round(uniform / len(batches), 4)}


def train_search_policy(out: str | Path, config: SearchPolicyConfig, progress: bool = True,
                        train_split: str = "train", eval_split: str | None = "valid_unseen",
                        eval_batches: int = 4, scenes: tuple[str, ...] = ()) -> dict:
    """Train (or resume) ``out/search_policy.pt`` on ``train_split`` (or the scene ids
    ``scenes``); returns a summary."""
    out = Path(out)
    path = out / POLICY_FILE
    torch.manual_seed(config.seed)
    net = build_net(config)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.lr)
    step, history = 0, []
    if path.exists():
        payload = read_checkpoint(path, config)
        net.load_state_dict(payload["model"])
        optimizer.load_state_dict(payload["optimizer"])
        step, history = int(payload["step"]), list(payload.get("history", []))
    truths = scene_truths(train_split, config, config.scenes, scenes)
    bar = None
    if progress and step < config.steps:
        from tqdm import tqdm
        bar = tqdm(total=config.steps, initial=step, unit="step", desc="search policy")
    net.train()
    while step < config.steps:
        batch = batch_of(truths, config, np.random.default_rng([config.seed, step]))
        for group in optimizer.param_groups:
            group["lr"] = learning_rate(config, step)
        loss = policy_loss(net(batch["maps"], batch["target"]), batch["goal"], batch["valid"])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        step += 1
        history.append(round(loss.item(), 5))
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f"{history[-1]:.3f}")
        if step % config.checkpoint_every == 0 or step == config.steps:
            write_checkpoint(path, net, optimizer, config, step, history)
    if bar is not None:
        bar.close()
    if not path.exists():  # asked for no more steps than a finished run had
        write_checkpoint(path, net, optimizer, config, step, history)
    summary = {"checkpoint": str(path), "step": step, "scenes": len(truths),
               "first_loss": history[0] if history else None,
               "last_loss": round(float(np.mean(history[-50:])), 4) if history else None}
    if eval_split:
        rng = np.random.default_rng([config.seed, 1 << 30])
        held = scene_truths(eval_split, config)
        summary.update(held_out(net, [batch_of(held, config, rng) for _ in range(eval_batches)]))
        summary["held_out_split"] = eval_split
    return summary
