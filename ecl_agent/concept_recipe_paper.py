"""The paper's concept recipe (ECL Sec. 3.2): object words grounded in proposals by
Hungarian matching; ``ecl train concepts`` (``--recipe paper``, its default) and the
agent ``ecl-paper-recipe``.

Supervision is the demonstrations' subgoal programs only: a frame near the end of a
subgoal ``PutObject(Apple, Fridge)`` is paired with the words {apple, fridge}; no object
class of any pixel or proposal is read. Training samples are mined as the paper does:

* the ``BEFORE`` = 4 frames before and ``AFTER`` = 2 frames after each subgoal
  completes (completion frame ``c`` = the observation after the subgoal's last action;
  frames ``c-4 .. c+1``), with the classes in ``plan.high_pddl[i].discrete_action.args``;
* frames while an object is held (from the completion of its ``PickupObject`` until the
  ``PutObject`` that releases it), with its word, every ``HELD_STRIDE``-th frame.

Each feature of the proposal network's proposals (1024-d, :mod:`ecl_agent.proposals`)
is projected by the :class:`~ecl_agent.concept_model.ProjectionMLP` into the
word-embedding space (:func:`ecl_agent.concept_space.word_targets`); the proposals (k)
and the frame's words (l) are paired by Hungarian matching on the squared distance
(:func:`ecl_agent.matching.match_costs`, re-solved at every step as the MLP learns), and
the MSE of matched pairs is minimised. Added to the paper's recipe (same supervision):
class-balanced sampling of frames (inverse word frequency), LayerNorm on the input
features, dropout, and calibration of the probabilities on held-out trajectories
(:func:`ecl_agent.concept_space.fit_scale`). Every setting is a field of
:class:`PaperConfig`.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from ecl_agent import checkpoint, configs
from ecl_agent.concept_model import CHECKPOINT, FEATURE_DIM, HIDDEN_DIM, TEMPERATURE, \
    ProjectionMLP
from ecl_agent.concept_space import INIT_SCALE, LANGUAGE_MODEL, calibration, holdout_split, \
    sq_distances, word_targets
from ecl_agent.concept_words import vocabulary
from ecl_agent.configs import setting
from ecl_agent.matching import match_costs
from ecl_agent.proposals import descriptor_identity

RECIPE = "paper"
BEFORE, AFTER, HELD_STRIDE = 4, 2, 3
FEATURE_MODE = "predicted"   # the proposal network's proposals (the cache key names it)
# what checkpoints of removed options stored (they are refused, not resumed)
REMOVED_OPTIONS = {"variant": "words", "proposals": FEATURE_MODE, "objective": "mse",
                   "warmup": 0.0, "prior": 0.0, "negatives": 0.0, "curriculum": 0.0,
                   "anchored": False, "unit_output": False}


@dataclass(frozen=True)
class PaperConfig:
    """The paper recipe's settings (each default stated once: the CLI's flags are built
    from these fields)."""

    steps: int = setting(1500, "optimisation steps (raising it on a finished run trains "
                               "further)")
    batch_size: int = setting(32, "frames per step")
    lr: float = setting(5e-4, "AdamW learning rate")
    holdout: float = setting(0.1, "fraction of trajectories held out to calibrate the "
                                  "probabilities")
    seed: int = setting(0, "random seed (initialisation, batches, dropout)")
    language_model: str = setting(LANGUAGE_MODEL, "encoder of the word embeddings "
                                                  "(e.g. bert-base-uncased)")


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


def extract_features(samples: list[dict], proposal_model, progress: bool = True) -> dict:
    """Features of the proposal network's proposals in every sample frame: ``features``
    float16 [P, 1024] (all proposals concatenated), ``offsets`` int64 [S + 1] (sample s
    owns rows offsets[s]:offsets[s+1])."""
    from ecl_sim import dataset as ds
    feats, offsets = [], [0]
    for s in tqdm(samples, desc=f"features ({FEATURE_MODE})", disable=not progress):
        p = proposal_model(ds.load_frame(s["traj_dir"], s["frame"])["rgb"])
        feats.append(torch.from_numpy(p.features).half())
        offsets.append(offsets[-1] + len(p))
    return {"features": torch.cat(feats) if feats else torch.zeros(0, FEATURE_DIM).half(),
            "offsets": torch.tensor(offsets, dtype=torch.long)}


def cached_features(samples, proposals_dir, progress: bool = True, encoder_dir=None) -> dict:
    """:func:`extract_features`, cached under ``proposals_dir/feature_cache/`` keyed by the
    samples and the proposal checkpoint (and the object encoder's, when ``encoder_dir``
    gives the features; shared by every concept run)."""
    from ecl_agent.proposals import ProposalModel, checkpoint_key
    key = hashlib.sha256(json.dumps([FEATURE_MODE, *checkpoint_key(proposals_dir, encoder_dir),
                                     [(s["traj_dir"], s["frame"]) for s in samples]])
                         .encode()).hexdigest()[:16]
    path = Path(proposals_dir) / "feature_cache" / f"{FEATURE_MODE}_{key}.pt"
    if path.exists():
        return checkpoint.load(path)["model"]
    cache = extract_features(samples, ProposalModel.load(proposals_dir, encoder_dir), progress)
    checkpoint.save(path, {"model": cache})
    return cache


# --------------------------------------------------------------------------------------
# Batches and the matched loss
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


def word_costs(d2: torch.Tensor, words: torch.Tensor) -> torch.Tensor:
    """Matching cost [B, K, L]: the squared distance of proposal k to word l's vector."""
    return torch.gather(d2, 2, words.unsqueeze(1).expand(-1, d2.shape[1], -1))


