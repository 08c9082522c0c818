"""What an episode is, for the demonstration generator and the evaluation harness alike.

Episode ``index`` of ``split`` is played in the scene ``scenes[index % n]`` (the split's
scenes, :func:`ecl_sim.splits.list_scenes`, unless a caller names others). Its attempts
``0, 1, ...`` each take a seed from (split, index, attempt) and go through two steps:

1. :func:`prepare` (no simulator): the task is ``sample_task(spec, default_rng(seed))``,
   its program ``build_program`` (with the scene's knife), its instruction and step
   instructions ``describe(..., default_rng([seed, language_stream]), split, scene)``.
2. :func:`solve`: the env is reset with the seed, scene and task, the world settles, and
   the scripted expert must meet every goal condition, following the program.

An attempt that fails either step raises :class:`Rejected` with a short reason, and the
next attempt is tried; the first attempt that passes both is the episode.

Generation and evaluation draw from different seed streams, an :class:`EpisodeRule`
each, kept as they were when the two were written apart so that neither's episodes
changed: demonstrations hash ``ecl-sim/<split>/<seed>/<index>/<attempt>`` and describe
with stream 1; benchmark episodes hash ``ecl-sim-eval/<split>/<index>/<attempt>``,
describe with stream 2, and also reject a task whose settled world already meets a goal
condition (benchmark version 2). A benchmark episode is therefore not the demonstration
of the same (split, index).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Callable

import numpy as np

# The benchmark episodes' version: it changes whenever (split, index) would give another
# episode. 2: no goal condition may be met at the start (1 rejected only solved tasks).
BENCHMARK_VERSION = 2
MAX_TASK_ATTEMPTS = 10
NO_FEASIBLE_TASK = "no feasible task"


class Rejected(Exception):
    """An attempt that yields no episode; ``reason`` is a short, countable string and
    ``expert_ran`` says whether the expert had been run."""

    def __init__(self, reason: str, expert_ran: bool = True, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason
        self.expert_ran = expert_ran


class EpisodeUnavailable(RuntimeError):
    """No task of this episode's scene could be solved by the expert."""


def derive_seed(*parts) -> int:
    """A 31-bit seed from the sha256 of ``parts`` joined by ``/``."""
    h = hashlib.sha256("/".join(str(p) for p in parts).encode())
    return int.from_bytes(h.digest()[:4], "big") & 0x7FFFFFFF


@dataclass(frozen=True)
class EpisodeRule:
    """How one caller numbers its attempts' seeds and what else it rejects.

    ``namespace`` leads the hashed seed key; ``base_seed`` (the generator's ``--seed``)
    follows the split when set; the language generator draws from
    ``default_rng([seed, language_stream])``; ``reject_met_at_start`` rejects a task
    whose settled start already meets a goal condition; ``conventions``: the language
    takes the human conventions of :mod:`ecl_sim.language_conventions` (demonstrations;
    the benchmark's instructions stay as benchmark v2 froze them).
    """

    namespace: str
    language_stream: int
    base_seed: int | None = None
    reject_met_at_start: bool = False
    conventions: bool = False

    def attempt_seed(self, split: str, index: int, attempt: int) -> int:
        base = [] if self.base_seed is None else [int(self.base_seed)]
        return derive_seed(self.namespace, split, *base, int(index), int(attempt))


EVALUATION = EpisodeRule("ecl-sim-eval", language_stream=2, reject_met_at_start=True)


def generation_rule(seed: int = 0) -> EpisodeRule:
    """The demonstration generator's rule for its ``seed`` setting."""
    return EpisodeRule("ecl-sim", language_stream=1, base_seed=int(seed), conventions=True)


def scene_for(split: str, index: int, scenes: list[str] | None = None) -> str:
    """The scene of episode ``index``: ``scenes[index % n]`` (default: the split's)."""
    from ecl_sim.splits import list_scenes
    scenes = list_scenes(split) if scenes is None else list(scenes)
    if not scenes:
        raise ValueError(f"split {split!r} has no scenes")
    return scenes[int(index) % len(scenes)]


