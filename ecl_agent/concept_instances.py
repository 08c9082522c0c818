"""Features of every view of every instance in the training demonstrations: the
propagated recipe's training rows, extracted once and cached beside the proposal
network.

Each view is a ground-truth instance mask of a frame (class-agnostic ids, no classes)
described by the proposal model's features (:meth:`ecl_agent.proposals.ProposalModel.
oracle`), optionally with metric cues from a trained depth network
(:mod:`ecl_agent.metric_cues`).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ecl_agent import checkpoint
from ecl_agent.concept_model import FEATURE_DIM


def _trajectory_instances(traj_dir, t: int, proposal_model, stride: int,
                          depth_model=None) -> dict:
    """The rows of :func:`extract_instances` for one trajectory (index ``t``)."""
    from ecl_agent import metric_cues as mc
    from ecl_sim import dataset as ds
    td = ds.load_trajectory(traj_dir, verify=False)
    rec = {k: [] for k in ("features", "frame", "instance", "area")}
    for i in range(0, td["frames"], stride):
        f = ds.load_frame(traj_dir, i)
        inst = np.asarray(f["instance"])
        o = proposal_model.oracle(f["rgb"], inst)
        if len(o) == 0:
            continue
        ids = np.unique(inst)
        feats = o.features
        if depth_model is not None:
            depth, _ = depth_model.predict(f["rgb"])
            feats = mc.add_cues(feats, o.masks, depth, frame_horizon(td, i))
        rec["features"].append(torch.from_numpy(feats).half())
        rec["frame"] += [i] * len(o)
        rec["instance"] += [int(k) for k in ids[ids > 0]]
        rec["area"].append(torch.from_numpy(
            o.masks.reshape(len(o), -1).mean(1).astype(np.float32)))
    return trajectory_rows(rec, t)


def trajectory_rows(rec: dict, t: int) -> dict:
    """Tensors of one trajectory's rows from per-frame lists (``t``: its index)."""
    n = len(rec["frame"])
    return {"features": (torch.cat(rec["features"]) if rec["features"]
                         else torch.zeros(0, FEATURE_DIM).half()),
            "traj": torch.full((n,), t, dtype=torch.long),
            "frame": torch.tensor(rec["frame"], dtype=torch.long),
            "instance": torch.tensor(rec["instance"], dtype=torch.long),
            "area": torch.cat(rec["area"]) if rec["area"] else torch.zeros(0)}


def extract_instances(data, split: str, proposal_model, stride: int = 1,
                      progress: bool = True, depth_model=None, partial=None,
                      save_every: int = 20) -> dict:
    """Oracle-proposal (instance-mask) features of every ``stride``-th frame of a split:
    ``features`` float16 [N, 1024], ``traj`` / ``frame`` / ``instance`` long [N] (the
    trajectory's index in ``dirs``, the frame, the class-agnostic instance id), ``area``
    float [N] (image fraction), ``dirs`` (trajectory folders). With a ``depth_model``
    (a :class:`~ecl_agent.depth.DepthModel`), the features carry the masks' metric cues
    (:mod:`ecl_agent.metric_cues`) from its predicted depth and the frame's camera tilt
    (odometry): no depth labels are read.

    ``partial``: a file the trajectories done so far are saved to every ``save_every``
    trajectories (atomically); a run that stopped resumes from it (when it was written
    for the same trajectory folders) and gives the same result as one that did not."""
    from ecl_sim import dataset as ds
    dirs = [str(d) for d in ds.trajectory_dirs(data, split)]
    chunks = per_trajectory(dirs, lambda d, t: _trajectory_instances(
        d, t, proposal_model, stride, depth_model), f"instance features ({split})",
        progress, partial, save_every)
    empty = {k: [] for k in ("features", "frame", "instance", "area")}
    chunks = chunks or [trajectory_rows(empty, 0)]
    out = {k: torch.cat([c[k] for c in chunks]) for k in chunks[0]}
    out["dirs"] = dirs
    return out


def per_trajectory(dirs: list[str], extract, desc: str, progress: bool = True,
                   partial=None, save_every: int = 20) -> list:
    """``[extract(dir, index) for each trajectory folder]``, with a progress bar;
    ``partial``: the results so far are saved there every ``save_every`` trajectories
    (atomically), and a run that stopped resumes from it when it was written for the same
    folders, to the same result as one that did not stop."""
    chunks: list = []
    if partial is not None and Path(partial).exists():
        saved = checkpoint.load(partial)["model"]
        if list(saved["dirs"]) == dirs:
            chunks = list(saved["chunks"])
    bar = tqdm(total=len(dirs), initial=len(chunks), desc=desc, disable=not progress)
    for t in range(len(chunks), len(dirs)):
        chunks.append(extract(dirs[t], t))
        bar.update(1)
        if partial is not None and (t + 1) % save_every == 0 and t + 1 < len(dirs):
            checkpoint.save(partial, {"model": {"dirs": dirs, "chunks": chunks}})
    bar.close()
    return chunks


def cached(path: Path, extract) -> dict:
    """The cache at ``path``, or ``extract(partial)`` saved there (``partial``: the file
    beside it a stopped extraction resumes from, removed once the cache is written)."""
    if path.exists():
        return checkpoint.load(path)["model"]
    partial = path.with_name(path.stem + ".partial.pt")
    cache = extract(partial)
    checkpoint.save(path, {"model": cache})
    partial.unlink(missing_ok=True)
    return cache


def split_key(data, split: str) -> str:
    """A hash of the trajectory folders a split holds (a split that grew gets a new one)."""
    from ecl_sim import dataset as ds
    return hashlib.sha256("\n".join(
        Path(d).name for d in ds.trajectory_dirs(data, split)).encode()).hexdigest()


def frame_horizon(traj_data: dict, frame: int) -> float:
    """The camera tilt (degrees, positive down) of a demonstration frame: the agent's own
    odometry-integrated pose, not a label."""
    return float(traj_data["poses"]["pose"][frame][3])


def cached_instances(data, split: str, proposals_dir, stride: int = 1,
                     progress: bool = True, depth_dir=None, encoder_dir=None) -> dict:
    """:func:`extract_instances`, cached under ``proposals_dir/feature_cache/`` keyed by
    the split's trajectories, the stride, the proposal checkpoint and (metric cues) the
    depth one; an extraction that was stopped resumes from its ``.partial.pt`` beside the
    cache. A split that gained (or lost) trajectories gets a cache of its own.
    ``encoder_dir``: the features come from that object encoder (and the key names it)."""
    from ecl_agent import metric_cues as mc
    from ecl_agent.proposals import ProposalModel, checkpoint_key
    parts = ["instances", str(Path(data).resolve()), split, stride,
             *checkpoint_key(proposals_dir, encoder_dir), split_key(data, split)]
    depth_model = None
    if depth_dir is not None:
        from ecl_agent.depth import CHECKPOINT as DCK, DepthModel
        dk = Path(depth_dir) / f"{DCK}.pt"
        depth_model = DepthModel.load(depth_dir)
        parts += ["cues", mc.VERSION, str(dk.resolve()), dk.stat().st_mtime_ns, dk.stat().st_size]
    key = hashlib.sha256(json.dumps(parts).encode()).hexdigest()[:16]
    path = Path(proposals_dir) / "feature_cache" / f"instances_{split}_{key}.pt"
    return cached(path, lambda partial: extract_instances(
        data, split, ProposalModel.load(proposals_dir, encoder_dir), stride, progress,
        depth_model=depth_model, partial=partial))
