"""Monocular depth with uncertainty (ECL Sec. 3.3): training, inference, evaluation.

Self-supervised (default): the network of :mod:`ecl_agent.depth_net` predicts the target
frame's disparity and log sigma; each source frame (the same view within
``pair_window`` frames, reached by a MoveAhead, known metric odometry
``T_source_target``: :class:`ecl_agent.depth_pairs.FramePairs`) is warped into the target
with that depth
(:mod:`ecl_agent.warping`); the loss (:mod:`ecl_agent.photometric`) at every scale is
the uncertainty-weighted minimum reprojection error ``r * exp(-s) + s`` over
auto-masked pixels plus edge-aware smoothness, each scale's outputs upsampled to the
working resolution first. Because the poses are metric, so is the depth: no median
scaling anywhere.

Supervised (``supervised=True``, "ECL w. depth"): the dataset's depth supervises
``|log d - log d_gt|`` under the same Laplace NLL ``e * exp(-s) + s``.

What ``sigma`` is (:meth:`DepthModel.predict`): a per-pixel depth uncertainty in
metres, from one of two sources (``SIGMA_SOURCES``):

* ``"head"``, the network's uncertainty head. Supervised, ``s`` is the Laplace scale of
  the log-depth error, so sigma = ``depth * exp(s)`` (first order: d(depth) = depth *
  d(log depth)). Self-supervised, ``s`` is the scale of the photometric residual
  (intensity units), propagated to depth to first order through the image gradient
  and the MoveAhead parallax (:func:`photometric_to_depth_sigma`):
  ``d^2 exp(s) / (f b (|grad I| + 0.01))``.
* ``"scales"``, the disagreement of the network's own scales
  (:func:`scale_disagreement`): how far the depths of the coarser output heads lie from
  the finest one's. It needs no labels and no extra inference.

The self-supervised head learns where the photometric residual is noisy, which is not
where the depth is wrong: on flat-shaded walls and doors the residual is small whatever
the depth. So self-supervised models default to ``"scales"`` and supervised ones to
``"head"`` (:func:`default_sigma`); :func:`ecl_agent.depth_eval.evaluate_depth` reports
how both rank the error.

The network works at ``DepthConfig.height x width`` (128 x 128 by default);
:class:`DepthModel` resizes any input to it and resizes depth and sigma back.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from ecl_agent import checkpoint
from ecl_agent.depth_net import DepthNet, NetConfig, disp_to_depth
from ecl_agent.photometric import (edge_aware_smoothness, min_reprojection,
                                   reprojection_errors, uncertainty_nll)
from ecl_agent.warping import inverse_warp

CHECKPOINT = "depth"  # the run directory holds depth.pt
SIGMA_SOURCES = ("scales", "head")
SIGMA_FLOOR = 0.01  # of the depth: the least uncertainty a "scales" sigma carries
MAX_EVAL_DEPTH = 10.0  # metres; pixels beyond are left out of the metrics


@dataclass(frozen=True)
class DepthConfig:
    height: int = 128
    """Network working height (pixels, multiple of 32)."""
    width: int = 128
    """Network working width (pixels, multiple of 32)."""
    net: NetConfig = field(default_factory=NetConfig)
    """Architecture and depth range."""
    supervised: bool = False
    """Train on ground-truth depth instead of photometric reprojection."""
    steps: int = 400
    """Optimiser steps."""
    batch_size: int = 6
    lr: float = 1e-3
    """Adam learning rate; cosine-decayed to 5 % over the run."""
    num_sources: int = 2
    """Source frames per target (FramePairs: 2 = one per side, 1 = each side's nearest)."""
    pair_window: int = 8
    """Frames on each side searched for sources (FramePairs ``window``). 1 = immediate
    neighbours only: mid-walk targets, no close range (checkpoints from before this
    setting load as 1)."""
    nll_beta: float = 1.0
    """beta-NLL weight of the uncertainty loss (0 = plain NLL; see photometric.uncertainty_nll)."""
    ssim_weight: float = 0.85
    smooth_weight: float = 1e-3
    """Weight of edge-aware smoothness (divided by 2^scale)."""
    flip: bool = True
    """Random horizontal flips (image, pose and depth mirrored consistently)."""
    checkpoint_every: int = 100
    seed: int = 0

    def __post_init__(self):
        if self.pair_window < 1:
            raise ValueError(f"pair_window: expected >= 1, got {self.pair_window}")
        if self.height % 32 or self.width % 32 or self.height <= 0 or self.width <= 0:
            raise ValueError(f"height, width: expected positive multiples of 32, got "
                             f"{self.height}x{self.width}")
        for name in ("steps", "batch_size", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: expected >= 1, got {getattr(self, name)}")

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["net"] = {k: list(v) if isinstance(v, tuple) else v for k, v in d["net"].items()}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "DepthConfig":
        d = dict(d)
        net = {k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("net").items()}
        net.setdefault("norm", False)  # checkpoints from before the BatchNorm blocks
        d.setdefault("pair_window", 1)  # checkpoints from before the window
        return cls(net=NetConfig(**net), **d)


# --------------------------------------------------------------------------------------
# Training data: frames decoded once, at the working resolution, kept in memory
# --------------------------------------------------------------------------------------

@dataclass
class TrainingSet:
    """Frames of a split at the network resolution and the items to train on.

    ``rgb`` uint8 [N, h, w, 3]; ``depth`` float32 [N, h, w] metres (supervised only);
    ``targets`` int [M] frame rows; ``sources`` int [M, S] frame rows; ``T`` float32
    [M, S, 4, 4] target -> source camera; ``K`` float32 [3, 3] at h x w.
    """
    rgb: np.ndarray
    depth: np.ndarray | None
    targets: np.ndarray
    sources: np.ndarray
    T: np.ndarray
    K: np.ndarray

    def __len__(self) -> int:
        return len(self.targets)


def _read_rgb(path: Path, size: tuple[int, int]) -> np.ndarray:
    from ecl_sim.dataset import decode_rgb
    rgb = decode_rgb(path, path.read_bytes())
    return cv2.resize(rgb, size[::-1], interpolation=cv2.INTER_AREA)


def _read_depth(path: Path, size: tuple[int, int]) -> np.ndarray:
    from ecl_sim.dataset import DEPTH_SCALE, decode_u16
    d = decode_u16(path, path.read_bytes()).astype(np.float32) / np.float32(DEPTH_SCALE)
    return cv2.resize(d, size[::-1], interpolation=cv2.INTER_NEAREST)


def load_training_set(root: Path, split: str, cfg: DepthConfig, progress: bool = True) -> TrainingSet:
    """Decode the frames a run needs (pairs' frames, or every frame when supervised)."""
    from tqdm import tqdm
    from ecl_sim.dataset import frame_names
    from ecl_agent.depth_pairs import FramePairs, relative_pose
    from ecl_sim.camera import intrinsics
    pairs = FramePairs(root, split, num_sources=cfg.num_sources, rgb="uint8_hwc",
                       window=cfg.pair_window)
    index = pairs.frames.index
    if cfg.supervised:
        wanted = [(t, i) for t, m in enumerate(index.meta) for i in range(m["frames"])]
    else:
        wanted = sorted({(t, f) for t, i, srcs in pairs.pairs for f in (i, *srcs)})
    if not wanted:
        raise ValueError(f"{root}/{split}: no {'frames' if cfg.supervised else 'MoveAhead pairs'} to train on")
    row = {key: k for k, key in enumerate(wanted)}
    size = (cfg.height, cfg.width)
    rgb = np.empty((len(wanted), *size, 3), np.uint8)
    depth = np.empty((len(wanted), *size), np.float32) if cfg.supervised else None
    for k, (t, i) in enumerate(tqdm(wanted, desc="decode frames", disable=not progress)):
        m, d = index.meta[t], index.dirs[t]
        names = frame_names(i, m["rgb_format"])
        rgb[k] = _read_rgb(d / names["rgb"], size)
        if depth is not None:
            depth[k] = _read_depth(d / names["depth"], size)
    h0, w0 = index.meta[0]["size"]
    K = intrinsics(w0, h0).astype(np.float32)
    K[0] *= cfg.width / w0
    K[1] *= cfg.height / h0
    if cfg.supervised:
        n = len(wanted)
        return TrainingSet(rgb, depth, np.arange(n), np.zeros((n, 0), np.int64),
                           np.zeros((n, 0, 4, 4), np.float32), K)
    targets = np.array([row[(t, i)] for t, i, _ in pairs.pairs])
    sources = np.array([[row[(t, s)] for s in srcs] for t, _, srcs in pairs.pairs])
    T = np.stack([np.stack([relative_pose(index.meta[t]["pose"][i], index.meta[t]["pose"][s])
                            for s in srcs]) for t, i, srcs in pairs.pairs]).astype(np.float32)
    return TrainingSet(rgb, None, targets, sources, T, K)


def batch_indices(n: int, batch_size: int, step: int, seed: int) -> np.ndarray:
    """Item indices of optimiser step ``step``: epochs of seeded permutations, so a run
    resumed at any step draws exactly the batches of an uninterrupted one."""
    per_epoch = max(n // batch_size, 1)
    epoch, k = divmod(step, per_epoch)
    perm = np.random.default_rng([seed, epoch]).permutation(n)
    if n < batch_size:
        perm = np.resize(perm, batch_size)
    return perm[k * batch_size:(k + 1) * batch_size]


FLIP = torch.diag(torch.tensor([-1.0, 1.0, 1.0, 1.0]))


def make_batch(data: TrainingSet, idx: np.ndarray, flip: np.ndarray) -> dict:
    """Tensors of items ``idx``; items with ``flip`` True mirrored left-right (the
    principal point is the image centre, so K is unchanged and T becomes F T F)."""
    def img(rows):
        return torch.from_numpy(data.rgb[rows]).permute(0, 3, 1, 2).float().div_(255.0)
    fl = torch.from_numpy(flip)
    tgt = img(data.targets[idx])
    tgt = torch.where(fl[:, None, None, None], tgt.flip(-1), tgt)
    batch = {"target": tgt, "K": torch.from_numpy(data.K).expand(len(idx), 3, 3)}
    if data.depth is not None:
        d = torch.from_numpy(data.depth[data.targets[idx]])[:, None]
        batch["depth"] = torch.where(fl[:, None, None, None], d.flip(-1), d)
    s = data.sources.shape[1]
    if s:
        src = img(data.sources[idx].reshape(-1)).reshape(len(idx), s, *tgt.shape[1:])
        batch["sources"] = torch.where(fl[:, None, None, None, None], src.flip(-1), src)
        T = torch.from_numpy(data.T[idx])
        batch["T"] = torch.where(fl[:, None, None, None], FLIP @ T @ FLIP, T)
    return batch


# --------------------------------------------------------------------------------------
# Losses
# --------------------------------------------------------------------------------------

def _up(x: torch.Tensor, size) -> torch.Tensor:
    return x if x.shape[-2:] == size else F.interpolate(x, size=size, mode="bilinear",
                                                        align_corners=False)


def self_supervised_loss(out: dict, batch: dict, cfg: DepthConfig) -> dict:
    """Uncertainty-weighted, auto-masked minimum reprojection + smoothness, all scales."""
    tgt, src, T, K = batch["target"], batch["sources"], batch["T"], batch["K"]
    b, s = src.shape[:2]
    size = tgt.shape[-2:]
    with torch.no_grad():
        identity = reprojection_errors(src, tgt, cfg.ssim_weight)
    photo, smooth = 0.0, 0.0
    for k, (disp, log_sigma) in enumerate(zip(out["disp"], out["log_sigma"])):
        depth = disp_to_depth(_up(disp, size))
        warped, valid = inverse_warp(src.flatten(0, 1), depth.repeat_interleave(s, 0),
                                     T.flatten(0, 1), K.repeat_interleave(s, 0))
        errors = reprojection_errors(warped.unflatten(0, (b, s)), tgt, cfg.ssim_weight)
        err, mask = min_reprojection(errors, valid.unflatten(0, (b, s)), identity)
        photo = photo + uncertainty_nll(err, _up(log_sigma, size), mask, cfg.nll_beta)
        img_k = F.interpolate(tgt, size=disp.shape[-2:], mode="area")
        smooth = smooth + edge_aware_smoothness(disp, img_k) / 2 ** k
    n = len(out["disp"])
    photo, smooth = photo / n, smooth / n
    return {"loss": photo + cfg.smooth_weight * smooth, "photometric": photo,
            "smoothness": smooth, "automask": mask.float().mean()}


def supervised_loss(out: dict, batch: dict, cfg: DepthConfig) -> dict:
    """Laplace NLL of the log-depth error on pixels with a reading within the range."""
    gt = batch["depth"]
    valid = (gt > cfg.net.min_depth) & (gt <= cfg.net.max_depth)
    log_gt = torch.log(gt.clamp(min=cfg.net.min_depth))
    nll, l1 = 0.0, 0.0
    for disp, log_sigma in zip(out["disp"], out["log_sigma"]):
        err = (torch.log(disp_to_depth(_up(disp, gt.shape[-2:]))) - log_gt).abs()
        nll = nll + uncertainty_nll(err, _up(log_sigma, gt.shape[-2:]), valid, cfg.nll_beta)
        l1 = l1 + (err * valid).sum() / valid.sum().clamp(min=1)
    n = len(out["disp"])
    return {"loss": nll / n, "log_depth_l1": l1 / n}


# --------------------------------------------------------------------------------------
# Training loop
# --------------------------------------------------------------------------------------

SELF_SUPERVISED_ONLY = ("pair_window", "num_sources")  # settings a supervised run never reads


def _resume_config(ckpt: dict, cfg: DepthConfig, path: Path) -> DepthConfig:
    old = DepthConfig.from_dict(ckpt["config"])
    if old.supervised and cfg.supervised:
        old = dataclasses.replace(old, **{k: getattr(cfg, k) for k in SELF_SUPERVISED_ONLY})
    keep = dataclasses.replace(old, steps=cfg.steps)
    if dataclasses.replace(cfg, checkpoint_every=old.checkpoint_every) != \
            dataclasses.replace(keep, checkpoint_every=old.checkpoint_every):
        diff = [f.name for f in dataclasses.fields(cfg)
                if f.name not in ("steps", "checkpoint_every")
                and getattr(cfg, f.name) != getattr(old, f.name)]
        raise ValueError(f"{path}: checkpoint was trained with other settings ({', '.join(diff)});"
                         " use another --out or the same settings")
    return dataclasses.replace(keep, checkpoint_every=cfg.checkpoint_every)


def _lr(cfg: DepthConfig, step: int) -> float:
    return cfg.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * step / cfg.steps)))


