"""The object encoder: what a proposal looks like, from a crop of the frame.

The proposal network sees the frame at 128 x 128 and is trained for masks only, so
features pooled from its maps blur a small object into a few cells and never learn what
tells a drawer from a cabinet. The object encoder looks at each proposal on its own,
at the frame's native resolution:

* **input**: a square crop around the mask's box, ``margin`` wider on each side for
  context, resampled to ``crop`` x ``crop``; four channels: RGB and the mask;
* **network**: four stride-2 convolution stages (``widths``), global average pooling,
  a linear layer to ``embed_dim``;
* **feature**: the unit-length embedding lifted into the directions of the 1024-d
  proposal feature that the pooled descriptor (:mod:`ecl_agent.proposal_net`) and the
  metric cues (:mod:`ecl_agent.metric_cues`) leave free, and added to the pooled
  descriptor: a proposal is described by both (``ProposalModel`` with an encoder), and
  :func:`ecl_agent.proposal_net.feature_geometry` and the cues read the feature unchanged.

**Training needs no class.** Views of one instance id within one demonstration are
positives, every other instance in the batch a negative (InfoNCE with a projection
head, as SimCLR): the same class-agnostic instance ids the proposal network trains on.
Two views are two frames of the instance when it was seen more than once, each with
flips, colour jitter, grey views and a random shift of the crop. No category label of
any pixel or instance is read.

**Optionally, program words** (``words`` > 0): the instances a demonstration interacted
with get their program word (:func:`ecl_agent.concept_propagation.anchor_instances`),
and every view of such an instance is trained to that word too (cross-entropy over the
vocabulary, on a linear head). This carries a word along the simulator's instance id,
the privileged tracker of the propagated recipe, so only that recipe may use such an
encoder; the contrast-only encoder is label-free and tracker-free.

The encoder is a module of its own (``MODELS/encoder/encoder.pt``). A concept model
trained on its features names it by hash (:func:`ecl_agent.proposals.descriptor_identity`),
and the agent then loads it beside the proposal network
(:func:`ecl_agent.registry.load_proposals`).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm import tqdm

from ecl_agent import checkpoint
from ecl_agent import proposal_net as pn
from ecl_agent.schedules import warmup_cosine

CHECKPOINT = "encoder"
FEATURE_DIM = pn.FEATURE_DIM


def _field(default, help: str):
    return field(default=default, metadata={"help": help})


@dataclass(frozen=True)
class EncoderConfig:
    """The object encoder's architecture and training settings (one place for each
    default: the CLI's flags are built from these fields)."""

    crop: int = _field(32, "crop side, pixels (the network input)")
    margin: float = _field(0.15, "context added on each side, fraction of the box side")
    widths: tuple = _field((24, 48, 96, 192), "channels of the four stride-2 stages")
    embed_dim: int = _field(256, "the embedding lifted into the 1024-d feature")
    head_dim: int = _field(128, "the contrastive projection head")
    temperature: float = _field(0.1, "InfoNCE temperature")
    steps: int = _field(800, "optimisation steps")
    batch: int = _field(64, "instances per step (two views each)")
    lr: float = _field(2e-3, "AdamW peak learning rate (warm-up, then cosine)")
    min_pixels: int = _field(12, "smallest instance view trained on, frame pixels")
    frame_stride: int = _field(3, "every n-th frame of each demonstration")
    max_views: int = _field(60000, "views decoded into memory (evenly spread)")
    jitter: float = _field(0.12, "random shift of a training crop, fraction of its side")
    words: float = _field(0.0, "weight of the program-word term (0: contrast only; > 0 "
                                "uses the propagated recipe's instance-id tracker)")
    grayscale: float = _field(0.2, "probability a training view loses its colour")
    seed: int = _field(0, "random seed (initialisation, batches, augmentation)")

    @classmethod
    def from_dict(cls, d: dict) -> "EncoderConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"encoder config: unknown fields {unknown}")
        d = dict(d)
        if "widths" in d:
            d["widths"] = tuple(d["widths"])
        return cls(**d)


# --------------------------------------------------------------------------------------
# Crops
# --------------------------------------------------------------------------------------

