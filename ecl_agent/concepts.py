"""The embodied concept learner (ECL Sec. 3.2): grounding object words in proposals.

Supervision is the demonstrations' subgoal programs only: a frame near the end of a
subgoal ``PutObject(Apple, Fridge)`` is paired with the words {apple, fridge}; no object
class of any pixel or proposal is read. Training samples are mined as the paper does:

* the ``BEFORE`` = 4 frames before and ``AFTER`` = 2 frames after each subgoal
  completes (completion frame ``c`` = the observation after the subgoal's last action;
  frames ``c-4 .. c+1``), with the classes in ``plan.high_pddl[i].discrete_action.args``;
* frames while an object is held (from the completion of its ``PickupObject`` until the
  ``PutObject`` that releases it), with its word, every ``HELD_STRIDE``-th frame.

Each proposal feature (1024-d, :mod:`ecl_agent.proposals`) is projected by an MLP
(1024 -> 1024 -> D, LayerNorm, GELU) into the word-embedding space; the proposals (k)
and the frame's words (l) are paired by Hungarian matching on the MSE cost
(:mod:`ecl_agent.matching`, re-solved at every step as the MLP learns), and the MSE of
matched pairs is minimised. Targets are either the pretrained language model's
embeddings of the words (``variant="words"``; D = 384 for MiniLM) or one free unit-norm
vector per concept (``variant="learned"``, the paper's ablation; a uniformity term keeps
the vectors apart so they cannot collapse).

Added to the paper's recipe (same supervision): class-balanced sampling of frames
(inverse word frequency), LayerNorm on the input features, dropout, and an optional
warm-up with uniform soft matching (``warmup`` > 0: every proposal of a frame regresses
to the mean of the frame's words; off by default: it did not help in a short trial).
Options of :func:`train_concepts`, all off by default (the paper's recipe):
``objective="ce"`` (cross-entropy over concepts on the matched pairs, logits
``-s d^2``), ``objective="mil"`` (soft, EM-like matching; both project onto the unit
sphere, :data:`UNIT_OUTPUT`), ``prior`` (a label-free large-and-central proposal prior
in the matching cost, read from the mask geometry in the proposal feature), ``negatives``
(unmatched proposals pushed off the frame's words), ``curriculum`` (single-word frames
first). ``anchored=True`` is a separate *variant*: the demonstration's own interaction
masks (ALFRED ``low_actions[*].discrete_action.args.mask``, part of the demonstration,
not a label) force which proposal the interacted object's word is matched to
(:func:`mine_anchors`, :func:`attach_anchors`).

The *propagated* recipe (:mod:`ecl_agent.concept_propagation`; ``--recipe propagated`` of
``python -m tools.train_perception concepts``; the best measured) goes further with the
same supervision: the instance id under each interaction mask (class-agnostic, as used by
the proposal network) carries the program word to every view of that object in its
demonstration (:func:`anchor_instances`, :func:`propagate_labels`), including the
receptacle the subgoal went to (:data:`LOCATION_RULES`); a cross-entropy over concepts is
trained on those views, then self-training adds instance-level pseudo-words
(:func:`pseudo_labels`; opened but unnamed receptacles take the most probable word the
programs open, ``openings``). The paper's recipe above stays the default path.

Calibration: ``holdout`` (10 %) of the training trajectories is kept out of training;
on it the final model's Hungarian-matched (proposal, word) pairs -- the weak supervision
only -- fit the scale ``s`` of ``softmax(-s d^2)`` by NLL (:func:`fit_scale`), stored
in the checkpoint's ``config["calibration"]``.

Inference (:class:`ConceptModel`): distances ``d_c`` from a projected proposal to each
concept's target vector; class = nearest; probabilities = ``softmax(-s d_c^2)`` with the
fitted ``s`` (``probability_mode="calibrated"``, the default when the checkpoint has
one) or the paper's softmax over classes of ``temperature / d_c`` (``"paper"``,
``temperature`` = 0.1); the argmax is the same.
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
from ecl_agent.concept_words import phrases, vocabulary
from ecl_agent.matching import match_batch, match_costs
from ecl_agent.proposals import descriptor_identity

CHECKPOINT = "concepts"
BEFORE, AFTER, HELD_STRIDE = 4, 2, 3
TEMPERATURE = 0.1
VARIANTS = ("words", "learned")
PROPOSAL_MODES = ("predicted", "oracle")
UNIFORMITY_WEIGHT = 0.05
FEATURE_DIM = 1024


class ProjectionMLP(nn.Module):
    """Proposal feature [N, 1024] -> concept space [N, D]; ``unit``: onto the unit sphere
    (where the targets are), as the cross-entropy objectives train it (:data:`UNIT_OUTPUT`)."""

    def __init__(self, d_in: int = FEATURE_DIM, d_hidden: int = 1024, d_out: int = 384,
                 dropout: float = 0.1, unit: bool = False):
        super().__init__()
        self.net = nn.Sequential(nn.LayerNorm(d_in), nn.Linear(d_in, d_hidden),
                                 nn.LayerNorm(d_hidden), nn.GELU(), nn.Dropout(dropout),
                                 nn.Linear(d_hidden, d_out))
        self.unit = bool(unit)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.net(x)
        return F.normalize(y, dim=-1) if self.unit else y


class LearnedEncoding(nn.Module):
    """One free vector per concept, kept at unit norm (like the word embeddings)."""

    def __init__(self, n: int, d: int, seed: int = 0):
        super().__init__()
        g = torch.Generator().manual_seed(seed)
        self.raw = nn.Parameter(torch.randn(n, d, generator=g))

    def forward(self) -> torch.Tensor:
        return F.normalize(self.raw, dim=1)


def uniformity_loss(z: torch.Tensor, t: float = 2.0) -> torch.Tensor:
    """log E[exp(-t ||z_i - z_j||^2)] over distinct pairs (Wang & Isola): low = spread out."""
    d2 = torch.cdist(z, z).pow(2)
    off = ~torch.eye(len(z), dtype=torch.bool)
    return torch.log(torch.exp(-t * d2[off]).mean())


def word_targets(classes: list[str], language_model: str = "all-MiniLM-L6-v2") -> torch.Tensor:
    """[C, D] normalised language-model embeddings of the classes' word phrases."""
    from ecl_agent.language_model import load_encoder
    return load_encoder(language_model).embed(phrases(classes)).float()


