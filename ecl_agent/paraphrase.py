"""Paraphrase augmentation: a training sentence with its things named by other synonyms.

The grammar names each class by several seen-split phrases ("pot", "cooking pot"; "trash
can", "bin"). A training sentence shows one of them in one context; :func:`paraphrase`
gives the parser the same sentence with each phrase that names exactly one class redrawn
among that class's other seen phrases, so a context is met with more names and a name
in more contexts. The label does not change: a synonym names the same class.

Only the seen pool is used (never the unseen-only phrases), and only phrases that carry
no other meaning are drawn as replacements: none naming a room ("kitchen counter" might
be said in a bathroom), none placing the thing by another ("cabinet under the sink"
brings a sink), none that two classes share ("knife"); a plural is replaced by a plural,
a mass noun by a mass noun ("some trash", never "a trash"). A shared phrase or a loose name in the sentence ("the lamp", "the
cup" for a mug) is left as it is: which class it means is the sentence's to say.

Example:
    >>> import numpy as np
    >>> paraphrase("Put the cooking pot in a trash can.", np.random.default_rng(1), rate=1.0)
    'Put the cooking pot in a garbage bin.'
"""

from __future__ import annotations

import functools
import re

import numpy as np

from ecl_sim.catalog import CATALOG

_WORD = re.compile(r"[A-Za-z]+")


@functools.cache
def _options() -> dict[str, tuple[str, ...]]:
    """``{class: seen phrases a sentence may get as replacements}``."""
    from ecl_sim.language_lexicon import AMBIGUOUS_PHRASES, noun_table
    from ecl_sim.language_rooms import ROOM_WORDS, relation_classes
    out = {}
    for cls in CATALOG:
        out[cls] = tuple(p for p in noun_table(cls)[0]
                         if p not in AMBIGUOUS_PHRASES and not set(p.split()) & set(ROOM_WORDS)
                         and not relation_classes(p))
    return out


@functools.cache
def _table() -> dict[tuple[str, ...], tuple[str, str]]:
    """Word tuple of each seen phrase (and its plural) that names one class ->
    (class, form): "plural", "mass" (no plural: "trash") or "count"."""
    from ecl_sim.language_lexicon import AMBIGUOUS_PHRASES, noun_table, plural
    owners: dict[tuple[str, ...], set[tuple[str, str]]] = {}
    for cls in CATALOG:
        for p in noun_table(cls)[0]:
            if p in AMBIGUOUS_PHRASES:
                continue
            many = plural(p)
            owners.setdefault(tuple(p.split()), set()).add((cls, "count" if many else "mass"))
            if many:
                owners.setdefault(tuple(many.split()), set()).add((cls, "plural"))
    return {k: next(iter(v)) for k, v in owners.items() if len({c for c, _ in v}) == 1}


def phrase_spans(text: str) -> list[tuple[int, int, str, str]]:
    """``(start, end, class, form)`` (:func:`_table`'s forms) of each phrase of ``text`` that names one class,
    left to right, the longest phrase at each word."""
    table = _table()
    longest = max(len(k) for k in table)
    words = list(_WORD.finditer(text))
    low = [m.group(0).lower() for m in words]
    out, i = [], 0
    while i < len(words):
        for n in range(min(longest, len(words) - i), 0, -1):
            hit = table.get(tuple(low[i:i + n]))
            if hit is not None and _adjacent(text, words[i:i + n]):
                out.append((words[i].start(), words[i + n - 1].end(), *hit))
                i += n
                break
        else:
            i += 1
    return out


def _adjacent(text: str, words: list[re.Match]) -> bool:
    """The words are separated by single spaces only (one phrase, not "sink. Basin")."""
    return all(text[a.end():b.start()] == " " for a, b in zip(words, words[1:]))


def _replacement(cls: str, form: str, rng: np.random.Generator) -> str | None:
    """A replacement phrase of ``cls`` in ``form``: a plural for a plural, a mass noun
    for a mass noun ("some trash"), a countable one for a countable one ("a bin")."""
    from ecl_sim.language_lexicon import plural
    if form == "plural":
        options = [plural(p) for p in _options()[cls]]
    else:
        options = [p for p in _options()[cls] if (plural(p) is None) == (form == "mass")]
    options = [p for p in options if p]
    if not options:
        return None
    return options[int(rng.integers(len(options)))]


def _article(before: str, phrase: str) -> str:
    """``before`` with a final "a" / "an" made to fit ``phrase``."""
    m = re.search(r"\b(a|an|A|An)( )$", before)
    if not m:
        return before
    an = phrase[:1].lower() in "aeiou"
    word = ("an" if an else "a") if m.group(1).islower() else ("An" if an else "A")
    return before[:m.start()] + word + " "


def paraphrase(text: str, rng: np.random.Generator, rate: float) -> str:
    """``text`` with, at chance ``rate`` (one draw from ``rng``), each phrase that names
    one class redrawn among that class's seen replacement phrases (it may draw itself);
    otherwise ``text`` unchanged. ValueError for a rate outside [0, 1]."""
    if not 0.0 <= rate <= 1.0:
        raise ValueError(f"rate: expected a share in [0, 1], got {rate!r}")
    if rate == 0.0 or rng.random() >= rate:
        return text
    out, last = "", 0
    for start, end, cls, form in phrase_spans(text):
        new = _replacement(cls, form, rng)
        if new is None:
            continue
        if text[start:end][:1].isupper():
            new = new[0].upper() + new[1:]
        out = _article(out + text[last:start], new) + new
        last = end
    return out + text[last:]