def _restore(out: Path, cfg: DepthConfig) -> tuple:
    """(config, network, optimiser, step) of a fresh run, or of the one saved in ``out``
    (whose settings must agree, :func:`_resume_config`)."""
    ckpt = checkpoint.latest(out, CHECKPOINT)
    if ckpt is not None:
        cfg = _resume_config(ckpt, cfg, out / f"{CHECKPOINT}.pt")
    torch.manual_seed(cfg.seed)
    net = DepthNet(cfg.net)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    if ckpt is None:
        return cfg, net, opt, 0
    net.load_state_dict(ckpt["model"])
    opt.load_state_dict(ckpt["optimizer"])
    return cfg, net, opt, int(ckpt["step"])


def _train_step(net, opt, train_set: TrainingSet, loss_fn, cfg: DepthConfig, step: int
                ) -> dict:
    """One optimisation step (its learning rate, batch and flips are functions of the
    step); returns the losses."""
    for g in opt.param_groups:
        g["lr"] = _lr(cfg, step)
    idx = batch_indices(len(train_set), cfg.batch_size, step, cfg.seed)
    flip = np.random.default_rng([cfg.seed, step, 1]).random(len(idx)) < 0.5
    batch = make_batch(train_set, idx, flip & cfg.flip)
    losses = loss_fn(net(batch["target"]), batch, cfg)
    opt.zero_grad(set_to_none=True)
    losses["loss"].backward()
    opt.step()
    return losses


