"""Grounding accuracy of the concept learner on demonstration frames (evaluation only).

Every ground-truth instance visible in a frame with at least ``min_area`` of the image
(default ``MIN_AREA`` = 0.5 %, i.e. 128 pixels at 160 x 160: below that an object is a
few pixels wide and neither recognisable nor a sensible interaction target) is one
trial. It is *recalled* when a proposal overlaps it with IoU >= ``IOU`` = 0.5, and
*correct* when such a proposal is grounded to the instance's class. Classes come from
the trajectory's ``instance_table`` (privileged: read here only, never in training).

Accuracy is pooled over trials (micro average) for all classes, the small classes
(catalog ``pickupable``) and the large ones (the rest: fixtures and receptacles), as in
the paper's appendix; per-class tables and a confusion matrix (ground-truth class vs
grounded class, plus a "missed" column for unrecalled instances) are kept as well.

Beside that figure, *every* visible instance, however small, is scored into bins of its
share of the image (:data:`AREA_BINS`: below 0.5 %, 0.5 to 2 %, above 2 %), so that
what the minimum area leaves out is measured too (``grounding_acc_by_area``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ecl_sim.catalog import CATALOG

MIN_AREA = 0.005
IOU = 0.5
MISSED = "(missed)"
# instance size bins, by share of the image: below MIN_AREA (what the headline figure
# leaves out), from MIN_AREA up to and including LARGE_AREA, above LARGE_AREA
LARGE_AREA = 0.02
AREA_BINS: tuple[str, ...] = ("<0.5%", "0.5-2%", ">2%")


def is_small(cls: str) -> bool:
    return CATALOG[cls].pickupable


def instance_classes(traj_data: dict) -> dict[int, str]:
    """``{instance id: class}`` from a trajectory's ``instance_table`` (id -> [name, class])."""
    return {int(k): v[1] for k, v in traj_data["instance_table"].items()}


def visible_instances(instance: np.ndarray, classes: dict[int, str],
                      min_area: float = MIN_AREA) -> tuple[np.ndarray, list[str]]:
    """Masks bool [G, H, W] and classes of instances covering >= ``min_area`` of the frame
    (id 0, the room shell, excluded)."""
    ids, counts = np.unique(instance, return_counts=True)
    keep = (ids > 0) & (counts >= min_area * instance.size)
    ids = ids[keep]
    unknown = [int(i) for i in ids if int(i) not in classes]
    if unknown:
        raise ValueError(f"instance ids {unknown} are missing from the instance table")
    return instance[None] == ids[:, None, None], [classes[int(i)] for i in ids]


def iou_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """[A, B] IoU between bool masks ``a`` [A, H, W] and ``b`` [B, H, W]."""
    if a.shape[1:] != b.shape[1:]:
        raise ValueError(f"mask sizes differ: {a.shape[1:]} vs {b.shape[1:]}")
    fa = a.reshape(len(a), -1).astype(np.float32)
    fb = b.reshape(len(b), -1).astype(np.float32)
    inter = fa @ fb.T
    union = fa.sum(1)[:, None] + fb.sum(1)[None] - inter
    return inter / np.maximum(union, 1.0)


@dataclass
class Tally:
    """Counts per ground-truth class: trials, recalled, correct; and the confusion pairs."""

    trials: dict = field(default_factory=dict)
    recalled: dict = field(default_factory=dict)
    correct: dict = field(default_factory=dict)
    confusion: dict = field(default_factory=dict)     # "gt|pred" -> count
    frames: int = 0
    confidence: list = field(default_factory=list)    # (probability, correct) per recall
    # per proposal: (grounded class, its probability, class of the instance it covers
    # with IoU >= 0.5 or None): the precision of each grounded class
    groundings: list = field(default_factory=list)
    # per AREA_BINS name: [instances, correct, proposed] over every visible instance
    by_area: dict = field(default_factory=dict)

    def add(self, gt: str, pred: str | None, prob: float | None = None):
        self.trials[gt] = self.trials.get(gt, 0) + 1
        if pred is not None and prob is not None:
            self.confidence.append((float(prob), pred == gt))
        if pred is not None:
            self.recalled[gt] = self.recalled.get(gt, 0) + 1
        if pred == gt:
            self.correct[gt] = self.correct.get(gt, 0) + 1
        key = f"{gt}|{pred if pred is not None else MISSED}"
        self.confusion[key] = self.confusion.get(key, 0) + 1