def proposal_geometry(features: torch.Tensor) -> torch.Tensor:
    """[N, 9] label-free mask geometry read back from proposal features [N, 1024].

    The proposal feature is a fixed orthonormal lift of its descriptor
    (:func:`ecl_agent.proposal_net.pool_descriptors`), whose last 9 entries are the mask
    geometry (area fraction, log area / 10, bbox x0 y0 x1 y1, centroid x y, fill), so
    ``features @ lift.T`` recovers it exactly (up to float16 rounding).
    """
    from ecl_agent import proposal_net as pn
    lift = _lift_matrix()
    desc = features.float() @ lift.T
    return desc[..., -pn.GEOMETRY_DIM:]


_LIFT: dict = {}


def _lift_matrix() -> torch.Tensor:
    from ecl_agent import proposal_net as pn
    if "m" not in _LIFT:
        net_widths = pn.ENCODER_WIDTHS + (pn.DECODER_WIDTHS[-1],)
        _LIFT["m"] = pn.orthonormal_lift(pn.descriptor_dim(net_widths), pn.FEATURE_DIM)
    return _LIFT["m"]


def proposal_prior(geometry: torch.Tensor) -> torch.Tensor:
    """Log-prior [..] that a proposal is the subgoal's object (label-free, mask geometry
    only): the object a subgoal ends at is near the image centre and not tiny, so
    ``log p = log(area) / 2 - 4 * (distance of the centroid from the centre)^2`` (area and
    distance as image fractions); only differences between a frame's proposals matter."""
    area = geometry[..., 0].clamp_min(1e-4)
    dx, dy = geometry[..., 6] - 0.5, geometry[..., 7] - 0.5
    return 0.5 * torch.log(area) - 4.0 * (dx * dx + dy * dy)


# --------------------------------------------------------------------------------------
# Sample mining (program words only)
# --------------------------------------------------------------------------------------

def mine_samples(traj_data: dict, classes=None, before: int = BEFORE, after: int = AFTER,
                 held_stride: int = HELD_STRIDE) -> dict[int, list[str]]:
    """``{frame index: sorted object words}`` of one trajectory's ``traj_data.json``.

    Words are the catalog classes among each subgoal's arguments; frames near a subgoal's
    completion and frames with an object held are mined (module docstring).
    """
    from ecl_sim import alfred_format as af
    from ecl_sim import dataset as ds
    vocab = set(classes if classes is not None else vocabulary())
    high = ds.frame_high_idx(traj_data)
    n = len(high)
    words: dict[int, set] = {}

    def add(frame: int, word: str):
        if 0 <= frame < n and word in vocab:
            words.setdefault(frame, set()).add(word)

    held, held_from = None, 0
    for sub in traj_data["plan"]["high_pddl"]:
        i = int(sub["high_idx"])
        frames = np.nonzero(high == i)[0]
        action, args = af.subgoal(sub)
        if len(frames) == 0 or action == "NoOp":
            continue
        c = int(frames[-1]) + 1
        for w in args:
            for f in range(c - before, c + after):
                add(f, w)
        if action == "PutObject" and held is not None:
            for f in range(held_from, c, held_stride):
                add(f, held)
            held = None
        if action == "PickupObject" and args:
            held, held_from = args[0], c
    if held is not None:
        for f in range(held_from, n, held_stride):
            add(f, held)
    return {f: sorted(w) for f, w in sorted(words.items())}