def train_depth(data: Path, out: Path, *, supervised: bool = False, steps: int | None = None,
                batch_size: int | None = None, seed: int = 0, progress: bool = True,
                split: str = "train", config: DepthConfig | None = None,
                stop_at: int | None = None, pair_window: int | None = None) -> dict:
    """Train (or resume) a depth model on ``data/split``; checkpoint ``out/depth.pt``.

    ``config`` gives every setting; ``supervised``, ``steps``, ``batch_size``, ``seed``
    and ``pair_window`` override it. Rerunning with the same ``out`` continues from the saved step
    and, with the same ``steps``, ends with exactly the weights of an uninterrupted run
    (deterministic given the seed; batches and the cosine learning-rate schedule are
    functions of the step). Raising ``steps`` on a finished run trains further on a
    stretched schedule. ``stop_at`` ends this call after that step (checkpointed), as an
    interruption would. Returns the mean losses of the last 50 steps of this call, the
    step reached, the wall time and the number of training items.
    """
    from tqdm import tqdm
    data, out = Path(data), Path(out)
    cfg = config or DepthConfig()
    cfg = dataclasses.replace(cfg, supervised=supervised, seed=seed,
                              steps=steps or cfg.steps, batch_size=batch_size or cfg.batch_size,
                              pair_window=pair_window or cfg.pair_window)
    cfg, net, opt, start = _restore(out, cfg)
    train_set = load_training_set(data, split, cfg, progress) if start < cfg.steps else None
    if train_set is not None and len(train_set) == 0:
        raise ValueError(f"{data}/{split}: no training items")
    loss_fn = supervised_loss if cfg.supervised else self_supervised_loss
    history: dict[str, list[float]] = {}
    t0 = time.time()

    def save(step: int) -> None:
        checkpoint.save(out / f"{CHECKPOINT}.pt", {
            "model": net.state_dict(), "optimizer": opt.state_dict(), "step": step,
            "config": cfg.to_dict(), "data": str(data), "split": split})

    net.train()
    bar = tqdm(total=cfg.steps, initial=start, desc="depth" + (" (supervised)" * cfg.supervised),
               disable=not progress, unit="step")
    end = cfg.steps if stop_at is None else min(cfg.steps, max(stop_at, start))
    for step in range(start, end):
        losses = _train_step(net, opt, train_set, loss_fn, cfg, step)
        for k, v in losses.items():
            history.setdefault(k, []).append(float(v.detach()))
        bar.update(1)
        bar.set_postfix(loss=f"{history['loss'][-1]:.4f}")
        if (step + 1) % cfg.checkpoint_every == 0:
            save(step + 1)
    bar.close()
    if end > start:
        save(end)
    result = {k: float(np.mean(v[-50:])) for k, v in history.items()}
    result.update(step=max(end, start), seconds=round(time.time() - t0, 1),
                  items=len(train_set) if train_set is not None else 0)
    return result


