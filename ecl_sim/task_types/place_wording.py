"""Goal wording shared by the types that end with the object in a receptacle.

Slots in braces are filled by :mod:`ecl_sim.language`; a leading verb slot can be
inflected there ("{put}" -> "{put_ing}") to make gerund forms. ``unseen_goal_first``
templates are produced only for unseen splits.
"""

from __future__ import annotations

IMPERATIVE = (
    "{put} {a_st_obj} {prep} {the_recep}",
    "{put} {the_st_obj} {prep} {the_recep}",
    "{put} {a_st_obj} {prep} {a_recep}",
    "{move} {the_st_obj} to {the_recep}",
    "{move} {a_st_obj} {src} to {the_recep}",
    "{put} {the_st_obj} {src} {prep} {the_recep}",
    "{move} {the_st_obj} {src} to {the_recep}",
    "{pick} {the_st_obj} {src} and {put} {it} {prep} {the_recep}",
)
TERSE = ("{st_obj} {at} {recep}", "{st_obj} to {recep}", "{a_st_obj} {at} {the_recep}",
         "{st_obj} {at} the {recep}", "{move} {st_obj} {src_bare} to {recep}",
         "{st_obj} {src_bare} to the {recep}")
GOAL_FIRST = (
    "{the_st_obj} should end up {at} {the_recep}",
    "{a_st_obj} go{es} {at} {the_recep}",
    "{the_st_obj} belong{s} {at} {the_recep}",
    "{the_st_obj} need{s} to be {put_pp} {prep} {the_recep}",
    "{the_recep} should have {a_st_obj} {in_it}",
)
I_WANT = ("I need {a_st_obj} {at} {the_recep}", "I want {a_st_obj} {at} {the_recep}",
          "I'd like {a_st_obj} {at} {the_recep}", "we need {a_st_obj} {at} {the_recep}")

# The "place" family: pick_and_place_simple and pick_two_obj_and_place.
PLACE_TEMPLATES: dict[str, tuple[str, ...]] = {
    "imperative": IMPERATIVE,
    "terse": TERSE,
    "goal_first": GOAL_FIRST,
    "i_want": I_WANT,
    "sequence": ("{pick} {the_obj} {src} before {put_ing} {it} {prep} {the_recep}",),
    "unseen_goal_first": ("{the_st_obj} {is} supposed to end up {at} {the_recep}",),
}


def place_clauses(rng) -> list[str]:
    """A composed place goal: pick the object up, then put it (no draw from ``rng``)."""
    return ["pick", "put"]