def collect_samples(data, split: str = "train", classes=None) -> list[dict]:
    """Mined samples of a split: dicts ``traj_dir``, ``frame``, ``words``."""
    from ecl_sim import dataset as ds
    out = []
    for d in ds.trajectory_dirs(data, split):
        td = ds.load_trajectory(d, verify=False)
        for f, w in mine_samples(td, classes).items():
            out.append({"traj_dir": str(d), "frame": f, "words": w})
    if not out:
        raise ValueError(f"{Path(data) / split}: no training samples could be mined")
    return out


def extract_features(samples: list[dict], proposal_model, mode: str,
                     progress: bool = True) -> dict:
    """Proposal features of every sample frame: ``features`` float16 [P, 1024] (all
    proposals concatenated), ``offsets`` int64 [S + 1] (sample s owns rows
    offsets[s]:offsets[s+1])."""
    from ecl_sim import dataset as ds
    if mode not in PROPOSAL_MODES:
        raise ValueError(f"proposals: expected one of {PROPOSAL_MODES}, got {mode!r}")
    feats, offsets = [], [0]
    for s in tqdm(samples, desc=f"features ({mode})", disable=not progress):
        f = ds.load_frame(s["traj_dir"], s["frame"])
        p = (proposal_model.oracle(f["rgb"], f["instance"]) if mode == "oracle"
             else proposal_model(f["rgb"]))
        feats.append(torch.from_numpy(p.features).half())
        offsets.append(offsets[-1] + len(p))
    return {"features": torch.cat(feats) if feats else torch.zeros(0, FEATURE_DIM).half(),
            "offsets": torch.tensor(offsets, dtype=torch.long)}


def cached_features(samples, proposals_dir, mode: str, progress: bool = True,
                    encoder_dir=None) -> dict:
    """:func:`extract_features`, cached under ``proposals_dir/feature_cache/`` keyed by the
    samples, the mode and the proposal checkpoint (and the object encoder's, when
    ``encoder_dir`` gives the features; shared by every concept run)."""
    from ecl_agent.proposals import ProposalModel, checkpoint_key
    key = hashlib.sha256(json.dumps([mode, *checkpoint_key(proposals_dir, encoder_dir),
                                     [(s["traj_dir"], s["frame"]) for s in samples]])
                         .encode()).hexdigest()[:16]
    path = Path(proposals_dir) / "feature_cache" / f"{mode}_{key}.pt"
    if path.exists():
        return checkpoint.load(path)["model"]
    cache = extract_features(samples, ProposalModel.load(proposals_dir, encoder_dir), mode,
                             progress)
    checkpoint.save(path, {"model": cache})
    return cache


# --------------------------------------------------------------------------------------
# Anchored variant: the demonstration's own interaction masks (not category labels)
# --------------------------------------------------------------------------------------

ANCHOR_IOU = 0.25
ANCHOR_BOOST = 4.0           # sampling weight of anchored frames in the anchored variant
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


def attach_anchors(samples: list[dict], proposal_model, mode: str, progress: bool = True,
                   min_iou: float = ANCHOR_IOU) -> int:
    """Give samples at interaction frames ``anchors`` ``{word: proposal row}`` (the
    proposal best overlapping the interaction mask, IoU >= ``min_iou``); adds the word to
    the sample's words if missing. Returns the number of anchors set."""
    from ecl_sim import dataset as ds
    by_traj: dict[str, list] = {}
    for s in samples:
        by_traj.setdefault(s["traj_dir"], []).append(s)
    n = 0
    for d, group in tqdm(by_traj.items(), desc="anchors", disable=not progress):
        td = ds.load_trajectory(d, verify=False)
        anchors = mine_anchors(td)
        for s in group:
            if s["frame"] not in anchors:
                continue
            f = ds.load_frame(d, s["frame"])
            p = (proposal_model.oracle(f["rgb"], f["instance"]) if mode == "oracle"
                 else proposal_model(f["rgb"]))
            if len(p) == 0:
                continue
            for w, rle in anchors[s["frame"]].items():
                m = ds.decode_mask(rle, f["rgb"].shape[:2])
                inter = (p.masks & m).reshape(len(p), -1).sum(1)
                union = (p.masks | m).reshape(len(p), -1).sum(1)
                iou = inter / np.maximum(union, 1)
                k = int(iou.argmax())
                if iou[k] >= min_iou:
                    s.setdefault("anchors", {})[w] = k
                    if w not in s["words"]:
                        s["words"] = sorted(s["words"] + [w])
                    n += 1
    return n


# --------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------

def sample_weights(samples: list[dict]) -> np.ndarray:
    """Class-balanced sampling: each frame weighs the mean inverse frequency of its words."""
    freq: dict[str, int] = {}
    for s in samples:
        for w in s["words"]:
            freq[w] = freq.get(w, 0) + 1
    w = np.array([np.mean([1.0 / freq[x] for x in s["words"]]) for s in samples])
    return w / w.sum()


