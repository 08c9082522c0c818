"""The program executor (ECL paper, Sec. 3.4): subgoal programs to low-level actions.

:class:`Executor` runs one program as a generator of action dicts: a full turn to map
around, then each subgoal's handler (:mod:`ecl_agent.executor.subgoals`), then ``Stop``.
A subgoal that cannot be completed logs an event the harness's error analysis reads
(``target_not_found``, ``interaction_failed``). A goto, pickup, put or toggle is then
tried again, up to ``max_retries`` times per episode, with the mapped instances of its
class around the agent given up (learned perception maps false detections, and a true
one may be out of reach from every cell it tried): the search resumes elsewhere, on a
map that has grown. Any other failure (inside a heat, cool or clean macro, which is not
safe to restart) ends the episode with ``Stop``.
"""

from __future__ import annotations

import math
from typing import Iterator

import numpy as np

from ecl_agent.executor import search
from ecl_agent.executor.config import DEFAULT, ExecutorConfig
from ecl_agent.executor.memory import SearchMemory
from ecl_agent.executor.skills import Skills
from ecl_agent.executor.subgoals import HANDLERS, acted_on
from ecl_agent.executor.world import SubgoalFailed, World, act


class Executor(Skills):
    """Runs one program; ``run()`` yields action dicts until ``Stop``. Deterministic given
    the world and ``seed`` (which seeds the exploration goals)."""

    def __init__(self, world: World, program: list[dict], seed: int | list[int] = 0,
                 config: ExecutorConfig = DEFAULT, alternatives: dict | None = None):
        super().__init__(world, config, SearchMemory(config))
        self.program = program
        # class in the program -> the other classes its words may mean, likeliest first
        # (the parser's reading of a family word such as "the knife")
        self.alternatives = {k: list(v) for k, v in (alternatives or {}).items()}
        self.rng = np.random.default_rng(seed)
        self.subgoal = 0
        self.handlers = dict(HANDLERS)  # subgoal action -> handler(executor, subgoal)

    def run(self) -> Iterator[dict]:
        yield from self.look_around()
        retries = 0
        k = 0
        while k < len(self.program):
            self.subgoal = k
            sg = self.program[k]  # read now: a subgoal may rewrite the rest
            try:
                yield from self.handlers[sg["action"]](self, sg)
            except SubgoalFailed as e:
                self.world.event(e.event, target=e.target, subgoal=k)
                if retries >= self.config.max_retries or sg["action"] not in self.config.retryable:
                    break
                retries += 1
                given_up = self.give_up_near(acted_on(sg))
                self.world.event("retry", subgoal=k, given_up=given_up)
                continue
            k += 1
        self.subgoal = len(self.program)
        yield act("Stop")

    def give_up_near(self, cls: str) -> int:
        """Forget the mapped instances of ``cls`` around the agent (where a subgoal on it
        just failed: a false detection, or one it cannot act on from anywhere it
        reached), so that the next try goes elsewhere; returns how many."""
        x, y = self.world.pose[:2]
        near = [tuple(i["centroid"][:3])
                for i in self.world.map.instances(cls, min_prob=self.config.weak_instance_prob)
                if math.hypot(i["centroid"][0] - x, i["centroid"][1] - y)
                <= self.config.give_up_radius]
        for centroid in near:
            self.memory.give_up(centroid)
        return len(near)

    # --- kept for tests/ecl_agent/test_container_prior.py ------------------------------
    @property
    def searched(self) -> list[tuple]:
        """The centroids of the closed receptacle stretches searched (the memory's list)."""
        return self.memory.searched

    def _next_to_search(self, cls: str) -> tuple[str, dict] | None:
        return search.next_to_search(self, cls)