@dataclass(frozen=True)
class Prepared:
    """One attempt before the simulator runs: its seed, task, program and language
    (``task_desc`` and ``high_descs``, as :func:`ecl_sim.language.describe` gives them)."""

    seed: int
    task: dict
    program: list
    language: dict


def prepare(spec, split: str, seed: int, rule: EpisodeRule) -> Prepared:
    """Sample, program and describe the task of one attempt in ``spec``; raises
    :class:`Rejected` (:data:`NO_FEASIBLE_TASK`) when the scene has no feasible task."""
    from ecl_sim.language import describe
    from ecl_sim.programs import build_program
    from ecl_sim.tasks import knife_class, sample_task

    task = sample_task(spec, np.random.default_rng(seed))
    if task is None:
        raise Rejected(NO_FEASIBLE_TASK, expert_ran=False, detail=spec.scene_id)
    program = build_program(task, knife=knife_class(spec) or "Knife")
    language = describe(task, program, np.random.default_rng([seed, rule.language_stream]),
                        split=split, scene=spec,  # names and landmarks that fit this room
                        conventions=rule.conventions)
    return Prepared(int(seed), task, program, language)


def solve(env, spec, prepared: Prepared, rule: EpisodeRule,
          on_reset: Callable | None = None, on_step: Callable | None = None) -> dict:
    """Reset ``env`` to the attempt and run the scripted expert; return its result
    (:func:`ecl_sim.expert.run_expert`). ``on_reset(obs, info)`` sees the settled start,
    ``on_step`` every expert step. Raises :class:`Rejected` when the start already meets
    a goal condition (if the rule says so), the expert fails, or it misses a goal."""
    from ecl_sim.expert import ExpertFailure, run_expert

    obs, info = env.reset(seed=prepared.seed, options={"spec": spec, "task": prepared.task})
    if rule.reject_met_at_start and info["privileged"]["goal_conditions"][0] > 0:
        raise Rejected("a goal condition met at the start", expert_ran=False)
    if on_reset is not None:
        on_reset(obs, info)
    try:
        result = run_expert(env, prepared.task, on_step)
    except ExpertFailure as e:
        raise Rejected(e.reason, detail=str(e)) from None
    if not result["success"]:
        raise Rejected("goal not met", detail=f"{result['goal_met']}/{result['goal_total']}")
    if list(result["program"]) != list(prepared.program):
        raise RuntimeError("the expert's program differs from build_program's")
    return result


@dataclass(frozen=True)
class Episode:
    """One benchmark episode: everything an evaluation needs to replay it exactly."""

    split: str
    index: int
    scene_id: str
    seed: int
    task: dict
    instruction: str
    step_instructions: tuple[str, ...]
    expert_steps: int
    goal_total: int


def episode_seed(split: str, index: int, attempt: int) -> int:
    """The seed of attempt ``attempt`` of benchmark episode ``index`` of ``split``."""
    return EVALUATION.attempt_seed(split, index, attempt)


def make_episode(env, split: str, index: int) -> Episode:
    """Benchmark episode ``index`` of ``split``, solved by the expert in ``env``; raises
    :class:`EpisodeUnavailable` if none of its :data:`MAX_TASK_ATTEMPTS` attempts is."""
    from ecl_sim.splits import load_scene

    scene_id = scene_for(split, index)
    spec = load_scene(scene_id)
    reasons = []
    for attempt in range(MAX_TASK_ATTEMPTS):
        try:
            prepared = prepare(spec, split, episode_seed(split, index, attempt), EVALUATION)
            result = solve(env, spec, prepared, EVALUATION)
        except Rejected as r:
            reasons.append(r.reason)
            if r.reason == NO_FEASIBLE_TASK:  # no seed gives this scene a task
                break
            continue
        return Episode(split, index, scene_id, prepared.seed, prepared.task,
                       prepared.language["task_desc"], tuple(prepared.language["high_descs"]),
                       int(result["steps"]), int(result["goal_total"]))
    raise EpisodeUnavailable(f"{split} episode {index} ({scene_id}): no solvable task "
                             f"({', '.join(reasons)})")
