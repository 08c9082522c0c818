"""The program executor (ECL paper, Sec. 3.4): subgoal programs to low-level actions.

The executor is a generator of actions. Between two actions the agent updates its
world model (pose, map, current percept) from the new observation; the executor reads
it through the small :class:`World` interface, so the same executor drives the learned
agent and the oracle ablation, and scripted worlds in tests.

=============  ==============================================================================
module         concept
=============  ==============================================================================
``config``     :class:`ExecutorConfig`: every tuning constant, with its unit
``world``      :class:`World` (what it reads), action dicts, the exceptions its skills raise
``memory``     :class:`SearchMemory`: what the search remembers within an episode
``geometry``   boxes, headings and tilts, approach rings, a fixture's front, stretches
``skills``     :class:`Skills`: see, navigate, face, approach, interact, close what was opened
``search``     how ``GotoLocation`` finds a class: :data:`~search.STRATEGIES`, in order
``subgoals``   one handler per program subgoal, the Heat / Cool / Clean macros
``runner``     :class:`Executor`: runs the program, retries failed subgoals, then ``Stop``
=============  ==============================================================================

The search order is ``MapAndExplore -> InViewOrMapped -> WeakInstances -> LookInside ->
LookOn`` (:mod:`ecl_agent.executor.search`). The special cases the strategies and skills
handle, each measured on closed-loop episodes:

* facing fixtures: receptacles to open or look into, and basins to rinse in, are
  approached square in front of the side they face (:func:`front_side`); of a long row
  of cabinets, the nearest stretch;
* closing in: a target in view from its approach ring but read beyond reach (an
  estimated depth reads near things too far) is walked up to where it is seen;
* giving up on map instances: one found missing up close (moved, or a false detection)
  or that cannot be reached after ``max_misses`` tries is forgotten;
* a pickup that fails on a proposal in reach rejects that spot for that class (a table
  read as a knife): its proposals and the map instances over it are passed over;
* after slicing, the slices are looked for where the object was cut; a receptacle an
  object was put in is excluded only for that object's class;
* taking back what the agent put in an appliance or basin: the object-sized proposal
  lying where it went counts, even when grounding does not recognise it there;
* "the lamp" read as one kind of lamp when the room has only the other: the other.
"""

from ecl_agent.executor.config import DEFAULT, ExecutorConfig
from ecl_agent.executor.geometry import (
    approach_radii,
    axis_band,
    bbox_centre,
    clearance,
    front_band,
    front_side,
    horizon_toward,
    main_part,
    on_lattice,
    ring_mask,
    split_long,
    tilt_actions,
    turn_actions,
    yaw_toward,
)
from ecl_agent.executor.memory import SearchMemory
from ecl_agent.executor.runner import Executor
from ecl_agent.executor.search import STRATEGIES, Outcome, Target
from ecl_agent.executor.skills import Skills
from ecl_agent.executor.world import SubgoalFailed, Unreachable, World

MIN_INSTANCE_PROB = DEFAULT.min_instance_prob  # what the funnel counts as mapped

__all__ = [
    "DEFAULT", "ExecutorConfig", "Executor", "MIN_INSTANCE_PROB", "Outcome", "STRATEGIES",
    "SearchMemory", "Skills", "SubgoalFailed", "Target", "Unreachable", "World",
    "approach_radii", "axis_band", "bbox_centre", "clearance", "front_band", "front_side",
    "horizon_toward", "main_part", "on_lattice", "ring_mask", "split_long", "tilt_actions",
    "turn_actions", "yaw_toward",
]
