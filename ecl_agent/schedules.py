"""Learning-rate schedules shared by the trainable modules."""

from __future__ import annotations

import numpy as np
import torch


def one_cycle(opt: torch.optim.Optimizer, max_lr: float, total_steps: int,
              pct_start: float = 0.05):
    """torch's one-cycle schedule for any ``total_steps`` >= 1: torch divides by zero
    when the warm-up ends on step 0 (``pct_start * total_steps == 1``) or on the last
    step, so the warm-up is then moved one step later, and a run of one or two steps
    keeps ``max_lr`` throughout. The same schedule as torch's wherever torch's works."""
    if total_steps < 1:
        raise ValueError(f"total_steps must be >= 1, got {total_steps}")
    if total_steps <= 2:
        for group in opt.param_groups:
            group["lr"] = max_lr
        return torch.optim.lr_scheduler.LambdaLR(opt, lambda step: 1.0)
    if float(pct_start * total_steps) - 1 == 0:
        pct_start = 2.0 / total_steps
    if float(pct_start * total_steps) - 1 >= total_steps - 1:
        pct_start = (total_steps - 1.0) / total_steps
    return torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=max_lr, total_steps=total_steps,
                                               pct_start=pct_start)


def warmup_cosine(opt: torch.optim.Optimizer, total_steps: int, warmup: float = 0.05):
    """Linear warm-up over ``warmup`` of the steps, then cosine to zero, for any
    ``total_steps`` >= 1 (the object encoder's schedule)."""
    w = max(1, int(round(total_steps * warmup)))

    def factor(step: int) -> float:
        if step < w:
            return (step + 1) / w
        return float(0.5 * (1 + np.cos(np.pi * min(1.0, (step - w) / max(1, total_steps - w)))))
    return torch.optim.lr_scheduler.LambdaLR(opt, factor)