# --------------------------------------------------------------------------------------
# Inference
# --------------------------------------------------------------------------------------

GRADIENT_FLOOR = 0.01  # intensity / pixel: keeps sigma finite on textureless pixels


def image_gradient(rgb: torch.Tensor) -> torch.Tensor:
    """|grad I| [B, 1, H, W] (intensity per pixel) of the grey level of ``rgb`` [B, 3, H, W]
    in [0, 1], by central differences after a 3x3 box blur."""
    grey = F.avg_pool2d(F.pad(rgb.mean(1, keepdim=True), (1, 1, 1, 1), mode="replicate"), 3, 1)
    g = F.pad(grey, (1, 1, 1, 1), mode="replicate")
    gx = (g[..., 1:-1, 2:] - g[..., 1:-1, :-2]) / 2
    gy = (g[..., 2:, 1:-1] - g[..., :-2, 1:-1]) / 2
    return torch.sqrt(gx * gx + gy * gy)


def photometric_to_depth_sigma(depth: torch.Tensor, log_sigma: torch.Tensor,
                               rgb: torch.Tensor) -> torch.Tensor:
    """Depth uncertainty (m) from the photometric sigma, by first-order propagation.

    A depth error dd moves a pixel's reprojection by about ``f * b * dd / d^2`` pixels
    (focal length f px at this resolution, baseline b = one MoveAhead), which changes
    its intensity by ``|grad I|`` per pixel; so a photometric residual scale sigma_I
    means ``sigma_d = d^2 * sigma_I / (f * b * (|grad I| + floor))``: large far away,
    on textureless pixels and where the warp residual is large. All [B, 1, H, W].
    """
    from ecl_sim.actions import MOVE_STEP
    from ecl_sim.camera import intrinsics
    h, w = depth.shape[-2:]
    f = float(intrinsics(w, h)[0, 0])
    grad = image_gradient(rgb) + GRADIENT_FLOOR
    return depth * depth * torch.exp(log_sigma) / (f * MOVE_STEP * grad)


