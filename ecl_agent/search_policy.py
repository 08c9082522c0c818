"""The learned semantic search policy (the paper's Table 4, "ECL w. depth + FILM's policy").

A small fully convolutional network reads the agent's partial semantic map (every class
channel, the explored cells and the obstacles, on a coarse window of the episode-start
frame, the frame every episode's map lives in) and the target class, and gives a
distribution over the window's cells: where the target is likely to be. It is trained
on train scenes with ground-truth semantic maps (:mod:`ecl_agent.search_policy_data`,
:mod:`ecl_agent.search_policy_train`): privileged supervision at training time, as
FILM's policy had.

:class:`SearchPolicy` has the interface of :class:`ecl_agent.search_prior.SearchPrior`
(``sample(cls, grid, explored, obstacle, rng)``, restricted to unexplored, not-obstacle
cells), plus the map itself (``semantic``: the map's class per cell), so the agent swaps
one for the other. Stored as ``search_policy.pt`` (format, version, config, weights,
optimiser, step).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ecl_agent import checkpoint
from ecl_agent.configs import from_dict, refuse_changes, setting
from ecl_agent.perception import CLASS_INDEX, CLASSES
from ecl_agent.search_policy_data import Window
from ecl_agent.search_prior import draw_goal

POLICY_FILE = "search_policy.pt"
FORMAT = "ecl-search-policy"
VERSION = 1
# settings a resumed run may change without training another model (min_explored is
# read at inference only)
RESUMABLE = ("steps", "checkpoint_every", "min_explored")


@dataclass(frozen=True)
class SearchPolicyConfig:
    """The search policy's window, network and training settings."""

    cell: float = setting(0.5, "window cell side, metres")
    extent: float = setting(8.0, "window half-width around the episode start, metres")
    width: int = setting(16, "channels of the network's first stage (doubled per stage)")
    embed: int = setting(32, "target-class embedding size")
    steps: int = setting(3000, "optimisation steps")
    batch: int = setting(32, "examples per step")
    lr: float = setting(2e-3, "Adam learning rate (cosine decay to 0.05 x lr)")
    sigma: float = setting(0.5, "target Gaussian around the target's cells, metres")
    max_stops: int = setting(5, "most random-walk stops revealed in a partial map")
    scenes: int = setting(0, "train scenes used (0: all)")
    seed: int = setting(0, "random seed (initialisation, examples)")
    checkpoint_every: int = setting(250, "steps between checkpoints")
    min_explored: float = setting(0.2, "share of a window cell's map cells that must be "
                                       "explored for the policy to see it explored")

    def __post_init__(self):
        for name in ("cell", "extent", "lr", "sigma", "min_explored"):
            if not getattr(self, name) > 0:
                raise ValueError(f"search policy config: {name} must be > 0, got "
                                 f"{getattr(self, name)!r}")
        for name in ("width", "embed", "steps", "batch", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"search policy config: {name} must be >= 1, got "
                                 f"{getattr(self, name)!r}")
        if self.scenes < 0 or self.max_stops < 0:
            raise ValueError("search policy config: scenes and max_stops must be >= 0")

    @property
    def window(self) -> Window:
        return Window(self.cell, self.extent)


def _block(cin: int, cout: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, padding=dilation, dilation=dilation),
                         nn.GroupNorm(8, cout), nn.ReLU(inplace=True))