def score_frame(tally: Tally, gt_masks: np.ndarray, gt_classes: list[str],
                prop_masks: np.ndarray, prop_classes: list[str], prop_probs=None,
                min_area: float = MIN_AREA) -> None:
    """Add one frame's trials: each instance takes its best-IoU proposal if IoU >= 0.5
    (``prop_probs``: the probability of each proposal's grounded class, for calibration).
    Proposals of at least ``min_area`` of the frame are scored for precision
    (``Tally.groundings``; smaller ones could only hit uncounted instances)."""
    tally.frames += 1
    if len(gt_classes) == 0:
        return
    if len(prop_classes) == 0:
        for g in gt_classes:
            tally.add(g, None)
        return
    iou = iou_matrix(gt_masks, prop_masks)
    if len(gt_classes):
        best = iou.argmax(0)
        big = prop_masks.reshape(len(prop_masks), -1).mean(1) >= min_area
        for j, c in enumerate(prop_classes):
            if not big[j]:
                continue
            hit = gt_classes[int(best[j])] if iou[best[j], j] >= IOU else None
            tally.groundings.append((c, None if prop_probs is None else float(prop_probs[j]),
                                     hit))
    for g, row in zip(gt_classes, iou):
        j = int(row.argmax())
        tally.add(g, prop_classes[j] if row[j] >= IOU else None,
                  None if prop_probs is None else prop_probs[j])


def area_bin(share: float) -> str:
    """The :data:`AREA_BINS` name of an instance covering ``share`` of the image."""
    if share < MIN_AREA:
        return AREA_BINS[0]
    return AREA_BINS[1] if share <= LARGE_AREA else AREA_BINS[2]


def score_areas(tally: Tally, gt_masks: np.ndarray, gt_classes: list[str],
                prop_masks: np.ndarray, prop_classes: list[str]) -> None:
    """Add one frame's instances (``gt_masks``: every visible one, no minimum area) to
    ``tally.by_area``: each is proposed when its best-IoU proposal reaches IoU >= 0.5,
    and correct when that proposal is also grounded to its class."""
    if not len(gt_classes):
        return
    shares = gt_masks.reshape(len(gt_masks), -1).mean(1)
    iou = iou_matrix(gt_masks, prop_masks) if len(prop_classes) else None
    for g, cls in enumerate(gt_classes):
        row = tally.by_area.setdefault(area_bin(float(shares[g])), [0, 0, 0])
        row[0] += 1
        if iou is not None:
            j = int(iou[g].argmax())
            row[1] += int(iou[g, j] >= IOU and prop_classes[j] == cls)
            row[2] += int(iou[g, j] >= IOU)


def accuracy_by_area(tally: Tally) -> dict:
    """``{bin: {"acc", "n"}}`` for every :data:`AREA_BINS` bin (acc None when empty)."""
    out = {}
    for name in AREA_BINS:
        n, ok = tally.by_area.get(name, (0, 0, 0))[:2]
        out[name] = {"acc": _acc(ok, n), "n": n}
    return out


def recall_by_area(tally: Tally) -> dict:
    """``{bin: {"recall", "n"}}``: the share of every visible instance of each
    :data:`AREA_BINS` bin that some proposal covers with IoU >= 0.5 (None when empty)."""
    out = {}
    for name in AREA_BINS:
        n, _, hit = tally.by_area.get(name, (0, 0, 0))
        out[name] = {"recall": _acc(hit, n), "n": n}
    return out


def _acc(num: int, den: int) -> float | None:
    return num / den if den else None


def calibration(pairs, bins: int = 10) -> dict:
    """Reliability of grounded probabilities: ``pairs`` (probability, correct). Returns
    ``mean_max_prob``, ``accuracy``, ``ece`` (expected calibration error over ``bins``
    equal-width bins) and the per-bin ``reliability`` rows (lo, hi, n, confidence,
    accuracy)."""
    if not pairs:
        return {"mean_max_prob": None, "accuracy": None, "ece": None, "reliability": [],
                "n": 0}
    p = np.array([x for x, _ in pairs], np.float64)
    ok = np.array([y for _, y in pairs], np.float64)
    b = np.minimum((p * bins).astype(int), bins - 1)
    rows, ece = [], 0.0
    for k in range(bins):
        m = b == k
        if m.any():
            ece += m.mean() * abs(ok[m].mean() - p[m].mean())
            rows.append({"lo": k / bins, "hi": (k + 1) / bins, "n": int(m.sum()),
                         "confidence": float(p[m].mean()), "accuracy": float(ok[m].mean())})
    return {"mean_max_prob": float(p.mean()), "accuracy": float(ok.mean()),
            "ece": float(ece), "reliability": rows, "n": int(len(p))}


UNKNOWN_THRESHOLDS = (0.0, 0.5, 0.8)


