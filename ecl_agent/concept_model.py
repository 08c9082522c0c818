"""A trained concept learner at inference: proposal features -> the nearest concept.

Both training recipes (:mod:`ecl_agent.concept_recipe_paper`, the paper's;
:mod:`ecl_agent.concept_recipe_propagated`, the shipped one) write one checkpoint format,
``concepts.pt``:

* ``model``: the :class:`ProjectionMLP` (1024 -> 1024 -> D, LayerNorm, GELU) that maps a
  proposal feature into the concept space;
* ``targets`` float [C, D]: one vector per concept (the language model's word
  embeddings), ``classes`` the C catalog names in that order;
* ``config``: what the recipe was trained with (its config dataclass as a dict, under
  ``recipe_config``), plus what inference reads: ``descriptor`` (which proposal
  features), ``metric_cues``, ``calibration`` (the fitted probability scale),
  ``temperature``, ``unit_output``.

Distances ``d_c`` from a projected proposal to each concept's vector: class = nearest;
probabilities = ``softmax(-s d_c^2)`` with the fitted ``s`` (``"calibrated"``, the
default when the checkpoint has one) or the paper's softmax over classes of
``temperature / d_c`` (``"paper"``, temperature 0.1); the argmax is the same.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ecl_agent import checkpoint

CHECKPOINT = "concepts"
FEATURE_DIM = 1024
HIDDEN_DIM = 1024
TEMPERATURE = 0.1
PROBABILITY_MODES = ("calibrated", "paper")


class ProjectionMLP(nn.Module):
    """Proposal feature [N, 1024] -> concept space [N, D]; ``unit``: onto the unit sphere
    (checkpoints of an earlier cross-entropy objective of the paper's recipe)."""

    def __init__(self, d_in: int = FEATURE_DIM, d_hidden: int = HIDDEN_DIM, d_out: int = 384,
                 dropout: float = 0.1, unit: bool = False):
        super().__init__()
        self.net = nn.Sequential(nn.LayerNorm(d_in), nn.Linear(d_in, d_hidden),
                                 nn.LayerNorm(d_hidden), nn.GELU(), nn.Dropout(dropout),
                                 nn.Linear(d_hidden, d_out))
        self.unit = bool(unit)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.net(x)
        return F.normalize(y, dim=-1) if self.unit else y


class ConceptModel:
    """A trained concept learner: ``classes`` (catalog names), ``probabilities``, ``ground``.

    ``probability_mode``: ``"calibrated"`` = softmax over classes of ``-scale * d^2``
    with ``scale`` fitted on held-out training demonstrations
    (:func:`ecl_agent.concept_space.fit_scale`); ``"paper"`` = softmax of
    ``temperature / d`` (the paper's rule, ``temperature`` 0.1). Both share the argmax
    (nearest concept). A checkpoint without a fitted scale falls back to ``"paper"``.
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
        """The model of ``run_dir/concepts.pt``, of either recipe and any version."""
        ck = checkpoint.load(Path(run_dir) / f"{CHECKPOINT}.pt")
        targets = ck["targets"]
        cfg = ck.get("config", {})
        mlp = ProjectionMLP(FEATURE_DIM, HIDDEN_DIM, targets.shape[1],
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