class PolicyNet(nn.Module):
    """[B, C + 2, n, n] maps + [B] target classes -> [B, n, n] logits. The map's
    channels are mixed per cell (1x1) and modulated by the target's embedding (scale and
    shift per channel), then a three-stage encoder (strides 1, 2, 4; dilated context at
    the coarsest) and a decoder with skip connections."""

    def __init__(self, num_classes: int, width: int = 16, embed: int = 32):
        super().__init__()
        w = width
        self.embed = nn.Embedding(num_classes, embed)
        self.stem = nn.Conv2d(num_classes + 2, w, 1)
        self.film = nn.Linear(embed, 2 * w)
        self.s1 = _block(w, w)
        self.s2 = _block(w, 2 * w, stride=2)
        self.s3 = nn.Sequential(_block(2 * w, 4 * w, stride=2), _block(4 * w, 4 * w, dilation=2),
                                _block(4 * w, 4 * w, dilation=4))
        self.u2 = _block(6 * w, 2 * w)
        self.u1 = _block(3 * w, w)
        self.head = nn.Conv2d(w, 1, 1)

    def forward(self, maps: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        scale, shift = self.film(self.embed(target)).chunk(2, dim=1)
        x = self.stem(maps) * (1 + scale[..., None, None]) + shift[..., None, None]
        x1 = self.s1(torch.relu(x))
        x2 = self.s2(x1)
        x3 = self.s3(x2)
        up = nn.functional.interpolate
        y2 = self.u2(torch.cat([up(x3, size=x2.shape[-2:]), x2], 1))
        y1 = self.u1(torch.cat([up(y2, size=x1.shape[-2:]), x1], 1))
        return self.head(y1)[:, 0]


def masked_log_softmax(logits: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """log p over each example's ``valid`` cells ([B, n, n]; -inf elsewhere)."""
    flat = logits.flatten(1).masked_fill(~valid.flatten(1), float("-inf"))
    return torch.log_softmax(flat, dim=1).view_as(logits)


def policy_loss(logits: torch.Tensor, goal: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Cross-entropy between the target distribution ``goal`` and the policy over the
    valid cells, averaged over the batch."""
    logp = masked_log_softmax(logits, valid)
    return -(goal * torch.where(valid, logp, torch.zeros_like(logp))).flatten(1).sum(1).mean()


class SearchPolicy:
    """A trained :class:`PolicyNet` with the sampling interface of ``SearchPrior``."""

    reads_map = True  # the agent passes its map's classes (``semantic``) to :meth:`sample`

    def __init__(self, net: PolicyNet, config: SearchPolicyConfig, step: int = 0):
        self.net = net.eval()
        self.config = config
        self.window = config.window
        self.step = int(step)
        self.count = self.step  # non-zero when trained, like SearchPrior.count

    # --- inputs -----------------------------------------------------------------------------
    def _window_cells(self, grid) -> tuple[np.ndarray, np.ndarray]:
        """The window cell (ci, cj) under each cell of the map's ``grid`` (may lie outside)."""
        xs, ys = grid.centres
        w = self.window
        return (np.floor((xs + w.extent) / w.cell).astype(np.int64),
                np.floor((ys + w.extent) / w.cell).astype(np.int64))

    def map_inputs(self, grid, explored: np.ndarray, obstacle: np.ndarray,
                   semantic: np.ndarray) -> np.ndarray:
        """float32 [C + 2, n, n]: the map resampled onto the window. A window cell holds a
        class if any of its map cells does, is explored when at least ``min_explored``
        of its map cells are, and is an obstacle if any explored map cell is."""
        n = self.window.n
        ci, cj = self._window_cells(grid)
        ok = (ci >= 0) & (ci < n) & (cj >= 0) & (cj < n)
        flat = (ci * n + cj)[ok]
        counts = np.bincount(flat, minlength=n * n).astype(np.float64)
        seen = np.bincount(flat, weights=explored[ok], minlength=n * n)
        maps = np.zeros((len(CLASSES) + 2, n * n), np.float32)
        labels = semantic[ok].astype(np.int64)
        has = labels >= 0
        maps[labels[has], flat[has]] = 1.0
        maps[-2] = seen >= self.config.min_explored * np.maximum(counts, 1)
        maps[-2] *= counts > 0
        maps[-1] = np.bincount(flat, weights=(obstacle & explored)[ok], minlength=n * n) > 0
        return maps.reshape(-1, n, n)

    @torch.no_grad()
    def probabilities(self, maps: np.ndarray, cls: str) -> np.ndarray:
        """float32 [n, n]: the policy's distribution for ``cls`` over the window's cells
        that ``maps`` (:meth:`map_inputs`) shows unexplored (all zeros when none is)."""
        if cls not in CLASS_INDEX:
            raise ValueError(f"search policy: unknown class {cls!r}")
        x = torch.from_numpy(np.ascontiguousarray(maps))[None]
        valid = x[:, -2] < 0.5
        if not valid.any():  # the map has looked everywhere: nothing left to suggest
            return np.zeros(maps.shape[1:], np.float32)
        logits = self.net(x, torch.tensor([CLASS_INDEX[cls]]))
        return masked_log_softmax(logits, valid).exp()[0].numpy()

    def sample(self, cls: str, grid, explored: np.ndarray, obstacle: np.ndarray,
               rng: np.random.Generator, semantic: np.ndarray | None = None):
        """A goal (x, y) on ``grid`` where ``cls`` is likely to be: a map cell drawn with
        the policy's probability of its window cell, among the unexplored, not-obstacle
        cells; None for an unknown class or when no such cell has mass. ``semantic``: the
        map's class per cell (-1 for none); without it the policy sees no classes."""
        if cls not in CLASS_INDEX:
            return None
        if semantic is None:
            semantic = np.full(explored.shape, -1, np.int16)
        probs = self.probabilities(self.map_inputs(grid, explored, obstacle, semantic), cls)
        n = self.window.n
        ci, cj = (np.clip(c, 0, n - 1) for c in self._window_cells(grid))
        weight = probs[ci, cj].astype(np.float64) * (~explored) * (~obstacle)
        return draw_goal(weight, grid, rng, min_total=1e-12)

    # --- files ------------------------------------------------------------------------------
    @classmethod
    def load(cls, run_dir: str | Path) -> "SearchPolicy":
        payload = read_checkpoint(Path(run_dir) / POLICY_FILE)
        config = from_dict(SearchPolicyConfig, payload["config"])
        net = build_net(config)
        net.load_state_dict(payload["model"])
        return cls(net, config, payload["step"])


def build_net(config: SearchPolicyConfig) -> PolicyNet:
    return PolicyNet(len(CLASSES), config.width, config.embed)


def read_checkpoint(path: Path, config: SearchPolicyConfig | None = None) -> dict:
    """A checkpoint's payload, checked: its format, version and class list (and, given a
    ``config``, that it was trained with the same settings outside :data:`RESUMABLE`).
    Errors name the file."""
    payload = checkpoint.load(path)
    if payload.get("format") != FORMAT:
        raise checkpoint.CheckpointError(path, f"not a search policy (format "
                                               f"{payload.get('format')!r}, expected {FORMAT!r})")
    if payload.get("version") != VERSION:
        raise checkpoint.CheckpointError(path, f"search policy format version "
                                               f"{payload.get('version')!r}; this code reads "
                                               f"{VERSION} (train into a new --out)")
    if payload.get("classes") != list(CLASSES):
        raise checkpoint.CheckpointError(path, "trained for another class list")
    try:
        stored = from_dict(SearchPolicyConfig, payload["config"])
    except (KeyError, TypeError, ValueError) as e:
        raise checkpoint.CheckpointError(path, f"unreadable config ({e})") from None
    if config is not None:
        refuse_changes(path, stored, config, ignore=RESUMABLE)
    return payload


def write_checkpoint(path: Path, net: PolicyNet, optimizer, config: SearchPolicyConfig,
                     step: int, history: list) -> Path:
    return checkpoint.save(path, {
        "format": FORMAT, "version": VERSION, "classes": list(CLASSES),
        "config": asdict(config), "model": net.state_dict(),
        "optimizer": optimizer.state_dict(), "step": int(step), "history": list(history)})