def precision(groundings, classes=None, thresholds=UNKNOWN_THRESHOLDS) -> dict:
    """Precision of the grounded classes over proposals (``Tally.groundings``): of the
    proposals (>= ``MIN_AREA``) grounded as class c with probability >= t, the fraction
    covering (IoU >= 0.5) an instance of class c. A probability below ``t`` is read as an explicit "unknown"
    outcome (the proposal is left out of the map). Returns ``{"per_class": {c: {"t":
    {"n", "precision"}}}, "micro": {"t": {"n", "precision", "kept"}}}`` over ``classes``
    (default: every grounded class)."""
    rows = [g for g in groundings if classes is None or g[0] in classes]
    out = {"per_class": {}, "micro": {}}
    for t in thresholds:
        key = f"{t:g}"
        kept = [g for g in rows if g[1] is None or g[1] >= t]
        ok = sum(g[0] == g[2] for g in kept)
        out["micro"][key] = {"n": len(kept), "precision": _acc(ok, len(kept)),
                             "kept": _acc(len(kept), len(rows))}
        for c in sorted({g[0] for g in rows}):
            kc = [g for g in kept if g[0] == c]
            out["per_class"].setdefault(c, {})[key] = {
                "n": len(kc), "precision": _acc(sum(g[2] == c for g in kc), len(kc))}
    return out


def summarize(tally: Tally, learnable=None) -> dict:
    """Accuracy (overall / small / large, and over the ``learnable`` classes when given:
    those that occur as program words in training), proposal recall, per-class rows and
    the calibration of the grounded probabilities (:func:`calibration`)."""
    out = {}
    groups = [("", lambda c: True), ("_small", is_small), ("_large", lambda c: not is_small(c))]
    if learnable is not None:
        learnable = set(learnable)
        groups.append(("_learnable", lambda c: c in learnable))
    for name, sel in groups:
        cls = [c for c in tally.trials if sel(c)]
        n = sum(tally.trials[c] for c in cls)
        out[f"grounding_acc{name}"] = _acc(sum(tally.correct.get(c, 0) for c in cls), n)
        out[f"proposal_recall{name}"] = _acc(sum(tally.recalled.get(c, 0) for c in cls), n)
        out[f"trials{name}"] = n
    out["frames"] = tally.frames
    out["grounding_acc_by_area"] = accuracy_by_area(tally)
    out["proposal_recall_by_area"] = recall_by_area(tally)
    out["calibration"] = calibration(tally.confidence)
    out["precision"] = precision(tally.groundings,
                                 None if learnable is None else set(learnable))
    if learnable is not None:
        out["unlearnable_classes"] = sorted(c for c in tally.trials if c not in learnable)
    out["per_class"] = {c: {"size": "small" if is_small(c) else "large",
                            "trials": tally.trials[c],
                            "recall": _acc(tally.recalled.get(c, 0), tally.trials[c]),
                            "accuracy": _acc(tally.correct.get(c, 0), tally.trials[c]),
                            **({} if learnable is None else {"learnable": c in learnable})}
                        for c in sorted(tally.trials, key=lambda c: -tally.trials[c])}
    return out


def markdown_tables(summary: dict, title: str = "Grounding accuracy") -> str:
    """Two markdown tables (small objects, large objects) of per-class accuracy."""
    def pct(v):
        return "-" if v is None else f"{100 * v:.1f}"
    lines = [f"## {title}", "",
             f"overall {pct(summary['grounding_acc'])} % | small "
             f"{pct(summary['grounding_acc_small'])} % | large "
             f"{pct(summary['grounding_acc_large'])} % | proposal recall@0.5 "
             f"{pct(summary['proposal_recall'])} % ({summary['trials']} instances, "
             f"{summary['frames']} frames)", ""]
    if summary.get("grounding_acc_by_area"):
        lines += ["every visible instance by its share of the image: " + area_text(
            summary["grounding_acc_by_area"]), ""]
    if summary.get("grounding_acc_learnable") is not None:
        lines += [f"classes that occur as training program words: "
                  f"{pct(summary['grounding_acc_learnable'])} % "
                  f"({summary['trials_learnable']} instances); never a program word "
                  f"(unlearnable from words): {', '.join(summary['unlearnable_classes'])}", ""]
    cal = summary.get("calibration") or {}
    if cal.get("n"):
        lines += [f"calibration of the grounded class's probability (recalled instances): "
                  f"mean {cal['mean_max_prob']:.3f}, accuracy {cal['accuracy']:.3f}, "
                  f"ECE {cal['ece']:.3f} ({cal['n']} instances)", ""]
    prec = (summary.get("precision") or {}).get("micro") or {}
    if prec:
        lines += ["precision of the grounded class over proposals (probability below t = "
                  "'unknown'): " + "; ".join(
                      f"t={t}: {pct(r['precision'])} % of {r['n']} (kept {pct(r['kept'])} %)"
                      for t, r in prec.items()), ""]
    for size in ("small", "large"):
        lines += [f"### {size} objects", "", "| class | instances | recall@0.5 % | accuracy % |",
                  "|---|---:|---:|---:|"]
        for c, row in summary["per_class"].items():
            if row["size"] == size:
                lines.append(f"| {c} | {row['trials']} | {pct(row['recall'])} | "
                             f"{pct(row['accuracy'])} |")
        lines.append("")
    return "\n".join(lines)