def matched_rows(d2, valid, words, word_valid) -> tuple[torch.Tensor, ...]:
    """(batch, proposal, word slot) indices of the Hungarian-matched pairs of a batch."""
    pairs = match_costs(word_costs(d2.detach(), words), valid, word_valid)
    bi = torch.cat([torch.full((len(r),), b, dtype=torch.long) for b, (r, _) in enumerate(pairs)])
    ri = torch.cat([torch.from_numpy(r) for r, _ in pairs])
    ci = torch.cat([torch.from_numpy(c) for _, c in pairs])
    return bi, ri, ci


def matched_loss(pred, valid, targets, words, word_valid) -> torch.Tensor:
    """The paper's loss of one batch: Hungarian-match proposals to the frame's words,
    then the MSE between matched projections and their words' vectors."""
    with torch.no_grad():
        d2 = sq_distances(pred, targets)
    bi, ri, ci = matched_rows(d2, valid, words, word_valid)
    if len(bi) == 0:
        return pred.sum() * 0.0
    return F.mse_loss(pred[bi, ri], targets[words[bi, ci]])


@torch.no_grad()
def matched_pairs(mlp, targets, cache, samples, word_index,
                  batch_size: int = 64) -> tuple[torch.Tensor, torch.Tensor]:
    """Distances [N, C] and word labels [N] of the Hungarian-matched (proposal, word)
    pairs of ``samples`` under the trained model (weak supervision only: the word)."""
    mlp.eval()
    d2s, labels = [], []
    for i in range(0, len(samples), batch_size):
        idx = list(range(i, min(i + batch_size, len(samples))))
        feats, valid, words, word_valid = make_batch(cache, samples, idx, word_index)
        d2 = sq_distances(project_valid(mlp, feats, valid), targets)
        for b, (r, c) in enumerate(match_costs(word_costs(d2, words), valid, word_valid)):
            d2s.append(d2[b, r])
            labels.append(words[b, c])
    if not d2s:
        return torch.zeros(0, len(targets)), torch.zeros(0, dtype=torch.long)
    return torch.cat(d2s), torch.cat(labels)


