"""The executor's side of the agent: the :class:`World` it reads and asks, the action
dicts it yields, and the exceptions its skills raise."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Unreachable(Exception):
    """No path leads to the navigation goal on the current map."""


class SubgoalFailed(Exception):
    """A subgoal could not be completed; ``event`` names why for the error analysis
    (``target_not_found``, ``interaction_failed``), ``target`` what it was about."""

    def __init__(self, event: str, target: str):
        super().__init__(f"{event}: {target}")
        self.event, self.target = event, target


class World(Protocol):
    """What the executor reads and asks of the agent."""

    map: object  # ecl_agent.semantic_map.SemanticMap
    percept: object  # ecl_agent.perception.Percept of the current frame
    last_success: bool

    @property
    def pose(self) -> tuple[float, float, float, float]: ...

    def plan_step(self, goal_mask: np.ndarray) -> str | None: ...  # action, None = arrived
    # raises Unreachable when no path exists

    def search_goal(self, cls: str, rng: np.random.Generator, visited=()) -> tuple | None: ...

    def mask_point(self, mask: np.ndarray) -> np.ndarray | None: ...  # world xyz of a mask

    def event(self, name: str, **fields) -> None: ...

    def containers(self, cls: str) -> dict[str, float]: ...  # receptacle class -> P(holds cls)

    def set_nav_goal(self, xy) -> None: ...


def act(name: str, mask=None, intent: str | None = None) -> dict:
    """An action dict: ``{"action": name}``, with the interaction ``mask`` and the class
    it is meant for (``intent``) when acting on something."""
    a = {"action": name}
    if mask is not None:
        a["mask"] = mask
        a["intent"] = intent
    return a
