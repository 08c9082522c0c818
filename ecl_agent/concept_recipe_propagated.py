"""The shipped concept recipe (``ecl train concepts --recipe propagated``, what ``ecl
train all`` trains): cross-entropy on interaction anchors carried along instance ids,
then one round of self-training.

* **rows**: every view (ground-truth instance mask, area >= ``min_area``) of every
  instance of the training demonstrations (:mod:`ecl_agent.concept_instances`);
* **labels**: views of an instance anchored by an interaction mask take its program
  word (:mod:`ecl_agent.concept_propagation`, the tracker);
* **association** ``geometric`` (the ablation without privileged tracking): the rows
  are the predicted proposals instead, and the views are linked into tracks by their
  3-D points from predicted depth and odometry (:mod:`ecl_agent.concept_tracks`); the
  rest of the recipe is the same;
* **loss**: cross-entropy over concepts of ``-s d^2`` to the word vectors (``s``
  learned), rows drawn with probability ``count(word) ** -balance / views(instance)``
  (class balance, and no dominance by long-watched instances); one-cycle schedule;
* **self-training**: ``self_train`` rounds of ``self_train_steps`` more steps, each
  adding pseudo-words for un-anchored instances (:func:`~ecl_agent.concept_propagation.
  pseudo_labels`); receptacles opened without a program word take the most probable of
  the words the programs open;
* **calibration**: whole scenes (``holdout``) are kept out; the probability scale is
  fitted on their propagated pairs (:func:`ecl_agent.concept_space.fit_scale`).

Every setting is a field of :class:`PropagatedConfig`. The checkpoint is the one
:class:`~ecl_agent.concept_model.ConceptModel` loads. A run is deterministic given the
seed and resumable: a stopped run continues from its last checkpoint to the result of
one never stopped.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm import tqdm

from ecl_agent import checkpoint, configs
from ecl_agent import concept_propagation as cp
from ecl_agent.concept_instances import cached_instances
from ecl_agent.concept_tracks import cached_tracks
from ecl_agent.concept_model import CHECKPOINT, FEATURE_DIM, HIDDEN_DIM, TEMPERATURE, \
    ProjectionMLP
from ecl_agent.concept_space import INIT_SCALE, LANGUAGE_MODEL, calibration, fit_scale, \
    sq_distances, trajectory_holdout, word_targets
from ecl_agent.concept_words import vocabulary
from ecl_agent.configs import setting
from ecl_agent.proposals import descriptor_identity
from ecl_agent.schedules import one_cycle

RECIPE = "propagated"
ASSOCIATIONS = ("instance_id", "geometric")
# what checkpoints of removed options stored (they are refused, not resumed)
REMOVED_OPTIONS = {"variant": "words", "share_scenes": False, "openings": True,
                   "holdout_scenes": True}


@dataclass(frozen=True)
class PropagatedConfig:
    """The propagated recipe's settings (each default stated once: the CLI's flags are
    built from these fields)."""

    steps: int = setting(500, "optimisation steps before self-training")
    batch_size: int = setting(128, "rows (instance views) per step")
    lr: float = setting(5e-4, "peak AdamW learning rate (one-cycle schedule)")
    holdout: float = setting(0.1, "fraction of scenes held out to calibrate the "
                                  "probabilities")
    stride: int = setting(1, "every n-th frame of each demonstration is used")
    min_area: float = setting(0.002, "smallest view trained on, image fraction")
    balance: float = setting(0.5, "class balance: rows drawn with weight "
                                  "count(word)**-balance")
    self_train: int = setting(1, "self-training rounds on un-anchored instances")
    self_train_steps: int = setting(500, "steps per self-training round")
    self_train_threshold: float = setting(0.9, "mean probability over an instance's views "
                                               "for a pseudo-word")
    seed: int = setting(0, "random seed (initialisation, batches, dropout)")
    association: str = setting("instance_id", "how the views of one object are linked "
                               "across frames: instance_id (ground-truth masks along the "
                               "simulator's instance ids, a perfect tracker) or geometric "
                               "(predicted proposals linked by their 3-D points from "
                               "predicted depth and odometry; no ids, no ground-truth masks)")
    language_model: str = setting(LANGUAGE_MODEL, "encoder of the word embeddings "
                                                  "(e.g. bert-base-uncased)")

    def __post_init__(self):
        for name in ("steps", "batch_size", "stride", "self_train_steps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: expected >= 1, got {getattr(self, name)}")
        if self.self_train < 0:
            raise ValueError(f"self_train: expected >= 0, got {self.self_train}")
        if self.association not in ASSOCIATIONS:
            raise ValueError(f"association: expected one of {', '.join(ASSOCIATIONS)}, "
                             f"got {self.association!r}")
        if not 0 <= self.holdout < 1:
            raise ValueError(f"holdout: expected in [0, 1), got {self.holdout}")

    @property
    def total_steps(self) -> int:
        return self.steps + self.self_train * self.self_train_steps


@dataclass
class Demonstrations:
    """What the recipe reads from the training split: the instance-view rows
    (:func:`~ecl_agent.concept_instances.extract_instances`), the tracker's anchors
    (trajectory index -> {instance id: word}), each trajectory's scene, the instances
    opened in it, and the words the programs open."""

    cache: dict
    anchors: dict
    scenes: list
    opened: dict
    openable: list


@dataclass
class Rows:
    """The labelled rows: ``labels`` long [N] (-1 = none), bool masks ``held`` (scenes
    kept for calibration), ``opened`` (opened instances without a word), ``big``
    (views large enough to train on), the concepts that have words (``allowed``)."""

    labels: torch.Tensor
    held: torch.Tensor
    opened: torch.Tensor
    big: torch.Tensor
    allowed: torch.Tensor
    word_counts: dict
    anchored_instances: int


def read_demonstrations(data, split: str, config: PropagatedConfig, proposals_dir,
                        encoder_dir=None, depth_dir=None, progress: bool = True
                        ) -> Demonstrations:
    """The :class:`Demonstrations` of ``data/split`` (features cached beside the
    proposal network), linked by the config's ``association``."""
    if config.association == "geometric":
        return tracked_demonstrations(data, split, config, proposals_dir, encoder_dir,
                                      depth_dir, progress)
    cache = cached_instances(data, split, proposals_dir, config.stride, progress,
                             depth_dir=depth_dir, encoder_dir=encoder_dir)
    dirs = list(cache["dirs"])
    anchors = {t: cp.anchor_instances(d) for t, d in
               enumerate(tqdm(dirs, desc="anchor instances", disable=not progress))}
    return Demonstrations(cache, anchors, [cp.scene_of(d) for d in dirs],
                          {t: cp.opened_instances(d) for t, d in enumerate(dirs)},
                          cp.openable_words(data, split, vocabulary()))


