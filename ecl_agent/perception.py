"""What the agent makes of one frame: depth with uncertainty, and grounded proposals.

:class:`Percept` is the plain-data result the map constructor and the executor use.
Two sources produce it:

* :class:`LearnedPerception` -- the trained modules: self-supervised (or supervised)
  depth with σ, class-agnostic proposals, and the concept learner's class probabilities
  (ECL and ECL w. depth);
* :class:`OraclePerception` -- ground-truth depth and instance masks with their classes,
  for the ECL-Oracle ablation (the harness only gives these to ``access="oracle"``).

Class probabilities are columns in :data:`CLASSES` order (ecl_sim's catalog order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ecl_agent import metric_cues as mc
from ecl_sim.camera import pixel_rays
from ecl_sim.catalog import CATALOG

CLASSES: tuple[str, ...] = tuple(CATALOG)
CLASS_INDEX = {c: i for i, c in enumerate(CLASSES)}
HELD_JUMP = 0.05  # metres: a range step this big separates the held object from the room
HELD_MAX_SHARE = 0.25  # a held object covers at most this share of the image
ORACLE_SIGMA = 0.02  # metres: ground-truth depth is nearly exact


@dataclass
class Percept:
    depth: np.ndarray  # float32 [H, W] metres
    sigma: np.ndarray  # float32 [H, W] metres
    masks: np.ndarray  # bool [N, H, W]
    probs: np.ndarray  # float32 [N, C], rows sum to 1

    def segments(self) -> np.ndarray:
        """int [H, W]: the proposal each pixel belongs to (-1 = none; smaller masks win
        where proposals overlap, so an apple on a counter stays an apple)."""
        h, w = self.depth.shape
        seg = np.full((h, w), -1, dtype=np.int64)
        if len(self.masks):
            for k in np.argsort(-self.masks.reshape(len(self.masks), -1).sum(1)):
                seg[self.masks[k]] = k
        return seg

    def hide(self, region: np.ndarray) -> None:
        """Forget the pixels of ``region`` (the held object): they leave the map, and the
        proposals mostly inside it are dropped."""
        self.hidden = region
        if len(self.masks):
            area = self.masks.reshape(len(self.masks), -1).sum(1)
            inside = (self.masks & region).reshape(len(self.masks), -1).sum(1)
            keep = inside < 0.5 * np.maximum(area, 1)
            self.masks, self.probs = self.masks[keep], self.probs[keep]

    def depth_for_map(self) -> np.ndarray:
        """Depth with hidden pixels set to 0 (no reading)."""
        hidden = getattr(self, "hidden", None)
        return self.depth if hidden is None else np.where(hidden, 0.0, self.depth)

    def ranges(self) -> np.ndarray:
        """float32 [H, W]: Euclidean distance (m) from the camera to each pixel's point."""
        if getattr(self, "_ranges", None) is None:
            h, w = self.depth.shape
            scale = np.linalg.norm(pixel_rays(w, h), axis=-1)
            self._ranges = (self.depth * scale).astype(np.float32)
        return self._ranges

    def distance(self, k: int) -> float:
        """Distance (m) to the near side of proposal k: the 10th percentile of its pixels'
        ranges (the simulator's reach is measured to the target's nearest point)."""
        r = self.ranges()[self.masks[k]]
        r = r[np.isfinite(r) & (r > 0)]
        return float(np.percentile(r, 10)) if r.size else float("inf")

    def candidates(self, cls: str, max_distance: float = float("inf"),
                   min_ratio: float = 0.6, min_prob: float = 0.0
                   ) -> list[tuple[int, float, float]]:
        """Proposals grounded as ``cls``: ``(index, probability, distance m)``, most likely
        first. A proposal qualifies when ``cls`` holds at least ``min_ratio`` of its
        best class's probability and at least ``min_prob``, and its near side is within
        ``max_distance``."""
        if not len(self.masks):
            return []
        c = CLASS_INDEX[cls]
        best = self.probs.max(axis=1)
        out = []
        p = self.probs[:, c]
        for k in np.flatnonzero((p >= min_ratio * best) & (p >= min_prob)):
            dist = self.distance(int(k))
            if dist <= max_distance:
                out.append((int(k), float(self.probs[k, c]), dist))
        return sorted(out, key=lambda t: (-t[1], t[2]))


def held_region(ranges: np.ndarray, near: np.ndarray, hand_uv, jump: float = HELD_JUMP,
                max_share: float = HELD_MAX_SHARE) -> np.ndarray | None:
    """The held object's pixels: the near region at (or nearest) the hand pixel. When
    that region is large (the object touches a near door or wall in the image), only its
    smooth part there (no range step over ``jump`` m between neighbours) is kept. Grown
    by two pixels; empty when nothing near lies close to the hand pixel; None when even
    the smooth part is too large to be a held object (then the caller falls back on a
    silhouette seen before)."""
    region = _component_at(near, hand_uv)
    if region.sum() > max_share * near.size:
        r = np.where(np.isfinite(ranges), ranges, 0.0)
        gy, gx = np.gradient(r)
        region = _component_at(region & (np.hypot(gx, gy) < jump), hand_uv)
        if region.sum() > max_share * near.size:
            return None
    return ndimage.binary_dilation(region, iterations=2) & near