# --------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------

def stored_config(ckpt: dict) -> PaperConfig:
    """The :class:`PaperConfig` a checkpoint was trained with (``recipe_config``; older
    checkpoints: read from the flat ``config``)."""
    cfg = ckpt.get("config", {})
    if "recipe_config" in cfg:
        return configs.from_dict(PaperConfig, cfg["recipe_config"])
    old = {k: cfg[k] for k in asdict(PaperConfig()) if k in cfg}
    return configs.from_dict(PaperConfig, old)


def check_resumable(prev: dict, config: PaperConfig, descriptor: dict, path: Path) -> None:
    """Refuse to continue a checkpoint of another recipe, other settings (``steps`` may
    grow) or other proposal features."""
    pc = prev.get("config", {})
    if pc.get("recipe", RECIPE) != RECIPE:           # older paper checkpoints name none
        raise ValueError(f"{path}: not a checkpoint of the paper recipe (recipe "
                         f"{pc['recipe']!r}); train into a new --out")
    configs.refuse_removed(path, pc, REMOVED_OPTIONS)
    configs.refuse_changes(path, stored_config(prev), config, ignore=("steps",))
    before = pc.get("descriptor") or {"kind": "pooled"}
    if before != descriptor:
        raise ValueError(f"{path}: trained on {before['kind']} features, cannot resume it "
                         f"on {descriptor['kind']} ones")


def run_facts(config: PaperConfig, data, split, proposals_dir, descriptor, train_s, held_s,
              dim: int) -> dict:
    """The checkpoint's ``config``: the settings plus what inference and reports read."""
    word_counts: dict[str, int] = {}
    for s in train_s:
        for w in s["words"]:
            word_counts[w] = word_counts.get(w, 0) + 1
    return {"recipe": RECIPE, "recipe_config": asdict(config), **asdict(config),
            "variant": "words", "proposals": FEATURE_MODE, "objective": "mse",
            "temperature": TEMPERATURE, "data": str(data), "split": split,
            "proposals_dir": str(proposals_dir), "samples": len(train_s), "dim": dim,
            "descriptor": descriptor, "unit_output": False, "holdout_samples": len(held_s),
            "word_counts": word_counts,
            "mining": {"before": BEFORE, "after": AFTER, "held_stride": HELD_STRIDE}}


def _save(out: Path, mlp, opt, targets, facts, classes, history, log_scale, step_done: int,
          cal: dict) -> None:
    mlp.eval()
    payload = {"model": mlp.state_dict(), "optimizer": opt.state_dict(), "step": step_done,
               "config": dict(facts, train_scale=INIT_SCALE, calibration=cal),
               "classes": classes, "targets": targets.clone(), "history": history,
               "log_scale": log_scale.clone()}
    checkpoint.save(out / f"{CHECKPOINT}.pt", payload)
    mlp.train()


def _train_steps(mlp, opt, targets, train_c, train_s, word_index, config: PaperConfig,
                 start: int, history: list, progress: bool, on_checkpoint) -> None:
    """Steps ``start .. config.steps``: batch ``s`` from an RNG seeded by ``(seed, s)``."""
    probs = sample_weights(train_s)
    seed = config.seed
    mlp.train()
    bar = tqdm(range(start, config.steps), desc="concepts (paper)", disable=not progress,
               initial=start, total=config.steps)
    for step in bar:
        rng = np.random.default_rng([seed, step])
        torch.manual_seed(seed * 1_000_003 + step)
        idx = rng.choice(len(train_s), config.batch_size, p=probs)
        feats, valid, words, word_valid = make_batch(train_c, train_s, idx, word_index)
        loss = matched_loss(project_valid(mlp, feats, valid), valid, targets, words,
                            word_valid)
        opt.zero_grad()
        loss.backward()
        opt.step()
        history.append(float(loss.detach()))
        bar.set_postfix(loss=f"{history[-1]:.4f}")
        on_checkpoint(step + 1)


