"""Class families: classes one word names, and whether a sentence says which one it means.

People say "the lamp" for a desk lamp or a floor lamp, "the knife" for either knife,
"the cup" for a mug where the room has no other cup. Read without the room, such a
sentence does not say which class it means: the honest reading is the *family*
(``DeskLamp|FloorLamp``), which the executor resolves in the scene. The families come
from the grammar's own tables (:mod:`ecl_sim.language_lexicon`): the phrases two classes
share (``AMBIGUOUS_PHRASES``: lamp, light, knife, towel) and the looser names
(``LOOSE_NAMES``: cup, spoon, pan, bottle), each with every class it may name.

Whether a sentence names a class is read off its noun phrases, longest first, so that
"butter knife" names ButterKnife, "the towel on the hand towel holder" names only the
holder, and "the knife" names the Knife family:

* the parser (:func:`parse_family`) reads with the phrases of the seen splits only
  (never the unseen-only pool): a class named only by a family word, and by no phrase
  of one member, is returned as the family;
* evaluation (:func:`names_class`, with ``unseen=True``) reads with every phrase the
  grammar has: a family counts as right only when the sentence does not name the class.

A family's token is its members joined by ``|`` in catalog order (``DeskLamp|FloorLamp``);
it is never a catalog class.

Example:
    >>> parse_family("Turn on the lamp and look at the vase", "FloorLamp")
    ('DeskLamp', 'FloorLamp')
    >>> parse_family("Turn on the floor lamp", "FloorLamp") is None
    True
"""

from __future__ import annotations

import functools
import re

from ecl_sim.catalog import CATALOG

_WORD = re.compile(r"[a-z]+")


@functools.cache
def families() -> dict[str, tuple[str, ...]]:
    """``{word: members}`` for every word that names several classes ("lamp":
    (DeskLamp, FloorLamp)), members in catalog order."""
    from ecl_sim.language_lexicon import AMBIGUOUS_PHRASES, NAMED_BY
    out = {w: tuple(c for c in CATALOG if c in cs)
           for w, cs in (*AMBIGUOUS_PHRASES.items(), *NAMED_BY.items())}
    return {w: cs for w, cs in out.items() if len(cs) > 1}


def family_of(cls: str) -> tuple[str, ...] | None:
    """The members of the largest family ``cls`` belongs to, or None (a fork)."""
    found = [cs for cs in families().values() if cls in cs]
    return max(found, key=len) if found else None


def family_token(members: tuple[str, ...]) -> str:
    """``DeskLamp|FloorLamp``: the members joined by ``|`` in catalog order."""
    return "|".join(c for c in CATALOG if c in members)


def token_members(token: str) -> tuple[str, ...]:
    """The classes of a family token, or of a plain class (``"Fork"`` -> ``("Fork",)``).
    ValueError names an unknown class."""
    members = tuple(token.split("|"))
    for c in members:
        if c not in CATALOG:
            raise ValueError(f"family token {token!r}: unknown object class {c!r}")
    return members


# --------------------------------------------------------------------------------------
# Which classes a sentence's noun phrases name
# --------------------------------------------------------------------------------------

@functools.cache
def _phrase_table(unseen: bool) -> dict[tuple[str, ...], frozenset[str]]:
    """Word tuple of each noun phrase (and its plural) -> the classes it may name: the
    grammar's phrases (the unseen-only pool too with ``unseen``) and the loose names."""
    from ecl_sim.language_lexicon import LOOSE_NAMES, noun_table, plural
    table: dict[tuple[str, ...], set[str]] = {}
    for cls in CATALOG:
        seen, unseen_only = noun_table(cls)
        phrases = (*seen, *(unseen_only if unseen else ()), *LOOSE_NAMES.get(cls, ()))
        for p in phrases:
            for form in {p, plural(p) or p}:
                table.setdefault(tuple(_WORD.findall(form.lower())), set()).add(cls)
    return {k: frozenset(v) for k, v in table.items()}


def mentions(text: str, unseen: bool = False) -> list[frozenset[str]]:
    """The classes each noun phrase of ``text`` may name, left to right, the longest
    phrase at each word ("the butter knife": [{ButterKnife}], "the knife": [{Knife,
    ButterKnife}])."""
    table = _phrase_table(unseen)
    longest = max(len(k) for k in table)
    words = _WORD.findall(text.lower())
    out, i = [], 0
    while i < len(words):
        for n in range(min(longest, len(words) - i), 0, -1):
            classes = table.get(tuple(words[i:i + n]))
            if classes is not None:
                out.append(classes)
                i += n
                break
        else:
            i += 1
    return out


def _reading(text: str, members: tuple[str, ...], unseen: bool) -> str | frozenset[str] | None:
    """How ``text`` refers to a family: the one member a phrase names, else the members
    a family word leaves open, else None (no phrase of the family at all)."""
    shared = None
    for classes in mentions(text, unseen):
        mine = classes & set(members)
        if len(mine) == 1:
            return next(iter(mine))
        if mine:
            shared = frozenset(mine) if shared is None else shared | mine
    return shared


def parse_family(text: str, cls: str) -> tuple[str, ...] | None:
    """The family the parser returns for ``cls`` read from ``text``: when a family word
    names it ("the lamp") and no seen phrase of one member does; else None (the text
    names a member, or none of the family's phrases, so the parser's class stands)."""
    members = family_of(cls)
    if members is None:
        return None
    reading = _reading(text, members, unseen=False)
    if not isinstance(reading, frozenset) or cls not in reading:
        return None
    return tuple(c for c in CATALOG if c in reading)


def names_class(text: str, cls: str) -> bool:
    """Whether ``text`` names ``cls`` itself by a phrase of the grammar (unseen-only
    phrases too: "the reading lamp" names DeskLamp), rather than by a family word."""
    members = family_of(cls)
    if members is None:
        return True
    return _reading(text, members, unseen=True) == cls
