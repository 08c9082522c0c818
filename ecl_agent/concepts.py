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

Inference (:class:`ConceptModel`): distances ``d_c`` from a projected proposal to each
concept's target vector; class = nearest; probabilities = softmax over classes of
``temperature / d_c`` (``temperature`` = 0.1 by default, as in the paper; it only
changes how peaked the probabilities are, never the argmax).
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
from ecl_agent.matching import match_batch

CHECKPOINT = "concepts"
BEFORE, AFTER, HELD_STRIDE = 4, 2, 3
TEMPERATURE = 0.1
VARIANTS = ("words", "learned")
PROPOSAL_MODES = ("predicted", "oracle")
UNIFORMITY_WEIGHT = 0.05
FEATURE_DIM = 1024


class ProjectionMLP(nn.Module):
    """Proposal feature [N, 1024] -> concept space [N, D]."""

    def __init__(self, d_in: int = FEATURE_DIM, d_hidden: int = 1024, d_out: int = 384,
                 dropout: float = 0.1):
        super().__init__()
        self.net = nn.Sequential(nn.LayerNorm(d_in), nn.Linear(d_in, d_hidden),
                                 nn.LayerNorm(d_hidden), nn.GELU(), nn.Dropout(dropout),
                                 nn.Linear(d_hidden, d_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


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


# --------------------------------------------------------------------------------------
# Sample mining (program words only)
# --------------------------------------------------------------------------------------

def mine_samples(traj_data: dict, classes=None, before: int = BEFORE, after: int = AFTER,
                 held_stride: int = HELD_STRIDE) -> dict[int, list[str]]:
    """``{frame index: sorted object words}`` of one trajectory's ``traj_data.json``.

    Words are the catalog classes among each subgoal's arguments; frames near a subgoal's
    completion and frames with an object held are mined (module docstring).
    """
    vocab = set(classes if classes is not None else vocabulary())
    high = np.array([im["high_idx"] for im in traj_data["images"]], np.int64)
    n = len(high)
    words: dict[int, set] = {}

    def add(frame: int, word: str):
        if 0 <= frame < n and word in vocab:
            words.setdefault(frame, set()).add(word)

    held, held_from = None, 0
    for sub in traj_data["plan"]["high_pddl"]:
        i = int(sub["high_idx"])
        frames = np.nonzero(high == i)[0]
        act = sub["discrete_action"]
        if len(frames) == 0 or act["action"] == "NoOp":
            continue
        c = int(frames[-1]) + 1
        for w in act["args"]:
            for f in range(c - before, c + after):
                add(f, w)
        if act["action"] == "PutObject" and held is not None:
            for f in range(held_from, c, held_stride):
                add(f, held)
            held = None
        if act["action"] == "PickupObject" and act["args"]:
            held, held_from = act["args"][0], c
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


def cached_features(samples, proposals_dir, mode: str, progress: bool = True) -> dict:
    """:func:`extract_features`, cached under ``proposals_dir/feature_cache/`` keyed by the
    samples, the mode and the proposal checkpoint (shared by every concept run)."""
    from ecl_agent.proposals import CHECKPOINT as PCK, ProposalModel
    ck = Path(proposals_dir) / f"{PCK}.pt"
    key = hashlib.sha256(json.dumps([mode, ck.stat().st_mtime_ns, ck.stat().st_size,
                                     [(s["traj_dir"], s["frame"]) for s in samples]])
                         .encode()).hexdigest()[:16]
    path = Path(proposals_dir) / "feature_cache" / f"{mode}_{key}.pt"
    if path.exists():
        return checkpoint.load(path)["model"]
    cache = extract_features(samples, ProposalModel.load(proposals_dir), mode, progress)
    checkpoint.save(path, {"model": cache})
    return cache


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


def train_concepts(data, out, *, proposals_dir, variant: str = "words",
                   proposals: str = "predicted", steps: int = 4000, seed: int = 0,
                   progress: bool = True, batch_size: int = 32, lr: float = 5e-4,
                   warmup: float = 0.0,
                   checkpoint_every: int = 250, language_model: str = "all-MiniLM-L6-v2",
                   split: str = "train", samples: list | None = None,
                   cache: dict | None = None) -> dict:
    """Train (or resume) the concept learner; writes ``out/concepts.pt``.

    ``proposals``: features of the network's proposals or of ground-truth instance
    masks. The first ``warmup`` fraction of the steps uses :func:`cooccurrence_mse`
    (soft, uniform matching), the rest Hungarian matching. Deterministic given ``seed`` (batch ``s`` drawn from an RNG seeded by
    ``(seed, s)``). Returns a summary: steps, final loss, samples, seconds.
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {VARIANTS}, got {variant!r}")
    if proposals not in PROPOSAL_MODES:
        raise ValueError(f"proposals: expected one of {PROPOSAL_MODES}, got {proposals!r}")
    out = Path(out)
    classes = vocabulary()
    word_index = {c: i for i, c in enumerate(classes)}
    samples = samples if samples is not None else collect_samples(data, split, classes)
    if cache is None:
        cache = cached_features(samples, proposals_dir, proposals, progress)
    torch.manual_seed(seed)
    if variant == "words":
        fixed = word_targets(classes, language_model)
        encoding = None
        dim = fixed.shape[1]
    else:
        dim = 384
        encoding = LearnedEncoding(len(classes), dim, seed)
    mlp = ProjectionMLP(cache["features"].shape[1], 1024, dim)
    params = list(mlp.parameters()) + (list(encoding.parameters()) if encoding else [])
    opt = torch.optim.AdamW(params, lr=lr, weight_decay=1e-4)
    config = {"variant": variant, "proposals": proposals, "steps": steps, "seed": seed,
              "batch_size": batch_size, "lr": lr, "language_model": language_model,
              "temperature": TEMPERATURE, "warmup": warmup, "data": str(data), "split": split,
              "proposals_dir": str(proposals_dir), "samples": len(samples), "dim": dim,
              "mining": {"before": BEFORE, "after": AFTER, "held_stride": HELD_STRIDE}}
    start, history = 0, []
    prev = checkpoint.latest(out, CHECKPOINT)
    if prev is not None:
        mlp.load_state_dict(prev["model"])
        if encoding is not None:
            encoding.load_state_dict(prev["encoding"])
        opt.load_state_dict(prev["optimizer"])
        start, history = int(prev["step"]), list(prev.get("history", []))
    probs = sample_weights(samples)
    t0 = time.time()
    mlp.train()
    bar = tqdm(range(start, steps), desc=f"concepts ({variant})", disable=not progress,
               initial=start, total=steps)
    for step in bar:
        rng = np.random.default_rng([seed, step])
        torch.manual_seed(seed * 1_000_003 + step)
        idx = rng.choice(len(samples), batch_size, p=probs)
        feats, valid, words, word_valid = make_batch(cache, samples, idx, word_index)
        targets = fixed if encoding is None else encoding()
        if step < warmup * steps:
            loss = cooccurrence_mse(mlp(feats), valid, targets, words, word_valid)
        else:
            loss, _ = matched_mse(mlp(feats), valid, targets, words, word_valid)
        total = loss if encoding is None else loss + UNIFORMITY_WEIGHT * uniformity_loss(targets)
        opt.zero_grad()
        total.backward()
        opt.step()
        history.append(float(loss.detach()))
        bar.set_postfix(mse=f"{history[-1]:.4f}")
        if (step + 1) % checkpoint_every == 0 or step + 1 == steps:
            tg = fixed if encoding is None else encoding().detach()
            payload = {"model": mlp.state_dict(), "optimizer": opt.state_dict(),
                       "step": step + 1, "config": config, "classes": classes,
                       "targets": tg.clone(), "history": history}
            if encoding is not None:
                payload["encoding"] = encoding.state_dict()
            checkpoint.save(out / f"{CHECKPOINT}.pt", payload)
    tail = history[-100:]
    return {"steps": steps, "resumed_from": start, "samples": len(samples),
            "proposals_in_cache": int(cache["offsets"][-1]),
            "final_mse": float(np.mean(tail)) if tail else None,
            "seconds": round(time.time() - t0, 1), "checkpoint": str(out / f"{CHECKPOINT}.pt")}


# --------------------------------------------------------------------------------------
# Inference
# --------------------------------------------------------------------------------------

class ConceptModel:
    """A trained concept learner: ``classes`` (catalog names), ``probabilities``, ``ground``."""

    def __init__(self, mlp: ProjectionMLP, targets: torch.Tensor, classes: list[str],
                 config: dict | None = None, temperature: float = TEMPERATURE):
        if targets.shape[0] != len(classes):
            raise ValueError(f"targets has {targets.shape[0]} rows for {len(classes)} classes")
        self.mlp = mlp.eval()
        self.targets = targets.float()
        self.classes = list(classes)
        self.config = dict(config or {})
        self.temperature = float(temperature)

    @classmethod
    def load(cls, run_dir) -> "ConceptModel":
        ck = checkpoint.load(Path(run_dir) / f"{CHECKPOINT}.pt")
        targets = ck["targets"]
        mlp = ProjectionMLP(FEATURE_DIM, 1024, targets.shape[1])
        mlp.load_state_dict(ck["model"])
        cfg = ck.get("config", {})
        return cls(mlp, targets, list(ck["classes"]), cfg, cfg.get("temperature", TEMPERATURE))

    @torch.no_grad()
    def distances(self, features) -> np.ndarray:
        """Euclidean distances [N, C] from projected features [N, 1024] to each concept."""
        x = torch.as_tensor(np.asarray(features, np.float32))
        if x.ndim != 2 or x.shape[1] != FEATURE_DIM:
            raise ValueError(f"features: expected [N, {FEATURE_DIM}], got {tuple(x.shape)}")
        if len(x) == 0:
            return np.zeros((0, len(self.classes)), np.float32)
        return torch.cdist(self.mlp(x), self.targets).numpy()

    def probabilities(self, features) -> np.ndarray:
        """float32 [N, C]: softmax over classes of ``temperature / distance``."""
        d = torch.from_numpy(self.distances(features)).clamp_min(1e-6)
        return torch.softmax(self.temperature / d, dim=1).numpy().astype(np.float32)

    def ground(self, proposals) -> tuple[np.ndarray, np.ndarray]:
        """(class index int64 [N] into ``classes``, its probability float32 [N])."""
        p = self.probabilities(proposals.features)
        idx = p.argmax(1) if len(p) else np.zeros(0, np.int64)
        return idx.astype(np.int64), p[np.arange(len(p)), idx].astype(np.float32)
