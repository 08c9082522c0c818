"""A geometric tracker for the propagated recipe: program words carried along *predicted*
proposals linked across frames by where they are, with no instance id and no
ground-truth mask (``PropagatedConfig.association = "geometric"``).

The recipe's other tracker (:mod:`ecl_agent.concept_propagation`) follows the
simulator's instance ids through a demonstration: a perfect tracker, and its views are
ground-truth masks. This one sees what the agent sees. In every used frame of a
demonstration:

* the proposal network's masks are the views (:class:`~ecl_agent.proposals.
  ProposalModel`), described by the same features inference uses;
* each view gets a 3-D point, the component-wise median of its pixels back-projected
  with the depth network's *predicted* depth and the demonstration's odometry pose, and
  a physical size (the mask's side in pixels times its median depth over the focal
  length) (:func:`view_points`);
* :class:`Tracker` links views across frames: a view joins the track whose mean point
  is nearest, within ``radius`` metres and a size ratio of ``size_ratio``, and no track
  takes two views of one frame; otherwise it starts a track of its own.

An interaction mask of the expert (the same program-word rules as the instance-id
tracker: :func:`~ecl_agent.concept_propagation.mine_anchors`) names the proposal it
overlaps best (IoU >= ``PROPAGATE_MIN_IOU``) in the frame it was taken from, and with
it that proposal's track: every view of the track takes the word. An object that is
picked up leaves its place; from the frame after its pickup to the frame its put is
taken from, the proposal over the hand pixel (:func:`~ecl_agent.perception.held_index`,
the rule the agent uses for what it holds) is that object, a track of its own with the
pickup's word, as in the paper's recipe ("the held object until it is dropped").
Tracks are per demonstration; ``instance`` in the rows below is the track id.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import torch

from ecl_agent import concept_propagation as cp
from ecl_agent.concept_instances import cached, per_trajectory, split_key, trajectory_rows
from ecl_agent.perception import held_index

TRACKS_VERSION = 2
HELD_TRACK = 90_000         # track ids of held objects: HELD_TRACK + the pickup's index
TRACK_RADIUS = 0.25       # metres between a view's point and its track's mean point
TRACK_SIZE_RATIO = 2.0    # largest ratio of a view's physical size to its track's
MIN_DEPTH = 0.05          # metres: predicted depth below this is no reading


def view_points(masks: np.ndarray, depth: np.ndarray, pose, rays: np.ndarray,
                focal: float) -> tuple[np.ndarray, np.ndarray]:
    """(float [N, 3] world points, float [N] physical sizes in metres) of the masks bool
    [N, H, W] of one frame, from ``depth`` [H, W] (metres), the camera ``pose`` (x, y,
    yaw, horizon) and the camera-frame ``rays`` [H, W, 3] (z = 1). A mask without a
    depth reading gets NaN."""
    from ecl_agent.depth_pairs import camera_pose
    from ecl_sim.camera import camera_to_world
    T = camera_to_world(camera_pose(pose))
    points = np.full((len(masks), 3), np.nan)
    sizes = np.full(len(masks), np.nan)
    for k, m in enumerate(masks):
        ok = m & np.isfinite(depth) & (depth > MIN_DEPTH)
        if not ok.any():
            continue
        cam = rays[ok] * depth[ok][:, None]
        world = cam @ T[:3, :3].T + T[:3, 3]
        points[k] = np.median(world, axis=0)
        sizes[k] = np.sqrt(m.sum()) * float(np.median(depth[ok])) / focal
    return points, sizes


class Tracker:
    """Links the views of one demonstration into tracks by 3-D point and size."""

    def __init__(self, radius: float = TRACK_RADIUS, size_ratio: float = TRACK_SIZE_RATIO):
        self.radius, self.size_ratio = float(radius), float(size_ratio)
        self.sums: list[np.ndarray] = []
        self.counts: list[int] = []
        self.sizes: list[float] = []

    def __len__(self) -> int:
        return len(self.counts)

    def assign(self, points: np.ndarray, sizes: np.ndarray) -> list[int]:
        """The track id of each view of one frame (a new id where none fits). Views are
        placed largest first; a view without a point always starts a track."""
        ids = [-1] * len(points)
        taken: set[int] = set()
        means = (np.array([s / c for s, c in zip(self.sums, self.counts)])
                 if self.counts else np.zeros((0, 3)))
        for k in np.argsort(-np.nan_to_num(sizes, nan=-1.0), kind="stable"):
            ids[k] = self._match(points[k], sizes[k], means, taken)
            taken.add(ids[k])
        return ids

    def _match(self, point: np.ndarray, size: float, means: np.ndarray,
               taken: set[int]) -> int:
        if np.isfinite(point).all() and len(means):
            d = np.linalg.norm(means - point, axis=1)
            known = np.array(self.sizes[:len(means)])     # tracks before this frame
            ratio = np.maximum(known / size, size / known)
            d[(ratio > self.size_ratio) | (d > self.radius)] = np.inf
            for j in taken:
                if j < len(d):
                    d[j] = np.inf
            j = int(np.argmin(d))
            if np.isfinite(d[j]):
                self.sums[j] = self.sums[j] + point
                self.counts[j] += 1
                self.sizes[j] = self.sizes[j] + (size - self.sizes[j]) / self.counts[j]
                return j
        self.sums.append(point.copy() if np.isfinite(point).all() else np.full(3, np.inf))
        self.counts.append(1)
        self.sizes.append(float(size) if np.isfinite(size) else 1.0)
        return len(self.counts) - 1


def _interaction_masks(td: dict) -> tuple[dict[int, dict[str, list]], dict[int, list]]:
    """(``{frame: {word: rle}}`` of the program-word anchors, ``{frame: [rle]}`` of the
    opens and closes) of one demonstration: the instance-id tracker's rules."""
    mined = cp.mine_anchors(td)
    for frame, by_word in cp.mine_location_anchors(td).items():
        for w, rle in by_word.items():
            mined.setdefault(frame, {}).setdefault(w, rle)
    opens: dict[int, list] = {}
    for j, low in enumerate(td["plan"]["low_actions"]):
        mask = (low.get("discrete_action", {}).get("args") or {}).get("mask")
        if mask and low["api_action"]["action"] in cp.OPEN_ACTIONS:
            opens.setdefault(j, []).append(mask)
    return mined, opens