def scale_disagreement(disps: list[torch.Tensor], size: tuple[int, int]) -> torch.Tensor:
    """Depth uncertainty (m) [B, 1, *size] from a network's multi-scale disparities
    (finest first, each [B, 1, h, w]): the summed distance of every coarser head's depth
    from the finest head's, all upsampled to ``size``, plus ``SIGMA_FLOOR`` of the depth.
    The heads agree where the image pins the depth down and drift apart where only the
    smoothness prior fills it in."""
    if len(disps) < 2:
        raise ValueError("scale_disagreement: needs at least two scales")
    depths = [F.interpolate(disp_to_depth(d), size=size, mode="bilinear", align_corners=False)
              for d in disps]
    spread = sum((depths[0] - d).abs() for d in depths[1:])
    return spread + SIGMA_FLOOR * depths[0]


def default_sigma(cfg: DepthConfig) -> str:
    """The sigma source a model of ``cfg`` uses unless told (see the module docstring)."""
    return "head" if cfg.supervised else "scales"


class DepthModel:
    """A trained depth network behind a numpy interface (any input size).

    ``sigma`` picks the uncertainty source (:data:`SIGMA_SOURCES`; default
    :func:`default_sigma`).

    >>> model = DepthModel.load("runs/models/depth")          # doctest: +SKIP
    >>> depth, sigma = model.predict(rgb)                      # doctest: +SKIP

    ``rgb`` uint8 [H, W, 3] gives float32 depth and sigma [H, W], in metres.
    """

    def __init__(self, net: DepthNet, cfg: DepthConfig, sigma: str | None = None):
        self.net = net.eval()
        self.cfg = cfg
        self.sigma = _check_sigma(sigma if sigma is not None else default_sigma(cfg))

    @classmethod
    def load(cls, run_dir: str | Path) -> "DepthModel":
        """The model in ``run_dir/depth.pt``; a bad file raises CheckpointError naming it."""
        path = Path(run_dir) / f"{CHECKPOINT}.pt"
        ckpt = checkpoint.load(path)
        try:
            cfg = DepthConfig.from_dict(ckpt["config"])
            net = DepthNet(cfg.net)
            net.load_state_dict(ckpt["model"])
        except (KeyError, TypeError, ValueError, RuntimeError) as e:
            raise checkpoint.CheckpointError(path, f"not a depth checkpoint ({e})") from None
        return cls(net, cfg)

    def predict_batch(self, rgb: np.ndarray, sigma: str | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
        """``rgb`` uint8 [B, H, W, 3] -> (depth float32 [B, H, W] m, sigma float32 [B, H, W] m);
        ``sigma`` overrides the model's uncertainty source for this call."""
        source = sigma if sigma is not None else self.sigma
        depth, sigmas = self.predict_sources(rgb, (source,))
        return depth, sigmas[source]

    @torch.no_grad()
    def predict_sources(self, rgb: np.ndarray, sources=SIGMA_SOURCES
                        ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """One inference, several uncertainty sources: ``rgb`` uint8 [B, H, W, 3] ->
        (depth float32 [B, H, W] m, ``{source: sigma float32 [B, H, W] m}``)."""
        sources = tuple(_check_sigma(src) for src in sources)
        rgb = np.asarray(rgb)
        if rgb.ndim != 4 or rgb.shape[-1] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb: expected uint8 [B, H, W, 3], got {rgb.dtype} {rgb.shape}")
        b, h, w, _ = rgb.shape
        size = (self.cfg.width, self.cfg.height)
        small = np.stack([cv2.resize(im, size, interpolation=cv2.INTER_AREA)
                          if (h, w) != size[::-1] else im for im in rgb])
        x = torch.from_numpy(small).permute(0, 3, 1, 2).float().div_(255.0)
        out = self.net(x)
        depth = disp_to_depth(out["disp"][0])
        depth = F.interpolate(depth, size=x.shape[-2:], mode="bilinear", align_corners=False)
        maps = torch.cat([depth] + [self._sigma(src, out, depth, x) for src in sources], 1)
        maps = F.interpolate(maps, size=(h, w), mode="bilinear", align_corners=False)
        maps = maps.numpy().astype(np.float32)
        return maps[:, 0], {src: maps[:, 1 + k] for k, src in enumerate(sources)}

    def _sigma(self, source: str, out: dict, depth: torch.Tensor, x: torch.Tensor
               ) -> torch.Tensor:
        """Sigma [B, 1, h, w] (m) of one source at the network's input size."""
        if source == "scales":
            return scale_disagreement(out["disp"], x.shape[-2:])
        log_sigma = F.interpolate(out["log_sigma"][0], size=x.shape[-2:], mode="bilinear",
                                  align_corners=False)
        return (depth * torch.exp(log_sigma) if self.cfg.supervised
                else photometric_to_depth_sigma(depth, log_sigma, x))

    def predict(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``rgb`` uint8 [H, W, 3] -> (depth float32 [H, W] metres, sigma float32 [H, W] metres)."""
        rgb = np.asarray(rgb)
        if rgb.ndim != 3:
            raise ValueError(f"rgb: expected uint8 [H, W, 3], got {rgb.dtype} {rgb.shape}")
        depth, sigma = self.predict_batch(rgb[None])
        return depth[0], sigma[0]


def _check_sigma(source: str) -> str:
    if source not in SIGMA_SOURCES:
        raise ValueError(f"sigma: unknown source {source!r}; expected one of "
                         f"{', '.join(SIGMA_SOURCES)}")
    return source