def tracked_demonstrations(data, split: str, config: PropagatedConfig, proposals_dir,
                           encoder_dir, depth_dir, progress: bool) -> Demonstrations:
    """The :class:`Demonstrations` of the geometric tracker (:mod:`ecl_agent.
    concept_tracks`): predicted proposals, tracks for instances."""
    cache = cached_tracks(data, split, proposals_dir, depth_dir, config.stride, progress,
                          encoder_dir=encoder_dir)
    dirs = list(cache["dirs"])
    return Demonstrations(cache, dict(cache["anchors"]), [cp.scene_of(d) for d in dirs],
                          dict(cache["opened"]), cp.openable_words(data, split, vocabulary()))


def label_rows(demos: Demonstrations, config: PropagatedConfig, classes: list[str]) -> Rows:
    """Propagated labels of every row, the scene hold-out and the trainable views."""
    cache, anchors = demos.cache, demos.anchors
    word_index = {c: i for i, c in enumerate(classes)}
    held_t = trajectory_holdout(list(cache["dirs"]), config.holdout, config.seed,
                                groups=list(demos.scenes))
    labels = cp.propagate_labels(cache, anchors, word_index)
    held = torch.tensor([t in held_t for t in cache["traj"].tolist()], dtype=torch.bool) \
        if len(held_t) else torch.zeros(len(labels), dtype=torch.bool)
    open_map = {t: {i: "?" for i in ids} for t, ids in demos.opened.items()}
    opened = (cp.propagate_labels(cache, open_map, {"?": 0}) >= 0) & (labels < 0)
    word_counts: dict[str, int] = {}
    for t, inst in anchors.items():
        if t in held_t:
            continue
        for w in inst.values():
            word_counts[w] = word_counts.get(w, 0) + 1
    allowed = torch.tensor([c in word_counts for c in classes], dtype=torch.bool)
    anchored = int(sum(len(v) for t, v in anchors.items() if t not in held_t))
    return Rows(labels, held, opened, cache["area"] >= config.min_area, allowed,
                word_counts, anchored)