def _split_samples(samples, cache, holdout: float, seed: int):
    pos = {id(s): i for i, s in enumerate(samples)}
    train_s, held_s = holdout_split(samples, holdout, seed)
    if not train_s:
        train_s, held_s = samples, []
    return (train_s, held_s, subset_cache(cache, [pos[id(s)] for s in train_s]),
            subset_cache(cache, [pos[id(s)] for s in held_s]))


def train_concepts(data, out, config: PaperConfig = PaperConfig(), *, proposals_dir,
                   encoder_dir=None, progress: bool = True, checkpoint_every: int = 250,
                   split: str = "train", samples: list | None = None,
                   cache: dict | None = None) -> dict:
    """Train (or resume) the concept learner with the paper's recipe; writes
    ``out/concepts.pt`` (:class:`~ecl_agent.concept_model.ConceptModel` loads it).

    ``proposals_dir``: the proposal network whose proposals are matched; with
    ``encoder_dir``, that object encoder's embedding is added to their features (the
    checkpoint's ``descriptor`` names it, and inference must use the same).
    ``samples`` / ``cache``: mined samples and their features, when given (tests).
    Deterministic given ``config.seed``; a rerun into ``out`` continues the checkpoint
    there (up to ``config.steps``) and refuses one trained with other settings.
    Returns a summary: steps, final loss, samples, calibration, seconds.
    """
    out = Path(out)
    classes = vocabulary()
    word_index = {c: i for i, c in enumerate(classes)}
    samples = samples if samples is not None else collect_samples(data, split, classes)
    if cache is None:
        cache = cached_features(samples, proposals_dir, progress, encoder_dir)
    train_s, held_s, train_c, held_c = _split_samples(samples, cache, config.holdout,
                                                      config.seed)
    torch.manual_seed(config.seed)
    targets = word_targets(classes, config.language_model)
    mlp = ProjectionMLP(cache["features"].shape[1], HIDDEN_DIM, targets.shape[1])
    log_scale = torch.tensor(float(np.log(INIT_SCALE)))
    opt = torch.optim.AdamW(mlp.parameters(), lr=config.lr, weight_decay=1e-4)
    descriptor = descriptor_identity(encoder_dir)
    facts = run_facts(config, data, split, proposals_dir, descriptor, train_s, held_s,
                      targets.shape[1])
    start, history = 0, []
    prev = checkpoint.latest(out, CHECKPOINT)
    if prev is not None:
        check_resumable(prev, config, descriptor, out / f"{CHECKPOINT}.pt")
        mlp.load_state_dict(prev["model"])
        opt.load_state_dict(prev["optimizer"])
        start, history = int(prev["step"]), list(prev.get("history", []))
    cal: dict = {}

    def on_checkpoint(step_done: int) -> None:
        nonlocal cal
        if step_done % checkpoint_every and step_done != config.steps:
            return
        if step_done == config.steps and held_s:
            cal = calibration(*matched_pairs(mlp, targets, held_c, held_s, word_index))
        _save(out, mlp, opt, targets, facts, classes, history, log_scale, step_done, cal)

    t0 = time.time()
    _train_steps(mlp, opt, targets, train_c, train_s, word_index, config, start, history,
                 progress, on_checkpoint)
    if start >= config.steps and prev is not None:
        cal = prev.get("config", {}).get("calibration", {})
    tail = history[-100:]
    return {"recipe": RECIPE, "steps": config.steps, "resumed_from": start,
            "samples": len(train_s), "holdout_samples": len(held_s),
            "proposals_in_cache": int(cache["offsets"][-1]),
            "final_loss": float(np.mean(tail)) if tail else None, "calibration": cal,
            "seconds": round(time.time() - t0, 1), "checkpoint": str(out / f"{CHECKPOINT}.pt")}
