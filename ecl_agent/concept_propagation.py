"""The propagated recipe of the concept learner: interaction-mask anchors carried along
the instance id through a demonstration, then cross-entropy and one round of
self-training (see the comment below). Trains the same :class:`ConceptModel`
checkpoint as :mod:`ecl_agent.concepts`, which holds the paper's recipe.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm import tqdm

from ecl_agent import checkpoint
from ecl_agent.concept_words import vocabulary
from ecl_agent.concepts import (
    CHECKPOINT,
    FEATURE_DIM,
    INIT_SCALE,
    TEMPERATURE,
    UNIFORMITY_WEIGHT,
    VARIANTS,
    LearnedEncoding,
    ProjectionMLP,
    fit_scale,
    holdout_split,
    mine_anchors,
    sq_distances,
    uniformity_loss,
    word_targets,
)
from ecl_agent.proposals import descriptor_identity
from ecl_agent.schedules import one_cycle

# --------------------------------------------------------------------------------------
# Propagated recipe: interaction-mask anchors carried along the instance id
# --------------------------------------------------------------------------------------
#
# The anchored variant uses an interaction mask only in the frame the action was taken
# from. The *instance id* of the interacted object (class-agnostic: the proposal network
# is trained on the same ids) identifies that object in every other frame of the same
# demonstration, so one interaction labels tens of views of the object, from afar and
# from other angles, plus the receptacles (Drawer, Cabinet, Fridge ...) it was opened,
# closed or put into. Training is then a plain cross-entropy over concepts (logits
# ``-s d^2`` to the word vectors, as in the other objectives) on the propagated
# (proposal, word) pairs, optionally followed by self-training: instances of the
# training demonstrations nobody interacted with get a pseudo-word when the model's
# probabilities, averaged over all views of the instance, are confident. No category
# label of any pixel or instance is read: the word comes from the program, the instance
# from the interaction mask.

PROPAGATE_MIN_IOU = 0.5      # interaction mask vs instance mask to identify the instance
PROPAGATE_MIN_AREA = 0.002   # views smaller than this image fraction are not trained on
SELF_TRAIN_THRESHOLD = 0.9   # mean probability over an instance's views for a pseudo-word
SELF_TRAIN_MIN_VIEWS = 3


# (high-level action, low-level action) whose mask is the receptacle the agent went to:
# the argument of the subgoal's preceding ``GotoLocation`` (a program word), used when
# it differs from the subgoal's own object (e.g. ``GotoLocation(Fridge)`` then
# ``CoolObject(Apple)``: its Open / Put / Close masks are the fridge's). Toggles inside
# ``CleanObject`` are the faucet, not the sink it went to: not listed.
LOCATION_RULES = {("PickupObject", "OpenObject"), ("PickupObject", "CloseObject"),
                  ("CleanObject", "PutObject"), ("CoolObject", "OpenObject"),
                  ("CoolObject", "CloseObject"), ("CoolObject", "PutObject"),
                  ("HeatObject", "OpenObject"), ("HeatObject", "CloseObject"),
                  ("HeatObject", "PutObject"), ("HeatObject", "ToggleObjectOn"),
                  ("HeatObject", "ToggleObjectOff"), ("SliceObject", "OpenObject"),
                  ("SliceObject", "CloseObject")}


def mine_location_anchors(traj_data: dict, classes=None) -> dict[int, dict[str, list]]:
    """Like :func:`mine_anchors` for the interactions of ``LOCATION_RULES``: the mask's
    object is the argument of the last ``GotoLocation`` before the subgoal (skipped when
    that is the subgoal's own object). Program words only; no class of any pixel."""
    from ecl_sim import alfred_format as af
    vocab = set(classes if classes is not None else vocabulary())
    high = [af.subgoal(h) for h in traj_data["plan"]["high_pddl"]]
    location, loc_of = None, {}
    for k, (action, args) in enumerate(high):
        if action == "GotoLocation" and args:
            location = args[0]
        loc_of[k] = location
    out: dict[int, dict[str, list]] = {}
    for j, low in enumerate(traj_data["plan"]["low_actions"]):
        mask = (low.get("discrete_action", {}).get("args") or {}).get("mask")
        if not mask:
            continue
        hi = int(low["high_idx"])
        action, args = high[hi]
        if (action, low["api_action"]["action"]) not in LOCATION_RULES:
            continue
        word = loc_of.get(hi)
        if word is None or word not in vocab or (args and word == args[0]):
            continue
        out.setdefault(j, {})[word] = mask
    return out


def instance_under(instance: np.ndarray, mask: np.ndarray, min_iou: float) -> int | None:
    """The instance id (> 0) of the ``instance`` frame best overlapping the bool ``mask``,
    when their IoU reaches ``min_iou``; else None."""
    if not mask.any():
        return None
    ids, inter = np.unique(instance[mask], return_counts=True)
    keep = ids > 0
    ids, inter = ids[keep], inter[keep]
    if len(ids) == 0:
        return None
    area = np.array([(instance == i).sum() for i in ids])
    iou = inter / (area + mask.sum() - inter)
    k = int(iou.argmax())
    return int(ids[k]) if iou[k] >= min_iou else None


def anchor_instances(traj_dir, traj_data: dict | None = None, classes=None,
                     min_iou: float = PROPAGATE_MIN_IOU,
                     locations: bool = True) -> dict[int, str]:
    """``{instance id: word}`` of one demonstration: the instance under each interaction
    mask (:func:`mine_anchors`; the instance id with IoU >= ``min_iou`` to the mask in the
    frame the action was taken from) gets the program word of that interaction. An
    instance voted for several words keeps the majority word (ties: dropped). Instance
    ids are class-agnostic; no class of any pixel is read. ``locations``: also the
    receptacle interactions of :func:`mine_location_anchors`."""
    from ecl_sim import dataset as ds
    td = traj_data if traj_data is not None else ds.load_trajectory(traj_dir, verify=False)
    votes: dict[int, dict[str, int]] = {}
    mined = mine_anchors(td, classes)
    if locations:
        for frame, by_word in mine_location_anchors(td, classes).items():
            for w, rle in by_word.items():
                mined.setdefault(frame, {}).setdefault(w, rle)
    for frame, by_word in mined.items():
        inst = np.asarray(ds.load_frame(traj_dir, frame)["instance"])
        for w, rle in by_word.items():
            i = instance_under(inst, ds.decode_mask(rle, inst.shape), min_iou)
            if i is not None:
                v = votes.setdefault(i, {})
                v[w] = v.get(w, 0) + 1
    out = {}
    for i, v in votes.items():
        best = max(v.values())
        top = [w for w, c in v.items() if c == best]
        if len(top) == 1:
            out[i] = top[0]
    return out


OPEN_ACTIONS = ("OpenObject", "CloseObject")


def opened_instances(traj_dir, traj_data: dict | None = None,
                     min_iou: float = PROPAGATE_MIN_IOU) -> set[int]:
    """Instance ids under the masks of every ``OpenObject`` / ``CloseObject`` of one
    demonstration, named by the program or not (e.g. the drawer opened inside
    ``PickupObject(Knife)``): objects known to be *openable*, without a word."""
    from ecl_sim import dataset as ds
    td = traj_data if traj_data is not None else ds.load_trajectory(traj_dir, verify=False)
    out = set()
    for j, low in enumerate(td["plan"]["low_actions"]):
        mask = (low.get("discrete_action", {}).get("args") or {}).get("mask")
        if not mask or low["api_action"]["action"] not in OPEN_ACTIONS:
            continue
        inst = np.asarray(ds.load_frame(traj_dir, j)["instance"])
        i = instance_under(inst, ds.decode_mask(mask, inst.shape), min_iou)
        if i is not None:
            out.add(i)
    return out


def openable_words(data, split: str = "train", classes=None) -> list[str]:
    """The words the split's programs open (``OpenObject(word)``): program words only."""
    from ecl_sim import alfred_format as af
    from ecl_sim import dataset as ds
    vocab = set(classes if classes is not None else vocabulary())
    out = set()
    for d in ds.trajectory_dirs(data, split):
        for h in ds.load_trajectory(d, verify=False)["plan"]["high_pddl"]:
            action, args = af.subgoal(h)
            if action == "OpenObject" and args and args[0] in vocab:
                out.add(args[0])
    return sorted(out)


def propagate_labels(cache: dict, anchors: dict[int, dict[int, str]],
                     word_index: dict[str, int]) -> torch.Tensor:
    """long [N]: the concept index of every row of an instance cache whose (trajectory,
    instance id) was anchored (``anchors``: trajectory index -> {instance id: word}),
    -1 elsewhere: every view of an anchored instance in its demonstration gets the word."""
    labels = torch.full((len(cache["traj"]),), -1, dtype=torch.long)
    traj, inst = cache["traj"].tolist(), cache["instance"].tolist()
    for r, (t, i) in enumerate(zip(traj, inst)):
        w = anchors.get(t, {}).get(i)
        if w is not None and w in word_index:
            labels[r] = word_index[w]
    return labels


def scene_of(traj_dir) -> str:
    """The scene identity of a demonstration (``traj_data["scene"]["scene_id"]``; the
    folder name when absent)."""
    from ecl_sim import dataset as ds
    sc = ds.load_trajectory(traj_dir, verify=False).get("scene")
    if isinstance(sc, dict) and sc.get("scene_id"):
        return str(sc["scene_id"])
    return sc if isinstance(sc, str) and sc else Path(traj_dir).name


def share_anchors(anchors: dict[int, dict[int, str]], scenes: list[str]) -> dict:
    """Anchors pooled over the demonstrations of one scene: an instance id is the same
    physical object in every demonstration of its scene (class-agnostic, like the ids
    within one demonstration), so an object anchored in one demonstration is labelled in
    the others too. Conflicting words of one (scene, id): majority, ties dropped.
    Returns the same form (trajectory index -> {instance id: word})."""
    votes: dict[tuple, dict[str, int]] = {}
    for t, inst in anchors.items():
        for i, w in inst.items():
            v = votes.setdefault((scenes[t], i), {})
            v[w] = v.get(w, 0) + 1
    pooled: dict[str, dict[int, str]] = {}
    for (sc, i), v in votes.items():
        best = max(v.values())
        top = [w for w, c in v.items() if c == best]
        if len(top) == 1:
            pooled.setdefault(sc, {})[i] = top[0]
    return {t: dict(pooled.get(scenes[t], {})) for t in range(len(scenes))}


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
    return _rows(rec, t)


def _rows(rec: dict, t: int) -> dict:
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
    chunks: list[dict] = []
    if partial is not None and Path(partial).exists():
        saved = checkpoint.load(partial)["model"]
        if list(saved["dirs"]) == dirs:
            chunks = list(saved["chunks"])
    bar = tqdm(total=len(dirs), initial=len(chunks), desc=f"instance features ({split})",
               disable=not progress)
    for t in range(len(chunks), len(dirs)):
        chunks.append(_trajectory_instances(dirs[t], t, proposal_model, stride, depth_model))
        bar.update(1)
        if partial is not None and (t + 1) % save_every == 0 and t + 1 < len(dirs):
            checkpoint.save(partial, {"model": {"dirs": dirs, "chunks": chunks}})
    bar.close()
    chunks = chunks or [_rows({k: [] for k in ("features", "frame", "instance", "area")}, 0)]
    out = {k: torch.cat([c[k] for c in chunks]) for k in chunks[0]}
    out["dirs"] = dirs
    return out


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
    from ecl_sim import dataset as ds
    trajectories = hashlib.sha256("\n".join(
        Path(d).name for d in ds.trajectory_dirs(data, split)).encode()).hexdigest()
    parts = ["instances", str(Path(data).resolve()), split, stride,
             *checkpoint_key(proposals_dir, encoder_dir), trajectories]
    depth_model = None
    if depth_dir is not None:
        from ecl_agent.depth import CHECKPOINT as DCK, DepthModel
        dk = Path(depth_dir) / f"{DCK}.pt"
        depth_model = DepthModel.load(depth_dir)
        parts += ["cues", mc.VERSION, str(dk.resolve()), dk.stat().st_mtime_ns, dk.stat().st_size]
    key = hashlib.sha256(json.dumps(parts).encode()).hexdigest()[:16]
    path = Path(proposals_dir) / "feature_cache" / f"instances_{split}_{key}.pt"
    if path.exists():
        return checkpoint.load(path)["model"]
    partial = path.with_name(path.stem + ".partial.pt")
    cache = extract_instances(data, split, ProposalModel.load(proposals_dir, encoder_dir),
                              stride, progress,
                              depth_model=depth_model, partial=partial)
    checkpoint.save(path, {"model": cache})
    partial.unlink(missing_ok=True)
    return cache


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


@torch.no_grad()
def _project_all(mlp, feats: torch.Tensor, chunk: int = 4096) -> torch.Tensor:
    mlp.eval()
    out = torch.cat([mlp(feats[i:i + chunk].float()) for i in range(0, len(feats), chunk)]) \
        if len(feats) else torch.zeros(0, mlp.net[-1].out_features)
    mlp.train()
    return out


def pseudo_labels(d2: torch.Tensor, cache: dict, rows: torch.Tensor, scale: float,
                  allowed: torch.Tensor, threshold: float = SELF_TRAIN_THRESHOLD,
                  min_views: int = SELF_TRAIN_MIN_VIEWS) -> torch.Tensor:
    """long [N] pseudo-words (-1 = none) for the unlabelled ``rows`` (bool [N]): each
    (trajectory, instance) averages ``softmax(-scale d2)`` over its views among ``rows``;
    an instance seen in >= ``min_views`` views whose mean probability of its argmax class
    (restricted to the ``allowed`` concepts: those with program words) is >= ``threshold``
    gives that class to all its views."""
    out = torch.full((len(d2),), -1, dtype=torch.long)
    idx = torch.nonzero(rows)[:, 0]
    if len(idx) == 0:
        return out
    logits = (-scale * d2[idx]).masked_fill(~allowed, -1e9)
    p = torch.softmax(logits, 1)
    key = cache["traj"][idx] * 100_000 + cache["instance"][idx]
    uniq, inv = torch.unique(key, return_inverse=True)
    sums = torch.zeros(len(uniq), p.shape[1]).index_add_(0, inv, p)
    cnt = torch.bincount(inv, minlength=len(uniq)).float()
    mean = sums / cnt[:, None]
    conf, cls = mean.max(1)
    ok = (conf >= threshold) & (cnt >= min_views)
    lab = torch.where(ok, cls, torch.full_like(cls, -1))
    out[idx] = lab[inv]
    return out


def train_propagated(data, out, *, proposals_dir, variant: str = "words", steps: int = 3000,
                     seed: int = 0, progress: bool = True, batch_size: int = 256,
                     lr: float = 5e-4, holdout: float = 0.1, stride: int = 1,
                     min_area: float = PROPAGATE_MIN_AREA, balance: float = 0.5,
                     self_train: int = 0, self_train_steps: int = 1000,
                     self_train_threshold: float = SELF_TRAIN_THRESHOLD,
                     language_model: str = "all-MiniLM-L6-v2", split: str = "train",
                     cache: dict | None = None, anchors: dict | None = None,
                     share_scenes: bool = False, scenes: list | None = None,
                     openings: bool = False, opened: dict | None = None,
                     openable: list | None = None, holdout_scenes: bool = False,
                     checkpoint_every: int = 500, depth_dir=None, encoder_dir=None) -> dict:
    """Train the concept learner on instance-propagated interaction anchors (the
    ``--recipe propagated`` of the training CLI); writes ``out/concepts.pt`` in the same
    format as :func:`train_concepts` (loads with :class:`ConceptModel`).

    * pairs: every view (oracle instance-mask proposal, area >= ``min_area``) of every
      instance anchored by an interaction mask (:func:`anchor_instances`) gets the
      program word (:func:`propagate_labels`);
    * loss: cross-entropy over concepts of ``-s d^2`` (``s`` learned); rows drawn with
      probability ``count(word) ** -balance`` / ``views(instance)`` (class balance and
      no dominance by long-watched instances); variant "learned" adds the uniformity term;
    * ``share_scenes``: anchors pooled over the demonstrations of a scene
      (:func:`share_anchors`; the hold-out is then drawn by scene);
    * ``self_train`` rounds of ``self_train_steps`` more steps, each adding pseudo-words
      (:func:`pseudo_labels`) for un-anchored instances of the training demonstrations;
      ``openings``: instances opened or closed without a program word
      (:func:`opened_instances`) take the most probable of the words the programs open
      (:func:`openable_words`), whatever the confidence;
    * ``holdout``: trajectories kept out; the scale of the probabilities is fitted on
      their propagated pairs (:func:`fit_scale`) into ``config["calibration"]``;
      ``holdout_scenes``: whole scenes are held out (calibration on unseen rooms, as at
      test time; always so with ``share_scenes``);
    * ``depth_dir``: a trained depth run; the features then carry metric cues from its
      predicted depth (:mod:`ecl_agent.metric_cues`), and so must they at inference
      (``config["metric_cues"]``);
    * ``encoder_dir``: that object encoder's embedding is added to the pooled features
      (``config["descriptor"]`` names it; inference must match).

    Deterministic given ``seed``, and resumable: every ``checkpoint_every`` steps the
    checkpoint keeps the optimiser, schedule, sampling state and the current (pseudo-)
    labels, and a rerun with the same configuration continues from it to the same result
    as a run that was never stopped; a finished checkpoint of the same recipe, variant,
    steps and seed in ``out`` is left as is (its summary is returned)."""
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {VARIANTS}, got {variant!r}")
    out = Path(out)
    classes = vocabulary()
    word_index = {c: i for i, c in enumerate(classes)}
    prev = checkpoint.latest(out, CHECKPOINT)
    if prev is not None:
        pc = prev.get("config", {})
        want = {"recipe": "propagated", "variant": variant, "seed": seed,
                "steps": steps + self_train * self_train_steps}
        same = all(pc.get(k) == v for k, v in want.items()) \
            and bool(pc.get("metric_cues")) == (depth_dir is not None) \
            and (pc.get("descriptor") or {"kind": "pooled"}) == descriptor_identity(encoder_dir)
        if same and int(prev["step"]) >= want["steps"]:
            return {"recipe": "propagated", "steps": want["steps"], "resumed_from": want["steps"],
                    "pairs": pc.get("pairs"), "calibration": pc.get("calibration", {}),
                    "self_train_rounds": pc.get("self_train_rounds", []),
                    "checkpoint": str(out / f"{CHECKPOINT}.pt"), "seconds": 0.0}
    if cache is None:
        cache = cached_instances(data, split, proposals_dir, stride, progress,
                                 depth_dir=depth_dir, encoder_dir=encoder_dir)
    dirs = list(cache["dirs"])
    if anchors is None:
        anchors = {t: anchor_instances(d) for t, d in
                   enumerate(tqdm(dirs, desc="anchor instances", disable=not progress))}
    if (share_scenes or holdout_scenes) and scenes is None:
        scenes = [scene_of(d) for d in dirs]
    if share_scenes:
        held_t = trajectory_holdout(dirs, holdout, seed, groups=list(scenes))
        # held-out scenes stay out of the pooling: their anchors label only themselves
        train_anchors = share_anchors({t: a for t, a in anchors.items() if t not in held_t},
                                      list(scenes))
        anchors = {t: (anchors.get(t, {}) if t in held_t else train_anchors.get(t, {}))
                   for t in range(len(dirs))}
    else:
        held_t = trajectory_holdout(dirs, holdout, seed,
                                    groups=list(scenes) if holdout_scenes else None)
    labels = propagate_labels(cache, anchors, word_index)
    is_held = torch.tensor([t in held_t for t in cache["traj"].tolist()], dtype=torch.bool) \
        if len(held_t) else torch.zeros(len(labels), dtype=torch.bool)
    open_rows = torch.zeros(len(labels), dtype=torch.bool)
    if openings:
        if opened is None:
            opened = {t: opened_instances(d) for t, d in enumerate(dirs)}
        if openable is None:
            openable = openable_words(data, split, classes)
        open_map = {t: {i: "?" for i in ids} for t, ids in opened.items()}
        open_rows = (propagate_labels(cache, open_map, {"?": 0}) >= 0) & (labels < 0)
    big = cache["area"] >= min_area
    word_counts: dict[str, int] = {}
    for t, inst in anchors.items():
        if t in held_t:
            continue
        for w in inst.values():
            word_counts[w] = word_counts.get(w, 0) + 1
    allowed = torch.tensor([c in word_counts for c in classes], dtype=torch.bool)
    torch.manual_seed(seed)
    if variant == "words":
        fixed, encoding = word_targets(classes, language_model), None
        dim = fixed.shape[1]
    else:
        dim, fixed = 384, None
        encoding = LearnedEncoding(len(classes), dim, seed)
    mlp = ProjectionMLP(FEATURE_DIM, 1024, dim)
    log_scale = nn.Parameter(torch.tensor(float(np.log(INIT_SCALE))))
    params = list(mlp.parameters()) + [log_scale] + \
        (list(encoding.parameters()) if encoding else [])
    total_steps = steps + self_train * self_train_steps
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=1e-4)
    sched = one_cycle(opt, lr, total_steps, pct_start=0.05)
    feats = cache["features"]
    config = {"variant": variant, "recipe": "propagated", "proposals": "oracle",
              "steps": total_steps, "base_steps": steps, "seed": seed,
              "batch_size": batch_size, "lr": lr, "language_model": language_model,
              "temperature": TEMPERATURE, "data": str(data), "split": split,
              "proposals_dir": str(proposals_dir), "stride": stride, "min_area": min_area,
              "balance": balance, "self_train": self_train,
              "self_train_steps": self_train_steps,
              "self_train_threshold": self_train_threshold, "holdout": holdout,
              "share_scenes": share_scenes, "openings": openings,
              "holdout_scenes": holdout_scenes or share_scenes,
              "metric_cues": depth_dir is not None,
              "depth_dir": None if depth_dir is None else str(depth_dir),
              "descriptor": descriptor_identity(encoder_dir),
              "objective": "ce", "word_counts": word_counts, "dim": dim,
              "anchored_instances": int(sum(len(v) for t, v in anchors.items()
                                            if t not in held_t))}

    def targets_now():
        return fixed if encoding is None else encoding()

    def draw_probs(lab):
        rows = (lab >= 0) & big & ~is_held
        p = torch.zeros(len(lab), dtype=torch.float64)
        if not rows.any():
            return p, rows
        cls_n = torch.bincount(lab[rows], minlength=len(classes)).double()
        key = cache["traj"] * 100_000 + cache["instance"]
        _, inv = torch.unique(key[rows], return_inverse=True)
        views = torch.bincount(inv).double()[inv]
        p[rows] = cls_n[lab[rows]].pow(-balance) / views
        return p / p.sum(), rows

    history, rounds = [], []
    cur = labels.clone()
    probs, rows = draw_probs(cur)
    if not rows.any():
        raise ValueError("no propagated (proposal, word) pairs: no interaction mask matched "
                         "an instance")
    config["pairs"] = int(rows.sum())
    rng_np = np.random.default_rng(seed)
    start = 0
    if prev is not None and _resumable(prev, config):
        start = int(prev["step"])
        mlp.load_state_dict(prev["model"])
        opt.load_state_dict(prev["optimizer"])
        with torch.no_grad():
            log_scale.copy_(prev["log_scale"])
        if encoding is not None:
            encoding.load_state_dict(prev["encoding"])
        state = prev["resume"]
        sched.load_state_dict(state["scheduler"])
        rng_np.bit_generator.state = state["rng"]
        cur, rounds = state["labels"].clone(), list(state["rounds"])
        history = list(prev.get("history", []))
        probs, rows = draw_probs(cur)
    t0 = time.time()
    mlp.train()
    bar = tqdm(range(start, total_steps), initial=start, total=total_steps,
               desc=f"concepts (propagated, {variant})", disable=not progress)
    for step in bar:
        if step >= steps and (step - steps) % self_train_steps == 0:
            with torch.no_grad():
                d2 = sq_distances(_project_all(mlp, feats), targets_now().detach())
            # confidences on the held-out scale: the training scale is over-confident
            hr = (labels >= 0) & is_held & big
            st_scale = (fit_scale(d2[hr], labels[hr], "sq")["scale"] if hr.any()
                        else float(log_scale.detach().exp()))
            pl = pseudo_labels(d2, cache, (labels < 0) & ~is_held & big & ~open_rows,
                               st_scale, allowed, self_train_threshold)
            if openings and open_rows.any():
                # opened but unnamed receptacles: the most probable openable word
                op = torch.tensor([c in set(openable) for c in classes]) & allowed
                po = pseudo_labels(d2, cache, open_rows & ~is_held & big, st_scale, op,
                                   threshold=0.0, min_views=1)
                pl = torch.where(po >= 0, po, pl)
            cur = torch.where(labels >= 0, labels, pl)
            probs, rows = draw_probs(cur)
            rounds.append({"step": step, "scale": st_scale, "pseudo_rows": int((pl >= 0).sum()),
                           "pairs": int(rows.sum())})
        idx = torch.from_numpy(rng_np.choice(len(cur), batch_size, p=probs.numpy()))
        x = feats[idx].float()
        tg = targets_now()
        logits = -log_scale.exp() * sq_distances(mlp(x), tg)
        loss = F.cross_entropy(logits, cur[idx])
        total = loss if encoding is None else loss + UNIFORMITY_WEIGHT * uniformity_loss(tg)
        opt.zero_grad()
        total.backward()
        opt.step()
        sched.step()
        history.append(float(loss.detach()))
        bar.set_postfix(loss=f"{history[-1]:.4f}")
        if (step + 1) % checkpoint_every == 0 and step + 1 < total_steps:
            _save_propagated(out, mlp, encoding, fixed, log_scale, opt, step + 1, config,
                             classes, history, {}, rounds,
                             resume={"scheduler": sched.state_dict(),
                                     "rng": rng_np.bit_generator.state, "labels": cur,
                                     "rounds": rounds})
    cal = {}
    tg = targets_now().detach()
    hr = (labels >= 0) & is_held & big
    if hr.any():
        d2 = sq_distances(_project_all(mlp, feats[hr]), tg)
        cal = {"sq": fit_scale(d2, labels[hr], "sq"),
               "inv": fit_scale(d2, labels[hr], "inv")}
    _save_propagated(out, mlp, encoding, fixed, log_scale, opt, total_steps, config, classes,
                     history, cal, rounds)
    tail = history[-100:]
    return {"recipe": "propagated", "steps": total_steps, "resumed_from": start,
            "pairs": config["pairs"], "anchored_instances": config["anchored_instances"],
            "holdout_pairs": int(hr.sum()), "self_train_rounds": rounds,
            "final_loss": float(np.mean(tail)) if tail else None, "calibration": cal,
            "learnable_classes": len(word_counts),
            "seconds": round(time.time() - t0, 1), "checkpoint": str(out / f"{CHECKPOINT}.pt")}


def _resumable(prev: dict, config: dict) -> bool:
    """Whether ``prev`` is a mid-run checkpoint of exactly this configuration."""
    pc = prev.get("config", {})
    return ("resume" in prev and int(prev["step"]) < config["steps"]
            and all(pc.get(k) == v for k, v in config.items()))


def _save_propagated(out, mlp, encoding, fixed, log_scale, opt, step, config, classes,
                     history, cal, rounds, resume: dict | None = None):
    mlp.eval()
    tg = fixed if encoding is None else encoding().detach()
    cfg = dict(config, train_scale=float(log_scale.detach().exp()), calibration=cal,
               self_train_rounds=rounds)
    payload = {"model": mlp.state_dict(), "optimizer": opt.state_dict(), "step": step,
               "config": cfg, "classes": classes, "targets": tg.clone(),
               "history": history, "log_scale": log_scale.detach().clone()}
    if encoding is not None:
        payload["encoding"] = encoding.state_dict()
    if resume is not None:  # mid-run: what a rerun needs to continue exactly
        payload["resume"] = resume
    checkpoint.save(Path(out) / f"{CHECKPOINT}.pt", payload)
    mlp.train()
