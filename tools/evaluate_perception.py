"""``ecl evaluate-perception``: grounding accuracy and depth metrics of trained models.

    python -m tools.evaluate_perception --models runs/models --data runs/data/d160 \\
        --split valid_unseen --max-frames 600 --json --out runs/eval/perception

``--models`` holds ``proposals/``, ``concepts/`` and ``depth/`` run directories; a missing
one leaves its metrics null with a note. ``grounding_acc`` counts instances of at least
0.5 % of the image; ``grounding_acc_by_area`` scores every visible instance in bins of
its image share (``{bin: {"acc", "n"}}``; the text output prints them as a line), and
``proposal_recall_by_area`` the share of them some proposal covers with IoU >= 0.5
(``{bin: {"recall", "n"}}``).
Writes ``perception.json``, ``grounding.md`` (per-class tables, small / large objects)
and ``confusion_{predicted,oracle}.png`` to ``--out`` (default:
``<models>/perception_eval``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

AREA_KEYS = ("grounding_acc_by_area", "oracle_grounding_acc_by_area", "proposal_recall_by_area")
DEPTH_KEYS = ("depth_absrel", "depth_rmse", "depth_delta1", "sigma_error_spearman", "sigma_source",
              "sigma_error_spearman_by_source")


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--models", required=True, help="directory with proposals/ concepts/ depth/")
    p.add_argument("--data", required=True, help="dataset root")
    p.add_argument("--split", default="valid_unseen",
                   help="split to evaluate (test splits only when named)")
    p.add_argument("--concepts", default=None,
                   help="concept run directory (default: MODELS/concepts), e.g. an ablation")
    p.add_argument("--max-frames", type=int, default=None,
                   help="frames spread evenly over the split (default: all)")
    p.add_argument("--min-area", type=float, default=None,
                   help="smallest instance counted, fraction of the image (default 0.005)")
    p.add_argument("--probabilities", choices=["calibrated", "paper"], default=None,
                   help="concept probabilities: the fitted scale (default when the "
                        "checkpoint has one) or the paper's softmax(0.1/d)")
    p.add_argument("--out", default=None, help="output directory for tables and plots")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    return p


def grounding_metrics(models: Path, args, out: Path, notes: list) -> dict:
    from ecl_agent import grounding_eval as ge
    if not (models / "proposals" / "proposals.pt").exists():
        notes.append(f"{models / 'proposals'}: no proposal model; grounding metrics null")
        return {}
    concepts = Path(args.concepts) if args.concepts else models / "concepts"
    if not (concepts / "concepts.pt").exists():
        notes.append(f"{concepts}: no concept model; grounding metrics null")
        return {}
    from ecl_agent.concept_model import ConceptModel
    from ecl_agent.registry import load_proposals
    cm = ConceptModel.load(concepts, probability_mode=getattr(args, "probabilities", None))
    learnable = learnable_classes(cm, args.data, notes)
    depth_model = None
    if cm.metric_cues:  # its cues come from the ECL agent's depth: the models' depth/
        from ecl_agent.depth import DepthModel
        depth_model = DepthModel.load(models / "depth")
    results = ge.evaluate_grounding(
        args.data, args.split, load_proposals(models, cm),
        cm, max_frames=args.max_frames,
        min_area=args.min_area if args.min_area is not None else ge.MIN_AREA,
        progress=not args.json, learnable=learnable, depth_model=depth_model)
    md = []
    for mode, (summary, tally) in results.items():
        ge.plot_confusion(tally, out / f"confusion_{mode}.png", f"grounding ({mode} proposals)")
        md.append(ge.markdown_tables(summary, f"Grounding accuracy, {mode} proposals"))
    (out / "grounding.md").write_text("\n".join(md))
    pred, orc = results["predicted"][0], results["oracle"][0]
    metrics = {k: pred[k] for k in ("grounding_acc", "grounding_acc_small", "grounding_acc_large",
                                    "proposal_recall", "proposal_recall_small",
                                    "proposal_recall_large", "trials", "frames")}
    metrics.update({f"oracle_{k}": orc[k] for k in ("grounding_acc", "grounding_acc_small",
                                                   "grounding_acc_large")})
    metrics["grounding_acc_by_area"] = pred["grounding_acc_by_area"]
    metrics["oracle_grounding_acc_by_area"] = orc["grounding_acc_by_area"]
    metrics["proposal_recall_by_area"] = pred["proposal_recall_by_area"]
    if learnable is not None:
        metrics["grounding_acc_learnable"] = pred["grounding_acc_learnable"]
        metrics["oracle_grounding_acc_learnable"] = orc["grounding_acc_learnable"]
        metrics["trials_learnable"] = pred["trials_learnable"]
        metrics["unlearnable_classes"] = sorted(set(pred["unlearnable_classes"])
                                                | set(orc["unlearnable_classes"]))
    metrics["probability_mode"] = cm.probability_mode
    metrics["calibration"] = pred["calibration"]
    metrics["oracle_calibration"] = orc["calibration"]
    metrics["precision"] = pred["precision"]["micro"]
    metrics["oracle_precision"] = orc["precision"]["micro"]
    metrics["precision_per_class"] = pred["precision"]["per_class"]
    metrics["oracle_precision_per_class"] = orc["precision"]["per_class"]
    metrics["per_class"] = pred["per_class"]
    metrics["oracle_per_class"] = orc["per_class"]
    return metrics


def learnable_classes(concept_model, data, notes: list):
    """Classes that occur as program words in the concept learner's training samples
    (stored in its checkpoint; else mined from ``data``'s train split; else None)."""
    words = concept_model.config.get("word_counts")
    if words:
        return sorted(words)
    try:
        from ecl_agent.concept_recipe_paper import collect_samples
        return sorted({w for s in collect_samples(data, "train") for w in s["words"]})
    except (ValueError, OSError, KeyError) as e:
        notes.append(f"learnable classes unknown ({type(e).__name__}); "
                     "grounding_acc_learnable omitted")
        return None


def depth_metrics(models: Path, args, notes: list) -> dict:
    if not (models / "depth").is_dir():
        notes.append(f"{models / 'depth'}: no depth model; depth metrics null")
        return {}
    try:
        from ecl_agent.depth import DepthModel
        from ecl_agent.depth_eval import evaluate_depth
    except ImportError as e:
        notes.append(f"ecl_agent.depth unavailable ({e}); depth metrics null")
        return {}
    res = evaluate_depth(DepthModel.load(models / "depth"), args.data, args.split,
                         args.max_frames if args.max_frames is not None else 300)
    return {k: res.get(k) for k in DEPTH_KEYS}


def run(args) -> dict:
    import torch
    torch.set_num_threads(1)
    models = Path(args.models)
    if not models.is_dir():
        raise FileNotFoundError(f"--models {models}: not a directory")
    out = Path(args.out) if args.out else models / "perception_eval"
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    result = {k: None for k in ("grounding_acc", "grounding_acc_small", "grounding_acc_large",
                                "oracle_grounding_acc", "proposal_recall") + DEPTH_KEYS}
    result.update(grounding_metrics(models, args, out, notes))
    result.update(depth_metrics(models, args, notes))
    result.update(split=args.split, notes=notes, out=str(out),
                  concepts=str(args.concepts or models / "concepts"))
    (out / "perception.json").write_text(json.dumps(result, indent=2))
    if not args.json:
        print_by_area(result)
    return result


def print_by_area(result: dict) -> None:
    """The per-area grounding accuracy as text lines (the other figures are scalars the
    caller prints)."""
    from ecl_agent.grounding_eval import area_text
    for key in AREA_KEYS:
        if result.get(key):
            print(f"{key}: {area_text(result[key], 'recall' if 'recall' in key else 'acc')}")


def _fmt(v) -> str:
    return "null" if v is None else f"{v:.4f}" if isinstance(v, float) else str(v)


def main(argv=None) -> int:
    parser = add_arguments(argparse.ArgumentParser(prog="ecl evaluate-perception",
                                                   description=__doc__.splitlines()[0]))
    args = parser.parse_args(argv)
    result = run(args)
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            if k not in ("per_class", "oracle_per_class", "precision_per_class",
                         "oracle_precision_per_class") + AREA_KEYS:
                print(f"{k}: {_fmt(v)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