def held_intervals(td: dict) -> dict[int, tuple[int, str]]:
    """``{frame: (pickup index, word)}``: the frames an object picked up under a program
    word is held in (after the pickup's frame, up to the frame its put is taken from).
    A held receptacle something was put in earlier (the plate carrying the tomato) is
    left out: the proposal at the hand may be either."""
    words = cp.mine_anchors(td)
    low = td["plan"]["low_actions"]
    out: dict[int, tuple[int, str]] = {}
    n_frames = int(td.get("frames", len(low) + 1))
    filled: set[str] = set()
    for j, a in enumerate(low):
        action = a["api_action"]["action"]
        if action == "PutObject" and words.get(j):
            filled.update(words[j])                 # the receptacle's word
        if action != "PickupObject" or not words.get(j):
            continue
        word = next(iter(words[j]))
        if word in filled:
            continue
        end = next((k for k in range(j + 1, len(low))
                    if low[k]["api_action"]["action"] == "PutObject"), n_frames - 1)
        for f in range(j + 1, end + 1):
            out[f] = (j, word)
    return out


def best_proposal(masks: np.ndarray, mask: np.ndarray, min_iou: float) -> int | None:
    """The index of the proposal (bool [N, H, W]) best overlapping ``mask``, when their
    IoU reaches ``min_iou``; else None."""
    if not len(masks) or not mask.any():
        return None
    inter = (masks & mask).reshape(len(masks), -1).sum(1)
    union = (masks | mask).reshape(len(masks), -1).sum(1)
    iou = inter / np.maximum(union, 1)
    k = int(iou.argmax())
    return k if iou[k] >= min_iou else None


def _vote(votes: dict[int, dict[str, int]], track: int, word: str) -> None:
    v = votes.setdefault(track, {})
    v[word] = v.get(word, 0) + 1


def majority(votes: dict[int, dict[str, int]]) -> dict[int, str]:
    """``{track: word}``: each track's most voted word (ties: dropped)."""
    out = {}
    for t, v in votes.items():
        best = max(v.values())
        top = [w for w, c in v.items() if c == best]
        if len(top) == 1:
            out[t] = top[0]
    return out


def _frame_rows(f: dict, pose, proposal_model, depth_model, horizon: float, rays, focal):
    """(proposals, 3-D points, sizes, features) of one demonstration frame."""
    from ecl_agent import metric_cues as mc
    props = proposal_model(f["rgb"])
    depth, _ = depth_model.predict(f["rgb"])
    feats = mc.add_cues(props.features, props.masks, depth, horizon)
    points, sizes = view_points(props.masks, depth, pose, rays, focal)
    return props, points, sizes, feats