def make_batch(cache: dict, samples: list[dict], idx, word_index: dict) -> tuple:
    """Padded ``feats`` [B, K, 1024], ``valid`` [B, K], ``words`` [B, L] class indices,
    ``word_valid`` [B, L]."""
    off = cache["offsets"]
    ks = [int(off[i + 1] - off[i]) for i in idx]
    ls = [len(samples[i]["words"]) for i in idx]
    b, kmax, lmax = len(idx), max(max(ks), 1), max(max(ls), 1)
    feats = torch.zeros(b, kmax, cache["features"].shape[1])
    valid = torch.zeros(b, kmax, dtype=torch.bool)
    words = torch.zeros(b, lmax, dtype=torch.long)
    word_valid = torch.zeros(b, lmax, dtype=torch.bool)
    for j, i in enumerate(idx):
        feats[j, :ks[j]] = cache["features"][off[i]:off[i + 1]].float()
        valid[j, :ks[j]] = True
        words[j, :ls[j]] = torch.tensor([word_index[w] for w in samples[i]["words"]])
        word_valid[j, :ls[j]] = True
    return feats, valid, words, word_valid


def matched_mse(pred: torch.Tensor, valid, targets: torch.Tensor, words, word_valid):
    """Hungarian-match each item's proposals to its words; mean MSE of matched pairs."""
    tgt = targets[words]                                             # [B, L, D]
    pairs = match_batch(pred.detach(), valid, tgt.detach(), word_valid)
    bi = torch.cat([torch.full((len(r),), b, dtype=torch.long) for b, (r, _) in enumerate(pairs)])
    ri = torch.cat([torch.from_numpy(r) for r, _ in pairs])
    ci = torch.cat([torch.from_numpy(c) for _, c in pairs])
    if len(bi) == 0:
        return pred.sum() * 0.0, 0
    return F.mse_loss(pred[bi, ri], tgt[bi, ci]), len(bi)


def cooccurrence_mse(pred: torch.Tensor, valid, targets: torch.Tensor, words, word_valid):
    """Warm-up loss: every proposal of a frame regresses to the mean of the frame's words
    (uniform soft matching). Its minimiser maps a feature to the expected word of the
    frames it appears in: the co-occurrence statistics that hard matching then sharpens."""
    wv = word_valid.float().unsqueeze(-1)
    mean = (targets[words] * wv).sum(1) / wv.sum(1).clamp_min(1.0)         # [B, D]
    keep = valid & word_valid.any(1, keepdim=True)
    if not keep.any():
        return pred.sum() * 0.0
    return F.mse_loss(pred[keep], mean.unsqueeze(1).expand_as(pred)[keep])


OBJECTIVES = ("mse", "ce", "mil")
INIT_SCALE = 5.0             # initial logit scale of the "ce" objective (logit = -s d^2)
# The objectives whose projection is kept on the unit sphere. With unit targets,
# ``-s ||p - t_c||^2 = 2 s <p, t_c> + const`` over concepts, so a free projection sharpens
# the softmax by growing ``|p|`` -- nothing in the cross-entropy resists it; Adam grew
# |p| from 8 to 37 in 30 steps of the unit test's recipe, logit gaps reached ~350, every
# batch was near 0 or a confident-mistake spike (CE 20-66) and the hard matching turned
# float rounding (the thread count) into different runs. On the sphere the learned ``s``
# is the only temperature (logits within [-4 s, 0]). The paper's MSE keeps a free output.
UNIT_OUTPUT = frozenset({"ce", "mil"})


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


def subset_cache(cache: dict, idx) -> dict:
    """The rows of the samples ``idx`` of a feature cache, re-packed (new offsets)."""
    off = cache["offsets"]
    parts = [cache["features"][off[i]:off[i + 1]] for i in idx]
    lens = [len(x) for x in parts]
    feats = torch.cat(parts) if parts else cache["features"][:0]
    return {"features": feats, "offsets": torch.tensor(np.concatenate([[0], np.cumsum(lens)]),
                                                       dtype=torch.long)}


