"""Conventions people follow when they name things, which the base grammar lacks.

Crowd workers call a ladle "the spoon" and a mug "the cup" even where the room has
spoons and cups; they say "under the sink" for the cabinet below it, "the sink" for the
bathroom counter it is set in, and "put the plate away" without saying where away is
(a cabinet). The grammar (:mod:`ecl_sim.language`) takes these liberties only when
asked (``describe(..., conventions=True)``): training text and demonstrations use them;
the benchmark's episodes are phrased without them, so their instructions stay those
that benchmark v2 froze. With conventions off, not one extra number is drawn.

The conventions were chosen by reading what the human ALFRED valid_seen set does (a
development set: none of its sentences is used); the rates are rough shares of it.
"""

from __future__ import annotations

import re

# A class goes by its looser name (ecl_sim.language_lexicon.LOOSE_NAMES) even where the
# room has the class that owns the name: a ladle is "the spoon" beside real spoons.
HABIT_RATE = 0.3
HABITUAL_NAMES: dict[str, tuple[str, ...]] = {"Mug": ("cup",), "Ladle": ("spoon",)}

# A bathroom counter is "the sink" it holds ("put the soap on the sink").
SINK_COUNTER_RATE = 0.15

# "in the cabinet under the sink" said as "under the sink" (goals only).
UNDER_SINK_RATE = 0.5
_UNDER_SINK = re.compile(r"\b(?:in|into|inside|inside of|in to|within) (the|a) "
                         r"(?:\w+ )?(?:cabinet|cupboard) (?:under|below|beneath) the sink\b")

# A goal that puts the thing in a cabinet says only "away".
PUT_AWAY_RATE = 0.1
PUT_AWAY: tuple[str, ...] = ("put {the_st_obj} away", "put away {the_st_obj}",
                             "{put} {the_st_obj} back in its place",
                             "{st_verb} {the_obj} and put {it} away")
PUT_AWAY_TYPES = ("pick_and_place_simple", "pick_two_obj_and_place",
                  "pick_clean_then_place_in_recep", "pick_heat_then_place_in_recep",
                  "pick_cool_then_place_in_recep")


def habitual_names(cls: str, task_classes: set[str]) -> tuple[str, ...]:
    """The names ``cls`` goes by from habit, less any that names another class of the
    task itself (a ladle in a cup is not "the spoon in the cup")."""
    from ecl_sim.language_lexicon import NAMED_BY
    return tuple(w for w in HABITUAL_NAMES.get(cls, ())
                 if not any(c in task_classes for c in NAMED_BY[w] if c != cls))


def clip_under_sink(text: str) -> str | None:
    """``text`` with "in the cabinet under the sink" as "under the sink", or None when it
    has no such phrase."""
    if not _UNDER_SINK.search(text):
        return None
    return _UNDER_SINK.sub("under the sink", text)


def put_away_fits(task_type: str, parent: str | None) -> bool:
    """Whether a goal of ``task_type`` into ``parent`` may be said as "put it away"."""
    return parent == "Cabinet" and task_type in PUT_AWAY_TYPES


def put_away_templates(has_state: bool) -> tuple[str, ...]:
    """:data:`PUT_AWAY`, less the one that names the state change where there is none."""
    return PUT_AWAY if has_state else tuple(t for t in PUT_AWAY if "{st_verb}" not in t)