def draw_probs(labels: torch.Tensor, rows: Rows, cache: dict, balance: float,
               n_classes: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(float64 [N] probability of drawing each row, bool [N] the rows drawn from):
    labelled, large, not held out; weight ``count(word) ** -balance / views``."""
    drawn = (labels >= 0) & rows.big & ~rows.held
    p = torch.zeros(len(labels), dtype=torch.float64)
    if not drawn.any():
        return p, drawn
    cls_n = torch.bincount(labels[drawn], minlength=n_classes).double()
    key = cache["traj"] * 100_000 + cache["instance"]
    _, inv = torch.unique(key[drawn], return_inverse=True)
    views = torch.bincount(inv).double()[inv]
    p[drawn] = cls_n[labels[drawn]].pow(-balance) / views
    return p / p.sum(), drawn


@dataclass
class Learner:
    """The projection, the concept vectors, the logit scale and their optimiser."""

    mlp: ProjectionMLP
    targets: torch.Tensor
    log_scale: nn.Parameter
    opt: torch.optim.Optimizer
    sched: object


def build_learner(config: PropagatedConfig, classes: list[str]) -> Learner:
    torch.manual_seed(config.seed)
    targets = word_targets(classes, config.language_model)
    mlp = ProjectionMLP(FEATURE_DIM, HIDDEN_DIM, targets.shape[1])
    log_scale = nn.Parameter(torch.tensor(float(np.log(INIT_SCALE))))
    opt = torch.optim.AdamW(list(mlp.parameters()) + [log_scale], lr=config.lr,
                            weight_decay=1e-4)
    sched = one_cycle(opt, config.lr, config.total_steps, pct_start=0.05)
    return Learner(mlp, targets, log_scale, opt, sched)


@torch.no_grad()
def _project_all(mlp, feats: torch.Tensor, chunk: int = 4096) -> torch.Tensor:
    mlp.eval()
    out = torch.cat([mlp(feats[i:i + chunk].float()) for i in range(0, len(feats), chunk)]) \
        if len(feats) else torch.zeros(0, mlp.net[-1].out_features)
    mlp.train()
    return out


def pseudo_words(learner: Learner, cache: dict, rows: Rows, config: PropagatedConfig,
                 openable: torch.Tensor) -> tuple[torch.Tensor, float]:
    """(long [N] pseudo-words of un-anchored training rows, -1 = none; the scale used).
    Confidences use the scale fitted on the held-out scenes (the training scale is
    over-confident); opened receptacles without a word take the most probable openable
    word whatever the confidence."""
    d2 = sq_distances(_project_all(learner.mlp, cache["features"]), learner.targets.detach())
    labels, hr = rows.labels, (rows.labels >= 0) & rows.held & rows.big
    scale = (fit_scale(d2[hr], labels[hr], "sq")["scale"] if hr.any()
             else float(learner.log_scale.detach().exp()))
    pl = cp.pseudo_labels(d2, cache, (labels < 0) & ~rows.held & rows.big & ~rows.opened,
                          scale, rows.allowed, config.self_train_threshold)
    if rows.opened.any():
        po = cp.pseudo_labels(d2, cache, rows.opened & ~rows.held & rows.big, scale,
                              openable & rows.allowed, threshold=0.0, min_views=1)
        pl = torch.where(po >= 0, po, pl)
    return pl, scale


def train_step(learner: Learner, feats: torch.Tensor, labels: torch.Tensor) -> float:
    """One optimisation step on rows ``feats`` [B, 1024] with words ``labels``."""
    logits = -learner.log_scale.exp() * sq_distances(learner.mlp(feats.float()),
                                                     learner.targets)
    loss = F.cross_entropy(logits, labels)
    learner.opt.zero_grad()
    loss.backward()
    learner.opt.step()
    learner.sched.step()
    return float(loss.detach())


def stored_config(ckpt: dict) -> PropagatedConfig:
    """The :class:`PropagatedConfig` a checkpoint was trained with (``recipe_config``;
    older checkpoints: read from the flat ``config``, where ``steps`` was the total)."""
    pc = ckpt.get("config", {})
    if "recipe_config" in pc:
        return configs.from_dict(PropagatedConfig, pc["recipe_config"])
    old = {k: pc[k] for k in asdict(PropagatedConfig()) if k in pc and k != "steps"}
    if "base_steps" in pc:
        old["steps"] = pc["base_steps"]
    return configs.from_dict(PropagatedConfig, old)


def check_previous(prev: dict, config: PropagatedConfig, inputs: dict, path: Path) -> None:
    """Refuse a checkpoint of another recipe, a removed option, other settings or other
    inputs (``inputs``: ``metric_cues``, ``descriptor``)."""
    pc = prev.get("config", {})
    if pc.get("recipe") != RECIPE:
        raise ValueError(f"{path}: not a checkpoint of the propagated recipe "
                         f"(recipe {pc.get('recipe', 'paper')!r}); train into a new --out")
    configs.refuse_removed(path, pc, REMOVED_OPTIONS)
    configs.refuse_changes(path, stored_config(prev), config)
    before = {"metric_cues": bool(pc.get("metric_cues")),
              "descriptor": pc.get("descriptor") or {"kind": "pooled"}}
    if before != inputs:
        raise ValueError(f"{path}: trained on other features ({before}, now {inputs}); "
                         "train into a new --out")


def finished_summary(prev: dict, config: PropagatedConfig, out: Path) -> dict:
    pc = prev.get("config", {})
    return {"recipe": RECIPE, "steps": config.total_steps, "resumed_from": config.total_steps,
            "pairs": pc.get("pairs"), "calibration": pc.get("calibration", {}),
            "self_train_rounds": pc.get("self_train_rounds", []),
            "checkpoint": str(out / f"{CHECKPOINT}.pt"), "seconds": 0.0}


def run_facts(config: PropagatedConfig, data, split: str, proposals_dir, depth_dir,
              inputs: dict, rows: Rows, pairs: int, dim: int) -> dict:
    """The checkpoint's ``config``: the settings plus what inference and reports read."""
    c = asdict(config)
    return {"recipe": RECIPE, "recipe_config": c, **c, "steps": config.total_steps,
            "base_steps": config.steps, "variant": "words",
            "proposals": "predicted" if config.association == "geometric" else "oracle",
            "objective": "ce", "temperature": TEMPERATURE, "data": str(data), "split": split,
            "proposals_dir": str(proposals_dir), "openings": True, "share_scenes": False,
            "holdout_scenes": True, **inputs,
            "depth_dir": None if depth_dir is None else str(depth_dir),
            "word_counts": rows.word_counts, "dim": dim,
            "anchored_instances": rows.anchored_instances, "pairs": pairs}


def _save(out: Path, learner: Learner, step: int, facts: dict, classes, history, cal: dict,
          rounds, resume: dict | None = None) -> None:
    mlp = learner.mlp
    mlp.eval()
    cfg = dict(facts, train_scale=float(learner.log_scale.detach().exp()), calibration=cal,
               self_train_rounds=rounds)
    payload = {"model": mlp.state_dict(), "optimizer": learner.opt.state_dict(),
               "step": step, "config": cfg, "classes": classes,
               "targets": learner.targets.clone(), "history": history,
               "log_scale": learner.log_scale.detach().clone()}
    if resume is not None:  # mid-run: what a rerun needs to continue exactly
        payload["resume"] = resume
    checkpoint.save(Path(out) / f"{CHECKPOINT}.pt", payload)
    mlp.train()


@dataclass
class Sampler:
    """Which rows are drawn: the current (pseudo-)labels, their draw probabilities, the
    batch RNG and the self-training rounds so far."""

    labels: torch.Tensor
    probs: torch.Tensor
    drawn: torch.Tensor
    rng: np.random.Generator
    rounds: list


def new_sampler(rows: Rows, cache: dict, config: PropagatedConfig, n_classes: int) -> Sampler:
    labels = rows.labels.clone()
    probs, drawn = draw_probs(labels, rows, cache, config.balance, n_classes)
    if not drawn.any():
        raise ValueError("no propagated (proposal, word) pairs: no interaction mask matched "
                         "an instance")
    return Sampler(labels, probs, drawn, np.random.default_rng(config.seed), [])


def resume_from(prev: dict, learner: Learner, sampler: Sampler, rows: Rows, cache: dict,
                config: PropagatedConfig, n_classes: int) -> tuple[int, list]:
    """Restore a mid-run checkpoint (weights, optimiser, schedule, sampler); returns
    (the step reached, the loss history)."""
    learner.mlp.load_state_dict(prev["model"])
    learner.opt.load_state_dict(prev["optimizer"])
    with torch.no_grad():
        learner.log_scale.copy_(prev["log_scale"])
    state = prev["resume"]
    learner.sched.load_state_dict(state["scheduler"])
    sampler.rng.bit_generator.state = state["rng"]
    if "torch_rng" in state:     # dropout's generator (mid-run checkpoints since the config)
        torch.set_rng_state(state["torch_rng"])
    sampler.labels, sampler.rounds = state["labels"].clone(), list(state["rounds"])
    sampler.probs, sampler.drawn = draw_probs(sampler.labels, rows, cache, config.balance,
                                              n_classes)
    return int(prev["step"]), list(prev.get("history", []))


def self_train_round(step: int, learner: Learner, sampler: Sampler, rows: Rows, cache: dict,
                     config: PropagatedConfig, openable: torch.Tensor) -> None:
    """Add pseudo-words to the un-anchored rows and redraw the sampler from them."""
    pl, scale = pseudo_words(learner, cache, rows, config, openable)
    sampler.labels = torch.where(rows.labels >= 0, rows.labels, pl)
    sampler.probs, sampler.drawn = draw_probs(sampler.labels, rows, cache, config.balance,
                                              len(rows.allowed))
    sampler.rounds.append({"step": step, "scale": scale, "pseudo_rows": int((pl >= 0).sum()),
                           "pairs": int(sampler.drawn.sum())})


def _train_loop(out: Path, learner: Learner, sampler: Sampler, rows: Rows, demos, config,
                facts: dict, classes, start: int, history: list, progress: bool,
                checkpoint_every: int) -> None:
    openable = torch.tensor([c in set(demos.openable) for c in classes])
    feats, total = demos.cache["features"], config.total_steps
    bar = tqdm(range(start, total), initial=start, total=total,
               desc="concepts (propagated)", disable=not progress)
    learner.mlp.train()
    for step in bar:
        if step >= config.steps and (step - config.steps) % config.self_train_steps == 0:
            self_train_round(step, learner, sampler, rows, demos.cache, config, openable)
        idx = torch.from_numpy(sampler.rng.choice(len(sampler.labels), config.batch_size,
                                                  p=sampler.probs.numpy()))
        history.append(train_step(learner, feats[idx], sampler.labels[idx]))
        bar.set_postfix(loss=f"{history[-1]:.4f}")
        if (step + 1) % checkpoint_every == 0 and step + 1 < total:
            _save(out, learner, step + 1, facts, classes, history, {}, sampler.rounds,
                  resume={"scheduler": learner.sched.state_dict(),
                          "rng": sampler.rng.bit_generator.state, "labels": sampler.labels,
                          "rounds": sampler.rounds, "torch_rng": torch.get_rng_state()})


def held_out_calibration(learner: Learner, cache: dict, rows: Rows) -> tuple[dict, int]:
    """(the calibration fitted on the held-out scenes' propagated pairs, their count)."""
    hr = (rows.labels >= 0) & rows.held & rows.big
    if not hr.any():
        return {}, 0
    d2 = sq_distances(_project_all(learner.mlp, cache["features"][hr]),
                      learner.targets.detach())
    return calibration(d2, rows.labels[hr]), int(hr.sum())


def train_propagated(data, out, config: PropagatedConfig = PropagatedConfig(), *,
                     proposals_dir, encoder_dir=None, depth_dir=None, progress: bool = True,
                     split: str = "train", demonstrations: Demonstrations | None = None,
                     checkpoint_every: int = 500) -> dict:
    """Train the concept learner with the propagated recipe (module docstring); writes
    ``out/concepts.pt``.

    ``proposals_dir``: the proposal network whose features describe the instance views;
    ``encoder_dir``: that object encoder's embedding is added to them
    (``config["descriptor"]`` names it); ``depth_dir``: a trained depth run whose
    predicted depth gives the metric cues (``config["metric_cues"]``); inference must
    use the same. ``demonstrations``: the inputs, when given (tests). A finished run of
    the same settings in ``out`` is left as is (its summary is returned); a stopped one
    continues; one of other settings is refused.
    """
    out, path = Path(out), Path(out) / f"{CHECKPOINT}.pt"
    classes = vocabulary()
    inputs = {"metric_cues": depth_dir is not None,
              "descriptor": descriptor_identity(encoder_dir)}
    prev = checkpoint.latest(out, CHECKPOINT)
    if prev is not None:
        check_previous(prev, config, inputs, path)
        if int(prev["step"]) >= config.total_steps:
            return finished_summary(prev, config, out)
    demos = demonstrations or read_demonstrations(data, split, config, proposals_dir,
                                                  encoder_dir, depth_dir, progress)
    rows = label_rows(demos, config, classes)
    learner = build_learner(config, classes)
    sampler = new_sampler(rows, demos.cache, config, len(classes))
    facts = run_facts(config, data, split, proposals_dir, depth_dir, inputs, rows,
                      int(sampler.drawn.sum()), learner.targets.shape[1])
    start, history = 0, []
    if prev is not None and "resume" in prev:
        _check_same_rows(prev, facts, path)
        start, history = resume_from(prev, learner, sampler, rows, demos.cache, config,
                                     len(classes))
    t0 = time.time()
    _train_loop(out, learner, sampler, rows, demos, config, facts, classes, start, history,
                progress, checkpoint_every)
    cal, held_pairs = held_out_calibration(learner, demos.cache, rows)
    _save(out, learner, config.total_steps, facts, classes, history, cal, sampler.rounds)
    tail = history[-100:]
    return {"recipe": RECIPE, "steps": config.total_steps, "resumed_from": start,
            "pairs": facts["pairs"], "anchored_instances": rows.anchored_instances,
            "holdout_pairs": held_pairs, "self_train_rounds": sampler.rounds,
            "final_loss": float(np.mean(tail)) if tail else None, "calibration": cal,
            "learnable_classes": len(rows.word_counts),
            "seconds": round(time.time() - t0, 1), "checkpoint": str(path)}


def _check_same_rows(prev: dict, facts: dict, path: Path) -> None:
    """A stopped run continues only on the rows it started on."""
    pc = prev.get("config", {})
    diff = [k for k, v in facts.items() if k in pc and pc[k] != v]
    if diff:
        raise ValueError(f"{path}: a stopped run on other training rows ({', '.join(diff)} "
                         "differ); train into a new --out")
