"""Hungarian matching between projected proposals and the words of a frame (DETR-style).

The cost of pairing proposal ``i`` (its projected feature ``pred[i]``, [D]) with word
``j`` (its embedding ``target[j]``, [D]) is the mean squared error between the two
vectors. :func:`match` solves one frame with ``scipy.optimize.linear_sum_assignment``:
with k proposals and l words it returns ``min(k, l)`` pairs (every word gets a proposal
when k >= l; some words stay unmatched when k < l; nothing when either is empty).
:func:`match_batch` does the same for a padded batch and equals :func:`match` applied
item by item. Matching runs without gradients.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.optimize import linear_sum_assignment


def mse_cost(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """[k, l] mean squared error between rows of ``pred`` [k, D] and ``target`` [l, D]."""
    if pred.ndim != 2 or target.ndim != 2 or pred.shape[1] != target.shape[1]:
        raise ValueError(f"pred [k, D] and target [l, D] must share D, got "
                         f"{tuple(pred.shape)} and {tuple(target.shape)}")
    return torch.cdist(pred.double(), target.double()).pow(2).float() / pred.shape[1]


@torch.no_grad()
def match(pred: torch.Tensor, target: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """Optimal one-to-one pairs ``(rows, cols)`` (int64 arrays) minimising the MSE cost."""
    if len(pred) == 0 or len(target) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    cost = (torch.cdist(pred.double(), target.double()).pow(2) / pred.shape[1]).cpu().numpy()
    rows, cols = linear_sum_assignment(cost)
    return rows.astype(np.int64), cols.astype(np.int64)


@torch.no_grad()
def match_batch(pred: torch.Tensor, pred_valid: torch.Tensor, target: torch.Tensor,
                target_valid: torch.Tensor) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per-item pairs of a padded batch.

    ``pred`` [B, K, D] with ``pred_valid`` bool [B, K]; ``target`` [B, L, D] with
    ``target_valid`` bool [B, L]. Valid entries must come first in each row (padding at
    the end), so returned indices address the padded tensors directly. One cost matrix is
    computed for the whole batch; each item is solved on its valid block.
    """
    if pred.ndim != 3 or target.ndim != 3 or pred.shape[0] != target.shape[0]:
        raise ValueError(f"pred [B, K, D] and target [B, L, D] expected, got "
                         f"{tuple(pred.shape)} and {tuple(target.shape)}")
    if pred_valid.shape != pred.shape[:2] or target_valid.shape != target.shape[:2]:
        raise ValueError("pred_valid / target_valid must be [B, K] / [B, L] masks")
    d = pred.shape[-1]
    cost = torch.cdist(pred.double(), target.double()).pow(2) / d
    return match_costs(cost, pred_valid, target_valid)


@torch.no_grad()
def match_costs(cost: torch.Tensor, pred_valid: torch.Tensor,
                target_valid: torch.Tensor) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`match_batch` for an arbitrary padded cost [B, K, L] (e.g. MSE plus a
    proposal prior, or a cross-entropy cost): per-item optimal pairs on the valid blocks."""
    if cost.ndim != 3 or pred_valid.shape != cost.shape[:2] or \
            target_valid.shape != (cost.shape[0], cost.shape[2]):
        raise ValueError(f"cost [B, K, L] with masks [B, K] / [B, L] expected, got "
                         f"{tuple(cost.shape)}, {tuple(pred_valid.shape)}, "
                         f"{tuple(target_valid.shape)}")
    c = cost.double().cpu().numpy()
    nk = pred_valid.sum(1).tolist()
    nl = target_valid.sum(1).tolist()
    out = []
    for b in range(c.shape[0]):
        if nk[b] == 0 or nl[b] == 0:
            out.append((np.zeros(0, np.int64), np.zeros(0, np.int64)))
            continue
        rows, cols = linear_sum_assignment(c[b, :nk[b], :nl[b]])
        out.append((rows.astype(np.int64), cols.astype(np.int64)))
    return out