def project_valid(mlp, feats: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """``mlp`` applied to the valid rows of a padded batch [B, K, F] only (padding rows of
    the result are 0): the same values, without spending the MLP on padding."""
    rows = mlp(feats[valid])
    out = rows.new_zeros(feats.shape[:2] + rows.shape[-1:])
    out[valid] = rows
    return out


def sq_distances(pred: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Squared Euclidean distances [..., C] from projected proposals [..., D] to targets."""
    d2 = pred.pow(2).sum(-1, keepdim=True) + targets.pow(2).sum(-1) - 2 * pred @ targets.T
    return d2.clamp_min(0.0)


def frame_costs(d2: torch.Tensor, words, geometry, *, objective: str, scale, prior: float,
                anchors=None) -> torch.Tensor:
    """Matching cost [B, K, L] of proposal k to word l of each frame.

    ``"mse"`` (the paper): the MSE between the projected proposal and the word vector;
    ``"ce"``: the cross-entropy of the word under softmax over concepts of
    ``-scale * d^2``. ``prior`` > 0 subtracts ``prior * proposal_prior`` (central,
    non-tiny proposals are cheaper; in MSE units scaled by ``scale`` for "mse").
    ``anchors`` long [B, L] (-1 = none): the proposal the demonstration's interaction
    mask picks for that word is forced (anchored variant)."""
    idx = words.unsqueeze(1).expand(-1, d2.shape[1], -1)                  # [B, K, L]
    if objective == "mse":
        cost = torch.gather(d2, 2, idx)
        unit = 1.0 / float(scale)
    else:
        logp = torch.log_softmax(-scale * d2, dim=-1)
        cost = -torch.gather(logp, 2, idx)
        unit = 1.0
    if prior > 0 and geometry is not None:
        cost = cost - prior * unit * proposal_prior(geometry).unsqueeze(-1)
    if anchors is not None:
        b, l = torch.nonzero(anchors >= 0, as_tuple=True)
        if len(b):
            cost = cost.clone()
            cost[b, anchors[b, l], l] = -1e6
    return cost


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


@torch.no_grad()
def matched_pairs(mlp, targets, cache, samples, word_index, *, objective, scale, prior,
                  batch_size: int = 64) -> tuple[torch.Tensor, torch.Tensor]:
    """Distances [N, C] and word labels [N] of the Hungarian-matched (proposal, word)
    pairs of ``samples`` under the trained model (weak supervision only: the word)."""
    mlp.eval()
    d2s, labels = [], []
    for i in range(0, len(samples), batch_size):
        idx = list(range(i, min(i + batch_size, len(samples))))
        feats, valid, words, word_valid = make_batch(cache, samples, idx, word_index)
        d2 = sq_distances(project_valid(mlp, feats, valid), targets)
        cost = frame_costs(d2, words, proposal_geometry(feats), objective=objective,
                           scale=scale, prior=prior)
        for b, (r, c) in enumerate(match_costs(cost, valid, word_valid)):
            d2s.append(d2[b, r])
            labels.append(words[b, c])
    if not d2s:
        return torch.zeros(0, len(targets)), torch.zeros(0, dtype=torch.long)
    return torch.cat(d2s), torch.cat(labels)


def train_concepts(data, out, *, proposals_dir, variant: str = "words",
                   proposals: str = "predicted", steps: int = 4000, seed: int = 0,
                   progress: bool = True, batch_size: int = 32, lr: float = 5e-4,
                   warmup: float = 0.0, objective: str = "mse", prior: float = 0.0,
                   negatives: float = 0.0, curriculum: float = 0.0, holdout: float = 0.1,
                   anchored: bool = False,
                   checkpoint_every: int = 250, language_model: str = "all-MiniLM-L6-v2",
                   split: str = "train", samples: list | None = None,
                   cache: dict | None = None, encoder_dir=None) -> dict:
    """Train (or resume) the concept learner; writes ``out/concepts.pt``.

    ``encoder_dir``: that object encoder's embedding (:mod:`ecl_agent.object_encoder`) is
    added to the pooled features; the checkpoint's ``descriptor`` says which, and
    inference must use the same.

    ``proposals``: features of the network's proposals or of ground-truth instance
    masks. The first ``warmup`` fraction of the steps uses :func:`cooccurrence_mse`
    (soft, uniform matching), the rest Hungarian matching. Deterministic given ``seed``
    (batch ``s`` drawn from an RNG seeded by ``(seed, s)``).

    Same supervision (program words), additions to the paper's recipe, all off by
    default except the hold-out:

    * ``objective="ce"``: on matched pairs, cross-entropy of the word over all concepts
      (logits ``-s d^2``, ``s`` learned) instead of the MSE to the word vector;
    * ``prior`` > 0: the matching cost favours large, central proposals
      (:func:`proposal_prior`);
    * ``negatives`` > 0: proposals left unmatched in a frame are pushed off that frame's
      words (``-log(1 - p(word))``, "ce" / "mil");
    * ``curriculum``: the first fraction of steps draws frames with a single word only;
    * ``anchored``: *a separate variant*: samples may carry ``anchors`` (word -> proposal
      row picked by the demonstration's interaction mask), forced in the matching;
    * ``holdout``: this fraction of the trajectories is kept out of training; on it the
      probability scale is calibrated (:func:`fit_scale`, matched words only) and stored.

    Returns a summary: steps, final loss, samples, calibration, seconds.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {VARIANTS}, got {variant!r}")
    if proposals not in PROPOSAL_MODES:
        raise ValueError(f"proposals: expected one of {PROPOSAL_MODES}, got {proposals!r}")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective: expected one of {OBJECTIVES}, got {objective!r}")
    if negatives > 0 and objective == "mse":
        raise ValueError("negatives need objective='ce' or 'mil'")
    out = Path(out)
    classes = vocabulary()
    word_index = {c: i for i, c in enumerate(classes)}
    samples = samples if samples is not None else collect_samples(data, split, classes)
    if cache is None:
        cache = cached_features(samples, proposals_dir, proposals, progress, encoder_dir)
    pos = {id(s): i for i, s in enumerate(samples)}
    train_s, held_s = holdout_split(samples, holdout, seed)
    if not train_s:
        train_s, held_s = samples, []
    train_c = subset_cache(cache, [pos[id(s)] for s in train_s])
    held_c = subset_cache(cache, [pos[id(s)] for s in held_s])
    torch.manual_seed(seed)
    if variant == "words":
        fixed = word_targets(classes, language_model)
        encoding = None
        dim = fixed.shape[1]
    else:
        dim = 384
        encoding = LearnedEncoding(len(classes), dim, seed)
    unit = objective in UNIT_OUTPUT
    mlp = ProjectionMLP(cache["features"].shape[1], 1024, dim, unit=unit)
    log_scale = nn.Parameter(torch.tensor(float(np.log(INIT_SCALE))))
    params = list(mlp.parameters()) + (list(encoding.parameters()) if encoding else [])
    if objective != "mse":
        params.append(log_scale)
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=1e-4)
    word_counts: dict[str, int] = {}
    for s in train_s:
        for w in s["words"]:
            word_counts[w] = word_counts.get(w, 0) + 1
    config = {"variant": variant, "proposals": proposals, "steps": steps, "seed": seed,
              "batch_size": batch_size, "lr": lr, "language_model": language_model,
              "temperature": TEMPERATURE, "warmup": warmup, "data": str(data), "split": split,
              "proposals_dir": str(proposals_dir), "samples": len(train_s), "dim": dim,
              "descriptor": descriptor_identity(encoder_dir),
              "objective": objective, "prior": prior, "negatives": negatives,
              "curriculum": curriculum, "anchored": anchored, "holdout": holdout,
              "unit_output": unit,
              "holdout_samples": len(held_s), "word_counts": word_counts,
              "mining": {"before": BEFORE, "after": AFTER, "held_stride": HELD_STRIDE}}
    start, history = 0, []
    prev = checkpoint.latest(out, CHECKPOINT)
    if prev is not None:
        if bool(prev.get("config", {}).get("unit_output")) != unit:
            raise ValueError(f"{out / CHECKPOINT}.pt: trained with unit_output="
                             f"{not unit}, cannot resume it as objective={objective!r}")
        before = prev.get("config", {}).get("descriptor") or {"kind": "pooled"}
        if before != config["descriptor"]:
            raise ValueError(f"{out / CHECKPOINT}.pt: trained on {before['kind']} features, "
                             f"cannot resume it on {config['descriptor']['kind']} ones")
        mlp.load_state_dict(prev["model"])
        if encoding is not None:
            encoding.load_state_dict(prev["encoding"])
        if "log_scale" in prev:
            log_scale.data.copy_(prev["log_scale"])
        opt.load_state_dict(prev["optimizer"])
        start, history = int(prev["step"]), list(prev.get("history", []))
    probs = sample_weights(train_s)
    if anchored:                      # frames with an interaction-mask anchor drawn more
        probs = probs * np.array([ANCHOR_BOOST if s.get("anchors") else 1.0 for s in train_s])
        probs = probs / probs.sum()
    single = np.array([len(s["words"]) == 1 for s in train_s])
    probs_single = probs * single / max((probs * single).sum(), 1e-12) if single.any() else probs
    t0 = time.time()
    mlp.train()
    bar = tqdm(range(start, steps), desc=f"concepts ({variant}, {objective})",
               disable=not progress, initial=start, total=steps)

    def save(step_done):
        mlp.eval()
        tg = fixed if encoding is None else encoding().detach()
        scale = float(log_scale.detach().exp()) if objective != "mse" else INIT_SCALE
        cal = {}
        if step_done == steps and held_s:
            d2, lab = matched_pairs(mlp, tg, held_c, held_s, word_index, objective=objective,
                                    scale=scale, prior=prior)
            cal = {"sq": fit_scale(d2, lab, "sq"), "inv": fit_scale(d2, lab, "inv")}
        cfg = dict(config, train_scale=scale, calibration=cal)
        payload = {"model": mlp.state_dict(), "optimizer": opt.state_dict(),
                   "step": step_done, "config": cfg, "classes": classes,
                   "targets": tg.clone(), "history": history,
                   "log_scale": log_scale.detach().clone()}
        if encoding is not None:
            payload["encoding"] = encoding.state_dict()
        checkpoint.save(out / f"{CHECKPOINT}.pt", payload)
        mlp.train()
        return cal

    cal = {}
    for step in bar:
        rng = np.random.default_rng([seed, step])
        torch.manual_seed(seed * 1_000_003 + step)
        p = probs_single if step < curriculum * steps else probs
        idx = rng.choice(len(train_s), batch_size, p=p)
        feats, valid, words, word_valid = make_batch(train_c, train_s, idx, word_index)
        targets = fixed if encoding is None else encoding()
        if step < warmup * steps:
            loss = cooccurrence_mse(mlp(feats), valid, targets, words, word_valid)
        else:
            anchors = (batch_anchors(train_s, idx, words.shape[1]) if anchored else None)
            loss = weak_loss(project_valid(mlp, feats, valid), valid, targets, words, word_valid,
                             proposal_geometry(feats), objective=objective,
                             log_scale=log_scale, prior=prior, negatives=negatives,
                             anchors=anchors)
        total = loss if encoding is None else loss + UNIFORMITY_WEIGHT * uniformity_loss(targets)
        opt.zero_grad()
        total.backward()
        opt.step()
        history.append(float(loss.detach()))
        bar.set_postfix(loss=f"{history[-1]:.4f}")
        if (step + 1) % checkpoint_every == 0 or step + 1 == steps:
            cal = save(step + 1)
    if start >= steps and prev is not None:
        cal = prev.get("config", {}).get("calibration", {})
    tail = history[-100:]
    return {"steps": steps, "resumed_from": start, "samples": len(train_s),
            "holdout_samples": len(held_s),
            "proposals_in_cache": int(cache["offsets"][-1]),
            "final_loss": float(np.mean(tail)) if tail else None,
            "final_mse": float(np.mean(tail)) if tail else None,
            "calibration": cal,
            "seconds": round(time.time() - t0, 1), "checkpoint": str(out / f"{CHECKPOINT}.pt")}


def batch_anchors(samples, idx, lmax: int) -> torch.Tensor:
    """long [B, L]: per word slot the anchored proposal row (-1 = none) of each sample."""
    a = torch.full((len(idx), lmax), -1, dtype=torch.long)
    for j, i in enumerate(idx):
        anc = samples[i].get("anchors") or {}
        for l, w in enumerate(samples[i]["words"]):
            if w in anc:
                a[j, l] = int(anc[w])
    return a


def mil_loss(d2, valid, words, word_valid, geometry, scale, prior: float = 0.0, anchors=None):
    """Soft matching (multiple-instance / EM form of the matching): each word of a frame is
    explained by a mixture over the frame's proposals, ``p(word) = sum_k pi_k p_k(word)``
    with ``p_k = softmax over concepts of -scale d^2`` and ``pi`` the proposal prior
    (softmax of ``prior * proposal_prior`` over the frame's proposals; uniform when 0; an
    anchored proposal takes all the mass). Loss: mean ``-log p(word)``. Its gradient
    weighs each proposal by its posterior responsibility, so the assignment stays soft
    while the concepts are still wrong (hard Hungarian matching latches on early picks)."""
    logp = torch.log_softmax(-scale * d2, dim=-1)                              # [B, K, C]
    lw = torch.gather(logp, 2, words.unsqueeze(1).expand(-1, logp.shape[1], -1))  # [B, K, L]
    lpi = torch.zeros(valid.shape, dtype=lw.dtype)
    if prior > 0 and geometry is not None:
        lpi = prior * proposal_prior(geometry)
    lpi = lpi.masked_fill(~valid, -1e9)
    lpi = torch.log_softmax(lpi, dim=1).unsqueeze(-1).expand_as(lw)             # [B, K, L]
    if anchors is not None:
        b, l = torch.nonzero(anchors >= 0, as_tuple=True)
        if len(b):
            lpi = lpi.clone()
            lpi[b, :, l] = -1e9
            lpi[b, anchors[b, l], l] = 0.0
    ll = torch.logsumexp(lw + lpi, dim=1)                                       # [B, L]
    m = word_valid & valid.any(1, keepdim=True)
    if not m.any():
        return d2.sum() * 0.0
    return -ll[m].mean()


def weak_loss(pred, valid, targets, words, word_valid, geometry, *, objective: str,
              log_scale, prior: float = 0.0, negatives: float = 0.0, anchors=None):
    """The loss of one batch under word supervision: Hungarian-match proposals to words
    (:func:`frame_costs`), then MSE (paper) or cross-entropy on matched pairs, plus the
    optional negative term on unmatched proposals."""
    d2 = sq_distances(pred, targets)                                        # [B, K, C]
    scale = log_scale.exp()
    if objective == "mil":
        return mil_loss(d2, valid, words, word_valid, geometry, scale, prior, anchors)
    with torch.no_grad():
        cost = frame_costs(d2.detach(), words, geometry, objective=objective,
                           scale=float(scale.detach()) if objective != "mse" else INIT_SCALE,
                           prior=prior, anchors=anchors)
    pairs = match_costs(cost, valid, word_valid)
    bi = torch.cat([torch.full((len(r),), b, dtype=torch.long) for b, (r, _) in enumerate(pairs)])
    ri = torch.cat([torch.from_numpy(r) for r, _ in pairs])
    ci = torch.cat([torch.from_numpy(c) for _, c in pairs])
    if len(bi) == 0:
        return pred.sum() * 0.0
    lab = words[bi, ci]
    if objective == "mse":
        return F.mse_loss(pred[bi, ri], targets[lab])
    logits = -scale * d2
    loss = F.cross_entropy(logits[bi, ri], lab)
    if negatives > 0:
        unmatched = valid.clone()
        unmatched[bi, ri] = False
        logp = torch.log_softmax(logits, -1)                                  # [B, K, C]
        pw = torch.gather(logp, 2, words.unsqueeze(1).expand(-1, logp.shape[1], -1)).exp()
        m = unmatched.unsqueeze(-1) & word_valid.unsqueeze(1)                 # [B, K, L]
        if m.any():
            loss = loss + negatives * -torch.log1p(-pw[m].clamp(max=1 - 1e-6)).mean()
    return loss


# --------------------------------------------------------------------------------------
# Inference
# --------------------------------------------------------------------------------------

PROBABILITY_MODES = ("calibrated", "paper")


class ConceptModel:
    """A trained concept learner: ``classes`` (catalog names), ``probabilities``, ``ground``.

    ``probability_mode``: ``"calibrated"`` = softmax over classes of ``-scale * d^2``
    with ``scale`` fitted on held-out training demonstrations (matched words only,
    :func:`fit_scale`); ``"paper"`` = softmax of ``temperature / d`` (the paper's rule,
    ``temperature`` 0.1). Both share the argmax (nearest concept). A checkpoint without a
    fitted scale falls back to ``"paper"``.
    """

    def __init__(self, mlp: ProjectionMLP, targets: torch.Tensor, classes: list[str],
                 config: dict | None = None, temperature: float = TEMPERATURE,
                 scale: float | None = None, probability_mode: str | None = None):
        if targets.shape[0] != len(classes):
            raise ValueError(f"targets has {targets.shape[0]} rows for {len(classes)} classes")
        self.mlp = mlp.eval()
        self.targets = targets.float()
        self.classes = list(classes)
        self.config = dict(config or {})
        self.temperature = float(temperature)
        self.scale = None if scale is None else float(scale)
        mode = probability_mode or ("calibrated" if self.scale is not None else "paper")
        if mode not in PROBABILITY_MODES:
            raise ValueError(f"probability_mode: expected one of {PROBABILITY_MODES}, "
                             f"got {mode!r}")
        if mode == "calibrated" and self.scale is None:
            raise ValueError("probability_mode 'calibrated' needs a fitted scale")
        self.probability_mode = mode

    @property
    def metric_cues(self) -> bool:
        """Whether this model was trained on features carrying metric cues (then so must
        its inputs be: :func:`ecl_agent.metric_cues.with_cues`)."""
        return bool(self.config.get("metric_cues"))

    @property
    def descriptor(self) -> dict:
        """The proposal features this model was trained on
        (:func:`ecl_agent.proposals.descriptor_identity`; older checkpoints: pooled)."""
        return dict(self.config.get("descriptor") or {"kind": "pooled"})

    @classmethod
    def load(cls, run_dir, probability_mode: str | None = None) -> "ConceptModel":
        ck = checkpoint.load(Path(run_dir) / f"{CHECKPOINT}.pt")
        targets = ck["targets"]
        cfg = ck.get("config", {})
        mlp = ProjectionMLP(FEATURE_DIM, 1024, targets.shape[1],
                            unit=bool(cfg.get("unit_output")))
        mlp.load_state_dict(ck["model"])
        scale = (cfg.get("calibration") or {}).get("sq", {}).get("scale")
        return cls(mlp, targets, list(ck["classes"]), cfg, cfg.get("temperature", TEMPERATURE),
                   scale=scale, probability_mode=probability_mode)

    @torch.no_grad()
    def distances(self, features) -> np.ndarray:
        """Euclidean distances [N, C] from projected features [N, 1024] to each concept."""
        x = torch.as_tensor(np.asarray(features, np.float32))
        if x.ndim != 2 or x.shape[1] != FEATURE_DIM:
            raise ValueError(f"features: expected [N, {FEATURE_DIM}], got {tuple(x.shape)}")
        if len(x) == 0:
            return np.zeros((0, len(self.classes)), np.float32)
        return torch.cdist(self.mlp(x), self.targets).numpy()

    def probabilities(self, features, mode: str | None = None) -> np.ndarray:
        """float32 [N, C] class probabilities (rows sum to 1) in ``mode`` (default: the
        model's ``probability_mode``)."""
        return self._probabilities(self.distances(features), mode)

    def _probabilities(self, distances: np.ndarray, mode: str | None = None) -> np.ndarray:
        mode = mode or self.probability_mode
        d = torch.from_numpy(distances).double()
        if mode == "paper":
            logits = self.temperature / d.clamp_min(1e-6)
        elif mode == "calibrated":
            if self.scale is None:
                raise ValueError("no fitted scale: use mode='paper'")
            logits = -self.scale * d * d
        else:
            raise ValueError(f"mode: expected one of {PROBABILITY_MODES}, got {mode!r}")
        return torch.softmax(logits, dim=1).numpy().astype(np.float32)

    def ground(self, proposals) -> tuple[np.ndarray, np.ndarray]:
        """(class index int64 [N] into ``classes`` = the nearest concept, its probability
        float32 [N]). The argmin is taken on the distances, so it does not depend on the
        probability mode (near-uniform float32 probabilities can tie)."""
        d = self.distances(proposals.features)
        p = self._probabilities(d)
        idx = d.argmin(1) if len(d) else np.zeros(0, np.int64)
        return idx.astype(np.int64), p[np.arange(len(p)), idx].astype(np.float32)
