"""The executor's tuning constants, one frozen dataclass.

Each value was measured on closed-loop episodes and earned its place; the defaults are
what the shipped agent runs. Distances are metres in the map's frame, counts are per the
scope each line names (a navigation leg, a ``GotoLocation``, a search, an episode).
"""

from __future__ import annotations

from dataclasses import dataclass

from ecl_sim.actions import INTERACT_DISTANCE


@dataclass(frozen=True)
class ExecutorConfig:
    """What the executor's skills and search strategies may spend, and how near is near."""

    reach: float = INTERACT_DISTANCE - 0.06
    """Metres: proposals farther than this from the camera are not acted on."""
    approach: tuple[float, float] = (0.4, 1.0)
    """Metres: the ring of goal cells around a mapped instance (inner, outer radius)."""
    close_approach: tuple[float, float] = (0.2, 0.6)
    """Metres: the ring when coming closer (low receptacles, a second try, a re-look)."""
    head_on: float = 0.25
    """Metres: half-width of the band square in front of a receptacle."""
    clearance: float = 1.5
    """Metres of floor looked at to tell a fixture's front (free floor) from its back."""
    thin: float = 0.15
    """Metres: a fixture mapped thinner than this along one axis is only its face."""
    tie: float = 0.3
    """Metres of clearance within which two sides could both be a fixture's front."""
    stretch: float = 0.6
    """Metres: a long closed receptacle (a row of drawers) is searched in stretches this long."""
    second_view: float = 0.5
    """Metres: a second look into a receptacle is taken from at least this far aside."""
    max_parts: int = 4
    """Doors or drawers opened per receptacle stretch searched."""
    put_spot: float = 0.25
    """Metres: half-width of the box an object put down is looked for in, when the
    receptacle it went into is not mapped."""
    explore_horizon: float = 30.0
    """Degrees down: the camera tilt an exploration leg and its full turn are made at
    (level enough to map the room; the last look at a counter may have left it at 60,
    which maps only the floor at the agent's feet)."""
    turned_here: float = 0.3
    """Metres: an exploration leg that ends this close to where the last full turn was
    made does not turn again (a goal that cannot be walked to leaves it where it was)."""
    max_nav_steps: int = 120
    """Actions per navigation leg."""
    max_search_legs: int = 12
    """Exploration legs per ``GotoLocation`` before the later strategies."""
    max_approaches: int = 12
    """Walks up to mapped instances per ``GotoLocation`` (false detections are given up)."""
    max_look_inside: int = 10
    """Doors and drawers opened per episode to search inside."""
    max_inside_visits: int = 12
    """Closed receptacle stretches walked up to per episode to search inside."""
    max_look_on: int = 8
    """Open receptacle stretches walked up to per search, to look over them up close."""
    surface_stretch: float = 1.2
    """Metres: a long counter is looked over in stretches this long."""
    same_spot: float = 0.5
    """Metres: an opened part is looked for this close to where it was opened, to close it."""
    gone_radius: float = 0.2
    """Metres: a mapped instance this close to one given up is that one, given up too."""
    same_instance: float = 0.25
    """Metres: a stretch this close to one already searched or looked over is that one."""
    max_misses: int = 2
    """Failed approaches after which a mapped instance is given up."""
    min_instance_prob: float = 0.45
    """Probability: mapped instances at least this likely the class are gone to."""
    weak_instance_prob: float = 0.25
    """Probability: weaker instances down to this are walked up to when nothing surer is."""
    max_weak: int = 4
    """Weakly mapped instances checked up close per ``GotoLocation``."""
    min_act_prob: float = 0.5
    """Probability: a proposal is acted on only when at least this likely the target."""
    vouched_act_prob: float = 0.25
    """Probability: a proposal grounded this weakly is still acted on when its point lies
    in a mapped instance of the target (the map's fusion of many views vouches for it;
    perfect perception never needs this)."""
    max_failed_opens: int = 2
    """Failed opens per receptacle stretch searched; then the next stretch."""
    search_failures: int = 4
    """Failed opens per episode spent searching inside; then no more searching inside."""
    tall: float = 1.3
    """Metres: receptacles whose top is higher are looked into from the normal ring."""
    reject_radius: float = 0.2
    """Metres: proposals this close to a failed pickup's spot are passed over."""
    rejecting: tuple[str, ...] = ("PickupObject",)
    """Actions whose failure on a proposal in reach says "not that class there"."""
    put_there_min_prob: float = 0.01
    """Probability: an object the agent put away is taken back when at least this likely."""
    put_there_max_area: float = 0.2
    """Image fraction: a bigger proposal where the agent put something is the receptacle."""
    max_retries: int = 2
    """Failed subgoals tried again per episode, the mapped instances there given up."""
    retryable: tuple[str, ...] = ("GotoLocation", "PickupObject", "PutObject", "ToggleObject")
    """Subgoals that are safe to start afresh after a failure (not the macros)."""
    give_up_radius: float = 1.5
    """Metres: mapped instances this close to the agent when a subgoal fails are given up."""
    max_turns: int = 8
    """Turns on the spot in a row after which navigation counts as stuck (two full turns)."""
    max_blocked: int = 8
    """Blocked moves per navigation leg after which navigation counts as stuck."""
    max_interact_attempts: int = 4
    """Proposals tried (or re-approaches) per interaction before it fails."""
    max_close_attempts: int = 3
    """Parts tried when closing a receptacle that was opened to look inside."""


DEFAULT = ExecutorConfig()