def held_proposal(masks: np.ndarray, hand_uv, max_share: float = HELD_MAX_SHARE
                  ) -> np.ndarray | None:
    """The held object's pixels by segmentation: the smallest proposal over the hand
    pixel's 5 x 5 neighbourhood (the held object rides there, in front of the room), or
    None when none is or it is too large to be a held object. For a depth that does not
    see the held object near (a self-supervised one: an object moving with the camera
    shows no parallax, so it reads far away, and would be mapped as an obstacle ahead)."""
    k = held_index(masks, hand_uv, max_share)
    return None if k is None else ndimage.binary_dilation(masks[k], iterations=2)


def held_index(masks: np.ndarray, hand_uv, max_share: float = HELD_MAX_SHARE) -> int | None:
    """The index of :func:`held_proposal`'s proposal (None when there is none)."""
    if not len(masks):
        return None
    h, w = masks.shape[1:]
    u, v = int(np.clip(hand_uv[0], 0, w - 1)), int(np.clip(hand_uv[1], 0, h - 1))
    patch = masks[:, max(0, v - 2):v + 3, max(0, u - 2):u + 3].any((1, 2))
    if not patch.any():
        return None
    area = masks.reshape(len(masks), -1).sum(1)
    k = int(np.flatnonzero(patch)[np.argmin(area[patch])])
    return None if area[k] > max_share * h * w else k


def _component_at(mask: np.ndarray, uv) -> np.ndarray:
    """The 8-connected component(s) of ``mask`` nearest pixel ``uv`` (within a quarter
    of the image size), as a mask."""
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
    if n == 0:
        return np.zeros_like(mask)
    h, w = mask.shape
    u, v = int(np.clip(uv[0], 0, w - 1)), int(np.clip(uv[1], 0, h - 1))
    ys, xs = np.nonzero(labels)
    d = np.hypot(xs - u, ys - v)
    if d.min() > max(h, w) / 4:
        return np.zeros_like(mask)
    close = d <= d.min() + 2
    return np.isin(labels, np.unique(labels[ys[close], xs[close]]))


def _resample_probs(probs: np.ndarray, classes: list[str]) -> np.ndarray:
    """Re-order a model's class columns into :data:`CLASSES` order (missing = 0)."""
    out = np.zeros((probs.shape[0], len(CLASSES)), dtype=np.float32)
    for j, c in enumerate(classes):
        if c in CLASS_INDEX:
            out[:, CLASS_INDEX[c]] = probs[:, j]
    s = out.sum(axis=1, keepdims=True)
    return out / np.maximum(s, 1e-9)


class LearnedPerception:
    """Depth + proposals + concepts from trained models (the ECL agent's perception)."""

    def __init__(self, depth_model, proposal_model, concept_model, min_score: float = 0.0):
        self.depth_model = depth_model
        self.proposal_model = proposal_model
        self.concept_model = concept_model
        self.min_score = min_score

    def perceive(self, observation: dict, horizon: float | None = None) -> Percept:
        """``horizon``: the camera tilt (degrees, from odometry); needed by a concept model
        trained with metric cues."""
        rgb = observation["rgb"]
        depth, sigma = self.depth_model.predict(rgb)
        props = self.proposal_model.propose(rgb)
        keep = np.asarray(props.scores) >= self.min_score
        masks = np.asarray(props.masks)[keep]
        probs = self.ground(masks, np.asarray(props.features)[keep], depth, horizon)
        return Percept(depth.astype(np.float32), sigma.astype(np.float32), masks.astype(bool),
                       probs)

    def ground(self, masks: np.ndarray, features: np.ndarray, depth: np.ndarray,
               horizon: float | None) -> np.ndarray:
        """float32 [N, len(CLASSES)] class probabilities of proposals (``masks`` [N, H, W],
        ``features`` [N, 1024]); a concept model trained with metric cues gets them from
        ``depth`` and the camera tilt ``horizon`` (degrees)."""
        if not len(masks):
            return np.zeros((0, len(CLASSES)), np.float32)
        if getattr(self.concept_model, "metric_cues", False):
            if horizon is None:
                raise ValueError("this concept model needs metric cues: pass the camera "
                                 "horizon to perceive()")
            features = mc.add_cues(features, masks, depth, horizon)
        probs = self.concept_model.probabilities(features)
        return _resample_probs(np.asarray(probs), list(self.concept_model.classes)
                               ).astype(np.float32)


class OraclePerception:
    """Ground-truth depth and segmentation (needs ``access="oracle"`` observations)."""

    def __init__(self, min_pixels: int = 4):
        self.min_pixels = min_pixels

    def perceive(self, observation: dict, horizon: float | None = None) -> Percept:
        if "instance" not in observation:
            raise ValueError("OraclePerception needs oracle observations (depth, instance, "
                             "instance_classes); the agent must declare access='oracle'")
        inst, classes = observation["instance"], observation["instance_classes"]
        ids, counts = np.unique(inst, return_counts=True)
        keep = [int(i) for i, n in zip(ids, counts)
                if i != 0 and n >= self.min_pixels and classes.get(int(i)) in CLASS_INDEX]
        masks = np.stack([inst == i for i in keep]) if keep else \
            np.zeros((0,) + inst.shape, bool)
        probs = np.zeros((len(keep), len(CLASSES)), np.float32)
        for k, i in enumerate(keep):
            probs[k, CLASS_INDEX[classes[i]]] = 1.0
        depth = np.asarray(observation["depth"], np.float32)
        return Percept(depth, np.full_like(depth, ORACLE_SIGMA), masks, probs)
