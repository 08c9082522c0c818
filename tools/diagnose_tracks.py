"""``ecl diagnose tracks``: how right are the geometric tracker's labels?

    ecl diagnose tracks --data D --models M --trajectories 20

Runs the geometric tracker of the propagated recipe (:mod:`ecl_agent.concept_tracks`:
predicted proposals of ``M/proposals`` (with ``M/encoder`` when present), placed by the
predicted depth of ``M/depth``) over demonstrations, and compares what it labels with
the ground truth, which only this diagnosis reads:

* **precision**: of the proposal views that took a program word along a track, the
  share whose pixels are mostly an instance the instance-id tracker gave that word;
* **recall**: of the ground-truth views the instance-id tracker labels (anchored
  instances, at least ``min_area`` of the image, in the same frames), the share that
  some labelled proposal of the same frame covers with the right word;
* anchors (interactions that named a track, against those that named an instance), views,
  tracks and views per track.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def add_parser(sub) -> None:
    """Register ``tracks`` under ``ecl diagnose``'s subcommands ``sub``."""
    from ecl_agent import concept_tracks as ct
    p = sub.add_parser("tracks", help="precision and recall of the geometric tracker's "
                       "labels against the instance ids (reads ground truth)")
    p.add_argument("--data", required=True, help="an `ecl generate` dataset")
    p.add_argument("--models", required=True,
                   help="models directory with proposals/, depth/ (and encoder/)")
    p.add_argument("--split", default="train", help="dataset split (default train)")
    p.add_argument("--trajectories", type=int, default=20, help="the first N demonstrations")
    p.add_argument("--stride", type=int, default=1, help="every n-th frame (and every "
                   "interaction frame)")
    p.add_argument("--radius", type=float, default=ct.TRACK_RADIUS,
                   help="metres between a view and its track")
    p.add_argument("--size-ratio", type=float, default=ct.TRACK_SIZE_RATIO,
                   help="largest size ratio of a view to its track")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run_tracks)


def majority_instance(mask: np.ndarray, instance: np.ndarray) -> int:
    """The instance id (0 = none) most of ``mask``'s pixels belong to."""
    ids, counts = np.unique(instance[mask], return_counts=True)
    return int(ids[counts.argmax()]) if len(ids) else 0


def compare_trajectory(traj_dir, proposal_model, depth_model, args, min_area: float) -> dict:
    """The counts of one demonstration (see the module docstring)."""
    from ecl_agent import concept_propagation as cp
    from ecl_agent import concept_tracks as ct
    from ecl_sim import dataset as ds
    td = ds.load_trajectory(traj_dir, verify=False)
    by_id = cp.anchor_instances(traj_dir, td)
    views: list[tuple[int, int, int]] = []       # (frame, track, ground-truth instance)

    def on_view(frame, masks, ids):
        inst = np.asarray(ds.load_frame(traj_dir, frame)["instance"])
        views.extend((frame, tr, majority_instance(m, inst)) for m, tr in zip(masks, ids))

    rows = ct.track_trajectory(traj_dir, 0, proposal_model, depth_model, args.stride,
                               args.radius, args.size_ratio, on_view=on_view)
    labelled = [(f, rows["anchors"][tr], gt) for f, tr, gt in views if tr in rows["anchors"]]
    right = sum(1 for _, w, gt in labelled if by_id.get(gt) == w)
    covered = {(f, gt) for f, w, gt in labelled if by_id.get(gt) == w}
    reference = 0
    for f in sorted({f for f, _, _ in views}):
        inst = np.asarray(ds.load_frame(traj_dir, f)["instance"])
        for i in by_id:
            if (inst == i).mean() >= min_area:
                reference += 1
    found = sum(1 for f, gt in covered if gt in by_id)
    return {"views": len(views), "tracks": rows["tracks"], "anchors": len(rows["anchors"]),
            "id_anchors": len(by_id), "labelled": len(labelled), "right": right,
            "reference": reference, "found": min(found, reference)}


def run_tracks(args) -> dict:
    from ecl_agent.concept_recipe_propagated import PropagatedConfig
    from ecl_agent.depth import DepthModel
    from ecl_agent.proposals import ProposalModel
    from ecl_sim import dataset as ds
    models = Path(args.models)
    encoder = models / "encoder"
    proposal_model = ProposalModel.load(models / "proposals",
                                        encoder if encoder.is_dir() else None)
    depth_model = DepthModel.load(models / "depth")
    dirs = ds.trajectory_dirs(args.data, args.split)[:args.trajectories]
    if not dirs:
        raise ValueError(f"{args.data}: no {args.split} demonstrations")
    total: dict[str, int] = {}
    for d in dirs:
        for k, v in compare_trajectory(d, proposal_model, depth_model, args,
                                       PropagatedConfig.min_area).items():
            total[k] = total.get(k, 0) + v
    out = summarise(total, len(dirs), args)
    print(json.dumps(out) if args.json else format_tracks(out))
    return out


def summarise(total: dict, n: int, args) -> dict:
    return {"trajectories": n, "radius": args.radius, "size_ratio": args.size_ratio,
            "stride": args.stride, **total,
            "views_per_track": round(total["views"] / max(total["tracks"], 1), 2),
            "precision": round(total["right"] / max(total["labelled"], 1), 4),
            "recall": round(total["found"] / max(total["reference"], 1), 4)}


def format_tracks(out: dict) -> str:
    return (f"{out['trajectories']} demonstrations, radius {out['radius']} m, size ratio "
            f"{out['size_ratio']}: {out['views']} proposal views in {out['tracks']} tracks "
            f"({out['views_per_track']} views per track); anchors {out['anchors']} tracks "
            f"(instance-id tracker: {out['id_anchors']} instances)\n"
            f"labelled views {out['labelled']}, precision {out['precision']:.3f}; recall of "
            f"the instance-id tracker's {out['reference']} views {out['recall']:.3f}")
