"""The floors every results table reports beside a learned agent.

* :class:`NoopAgent` (``noop``) stops at once. On a benchmark whose episodes never start
  with a goal condition already met (:func:`ecl_sim.tasks.sample_task`) it scores
  SR = GC = 0: anything above that is a bug in the benchmark, not skill.
* :class:`RandomAgent` (``random``) picks each step uniformly among ALFRED's twelve
  actions (never ``Stop``: it ends at the step or failure limit), and acts on a random
  box of the frame. Its randomness comes from the episode's seed alone.

Both speak :mod:`ecl_sim.agent` with ``access="sensors"``.
"""

from __future__ import annotations

import numpy as np

from ecl_sim.actions import INTERACTION, NAVIGATION
from ecl_sim.agent import EpisodeStart

MASK_SIDES = (0.1, 0.4)  # a random mask's side, as a fraction of the frame's


class NoopAgent:
    """Stops on its first step."""

    access = "sensors"
    name = "noop"

    def reset(self, start: EpisodeStart) -> None:
        pass

    def act(self, observation: dict) -> dict:
        return {"action": "Stop"}


class RandomAgent:
    """Uniform over navigation and interaction actions; interactions on a random box."""

    access = "sensors"
    name = "random"
    actions = NAVIGATION + INTERACTION

    def __init__(self, seed: int = 0):
        self.seed = seed

    def reset(self, start: EpisodeStart) -> None:
        self.rng = np.random.default_rng([self.seed, start.seed])
        self.shape = (start.height, start.width)

    def act(self, observation: dict) -> dict:
        name = self.actions[int(self.rng.integers(len(self.actions)))]
        if name not in INTERACTION:
            return {"action": name}
        return {"action": name, "mask": random_box(self.rng, self.shape)}


def random_box(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """A boolean mask of ``shape`` holding one axis-aligned box of random size
    (:data:`MASK_SIDES` of each side) at a random place inside the frame."""
    h, w = shape
    bh, bw = (max(1, int(round(s * rng.uniform(*MASK_SIDES)))) for s in (h, w))
    top, left = int(rng.integers(h - bh + 1)), int(rng.integers(w - bw + 1))
    mask = np.zeros(shape, bool)
    mask[top:top + bh, left:left + bw] = True
    return mask