def area_text(by_area: dict, key: str = "acc") -> str:
    """``"<0.5%: 12.0 % of 300 | ..."`` of a ``grounding_acc_by_area`` dict (``key``
    "recall": of a ``proposal_recall_by_area`` one)."""
    def pct(v):
        return "-" if v is None else f"{100 * v:.1f} %"
    return " | ".join(f"{b}: {pct(r[key])} of {r['n']}" for b, r in by_area.items())


def confusion_array(tally: Tally) -> tuple[np.ndarray, list[str], list[str]]:
    """Counts [R, C]: rows = ground-truth classes seen, columns = those + grounded classes
    + ``MISSED``."""
    rows = sorted(tally.trials)
    preds = {k.split("|")[1] for k in tally.confusion} - {MISSED}
    cols = rows + sorted(preds - set(rows)) + [MISSED]
    m = np.zeros((len(rows), len(cols)), np.int64)
    for k, n in tally.confusion.items():
        g, p = k.split("|")
        m[rows.index(g), cols.index(p)] += n
    return m, rows, cols


def plot_confusion(tally: Tally, path, title: str = "grounding confusion") -> Path:
    """Row-normalised confusion matrix PNG at ``path``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    m, rows, cols = confusion_array(tally)
    norm = m / np.maximum(m.sum(1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(2 + 0.22 * len(cols), 2 + 0.22 * len(rows)))
    ax.imshow(norm, cmap="viridis", vmin=0, vmax=1, aspect="auto")
    ax.set_xticks(range(len(cols)), cols, rotation=90, fontsize=6)
    ax.set_yticks(range(len(rows)), rows, fontsize=6)
    ax.set_xlabel("grounded as")
    ax.set_ylabel("ground truth")
    ax.set_title(title, fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def pick_frames(frame_counts: list[int], max_frames: int | None) -> list[tuple[int, int]]:
    """(trajectory, frame) pairs spread evenly over a split (all when ``max_frames`` is None)."""
    picks = [(t, i) for t, n in enumerate(frame_counts) for i in range(n)]
    if max_frames is not None and len(picks) > max_frames:
        sel = np.linspace(0, len(picks) - 1, max_frames).round().astype(int)
        picks = [picks[j] for j in sel]
    return picks


def evaluate_grounding(data, split, proposal_model, concept_model, *, max_frames=None,
                       min_area: float = MIN_AREA, modes=("predicted", "oracle"),
                       progress: bool = False, learnable=None,
                       depth_model=None) -> dict[str, tuple[dict, Tally]]:
    """``{mode: (summary, tally)}`` over frames of ``data/split`` for each proposal mode
    (``learnable``: classes to report ``grounding_acc_learnable`` over). A concept model
    trained with metric cues needs the ``depth_model`` they are computed from (its
    predicted depth, the frame's camera tilt from odometry)."""
    from tqdm import tqdm

    from ecl_agent import metric_cues as mc
    from ecl_agent.concept_instances import frame_horizon
    from ecl_sim import dataset as ds
    cues = bool(getattr(concept_model, "metric_cues", False))
    if cues and depth_model is None:
        raise ValueError("this concept model was trained with metric cues: a depth model "
                         "is needed to evaluate it")
    dirs = ds.trajectory_dirs(data, split)
    if not dirs:
        raise ValueError(f"{Path(data) / split}: no trajectories")
    metas = [ds.load_trajectory(d, verify=False) for d in dirs]
    tallies = {m: Tally() for m in modes}
    for t, i in tqdm(pick_frames([m["frames"] for m in metas], max_frames),
                     desc="grounding", disable=not progress):
        f = ds.load_frame(dirs[t], i)
        table = instance_classes(metas[t])
        gt_masks, gt_classes = visible_instances(f["instance"], table, min_area)
        all_masks, all_classes = visible_instances(f["instance"], table, 0.0)
        depth = depth_model.predict(f["rgb"])[0] if cues else None
        for mode in modes:
            props = (proposal_model.oracle(f["rgb"], f["instance"]) if mode == "oracle"
                     else proposal_model(f["rgb"]))
            if cues and len(props):
                props = replace(props, features=mc.add_cues(
                    props.features, props.masks, depth, frame_horizon(metas[t], i)))
            idx, prob = concept_model.ground(props)
            names = [concept_model.classes[k] for k in idx]
            score_frame(tallies[mode], gt_masks, gt_classes, props.masks, names, prob,
                        min_area)
            score_areas(tallies[mode], all_masks, all_classes, props.masks, names)
    return {m: (summarize(tl, learnable), tl) for m, tl in tallies.items()}
