"""Per-voxel semantic fusion rules (ECL paper, Sec. 3.3): pure functions on arrays.

A voxel holds a probability vector ``p`` over K = C classes + 1 "none" (the last entry)
and an uncertainty ``sigma`` (metres, from the depth estimate). A new observation
``(p_s, sigma_s)`` is fused by the paper's Bayesian rule::

    p_m     <- sigma_s^2 / (sigma_s^2 + sigma_m^2) * p_m + sigma_m^2 / (sigma_s^2 + sigma_m^2) * p_s
    sigma_m <- (sigma_s^-2 + sigma_m^-2) ^ -1/2

i.e. an inverse-variance weighted mean: the more certain source dominates and sigma only
shrinks. Several observations of one voxel in the same frame are first combined with
:func:`combine_observations` (the closed form of fusing them one after another).

The ablation's ``max`` rule keeps, per voxel, whichever of map and observation is more
confident (larger max-probability); an early confident label is never overturned by
later, individually less confident ones.

Shapes: ``p`` [N, K] float, ``sigma`` [N] float (> 0), one row per voxel.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

RULES = ("bayes", "max")


def _check(p: np.ndarray, sigma: np.ndarray, name: str) -> None:
    if p.ndim != 2 or sigma.shape != (p.shape[0],):
        raise ValueError(f"{name}: expected p [N, K] and sigma [N], got {p.shape} and "
                         f"{sigma.shape}")
    if sigma.size and not np.all(sigma > 0):
        raise ValueError(f"{name}: sigma must be > 0, got min {float(sigma.min())}")


def bayes_fuse(p_m: np.ndarray, sigma_m: np.ndarray, p_s: np.ndarray,
               sigma_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's rule: fused (p [N, K], sigma [N]) of map rows and observations."""
    _check(p_m, sigma_m, "map")
    _check(p_s, sigma_s, "observation")
    if p_m.shape != p_s.shape:
        raise ValueError(f"map p {p_m.shape} and observation p {p_s.shape} differ")
    vm, vs = np.square(sigma_m), np.square(sigma_s)
    total = vm + vs
    p = p_m + (vm / total)[:, None] * (p_s - p_m)  # = vs/total p_m + vm/total p_s
    sigma = 1.0 / np.sqrt(1.0 / vm + 1.0 / vs)
    return p, sigma


def max_fuse(p_m: np.ndarray, sigma_m: np.ndarray, p_s: np.ndarray,
             sigma_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ablation rule: keep the row (map or observation) with the larger max-probability;
    ties keep the map. Sigma still shrinks as in :func:`bayes_fuse` (it measures how
    often the geometry was seen, not which label won)."""
    _check(p_m, sigma_m, "map")
    _check(p_s, sigma_s, "observation")
    if p_m.shape != p_s.shape:
        raise ValueError(f"map p {p_m.shape} and observation p {p_s.shape} differ")
    take_new = p_s.max(axis=1) > p_m.max(axis=1)
    p = np.where(take_new[:, None], p_s, p_m)
    sigma = 1.0 / np.sqrt(1.0 / np.square(sigma_m) + 1.0 / np.square(sigma_s))
    return p, sigma


def fuse(rule: str, p_m, sigma_m, p_s, sigma_s) -> tuple[np.ndarray, np.ndarray]:
    """Dispatch on ``rule`` ("bayes" or "max")."""
    if rule == "bayes":
        return bayes_fuse(p_m, sigma_m, p_s, sigma_s)
    if rule == "max":
        return max_fuse(p_m, sigma_m, p_s, sigma_s)
    raise ValueError(f"fusion rule: expected one of {RULES}, got {rule!r}")


def combine_observations(rule: str, group: np.ndarray, n_groups: int, label: np.ndarray,
                         labels_p: np.ndarray, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge many point observations into one observation per voxel.

    ``group`` int [M] voxel index (0..n_groups-1) of each point, ``label`` int [M] row of
    ``labels_p`` [L, K] giving each point's probability vector, ``sigma`` [M] > 0.
    For ``bayes`` the result equals fusing the points one by one with
    :func:`bayes_fuse`: p = sum(w p) / sum(w), sigma = sum(w)^-1/2, w = sigma^-2.
    For ``max`` each voxel keeps its most confident point's vector (sigma as for bayes).
    Returns (p [n_groups, K], sigma [n_groups]); every group must have a point.
    """
    w = 1.0 / np.square(sigma.astype(np.float64))
    w_sum = np.bincount(group, weights=w, minlength=n_groups)
    if np.any(w_sum <= 0):
        raise ValueError("combine_observations: a voxel group has no observation")
    out_sigma = (1.0 / np.sqrt(w_sum)).astype(np.float32)
    if rule == "bayes":
        # sparse [voxel, label] weight matrix (duplicates summed) times the label table
        n_labels = labels_p.shape[0]
        weights = sparse.csr_matrix((w / w_sum[group], (group, label)),
                                    shape=(n_groups, n_labels))
        return np.asarray(weights @ labels_p.astype(np.float32), dtype=np.float32), out_sigma
    if rule == "max":
        conf = labels_p.max(axis=1)[label]
        order = np.lexsort((-conf, group))  # by group, most confident first
        first = np.ones(order.size, dtype=bool)
        first[1:] = group[order][1:] != group[order][:-1]
        best = np.empty(n_groups, dtype=np.int64)
        best[group[order][first]] = label[order][first]
        return labels_p[best].astype(np.float32), out_sigma
    raise ValueError(f"fusion rule: expected one of {RULES}, got {rule!r}")


def normalise(p: np.ndarray) -> np.ndarray:
    """Rows scaled to sum to 1 (negative entries clipped; all-zero rows -> uniform)."""
    p = np.clip(np.asarray(p, dtype=np.float64), 0.0, None)
    total = p.sum(axis=1, keepdims=True)
    uniform = np.full_like(p, 1.0 / max(p.shape[1], 1))
    return np.where(total > 0, p / np.where(total > 0, total, 1.0), uniform)