def mask_boxes(masks: np.ndarray) -> np.ndarray:
    """float32 [N, 4] (x0, y0, x1, y1) pixel boxes of bool masks [N, H, W] (x1, y1
    exclusive); an empty mask gets the whole frame."""
    masks = np.asarray(masks, dtype=bool)
    n, h, w = masks.shape
    rows, cols = masks.any(2), masks.any(1)
    boxes = np.tile(np.array([0, 0, w, h], np.float32), (n, 1))
    for k in range(n):
        ys, xs = np.flatnonzero(rows[k]), np.flatnonzero(cols[k])
        if len(ys):
            boxes[k] = (xs[0], ys[0], xs[-1] + 1, ys[-1] + 1)
    return boxes


def square_windows(boxes: np.ndarray, margin: float, scale: float = 1.0) -> np.ndarray:
    """[N, 3] (centre x, centre y, side) of the square around each box, ``margin`` of
    its longer side added on each side, times ``scale``; at least 4 pixels."""
    boxes = np.asarray(boxes, np.float32)
    cx, cy = (boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2
    side = np.maximum(boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1])
    side = np.maximum(side * (1 + 2 * margin) * scale, 4.0)
    return np.stack([cx, cy, side], 1)


def proposal_crops(rgb: np.ndarray, masks: np.ndarray, config: EncoderConfig,
                   scale: float = 1.0) -> torch.Tensor:
    """Float crops [N, 4, crop*scale, crop*scale] in [0, 1] (RGB, mask) of the proposals
    ``masks`` bool [N, H, W] of one frame ``rgb`` uint8 [H, W, 3]. ``scale`` > 1 widens
    the window and the output alike (the same pixels per side), for training shifts.
    Bilinear, zeros outside the frame; the cost grows with the crops, not the frame."""
    masks = np.asarray(masks, dtype=bool)
    if masks.ndim != 3 or masks.shape[1:] != rgb.shape[:2]:
        raise ValueError(f"masks: expected [N, {rgb.shape[0]}, {rgb.shape[1]}], "
                         f"got {masks.shape}")
    size = int(round(config.crop * scale))
    out = np.zeros((len(masks), size, size, 4), np.uint8)
    if len(masks) == 0:
        return torch.zeros(0, 4, size, size)
    rgb = np.ascontiguousarray(rgb)
    for k, (cx, cy, side) in enumerate(square_windows(mask_boxes(masks), config.margin, scale)):
        step = side / size                    # source pixels per crop pixel
        m = np.array([[step, 0, cx - side / 2 + 0.5 * step - 0.5],
                      [0, step, cy - side / 2 + 0.5 * step - 0.5]], np.float64)
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        out[k, :, :, :3] = cv2.warpAffine(rgb, m, (size, size), flags=flags,
                                          borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        out[k, :, :, 3] = cv2.warpAffine(masks[k].view(np.uint8) * np.uint8(255), m,
                                         (size, size), flags=flags,
                                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return torch.from_numpy(out).permute(0, 3, 1, 2).float().div_(255.0)


# --------------------------------------------------------------------------------------
# Network
# --------------------------------------------------------------------------------------

def _stage(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(pn.conv_bn(cin, cout, 2), pn.conv_bn(cout, cout))


def feature_lift(embed_dim: int, seed: int = 2) -> torch.Tensor:
    """Fixed [embed_dim, 1024] orthonormal rows, orthogonal to every row of the pooled
    descriptor's lift and to the metric-cue directions, so the three parts of a
    feature never mix."""
    from ecl_agent import metric_cues as mc
    widths = pn.ENCODER_WIDTHS + (pn.DECODER_WIDTHS[-1],)
    pooled = pn.orthonormal_lift(pn.descriptor_dim(widths), FEATURE_DIM).double()
    taken = torch.cat([pooled, torch.from_numpy(mc.cue_basis()).double()])
    if embed_dim > FEATURE_DIM - len(taken):
        raise ValueError(f"embed_dim {embed_dim}: at most {FEATURE_DIM - len(taken)} "
                         "directions of the feature are free")
    g = torch.Generator().manual_seed(seed)
    r = torch.randn(embed_dim, FEATURE_DIM, generator=g, dtype=torch.float64)
    basis, _ = torch.linalg.qr(taken.T)
    r = r - (r @ basis) @ basis.T
    q, _ = torch.linalg.qr(r.T)
    return q.T.float().contiguous()


class ObjectEncoder(nn.Module):
    """Crop [B, 4, S, S] -> unit embedding [B, embed_dim] (and the contrastive head)."""

    def __init__(self, config: EncoderConfig = EncoderConfig()):
        super().__init__()
        self.config = config
        stages, cin = [], 4
        for w in config.widths:
            stages.append(_stage(cin, w))
            cin = w
        self.stages = nn.Sequential(*stages)
        self.embed = nn.Linear(cin, config.embed_dim)
        self.head = nn.Sequential(nn.Linear(config.embed_dim, config.embed_dim),
                                  nn.ReLU(inplace=True),
                                  nn.Linear(config.embed_dim, config.head_dim))
        if config.words > 0:                     # a cosine classifier over the vocabulary
            from ecl_agent.concept_words import vocabulary
            self.word_head = nn.Parameter(0.01 * torch.randn(len(vocabulary()),
                                                             config.embed_dim))
        mean, std = list(pn.RGB_MEAN) + [0.5], list(pn.RGB_STD) + [0.5]
        self.register_buffer("mean", torch.tensor(mean).view(1, 4, 1, 1))
        self.register_buffer("std", torch.tensor(std).view(1, 4, 1, 1))
        self.register_buffer("lift", feature_lift(config.embed_dim), persistent=False)

    def forward(self, crops: torch.Tensor) -> torch.Tensor:
        x = self.stages((crops - self.mean) / self.std)
        return F.normalize(self.embed(x.mean((2, 3))), dim=1)

    def features(self, crops: torch.Tensor) -> torch.Tensor:
        """[B, 1024]: the embedding along its own directions of the proposal feature
        (added to the pooled descriptor by :class:`ecl_agent.proposals.ProposalModel`)."""
        return self(crops) @ self.lift


def build_encoder(config: EncoderConfig = EncoderConfig()) -> ObjectEncoder:
    return ObjectEncoder(config)


def load_encoder(path) -> ObjectEncoder:
    """The trained encoder of ``path`` (``encoder.pt`` or its run directory), in eval mode."""
    path = Path(path)
    if path.is_dir():
        path = path / f"{CHECKPOINT}.pt"
    ckpt = checkpoint.load(path)
    if "encoder_config" not in ckpt:
        raise ValueError(f"{path}: not an object-encoder checkpoint (no encoder_config)")
    enc = build_encoder(EncoderConfig.from_dict(ckpt["encoder_config"]))
    fixed = ("lift", "geometry")          # rebuilt, not stored (older checkpoints kept them)
    enc.load_state_dict({k: v for k, v in ckpt["model"].items() if k not in fixed})
    return enc.eval()


@torch.no_grad()
def describe(encoder: ObjectEncoder, rgb: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """float32 [N, 1024]: the encoder's part of the features of the proposals ``masks``
    [N, H, W] of frame ``rgb`` (:meth:`ObjectEncoder.features`)."""
    masks = np.asarray(masks, dtype=bool)
    if len(masks) == 0:
        return np.zeros((0, FEATURE_DIM), np.float32)
    crops = proposal_crops(rgb, masks, encoder.config)
    return encoder.features(crops).numpy().astype(np.float32)


# --------------------------------------------------------------------------------------
# Training data: instance views of the demonstrations (instance ids, no classes)
# --------------------------------------------------------------------------------------

TRAIN_SCALE = 1.25      # stored views are this much wider than a crop: room for shifts


def load_views(data, config: EncoderConfig, split: str = "train",
               progress: bool = True) -> dict:
    """Instance views of every ``frame_stride``-th demonstration frame: ``crops`` uint8
    [V, 4, S', S'] (S' = crop * TRAIN_SCALE), ``key`` long [V] (one id per (demonstration,
    instance id)). At most ``max_views``, evenly spread over the frames."""
    from ecl_sim.torch_dataset import Frames
    frames = Frames(data, split, masks=False)
    picks = [(t, i) for t, m in enumerate(frames.index.meta)
             for i in range(0, m["frames"], config.frame_stride)]
    crops, keys, key_of = [], [], {}
    for t, i in tqdm(picks, desc="encoder views", disable=not progress):
        f = frames.frame(t, i)
        inst = f["instance"].numpy()
        ids, area = np.unique(inst, return_counts=True)
        ids = ids[(ids > 0) & (area >= config.min_pixels)]
        if not len(ids):
            continue
        masks = inst[None] == ids[:, None, None]
        c = proposal_crops(f["rgb"].numpy(), masks, config, TRAIN_SCALE)
        crops.append((c * 255).round().to(torch.uint8))
        keys += [key_of.setdefault((t, int(k)), len(key_of)) for k in ids]
    if not crops:
        raise ValueError(f"{Path(data) / split}: no instance views to train the encoder on")
    out = {"crops": torch.cat(crops), "key": torch.tensor(keys, dtype=torch.long)}
    if config.words > 0:
        out["word"] = view_words(frames.index.dirs, key_of, keys)
    if len(out["key"]) > config.max_views:
        sel = torch.from_numpy(np.linspace(0, len(out["key"]) - 1, config.max_views)
                               .round().astype(np.int64))
        out = {k: v[sel] for k, v in out.items()}
    return out


def view_words(dirs, key_of: dict, keys: list[int]) -> torch.Tensor:
    """long [V]: the vocabulary index of each view's program word (-1 = none): the word
    of the interaction that anchored its instance in its demonstration."""
    from ecl_agent.concept_propagation import anchor_instances
    from ecl_agent.concept_words import vocabulary
    index = {w: i for i, w in enumerate(vocabulary())}
    anchors = {t: anchor_instances(dirs[t]) for t in sorted({t for t, _ in key_of})}
    word_of_key = {k: index.get(anchors[t].get(i), -1) for (t, i), k in key_of.items()}
    return torch.tensor([word_of_key[k] for k in keys], dtype=torch.long)


def view_groups(keys: torch.Tensor) -> list[np.ndarray]:
    """The view indices of each key, keys in order."""
    order = torch.argsort(keys, stable=True).numpy()
    bounds = np.searchsorted(keys[order].numpy(), np.arange(int(keys.max()) + 2))
    groups = [order[bounds[k]:bounds[k + 1]] for k in range(len(bounds) - 1)]
    return [g for g in groups if len(g)]


def augment(crops: torch.Tensor, config: EncoderConfig, rng: np.random.Generator
            ) -> torch.Tensor:
    """Training views [B, 4, S, S] from stored uint8 views [B, 4, S', S']: a random
    shift (up to ``jitter`` of the side) and scale (0.85-1.15) of the window, a flip and
    brightness / contrast / colour jitter on RGB."""
    b, _, big, _ = crops.shape
    x = crops.float() / 255.0
    s = config.crop / big * rng.uniform(0.85, 1.15, b)
    shift = rng.uniform(-config.jitter, config.jitter, (b, 2)) * s[:, None] * 2
    theta = torch.zeros(b, 2, 3)
    flip = np.where(rng.random(b) < 0.5, -1.0, 1.0)
    theta[:, 0, 0] = torch.from_numpy(s * flip).float()
    theta[:, 1, 1] = torch.from_numpy(s).float()
    theta[:, :, 2] = torch.from_numpy(shift).float()
    grid = F.affine_grid(theta, (b, 4, config.crop, config.crop), align_corners=False)
    x = F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    gain = torch.from_numpy(rng.uniform(0.75, 1.25, (b, 1, 1, 1))).float()
    tint = torch.from_numpy(rng.uniform(0.92, 1.08, (b, 3, 1, 1))).float()
    bias = torch.from_numpy(rng.uniform(-0.08, 0.08, (b, 1, 1, 1))).float()
    rgb = (x[:, :3] * gain * tint + bias).clamp(0, 1)
    grey = torch.from_numpy(rng.random(b) < config.grayscale)
    rgb[grey] = rgb[grey].mean(1, keepdim=True).expand(-1, 3, -1, -1)
    return torch.cat([rgb, x[:, 3:]], 1)


def sample_pairs(groups: list[np.ndarray], batch: int, rng: np.random.Generator,
                 prefer: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Two view indices for each of ``batch`` distinct keys: two different views where
    the key has several, else the same view twice (augmentation makes them differ).
    ``prefer``: group indices half the batch is drawn from (the worded instances)."""
    picks = rng.choice(len(groups), size=min(batch, len(groups)), replace=False)
    if prefer is not None and len(prefer):
        half = rng.choice(prefer, size=min(batch // 2, len(prefer)), replace=False)
        taken = set(half.tolist())
        rest = [k for k in picks if k not in taken][:batch - len(half)]
        picks = np.concatenate([half, np.asarray(rest, dtype=half.dtype)])
    a, b = [], []
    for k in picks:
        g = groups[k]
        if len(g) > 1:
            i, j = rng.choice(len(g), 2, replace=False)
        else:
            i = j = 0
        a.append(g[i])
        b.append(g[j])
    return np.array(a), np.array(b)


def info_nce(za: torch.Tensor, zb: torch.Tensor, temperature: float) -> torch.Tensor:
    """Symmetric InfoNCE: each view's positive is its pair, the other 2B - 2 views of
    the batch are negatives."""
    z = F.normalize(torch.cat([za, zb]), dim=1)
    sim = z @ z.T / temperature
    n = len(za)
    sim.fill_diagonal_(float("-inf"))
    target = torch.cat([torch.arange(n, 2 * n), torch.arange(0, n)])
    return F.cross_entropy(sim, target)


def word_loss(enc: ObjectEncoder, emb: torch.Tensor, words: torch.Tensor,
              temperature: float) -> torch.Tensor:
    """Cross-entropy of the worded views (``words`` >= 0) over the vocabulary, on the
    cosine classifier ``enc.word_head``; zero when the batch has none."""
    keep = words >= 0
    if not keep.any():
        return emb.sum() * 0.0
    logits = emb[keep] @ F.normalize(enc.word_head, dim=1).T / temperature
    return F.cross_entropy(logits, words[keep])


def _step_loss(enc, views: dict, groups: list, worded, config: EncoderConfig, step: int
               ) -> torch.Tensor:
    """The loss of batch ``step`` (drawn from an RNG seeded by ``(seed, step)``): InfoNCE
    between two views of each instance, plus the program-word term where asked."""
    rng = np.random.default_rng([config.seed, step])
    a, b = sample_pairs(groups, config.batch, rng, worded)
    idx = np.concatenate([a, b])
    emb = enc(augment(views["crops"][idx], config, rng))
    z = enc.head(emb)
    loss = info_nce(z[:len(a)], z[len(a):], config.temperature)
    if worded is not None:
        loss = loss + config.words * word_loss(enc, emb, views["word"][idx],
                                               config.temperature)
    return loss


def train_encoder(data, out, config: EncoderConfig = EncoderConfig(), *,
                  progress: bool = True, checkpoint_every: int = 100,
                  views: dict | None = None) -> dict:
    """Train (or resume) the object encoder on the demonstrations of ``data``; writes
    ``out/encoder.pt``. Batch ``s`` is drawn from an RNG seeded by ``(seed, s)``, so a
    resumed run sees the same batches as an uninterrupted one. Resuming with another
    config is refused. Returns a summary (steps, final loss, views, seconds)."""
    if config.steps < 1 or config.batch < 2:
        raise ValueError(f"steps must be >= 1 and batch >= 2, got {config.steps}, "
                         f"{config.batch}")
    out = Path(out)
    torch.manual_seed(config.seed)
    enc = build_encoder(config)
    opt = torch.optim.AdamW(enc.parameters(), lr=config.lr, weight_decay=1e-4)
    sched = warmup_cosine(opt, config.steps)
    start, history = 0, []
    prev = checkpoint.latest(out, CHECKPOINT)
    if prev is not None:
        if prev.get("encoder_config") != asdict(config):
            raise ValueError(f"{out / (CHECKPOINT + '.pt')}: trained with another config "
                             f"{prev.get('encoder_config')}; train into a new --out")
        enc.load_state_dict(prev["model"])
        opt.load_state_dict(prev["optimizer"])
        sched.load_state_dict(prev["scheduler"])
        start, history = int(prev["step"]), list(prev.get("history", []))
    if views is None and start < config.steps:
        views = load_views(data, config, progress=progress)
    groups = view_groups(views["key"]) if views is not None else []
    worded = None
    if config.words > 0 and views is not None:
        if "word" not in views:
            raise ValueError("words > 0 needs the views' program words (load_views)")
        worded = np.array([k for k, g in enumerate(groups) if views["word"][g[0]] >= 0])
    t0 = time.time()
    enc.train()
    bar = tqdm(range(start, config.steps), desc="encoder", disable=not progress,
               initial=start, total=config.steps)
    for step in bar:
        loss = _step_loss(enc, views, groups, worded, config, step)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        history.append(float(loss.detach()))
        bar.set_postfix(loss=f"{history[-1]:.3f}")
        if (step + 1) % checkpoint_every == 0 or step + 1 == config.steps:
            checkpoint.save(out / f"{CHECKPOINT}.pt", {
                "model": enc.state_dict(), "optimizer": opt.state_dict(),
                "scheduler": sched.state_dict(), "step": step + 1,
                "encoder_config": asdict(config), "config": {"data": str(data)},
                "history": history})
    tail = history[-50:]
    return {"steps": config.steps, "resumed_from": start,
            "final_loss": float(np.mean(tail)) if tail else None,
            "views": 0 if views is None else int(len(views["key"])),
            "instances": len(groups), "seconds": round(time.time() - t0, 1),
            "checkpoint": str(out / f"{CHECKPOINT}.pt")}