def track_trajectory(traj_dir, t: int, proposal_model, depth_model, stride: int,
                     radius: float = TRACK_RADIUS, size_ratio: float = TRACK_SIZE_RATIO,
                     min_iou: float = cp.PROPAGATE_MIN_IOU, on_view=None) -> dict:
    """The rows of one demonstration (index ``t``): every predicted proposal of every
    ``stride``-th frame and of every interaction frame, with its track id (``instance``),
    plus ``anchors`` ({track: word}) and ``opened`` (tracks opened or closed).
    ``on_view(frame, masks, track_ids)``, when given, sees each frame's proposals (an
    evaluation may compare them with ground truth; training never does)."""
    from ecl_sim import dataset as ds
    from ecl_sim.camera import hand_pixel, intrinsics, pixel_rays
    td = ds.load_trajectory(traj_dir, verify=False)
    mined, opens = _interaction_masks(td)
    held = held_intervals(td)
    frames = sorted(set(range(0, td["frames"], stride)) | set(mined) | set(opens))
    tracker, votes, opened = Tracker(radius, size_ratio), {}, set()
    rec = {k: [] for k in ("features", "frame", "instance", "area")}
    rays = focal = hand = None
    for i in frames:
        f = ds.load_frame(traj_dir, i)
        if rays is None:
            h, w = np.asarray(f["rgb"]).shape[:2]
            rays, focal = pixel_rays(w, h), float(intrinsics(w, h)[0, 0])
            hand = hand_pixel(w, h)
        pose = td["poses"]["pose"][i]
        props, points, sizes, feats = _frame_rows(f, pose, proposal_model, depth_model,
                                                  float(pose[3]), rays, focal)
        if not len(props.masks):
            continue
        k_held = held_index(props.masks, hand) if i in held else None
        if k_held is not None:
            points[k_held], sizes[k_held] = np.nan, np.nan  # rides with the camera
        ids = tracker.assign(points, sizes)
        if k_held is not None:
            pickup, word = held[i]
            ids[k_held] = HELD_TRACK + pickup
            _vote(votes, ids[k_held], word)
        if on_view is not None:
            on_view(i, props.masks, ids)
        shape = props.masks.shape[1:]
        for word, rle in mined.get(i, {}).items():
            k = best_proposal(props.masks, ds.decode_mask(rle, shape), min_iou)
            if k is not None:
                _vote(votes, ids[k], word)
        for rle in opens.get(i, []):
            k = best_proposal(props.masks, ds.decode_mask(rle, shape), min_iou)
            if k is not None:
                opened.add(ids[k])
        rec["features"].append(torch.from_numpy(np.asarray(feats, np.float32)).half())
        rec["frame"] += [i] * len(ids)
        rec["instance"] += ids
        rec["area"].append(torch.from_numpy(
            props.masks.reshape(len(ids), -1).mean(1).astype(np.float32)))
    return {**trajectory_rows(rec, t), "anchors": majority(votes), "opened": opened,
            "tracks": len(tracker)}


TENSORS = ("features", "traj", "frame", "instance", "area")


def extract_tracks(data, split: str, proposal_model, depth_model, stride: int = 1,
                   progress: bool = True, partial=None, save_every: int = 20) -> dict:
    """:func:`track_trajectory` for every demonstration of a split: the rows (``features``
    float16 [N, 1024], ``traj`` / ``frame`` / ``instance`` (track) long [N], ``area``
    float [N]), ``dirs``, and per trajectory index ``anchors`` ({track: word}) and
    ``opened`` (tracks). ``partial``: saved every ``save_every`` trajectories; a stopped
    run resumes from it to the same result."""
    from ecl_sim import dataset as ds
    dirs = [str(d) for d in ds.trajectory_dirs(data, split)]
    chunks = per_trajectory(dirs, lambda d, t: track_trajectory(
        d, t, proposal_model, depth_model, stride), f"tracked proposals ({split})",
        progress, partial, save_every)
    if not chunks:
        empty = {k: [] for k in ("features", "frame", "instance", "area")}
        chunks = [{**trajectory_rows(empty, 0),
                   "anchors": {}, "opened": set(), "tracks": 0}]
    out = {k: torch.cat([c[k] for c in chunks]) for k in TENSORS}
    out["dirs"] = dirs
    out["anchors"] = {t: c["anchors"] for t, c in enumerate(chunks)}
    out["opened"] = {t: set(c["opened"]) for t, c in enumerate(chunks)}
    out["tracks"] = int(sum(c["tracks"] for c in chunks))
    return out


def cached_tracks(data, split: str, proposals_dir, depth_dir, stride: int = 1,
                  progress: bool = True, encoder_dir=None) -> dict:
    """:func:`extract_tracks`, cached under ``proposals_dir/feature_cache/`` keyed by the
    split's trajectories, the stride, the proposal (and encoder) checkpoint, the depth
    checkpoint and the tracker's settings; a stopped extraction resumes."""
    from ecl_agent import metric_cues as mc
    from ecl_agent.depth import CHECKPOINT as DCK, DepthModel
    from ecl_agent.proposals import ProposalModel, checkpoint_key
    if depth_dir is None:
        raise ValueError("the geometric tracker needs a depth network (--depth-dir): its "
                         "predicted depth places the proposals")
    dk = Path(depth_dir) / f"{DCK}.pt"
    parts = ["tracks", TRACKS_VERSION, TRACK_RADIUS, TRACK_SIZE_RATIO, mc.VERSION,
             str(Path(data).resolve()), split, stride,
             *checkpoint_key(proposals_dir, encoder_dir), split_key(data, split),
             str(dk.resolve()), dk.stat().st_mtime_ns, dk.stat().st_size]
    key = hashlib.sha256(json.dumps(parts).encode()).hexdigest()[:16]
    path = Path(proposals_dir) / "feature_cache" / f"tracks_{split}_{key}.pt"
    return cached(path, lambda partial: extract_tracks(
        data, split, ProposalModel.load(proposals_dir, encoder_dir),
        DepthModel.load(depth_dir), stride, progress, partial=partial))
