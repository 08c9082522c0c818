"""``ecl diagnose proposals``: where the proposal network loses small objects.

    ecl diagnose proposals --data D --models M [--split valid_unseen] [--trajectories 10]

For every visible instance below ``--max-area`` of the image (0.5 % by default) in every
``--stride``-th frame, it asks, reading the ground-truth instance ids (evaluation only):

* **foreground**: does the foreground head mark most of its pixels (mean sigmoid > 0.5)?
* **peak**: does a centre peak of its own lie inside it?
* **recalled**: does a final proposal have IoU >= 0.5 with it?
* otherwise, what happened: **swallowed** (the proposal holding most of its pixels is
  more than twice its size: the surface under it took it in), **fragment** (that
  proposal is less than half its size), **no proposal** (none covers it), or **other**.

Each count is a share of the small instances. ``spill`` is the median of the peak's
proposal area over the instance's area, over instances with a peak.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def add_parser(sub) -> None:
    """Register ``proposals`` under ``ecl diagnose``'s subcommands ``sub``."""
    p = sub.add_parser("proposals", help="small objects and the proposal network: "
                       "foreground, centre peak, recalled or swallowed (reads ground truth)")
    p.add_argument("--data", required=True, help="an `ecl generate` dataset")
    p.add_argument("--models", required=True, help="models directory with proposals/")
    p.add_argument("--split", default="valid_unseen", help="dataset split")
    p.add_argument("--trajectories", type=int, default=10, help="the first N demonstrations")
    p.add_argument("--stride", type=int, default=3, help="every n-th frame")
    p.add_argument("--max-area", type=float, default=0.005,
                   help="instances below this image fraction are small")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run_proposals)


def frame_outputs(model, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(foreground probability [G, G], centre peaks [K, 2] as (x, y) cells, the final
    proposal label map [H, W] with 0 = none) of one frame."""
    import torch

    from ecl_agent import proposals as pr
    props = model(rgb)
    out, _ = model._forward(rgb)
    heat = torch.sigmoid(out["center"][0, 0])
    peaks = pr.find_peaks(heat, pr.PEAK_THRESHOLD, pr.MAX_PROPOSALS).long().numpy()
    labels = np.zeros(rgb.shape[:2], np.int32)
    for k, m in enumerate(props.masks):
        labels[m & (labels == 0)] = k + 1
    return torch.sigmoid(out["fg"][0, 0]).numpy(), peaks, labels


def instance_fate(m: np.ndarray, fg: np.ndarray, peaks: np.ndarray, labels: np.ndarray,
                  peak_labels: list[int]) -> dict:
    """The answers for one instance mask ``m`` (see the module docstring)."""
    h, w = m.shape
    g = fg.shape[0]
    ys, xs = np.nonzero(m)
    cells = (ys * g // h, xs * g // w)
    inside = [k for k, (px, py) in enumerate(peaks)
              if m[min(h - 1, int((py + 0.5) * h / g)), min(w - 1, int((px + 0.5) * w / g))]]
    ids, counts = np.unique(labels[m], return_counts=True)
    area = m.sum()
    best_iou, holder = 0.0, 0
    for i in ids[ids > 0]:
        p = labels == i
        best_iou = max(best_iou, (p & m).sum() / (p | m).sum())
    covering = ids > 0
    if covering.any():
        holder = int(ids[covering][counts[covering].argmax()])
    size = (labels == holder).sum() if holder else 0
    fate = ("recalled" if best_iou >= 0.5 else "no_proposal" if not holder
            else "swallowed" if size > 2 * area else "fragment" if size < area / 2
            else "other")
    spill = None
    if inside and peak_labels[inside[0]]:
        spill = float((labels == peak_labels[inside[0]]).sum() / area)
    return {"foreground": bool(fg[cells].mean() > 0.5), "peak": bool(inside), "fate": fate,
            "spill": spill}


def _peak_labels(peaks: np.ndarray, labels: np.ndarray, g: int) -> list[int]:
    h, w = labels.shape
    return [int(labels[min(h - 1, int((py + 0.5) * h / g)), min(w - 1, int((px + 0.5) * w / g))])
            for px, py in peaks]


def run_proposals(args) -> dict:
    from ecl_agent.proposals import ProposalModel
    from ecl_sim import dataset as ds
    model = ProposalModel.load(Path(args.models) / "proposals")
    dirs = ds.trajectory_dirs(args.data, args.split)[:args.trajectories]
    if not dirs:
        raise ValueError(f"{args.data}: no {args.split} demonstrations")
    rows = []
    for d in dirs:
        for i in range(0, ds.load_trajectory(d, verify=False)["frames"], args.stride):
            f = ds.load_frame(d, i)
            rgb, inst = np.asarray(f["rgb"]), np.asarray(f["instance"])
            fg, peaks, labels = frame_outputs(model, rgb)
            owners = _peak_labels(peaks, labels, fg.shape[0])
            for k in np.unique(inst):
                m = inst == k
                if k > 0 and 4 <= m.sum() and m.mean() < args.max_area:
                    rows.append(instance_fate(m, fg, peaks, labels, owners))
    out = summarise(rows, len(dirs), args)
    print(json.dumps(out) if args.json else format_proposals(out))
    return out


def summarise(rows: list[dict], n: int, args) -> dict:
    total = max(len(rows), 1)
    fates = ("recalled", "swallowed", "fragment", "no_proposal", "other")
    spills = [r["spill"] for r in rows if r["spill"] is not None]
    return {"trajectories": n, "split": args.split, "max_area": args.max_area,
            "small_instances": len(rows),
            "foreground": round(sum(r["foreground"] for r in rows) / total, 4),
            "peak": round(sum(r["peak"] for r in rows) / total, 4),
            **{f: round(sum(r["fate"] == f for r in rows) / total, 4) for f in fates},
            "spill": round(float(np.median(spills)), 2) if spills else None}


def format_proposals(out: dict) -> str:
    return (f"{out['small_instances']} small instances (< {100 * out['max_area']:.1f} % of "
            f"the image) in {out['trajectories']} {out['split']} demonstrations: foreground "
            f"{out['foreground']:.3f}, own centre peak {out['peak']:.3f}; recalled "
            f"{out['recalled']:.3f}, swallowed {out['swallowed']:.3f}, fragment "
            f"{out['fragment']:.3f}, no proposal {out['no_proposal']:.3f}, other "
            f"{out['other']:.3f}; the peak's proposal is {out['spill']}x the object (median)")
