"""How good and how fast a trained depth model is: AbsRel, RMSE, delta1 and the
uncertainty's rank correlation with the error over a split (:func:`evaluate_depth`,
``ecl evaluate-perception``), and the cost of one prediction (:func:`time_inference`).
"""

from __future__ import annotations

import time

import numpy as np
import torch
from scipy.stats import spearmanr

from ecl_agent.depth import MAX_EVAL_DEPTH, SIGMA_SOURCES, DepthModel

def time_inference(model: DepthModel, height: int = 300, width: int = 300,
                   repeats: int = 50, seed: int = 0) -> dict:
    """Cost of :meth:`DepthModel.predict` on one random uint8 frame, in ms over
    ``repeats`` calls after 5 warm-up calls: wall time (median, min, p90) and CPU time of
    this process (median; equals wall time on an idle machine with one torch thread,
    and stays meaningful when other jobs share the cores)."""
    rgb = np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)
    for _ in range(5):
        model.predict(rgb)
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        model.predict(rgb)
        wall.append((time.perf_counter() - t) * 1000)
        cpu.append((time.process_time() - c) * 1000)
    return {"ms_median": float(np.median(wall)), "ms_min": float(np.min(wall)),
            "ms_p90": float(np.percentile(wall, 90)), "cpu_ms_median": float(np.median(cpu)),
            "size": [height, width], "threads": torch.get_num_threads()}


def depth_metrics(pred, gt, sigma=None, valid=None, max_pixels: int = 200_000, seed: int = 0) -> dict:
    """AbsRel, RMSE (m), delta1 (max(p/g, g/p) < 1.25) over valid pixels, pooled.

    Arrays of one shape (any: [H, W] or [N, H, W]). Pixels count where ``gt > 0`` (0 = no
    reading), ``gt <= 10 m`` and ``valid`` (optional bool). With ``sigma``,
    ``sigma_error_spearman`` is the Spearman rank correlation of sigma with |pred - gt|
    over at most ``max_pixels`` of those pixels (seeded subsample).
    """
    pred, gt = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
    if pred.shape != gt.shape:
        raise ValueError(f"pred {pred.shape} and gt {gt.shape} differ in shape")
    keep = (gt > 0) & (gt <= MAX_EVAL_DEPTH) & np.isfinite(pred)
    if valid is not None:
        keep &= np.asarray(valid, bool)
    if not keep.any():
        raise ValueError("no valid pixels (gt > 0, gt <= 10 m) to evaluate")
    p, g = pred[keep], gt[keep]
    err = np.abs(p - g)
    out = {"depth_absrel": float(np.mean(err / g)), "depth_rmse": float(np.sqrt(np.mean(err ** 2))),
           "depth_delta1": float(np.mean(np.maximum(p / g, g / p) < 1.25)), "pixels": int(keep.sum())}
    if sigma is not None:
        s = np.asarray(sigma, np.float64)
        if s.shape != gt.shape:
            raise ValueError(f"sigma {s.shape} and gt {gt.shape} differ in shape")
        s = s[keep]
        if len(s) > max_pixels:
            pick = np.random.default_rng(seed).choice(len(s), max_pixels, replace=False)
            s, err = s[pick], err[pick]
        out["sigma_error_spearman"] = float(spearmanr(s, err)[0])
    return out


def evaluate_depth(model: DepthModel, data_root, split: str = "valid_unseen",
                   max_frames: int = 300, batch_size: int = 16) -> dict:
    """:func:`depth_metrics` over up to ``max_frames`` frames of a split (evenly spaced,
    at the dataset's resolution) plus ``sigma_error_spearman_per_frame`` (mean of the
    per-frame Spearman correlations: ranking within an image only), ``frames``,
    ``sigma_source`` (the model's) and ``sigma_error_spearman_by_source`` (every source
    in :data:`SIGMA_SOURCES`, ranked against the same pixels)."""
    from ecl_sim.torch_dataset import Frames
    frames = Frames(data_root, split, masks=False)
    n = min(max_frames, len(frames))
    pick = np.unique(np.linspace(0, len(frames) - 1, n).round().astype(int))
    preds, gts = [], []
    sigmas: dict[str, list] = {src: [] for src in SIGMA_SOURCES}
    for start in range(0, len(pick), batch_size):
        items = [frames[int(i)] for i in pick[start:start + batch_size]]
        d, by_src = model.predict_sources(np.stack([it["rgb"].numpy() for it in items]))
        for src, s in by_src.items():
            sigmas[src].append(s)
        preds.append(d), gts.append(np.stack([it["depth"].numpy() for it in items]))
    pred, gt = np.concatenate(preds), np.concatenate(gts)
    by_source = {src: np.concatenate(v) for src, v in sigmas.items()}
    sigma = by_source[model.sigma]
    metrics = {src: depth_metrics(pred, gt, s) for src, s in by_source.items()}
    out = dict(metrics[model.sigma])
    out["sigma_source"] = model.sigma
    out["sigma_error_spearman_by_source"] = {src: m["sigma_error_spearman"]
                                             for src, m in metrics.items()}
    per = []
    for p, s, g in zip(pred, sigma, gt):
        keep = (g > 0) & (g <= MAX_EVAL_DEPTH)
        if keep.sum() > 10:
            per.append(spearmanr(s[keep], np.abs(p - g)[keep])[0])
    out["sigma_error_spearman_per_frame"] = float(np.nanmean(per)) if per else float("nan")
    out["frames"] = int(len(pick))
    return out
