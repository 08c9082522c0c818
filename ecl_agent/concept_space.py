"""The concept space both training recipes learn into, and what they share.

* **targets**: one unit vector per concept, the pretrained language model's embedding
  of the class's word phrase (:func:`word_targets`; D = 384 for MiniLM);
* **distances**: squared Euclidean distances from projected proposals to the targets
  (:func:`sq_distances`); cross-entropy logits are ``-s d^2`` with a learned ``s``
  starting at :data:`INIT_SCALE`;
* **hold-out and calibration**: a fraction of the training trajectories (or scenes) is
  kept out (:func:`holdout_split`, :func:`trajectory_holdout`); on it the final model's
  (proposal, word) pairs fit the scale ``s`` of ``softmax(-s d^2)`` by NLL
  (:func:`fit_scale`), which inference reads from ``config["calibration"]``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from ecl_agent.concept_words import phrases

INIT_SCALE = 5.0             # initial logit scale (logit = -s d^2)
LANGUAGE_MODEL = "all-MiniLM-L6-v2"


def word_targets(classes: list[str], language_model: str = LANGUAGE_MODEL) -> torch.Tensor:
    """[C, D] normalised language-model embeddings of the classes' word phrases."""
    from ecl_agent.language_model import load_encoder
    return load_encoder(language_model).embed(phrases(classes)).float()


def sq_distances(pred: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Squared Euclidean distances [..., C] from projected proposals [..., D] to targets."""
    d2 = pred.pow(2).sum(-1, keepdim=True) + targets.pow(2).sum(-1) - 2 * pred @ targets.T
    return d2.clamp_min(0.0)


def holdout_split(samples: list[dict], fraction: float, seed: int = 0) -> tuple[list, list]:
    """(train, held-out) sample lists, split by trajectory (a stable hash of its folder
    name), so calibration sees demonstrations the MLP never trained on."""
    if fraction <= 0:
        return list(samples), []

    def held(d):
        h = hashlib.sha256(f"{seed}:{Path(d).name}".encode()).digest()
        return int.from_bytes(h[:4], "little") / 2 ** 32 < fraction
    trajs = sorted({s["traj_dir"] for s in samples})
    out = {t for t in trajs if held(t)}
    if len(trajs) > 1 and not out:
        out = {trajs[-1]}
    if len(out) == len(trajs):
        out = set(trajs[:max(1, len(trajs) // 10)])
    return ([s for s in samples if s["traj_dir"] not in out],
            [s for s in samples if s["traj_dir"] in out])


def trajectory_holdout(dirs: list[str], fraction: float, seed: int = 0,
                       groups: list[str] | None = None) -> set[int]:
    """Indices of the trajectories held out for calibration (same hash rule as
    :func:`holdout_split`); with ``groups`` (e.g. scenes) whole groups are held out."""
    if fraction <= 0:
        return set()
    keys = groups if groups is not None else dirs
    fake = [{"traj_dir": k} for k in sorted(set(keys))]
    _, held = holdout_split(fake, fraction, seed)
    held_keys = {s["traj_dir"] for s in held}
    return {t for t, k in enumerate(keys) if k in held_keys}


def fit_scale(d2: torch.Tensor, labels: torch.Tensor, mode: str = "sq") -> dict:
    """Calibration: the scale ``s`` of ``softmax(-s * d^2)`` (or, ``mode="inv"``, the
    temperature of the paper's ``softmax(t / d)``) minimising the NLL of ``labels`` given
    distances ``d2`` [N, C]; a 1-D search over log s. Returns ``scale``, ``nll``,
    ``mean_max_prob``, ``accuracy``, ``pairs``."""
    if len(labels) == 0:
        return {"scale": INIT_SCALE, "nll": None, "pairs": 0}
    d2 = d2.double()
    x = -d2 if mode == "sq" else 1.0 / d2.clamp_min(1e-12).sqrt()

    def nll(ls):
        return float(F.cross_entropy(np.exp(ls) * x, labels))
    grid = np.linspace(np.log(1e-3), np.log(1e4), 141)
    vals = [nll(g) for g in grid]
    best = grid[int(np.argmin(vals))]
    lo, hi = best - 0.1, best + 0.1
    for _ in range(40):                                       # golden-section refinement
        a, b = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
        if nll(a) < nll(b):
            hi = b
        else:
            lo = a
    s = float(np.exp((lo + hi) / 2))
    p = torch.softmax(s * x, 1)
    return {"scale": s, "nll": nll(np.log(s)), "mean_max_prob": float(p.max(1).values.mean()),
            "accuracy": float((p.argmax(1) == labels).double().mean()), "pairs": int(len(labels))}


def calibration(d2: torch.Tensor, labels: torch.Tensor) -> dict:
    """Both calibrations stored in a checkpoint: ``sq`` (what inference uses) and
    ``inv`` (the paper's rule, for comparison)."""
    return {"sq": fit_scale(d2, labels, "sq"), "inv": fit_scale(d2, labels, "inv")}
