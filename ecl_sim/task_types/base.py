"""What one task type is: its parameters, goal conditions, feasibility, program and wording.

A :class:`TaskType` is plain, frozen data plus three functions. Everything the suite
does per type reads one of its fields: :mod:`ecl_sim.tasks` (validation, goal
conditions, feasibility), :mod:`ecl_sim.programs` (the subgoal program) and
:mod:`ecl_sim.language` (the goal sentence). The seven ALFRED types live one per module
in this package; :mod:`ecl_sim.task_types.registry` holds them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

# The optional class parameters of a task; each type requires some and forbids the rest.
CLASS_PARAMS: tuple[str, ...] = ("parent_target", "mrecep_target", "toggle_target")

# The goal-sentence shapes a type's templates must provide (see ecl_sim.language).
GOAL_SHAPES: tuple[str, ...] = ("imperative", "terse", "goal_first", "i_want", "sequence",
                                "unseen_goal_first")


@dataclass(frozen=True)
class StateChange:
    """A change of the object's state on the way to its receptacle (clean / heat / cool)."""

    flag: str                # the event flag in the world-state snapshot ("hot")
    prop: str                # the catalog property the object must have ("heatable")
    appliance: str           # the fixture where it happens; never the goal receptacle
    needs: tuple[str, ...]   # other fixtures the change needs (a Faucet for the sink)
    action: str              # the program's macro subgoal ("HeatObject")
    word: str                # what the grammar calls it ("heat": verbs, adjectives)

    def as_row(self) -> tuple[str, str, str, tuple[str, ...]]:
        """``(flag, prop, appliance, needs)``, the row of ``tasks.STATE_CHANGES``."""
        return self.flag, self.prop, self.appliance, self.needs


@dataclass(frozen=True)
class GoalLanguage:
    """How goal sentences of a type are worded.

    ``family`` names types that share wording ("place" for simple and two_obj);
    ``templates`` maps each of :data:`GOAL_SHAPES` to its templates (slots as
    :mod:`ecl_sim.language` fills them); ``clauses(rng)`` gives the clause keys of a
    composed multi-step goal (``["pick", "put"]``); ``receptacle_verbs`` lets the
    goal use the receptacle's own verbs ("throw away" for a GarbageCan, "store" for a
    Fridge, "hang" for a towel holder).
    """

    family: str
    templates: Mapping[str, tuple[str, ...]]
    clauses: Callable
    receptacle_verbs: bool = False


@dataclass(frozen=True)
class TaskType:
    """One task type.

    ``label`` is the short name tables and plots use ("two objects"). ``rank`` orders
    the registry (the benchmark's order: sampling draws a type by its
    position, tables list types in it). ``required_params`` are the class parameters
    the type takes (:data:`CLASS_PARAMS`; the rest must be None).
    ``count(task, goal_cls, objects, state) -> (met, total)`` counts the goal
    conditions before the sliced ones, and its docstring states them.
    ``program(task, goal_cls, knife) -> [subgoal]`` expands the task into subgoals.
    ``objects`` is how many goal objects the type places (2 for two_obj): a sliced
    variant adds that many conditions, that many must fit the parent together, and the
    grammar says them in the plural. ``free_needed``: an unsliced task needs this many
    target objects not already in a parent_target instance at the start (a sliced one,
    when it is not 0, needs one).
    """

    name: str
    label: str
    rank: int
    required_params: tuple[str, ...]
    count: Callable
    program: Callable
    language: GoalLanguage
    state_change: StateChange | None = None
    objects: int = 1
    free_needed: int = 0

    @property
    def slice_conditions(self) -> int:
        """Goal conditions a sliced variant adds (ALFRED: two for two_obj, one otherwise)."""
        return self.objects
