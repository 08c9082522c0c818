"""Class-agnostic object proposals: inference (predicted or oracle masks) and training.

:class:`ProposalModel` turns one RGB frame into :class:`Proposals`: bool masks at the
input resolution, scores and 1024-d features. Masks come from the proposal network's
centre heatmap and offset votes (:mod:`ecl_agent.proposal_net`), snapped to the frame's
colour-uniform regions (each region goes whole to the label most of its pixels voted
for: masks follow the edges, and a flat surface split between two peaks is made whole
again; no learning, no classes); in oracle mode they
are the ground-truth instance masks (still no classes) and only the features come from
the network. Features = masked averages of the network's multi-scale maps + colour
statistics + mask geometry, lifted to 1024-d by a fixed orthonormal matrix ("pooled");
or, with an object encoder (:mod:`ecl_agent.object_encoder`, ``load(...,
encoder_dir=...)``), a crop of each mask at the frame's resolution through that encoder
added to the pooled one ("pooled+encoder"). :func:`descriptor_identity` names which, for
the concept model to check.

:func:`train_proposals` learns the network from instance masks only (instance ids of the
demonstration frames; id 0 = room shell = background; no class labels are read).

Example:
    >>> model = ProposalModel.load("runs/models/proposals")        # doctest: +SKIP
    >>> props = model(rgb)            # rgb uint8 [H, W, 3]         # doctest: +SKIP
    >>> props.masks.shape, props.features.shape                     # doctest: +SKIP
    ((N, H, W), (N, 1024))
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from ecl_agent import checkpoint, configs
from ecl_agent import proposal_net as pn
from ecl_agent.configs import setting
from ecl_agent.schedules import one_cycle

CHECKPOINT = "proposals"
PEAK_THRESHOLD = 0.1         # minimum centre-heatmap probability of a proposal (0.2 before:
                             # valid_unseen grounding 55.8 -> 56.6 %, small-object recall 69.9 -> 72.0 %)
FG_THRESHOLD = 0.5           # foreground probability of a pixel
MAX_PROPOSALS = 48
MIN_PIXELS = 6               # proposals smaller than this (working-resolution pixels) go
WORK_SIZE = 160              # pixels are grouped at most at this resolution per side, or at
                             # the network's input size where that is larger
SNAP_TAU = 8                 # colour step (0-255, any channel) that separates two regions
SNAP_MIN_PIXELS = 12         # regions smaller than this keep the network's labels


@dataclass
class Proposals:
    """Proposals of one frame: ``masks`` bool [N, H, W] (input resolution), ``scores``
    float32 [N] in [0, 1], ``features`` float32 [N, 1024]."""

    masks: np.ndarray
    scores: np.ndarray
    features: np.ndarray

    def __len__(self) -> int:
        return int(self.masks.shape[0])


def check_rgb(rgb) -> np.ndarray:
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb: expected uint8 [H, W, 3], got {rgb.dtype} {rgb.shape}")
    return rgb


def net_input(rgb: np.ndarray, size: int = pn.INPUT_SIZE) -> torch.Tensor:
    """uint8 [H, W, 3] -> float [1, 3, size, size] in [0, 1] (area resize)."""
    small = cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA)
    return torch.from_numpy(small).permute(2, 0, 1)[None].float().div_(255.0)


def find_peaks(heat: torch.Tensor, threshold: float, max_peaks: int) -> torch.Tensor:
    """Local maxima (3x3) of a heatmap [G, G] above ``threshold``: [K, 2] (x, y) cells."""
    pooled = F.max_pool2d(heat[None, None], 3, 1, 1)[0, 0]
    keep = (heat == pooled) & (heat > threshold)
    ys, xs = torch.nonzero(keep, as_tuple=True)
    vals = heat[ys, xs]
    order = torch.argsort(vals, descending=True)[:max_peaks]
    return torch.stack([xs[order], ys[order]], 1).float()


def group_pixels(fg_logit: torch.Tensor, offset: torch.Tensor, peaks: torch.Tensor,
                 size: tuple[int, int]) -> torch.Tensor:
    """Instance label map [H, W] (0 = background, k = peak k-1) by offset voting.

    ``fg_logit`` [G, G] and ``offset`` [2, G, G] are upsampled bilinearly to ``size``;
    every foreground pixel votes for (its grid position + offset) and joins the nearest
    peak.
    """
    h, w = size
    g = fg_logit.shape[-1]
    labels = torch.zeros(h, w, dtype=torch.long)
    if len(peaks) == 0:
        return labels
    up = F.interpolate(torch.cat([fg_logit[None], offset])[None], size=(h, w),
                       mode="bilinear", align_corners=False)[0]
    ys, xs = torch.nonzero(up[0] > np.log(FG_THRESHOLD / (1 - FG_THRESHOLD)), as_tuple=True)
    if len(ys) == 0:
        return labels
    gx = (xs.float() + 0.5) * g / w - 0.5 + up[1, ys, xs] * g
    gy = (ys.float() + 0.5) * g / h - 0.5 + up[2, ys, xs] * g
    d = torch.cdist(torch.stack([gx, gy], 1), peaks)
    labels[ys, xs] = d.argmin(1) + 1
    return labels


def colour_regions(rgb: np.ndarray, tau: float = SNAP_TAU) -> np.ndarray:
    """int32 [H, W] ids of the colour-uniform regions of an RGB frame: 4-connected runs of
    pixels none of whose 4 neighbours differs by ``tau`` or more in any channel (0 = the
    edge pixels between regions, 1.. = regions)."""
    a = rgb.astype(np.int16)
    dx, dy = _steps(np.diff(a, axis=1), tau), _steps(np.diff(a, axis=0), tau)
    edge = np.zeros(rgb.shape[:2], bool)
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:] |= dy
    edge[:-1] |= dy
    _, regions = cv2.connectedComponents((~edge).astype(np.uint8), connectivity=4)
    return regions.astype(np.int32)


def _steps(diff: np.ndarray, tau: float) -> np.ndarray:
    """Where any channel of a colour difference [..., 3] reaches ``tau`` (the channel
    maximum taken pairwise: numpy's reduction over a trailing axis of 3 is 5x slower)."""
    d = np.abs(diff)
    return np.maximum(np.maximum(d[..., 0], d[..., 1]), d[..., 2]) >= tau


def snap_to_regions(labels: np.ndarray, regions: np.ndarray,
                    min_pixels: int = SNAP_MIN_PIXELS) -> np.ndarray:
    """Relabel each colour region of at least ``min_pixels`` with the label most of its
    pixels carry (0 = background included), so proposal masks follow the image's edges
    and a flat surface split between two votes goes whole to one; edge pixels and
    smaller regions keep their own label."""
    n = int(labels.max()) + 1
    count = int(regions.max()) + 1
    hist = np.bincount((regions.astype(np.int64) * n + labels).ravel(),
                       minlength=count * n).reshape(count, n)
    snapped = hist.sum(1) >= min_pixels
    snapped[0] = False                                         # the edge pixels
    return np.where(snapped[regions], hist.argmax(1)[regions], labels)


class ProposalModel:
    """The trained proposal network with its inference settings: ``input_size``, the
    side the frame is resized to (the one it was trained at, unless overridden), and
    ``work_size``, the largest side pixels are grouped at (default: ``WORK_SIZE`` or the
    input size, whichever is larger)."""

    def __init__(self, net: pn.ProposalNet, config: dict | None = None, encoder=None,
                 descriptor: dict | None = None, input_size: int = pn.INPUT_SIZE,
                 work_size: int | None = None):
        self.net = net.eval()
        self.config = dict(config or {})
        self.encoder = None if encoder is None else encoder.eval()
        self.descriptor = descriptor or {"kind": "pooled"}
        self.input_size = pn.check_input_size(input_size)
        self.grid = pn.grid_of(input_size)
        self.work_size = max(WORK_SIZE, input_size) if work_size is None else work_size
        if not isinstance(self.work_size, int) or self.work_size < 1:
            raise ValueError(f"work_size: expected a positive int, got {work_size!r}")

    @classmethod
    def load(cls, run_dir, encoder_dir=None, input_size: int | None = None,
             work_size: int | None = None) -> "ProposalModel":
        """The proposal network of ``run_dir`` at the input size it was trained at (a
        checkpoint from before that setting: 128), with the inference settings its
        checkpoint names (:func:`tune_inference`); ``input_size`` / ``work_size``
        override both (the network is fully convolutional, but its features shift with
        the input size). With ``encoder_dir``, that object encoder's embedding is added
        to the features pooled from the network's maps."""
        ckpt = checkpoint.load(Path(run_dir) / f"{CHECKPOINT}.pt")
        net = pn.build_net()
        net.load_state_dict(ckpt["model"])
        encoder = None
        if encoder_dir is not None:
            from ecl_agent.object_encoder import load_encoder
            encoder = load_encoder(encoder_dir)
        tuned = inference_settings(ckpt, Path(run_dir) / f"{CHECKPOINT}.pt")
        size = input_size or tuned.get("input_size") or stored_config(ckpt).input_size
        return cls(net, ckpt.get("config"), encoder, descriptor_identity(encoder_dir), size,
                   work_size or tuned.get("work_size"))

    @torch.no_grad()
    def _forward(self, rgb: np.ndarray) -> tuple[dict, torch.Tensor]:
        x = net_input(rgb, self.input_size)
        out = self.net(x)
        rgb_grid = F.interpolate(x, size=(self.grid, self.grid), mode="area")[0]
        return out, rgb_grid

    @torch.no_grad()
    def _features(self, out: dict, labels: torch.Tensor, n: int,
                  rgb_grid: torch.Tensor) -> np.ndarray:
        desc = pn.pool_descriptors([f[0] for f in out["feats"]], labels, n, rgb_grid)
        return (desc @ self.net.lift).numpy().astype(np.float32)

    def _describe(self, rgb: np.ndarray, masks: np.ndarray, out: dict,
                  labels: torch.Tensor, rgb_grid: torch.Tensor) -> np.ndarray:
        """Features of the final ``masks``: pooled over ``labels``, plus the object
        encoder's embedding of their crops (its own directions) when there is one."""
        pooled = self._features(out, labels, len(masks), rgb_grid)
        if self.encoder is None:
            return pooled
        from ecl_agent.object_encoder import describe
        return pooled + describe(self.encoder, rgb, masks)

    @torch.no_grad()
    def __call__(self, rgb) -> Proposals:
        """Predicted proposals of one frame (uint8 [H, W, 3]).

        Pixels are grouped at a working resolution of at most ``work_size`` per side;
        larger frames get the label map upsampled (nearest) to the input resolution.
        """
        rgb = check_rgb(rgb)
        h, w = rgb.shape[:2]
        out, rgb_grid = self._forward(rgb)
        heat = torch.sigmoid(out["center"][0, 0])
        peaks = find_peaks(heat, PEAK_THRESHOLD, MAX_PROPOSALS)
        work = (min(h, self.work_size), min(w, self.work_size))
        labels = group_pixels(out["fg"][0, 0], out["offset"][0], peaks, work)
        small = rgb if work == (h, w) else cv2.resize(rgb, work[::-1],
                                                      interpolation=cv2.INTER_AREA)
        labels = torch.from_numpy(snap_to_regions(labels.numpy(), colour_regions(small)))
        area = torch.bincount(labels.flatten(), minlength=len(peaks) + 1)[1:]
        ids = torch.nonzero(area >= MIN_PIXELS)[:, 0]
        remap = torch.zeros(len(peaks) + 1, dtype=torch.long)
        remap[ids + 1] = torch.arange(1, len(ids) + 1)
        labels = remap[labels]                                  # 1..n, small ones dropped
        n = len(ids)
        cells = pn.cell_fractions(labels, n, self.grid)
        fg = torch.sigmoid(out["fg"][0, 0])
        fg_mean = (cells * fg).sum((1, 2)) / cells.sum((1, 2)).clamp_min(1e-6)
        pk = peaks[ids].long()
        scores = (heat[pk[:, 1], pk[:, 0]] * fg_mean).numpy().astype(np.float32)
        lab = labels.numpy().astype(np.int32)
        if work != (h, w):
            lab = cv2.resize(lab, (w, h), interpolation=cv2.INTER_NEAREST)
        masks = lab[None] == np.arange(1, n + 1, dtype=np.int32)[:, None, None]
        features = self._describe(rgb, masks, out, labels, rgb_grid)
        return Proposals(masks, scores, features)

    predict = propose = __call__

    @torch.no_grad()
    def oracle(self, rgb, instance) -> Proposals:
        """Ground-truth instance masks (ids > 0, no classes) with this model's features."""
        rgb = check_rgb(rgb)
        instance = np.asarray(instance)
        if instance.shape != rgb.shape[:2]:
            raise ValueError(f"instance: expected shape {rgb.shape[:2]}, got {instance.shape}")
        ids, labels = np.unique(instance, return_inverse=True)
        labels = labels.reshape(instance.shape)
        if len(ids) and ids[0] == 0:
            ids = ids[1:]
        else:
            labels = labels + 1                                  # no background pixels
        out, rgb_grid = self._forward(rgb)
        n = len(ids)
        masks = instance[None] == ids[:, None, None]
        features = self._describe(rgb, masks, out, torch.from_numpy(labels.astype(np.int64)),
                                  rgb_grid)
        return Proposals(masks, np.ones(n, np.float32), features)


INFERENCE_SETTINGS = ("input_size", "work_size")


def inference_settings(ckpt: dict, path) -> dict:
    """The checkpoint's ``inference`` entry (settings that change how a trained network
    is run, not the network), its keys checked against :data:`INFERENCE_SETTINGS`."""
    tuned = dict(ckpt.get("inference") or {})
    unknown = sorted(set(tuned) - set(INFERENCE_SETTINGS))
    if unknown:
        raise ValueError(f"{path}: unknown inference settings {unknown}; expected some of "
                         f"{list(INFERENCE_SETTINGS)}")
    return tuned


def tune_inference(run_dir, out_dir, **settings) -> Path:
    """Write ``run_dir``'s network to ``out_dir`` with inference ``settings``
    (``input_size``, ``work_size``) stored in its checkpoint, so that every loader
    (agent, evaluation, concept training) runs it so; checked by building the model.
    Training into ``out_dir`` again drops them."""
    src = Path(run_dir) / f"{CHECKPOINT}.pt"
    ckpt = checkpoint.load(src)
    tuned = {**inference_settings(ckpt, src), **inference_settings({"inference": settings}, src)}
    size = tuned.get("input_size") or stored_config(ckpt).input_size
    ProposalModel(pn.build_net(), input_size=size, work_size=tuned.get("work_size"))
    out = Path(out_dir) / f"{CHECKPOINT}.pt"
    checkpoint.save(out, {**ckpt, "inference": tuned})
    return out


def descriptor_identity(encoder_dir=None) -> dict:
    """Which descriptor a proposal model's features are: ``{"kind": "pooled"}``, or
    ``{"kind": "pooled+encoder", "sha256": ...}`` with the object encoder's checkpoint.
    A concept model stores it and is refused features of another descriptor."""
    if encoder_dir is None:
        return {"kind": "pooled"}
    from ecl_agent.object_encoder import CHECKPOINT as ECK
    from ecl_sim.dataset import sha256_file
    path = Path(encoder_dir) / f"{ECK}.pt"
    if not path.exists():
        raise FileNotFoundError(f"{encoder_dir}: no object encoder ({ECK}.pt) there")
    return {"kind": "pooled+encoder", "sha256": sha256_file(path)}


def load_for(descriptor: dict, proposals_dir, encoder_dir=None) -> "ProposalModel":
    """The proposal model whose features are ``descriptor`` (a concept model's): the
    pooled network alone, or with the object encoder of ``encoder_dir``, which must be
    the very encoder the concept model was trained on."""
    if descriptor.get("kind", "pooled") == "pooled":
        return ProposalModel.load(proposals_dir)
    if encoder_dir is None or not Path(encoder_dir).is_dir():
        raise FileNotFoundError(f"the concept model was trained on object-encoder features; "
                                f"no encoder directory {encoder_dir}")
    model = ProposalModel.load(proposals_dir, encoder_dir)
    if model.descriptor != descriptor:
        raise ValueError(f"{encoder_dir}: object encoder "
                         f"{model.descriptor.get('sha256', '')[:12]} is not the one the "
                         f"concept model was trained on ({descriptor.get('sha256', '')[:12]}); "
                         "retrain the concepts")
    return model


def checkpoint_key(proposals_dir, encoder_dir=None) -> list:
    """What a feature cache of a proposal model is keyed by: its checkpoint file and
    (when features come from one) the object encoder's."""
    ck = Path(proposals_dir) / f"{CHECKPOINT}.pt"
    key = [ck.stat().st_mtime_ns, ck.stat().st_size]
    if encoder_dir is not None:
        ident = descriptor_identity(encoder_dir)
        key += [ident["kind"], ident["sha256"]]
    return key


# --------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------

def load_training_frames(data, split: str = "train", frame_stride: int = 2,
                         max_frames: int | None = None, progress: bool = True,
                         input_size: int = pn.INPUT_SIZE) -> dict:
    """Decode every ``frame_stride``-th frame of a split into memory: ``rgb`` uint8
    [F, S, S, 3] (S = ``input_size``) and ``instance`` int16 [F, G, G] (G = S / 2). Frames
    smaller than S are upsampled, which adds no detail: train a large input on
    demonstrations recorded at least that large."""
    from ecl_sim.torch_dataset import Frames
    frames = Frames(data, split, masks=False)
    picks = [(t, i) for t, m in enumerate(frames.index.meta)
             for i in range(0, m["frames"], frame_stride)]
    if max_frames is not None and len(picks) > max_frames:
        sel = np.linspace(0, len(picks) - 1, max_frames).round().astype(int)
        picks = [picks[j] for j in sel]
    grid = pn.grid_of(input_size)
    rgb = np.zeros((len(picks), input_size, input_size, 3), np.uint8)
    inst = np.zeros((len(picks), grid, grid), np.int16)
    for j, (t, i) in enumerate(tqdm(picks, desc="decode frames", disable=not progress)):
        f = frames.frame(t, i)
        rgb[j] = cv2.resize(f["rgb"].numpy(), (input_size,) * 2, interpolation=cv2.INTER_AREA)
        inst[j] = pn.downsample_instance(f["instance"].numpy(), grid)
    return {"rgb": rgb, "instance": inst, "trajectories": frames.trajectories}


def make_batch(cache: dict, idx: np.ndarray, flips: np.ndarray,
               corners: np.ndarray | None = None, crop: int = 0) -> tuple[torch.Tensor, dict]:
    """Network input and stacked targets of frames ``idx`` (horizontally flipped where
    ``flips``). With ``crop`` > 0, each is the ``crop`` x ``crop`` window of the input
    whose top-left grid cell is ``corners`` [B, 2] (row, column): the targets are the
    whole frame's, cut to the window, so a centre and the offsets towards it are the
    whole object's even where the window cuts it."""
    rgbs, tgts = [], []
    for k, (j, flip) in enumerate(zip(idx, flips)):
        rgb, inst = cache["rgb"][j], cache["instance"][j]
        if flip:
            rgb, inst = rgb[:, ::-1], inst[:, ::-1]
        t = pn.make_targets(np.ascontiguousarray(inst))
        if crop:
            (r, c), g = corners[k], crop // 2
            rgb = rgb[2 * r:2 * r + crop, 2 * c:2 * c + crop]
            t = {name: v[..., r:r + g, c:c + g] for name, v in t.items()}
        rgbs.append(np.ascontiguousarray(rgb))
        tgts.append({name: np.ascontiguousarray(v) for name, v in t.items()})
    x = torch.from_numpy(np.stack(rgbs)).permute(0, 3, 1, 2).float().div_(255.0)
    tgt = {k: torch.from_numpy(np.stack([t[k] for t in tgts])) for k in tgts[0]}
    return x, tgt


@dataclass(frozen=True)
class ProposalConfig:
    """The proposal network's training settings (each default stated once: the CLI's
    flags are built from these fields)."""

    steps: int = setting(1500, "optimisation steps (one-cycle schedule over them)")
    batch_size: int = setting(16, "frames per step")
    lr: float = setting(2e-3, "peak AdamW learning rate")
    frame_stride: int = setting(2, "use every n-th frame")
    max_frames: int = setting(8000, "frames decoded into memory (evenly spread)")
    seed: int = setting(0, "random seed (batches, init)")
    input_size: int = setting(pn.INPUT_SIZE, "network input side in pixels (a multiple of "
                              "16; the output grid is half of it); inference uses the "
                              "trained one")
    train_crop: int = setting(0, "train on random square windows of this side (input "
                              "pixels, a multiple of 16, below input_size) with the whole "
                              "frame's targets: a large input at the cost of a small one; "
                              "0 = whole frames")

    def __post_init__(self):
        for name in ("steps", "batch_size", "frame_stride", "max_frames"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: expected >= 1, got {getattr(self, name)}")
        pn.check_input_size(self.input_size)
        crop = self.train_crop
        if crop and not (isinstance(crop, int) and crop % pn.SIZE_MULTIPLE == 0
                         and pn.MIN_INPUT_SIZE <= crop < self.input_size):
            raise ValueError(f"train_crop: expected 0, or a multiple of {pn.SIZE_MULTIPLE} "
                             f"from {pn.MIN_INPUT_SIZE} to below input_size "
                             f"{self.input_size}, got {crop!r}")


def crop_corners(rng: np.random.Generator, n: int, cache_grid: int, crop: int) -> np.ndarray:
    """[n, 2] random top-left grid cells (row, column) of ``crop``-pixel windows in
    frames whose grid is ``cache_grid``."""
    return rng.integers(0, cache_grid - crop // 2 + 1, (n, 2))


def stored_config(ckpt: dict) -> ProposalConfig:
    """The :class:`ProposalConfig` of a checkpoint (older ones: read from ``config``; one
    from before ``input_size`` was a setting was trained at 128, the default)."""
    if "proposal_config" in ckpt:
        return configs.from_dict(ProposalConfig, ckpt["proposal_config"])
    old = ckpt.get("config", {})
    return configs.from_dict(ProposalConfig, {k: old[k] for k in asdict(ProposalConfig())
                                              if old.get(k) is not None})


def _save(out: Path, net, opt, sched, step: int, config: ProposalConfig, facts: dict,
          history: list) -> None:
    checkpoint.save(out / f"{CHECKPOINT}.pt", {
        "model": net.state_dict(), "optimizer": opt.state_dict(),
        "scheduler": sched.state_dict(), "step": step, "config": facts,
        "proposal_config": asdict(config), "history": history})


def train_proposals(data, out, config: ProposalConfig = ProposalConfig(), *,
                    progress: bool = True, checkpoint_every: int = 100,
                    split: str = "train", cache: dict | None = None) -> dict:
    """Train (or resume) the proposal network; writes ``out/proposals.pt``.

    Deterministic given ``config.seed``: batch ``s`` is drawn from an RNG seeded by
    ``(seed, s)``, so a resumed run sees the same batches as an uninterrupted one; a
    checkpoint in ``out`` trained with other settings is refused. ``cache``: decoded
    frames (:func:`load_training_frames`), when given (tests). Returns a summary:
    steps, final losses (mean of the last 50 steps), seconds.
    """
    out, c = Path(out), config
    torch.manual_seed(c.seed)
    net = pn.build_net()
    opt = torch.optim.AdamW(net.parameters(), lr=c.lr, weight_decay=1e-4)
    sched = one_cycle(opt, c.lr, c.steps, pct_start=0.05)
    facts = {"data": str(data), "split": split, **asdict(c),
             "grid": pn.grid_of(c.input_size), "feature_dim": pn.FEATURE_DIM}
    start, history = 0, []
    prev = checkpoint.latest(out, CHECKPOINT)
    if prev is not None:
        configs.refuse_changes(out / f"{CHECKPOINT}.pt", stored_config(prev), c)
        net.load_state_dict(prev["model"])
        opt.load_state_dict(prev["optimizer"])
        sched.load_state_dict(prev["scheduler"])
        start, history = int(prev["step"]), list(prev.get("history", []))
    if cache is None and start < c.steps:
        cache = load_training_frames(data, split, c.frame_stride, c.max_frames, progress,
                                     c.input_size)
    t0 = time.time()
    net.train()
    bar = tqdm(range(start, c.steps), desc="proposals", disable=not progress,
               initial=start, total=c.steps)
    for step in bar:
        rng = np.random.default_rng([c.seed, step])
        idx = rng.integers(0, len(cache["rgb"]), c.batch_size)
        flips = rng.random(c.batch_size) < 0.5
        corners = (crop_corners(rng, c.batch_size, cache["instance"].shape[-1], c.train_crop)
                   if c.train_crop else None)
        x, tgt = make_batch(cache, idx, flips, corners, c.train_crop)
        parts = pn.losses(net(x), tgt)
        loss = pn.total_loss(parts)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        history.append({k: float(v.detach()) for k, v in parts.items()})
        bar.set_postfix(loss=f"{float(loss.detach()):.3f}")
        if (step + 1) % checkpoint_every == 0 or step + 1 == c.steps:
            _save(out, net, opt, sched, step + 1, c, facts, history)
    tail = history[-50:]
    final = {k: float(np.mean([h[k] for h in tail])) for k in tail[0]} if tail else {}
    return {"steps": c.steps, "resumed_from": start, "final_losses": final,
            "seconds": round(time.time() - t0, 1), "checkpoint": str(out / f"{CHECKPOINT}.pt")}
