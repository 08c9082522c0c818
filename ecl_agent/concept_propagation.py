"""The propagated recipe's tracker: program words carried along the simulator's
instance ids through a demonstration (no category label of any pixel is read).

An interaction mask of a demonstration (ALFRED ``low_actions[*].discrete_action.args.
mask``) names an object through the subgoal it belongs to: the mask of ``PutObject``
inside ``PutObject(Apple, Fridge)`` is the fridge's (:data:`ANCHOR_RULES`,
:func:`mine_anchors`), and the masks of opening, putting and toggling inside a subgoal
that went to a receptacle are that receptacle's (:data:`LOCATION_RULES`). The *instance
id* under the mask (class-agnostic: the proposal network trains on the same ids)
identifies that object in every other frame of the same demonstration, so one
interaction labels tens of views of it (:func:`anchor_instances`,
:func:`propagate_labels`): a perfect tracker, a privileged training signal. Instances
opened without a program word are known to be openable (:func:`opened_instances`);
instances nobody interacted with may get a pseudo-word from the model's own confident
predictions, averaged over their views (:func:`pseudo_labels`). The training itself is
:mod:`ecl_agent.concept_recipe_propagated`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ecl_agent.concept_words import vocabulary

PROPAGATE_MIN_IOU = 0.5      # interaction mask vs instance mask to identify the instance
SELF_TRAIN_MIN_VIEWS = 3     # views of an instance needed for a pseudo-word

# (high-level action, low-level action) -> which program argument the mask's object is
ANCHOR_RULES = {("PickupObject", "PickupObject"): 0, ("CleanObject", "PickupObject"): 0,
                ("HeatObject", "PickupObject"): 0, ("CoolObject", "PickupObject"): 0,
                ("PutObject", "PutObject"): -1, ("SliceObject", "SliceObject"): 0,
                ("ToggleObject", "ToggleObjectOn"): 0, ("OpenObject", "OpenObject"): 0,
                ("CloseObject", "CloseObject"): 0}


def mine_anchors(traj_data: dict, classes=None) -> dict[int, dict[str, list]]:
    """``{frame: {word: run-length mask}}``: the expert's interaction mask of each low-level
    interaction whose object is unambiguous from the subgoal program (``ANCHOR_RULES``:
    e.g. the mask of ``PutObject`` inside ``PutObject(Apple, Fridge)`` is the fridge's).
    Frame = the observation the action was taken from. No class of any pixel is read."""
    from ecl_sim import alfred_format as af
    vocab = set(classes if classes is not None else vocabulary())
    high = traj_data["plan"]["high_pddl"]
    out: dict[int, dict[str, list]] = {}
    for j, low in enumerate(traj_data["plan"]["low_actions"]):
        mask = (low.get("discrete_action", {}).get("args") or {}).get("mask")
        if not mask:
            continue
        action, args = af.subgoal(high[int(low["high_idx"])])
        arg = ANCHOR_RULES.get((action, low["api_action"]["action"]))
        if arg is None or not args:
            continue
        word = args[arg]
        if word in vocab:
            out.setdefault(j, {})[word] = mask
    return out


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


def pseudo_labels(d2: torch.Tensor, cache: dict, rows: torch.Tensor, scale: float,
                  allowed: torch.Tensor, threshold: float,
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

