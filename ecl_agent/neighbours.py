"""What the pretrained encoder knows of words the parser never read: nearest seen words.

The parser is trained on the grammar's seen-split words only, so "skillet" or
"espresso machine" reach it as word pieces it never learned to read. The frozen MiniLM
(:func:`ecl_agent.language_model.load_encoder`, sentence embeddings) may still place
such a phrase near a seen one ("skillet" by "pan"). This module measures that and uses
it:

* :class:`SeenWords`: every seen-split phrase that means one thing (a class's noun
  phrases, less those two classes share; the verbs and state adjectives, each with its
  meaning), embedded once; :meth:`SeenWords.nearest` gives a phrase's nearest entries
  of distinct senses.
* :func:`neighbour_table`: the diagnostic, for given phrases (by default every
  unseen-only noun phrase of the grammar): nearest seen phrase, its sense, cosine, and
  the margin over the best entry of any other sense (``ecl bench parser-accuracy
  --neighbours``).
* :func:`rewrite_unknown`: the fallback. A word outside the parser's training
  vocabulary (after compound splitting, :mod:`ecl_agent.vocabulary`), alone or with the
  seen head word after it ("squirt bottle"), is replaced by its nearest seen noun phrase,
  only where a noun may stand (never "then refrigerate it", "the refrigerated loaf":
  the encoder does not know verbs and adjectives well enough), when the encoder is sure: cosine at least ``similarity`` and a lead of at least ``margin``
  over every other sense. A head word stays ("espresso machine" may become "coffee
  machine", never "coffee"). The text is then parsed as usual.

Example:
    >>> [s.text for s in rewrite_spans("Put the squirt bottle away",
    ...                                frozenset({"put", "the", "bottle", "away"}))]
    ['squirt', 'squirt bottle']
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

import torch

from ecl_agent.vocabulary import known

SIMILARITY = 0.55  # least cosine to the nearest seen entry for a rewrite
MARGIN = 0.1       # least lead of that entry's sense over any other sense
_WORD = re.compile(r"[A-Za-z]+")


@functools.cache
def seen_entries() -> tuple[tuple[str, str], ...]:
    """``(phrase, sense)`` of every seen-split phrase that means one thing: noun
    phrases (sense: the class), verbs (their meaning: ``cool`` for "chill") and state
    adjectives (their change: ``cool`` for "chilled"); a phrase with two senses is
    left out."""
    from ecl_sim.catalog import CATALOG
    from ecl_sim.language_lexicon import AMBIGUOUS_PHRASES, STATE_ADJ, VERBS, noun_table
    senses: dict[str, set[str]] = {}
    for cls in CATALOG:
        for p in noun_table(cls)[0]:
            if p not in AMBIGUOUS_PHRASES:
                senses.setdefault(p, set()).add(cls)
    for meaning, verbs in VERBS.items():
        for v in verbs:
            senses.setdefault(v, set()).add(meaning)
    for change, adjectives in STATE_ADJ.items():
        for a in adjectives:
            senses.setdefault(a, set()).add(change)
    return tuple((p, next(iter(s))) for p, s in senses.items() if len(s) == 1)


@functools.cache
def head_words() -> frozenset[str]:
    """The last word of every seen noun phrase of one class ("bottle", "machine"): a
    word after which an unknown word is a modifier ("squirt bottle")."""
    from ecl_sim.catalog import CATALOG
    return frozenset(p.split()[-1] for p, sense in seen_entries() if sense in CATALOG)


@dataclass(frozen=True)
class Neighbour:
    """A phrase's nearest seen entry and how sure the encoder is."""

    phrase: str
    nearest: str
    sense: str
    similarity: float
    runner_up: str        # the best entry of another sense
    runner_up_sense: str
    margin: float         # similarity - the runner-up's


KINDS = ("any", "noun", "other")  # which entries a phrase is compared with


class SeenWords:
    """The seen entries embedded by ``encoder`` (an :class:`~ecl_agent.language_model.
    Encoder`); phrases' nearest entries of distinct senses."""

    def __init__(self, encoder):
        from ecl_sim.catalog import CATALOG
        self.encoder = encoder
        self.entries = seen_entries()
        self.matrix = encoder.embed([p for p, _ in self.entries])
        nouns = [sense in CATALOG for _, sense in self.entries]
        self._allowed = {"any": [True] * len(nouns), "noun": nouns,
                         "other": [not n for n in nouns]}
        self._cache: dict[tuple[str, str], Neighbour] = {}
        self._vectors: dict[str, torch.Tensor] = {}

    def nearest(self, phrases: list[str], kind: str = "any") -> list[Neighbour]:
        """The :class:`Neighbour` of each phrase (lower-cased) among the entries of
        ``kind`` (:data:`KINDS`: all, class noun phrases only, or verbs and adjectives
        only), cached per phrase."""
        if kind not in KINDS:
            raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
        todo = sorted({p.lower() for p in phrases} - set(self._vectors))
        if todo:
            self._vectors.update(zip(todo, self.encoder.embed(todo)))
        out = []
        for p in phrases:
            key = (p.lower(), kind)
            if key not in self._cache:
                self._cache[key] = self._neighbour(key[0], self.matrix @ self._vectors[key[0]],
                                                   self._allowed[kind])
            out.append(self._cache[key])
        return out

    def _neighbour(self, phrase: str, row: torch.Tensor, allowed: list[bool]) -> Neighbour:
        order = [i for i in torch.argsort(row, descending=True).tolist() if allowed[i]]
        best, sense = self.entries[order[0]]
        other = next(i for i in order if self.entries[i][1] != sense)
        return Neighbour(phrase, best, sense, round(float(row[order[0]]), 4),
                         self.entries[other][0], self.entries[other][1],
                         round(float(row[order[0]] - row[other]), 4))


def neighbour_table(words: SeenWords, phrases: list[tuple[str, str]] | None = None) -> list[dict]:
    """The diagnostic: for each ``(phrase, true sense)`` (default:
    :func:`unseen_only_entries`), its :class:`Neighbour` as a dict plus ``right`` (the nearest
    sense is the true one) and ``sure`` (it passes :data:`SIMILARITY` and
    :data:`MARGIN`, so :func:`rewrite_unknown` would use it)."""
    if phrases is None:
        phrases = unseen_only_entries()
    out = []
    for (phrase, truth), n in zip(phrases, words.nearest([p for p, _ in phrases])):
        out.append({**n.__dict__, "truth": truth, "right": n.sense == truth,
                    "sure": _sure(n, SIMILARITY, MARGIN)})
    return out


def unseen_only_entries() -> list[tuple[str, str]]:
    """``(phrase, sense)`` of the grammar's unseen-only noun phrases (sense: the class),
    verbs and state adjectives (sense: the meaning, as :func:`seen_entries`)."""
    from ecl_sim.catalog import CATALOG
    from ecl_sim.language_lexicon import UNSEEN_ADJ, UNSEEN_VERBS, noun_table
    out = [(p, c) for c in CATALOG for p in noun_table(c)[1]]
    out += [(v, m) for m, vs in UNSEEN_VERBS.items() for v in vs]
    return out + [(a, m) for m, a_s in UNSEEN_ADJ.items() for a in a_s]


def _sure(n: Neighbour, similarity: float, margin: float) -> bool:
    return n.similarity >= similarity and n.margin >= margin


@dataclass(frozen=True)
class Span:
    """A candidate for rewriting: ``text[start:end]``, built around the unknown word
    at ``word``; ``head``: the seen head word it ends with, which a rewrite must keep."""

    start: int
    end: int
    text: str
    word: int
    head: str | None = None
    noun_slot: bool = True  # a noun may stand here: after a determiner or attribute,
    # and not before more of a noun phrase ("the refrigerated mug", "then refrigerate it")


def rewrite_spans(text: str, vocabulary: frozenset[str]) -> list[Span]:
    """The candidates of ``text``: each word outside ``vocabulary`` (nor a plural of a
    word in it) alone, and, where a seen head word follows it ("squirt bottle"), with
    that word. A word alone is in a noun's slot after a determiner, number, attribute or
    state adjective and before no more of a noun phrase (nor another unknown word).
    Nothing for an empty vocabulary."""
    if not vocabulary:
        return []
    tokens = list(_TOKEN.finditer(text))
    out = []
    for i, m in enumerate(tokens):
        if not m.group(0).isalpha() or known(m.group(0).lower(), vocabulary):
            continue
        before = _neighbour_token(text, tokens, i, -1)
        nxt = _neighbour_token(text, tokens, i, +1)
        head = _head(nxt.group(0)) if nxt is not None else None
        noun_slot = (before is not None and before.group(0).lower() in _before_nouns()
                     and (nxt is None or (known(nxt.group(0).lower(), vocabulary)
                                          and nxt.group(0).lower() not in _phrase_words())))
        out.append(Span(m.start(), m.end(), m.group(0), m.start(), noun_slot=noun_slot))
        if head is not None:
            out.append(Span(m.start(), nxt.end(), text[m.start():nxt.end()], m.start(), head))
    return out


_TOKEN = re.compile(r"[A-Za-z]+|[0-9]+")
# Words after which a noun may come: determiners, numbers (any digits), and, read from
# the grammar, every referring attribute and state adjective.
_DETERMINERS = frozenset({"the", "a", "an", "some", "two", "both", "this", "that", "its",
                          "another", "each", "your", "of", "pair"})
# Words of noun phrases that do not make the next word a modifier's head.
_FUNCTION_WORDS = frozenset({"of", "the", "a", "under", "below", "to"})


def _neighbour_token(text: str, tokens: list[re.Match], i: int, step: int) -> re.Match | None:
    """The token before (``step`` -1) or after (+1) token ``i`` if only a space
    separates them (punctuation ends a phrase), else None."""
    j = i + step
    if not 0 <= j < len(tokens):
        return None
    a, b = (tokens[j], tokens[i]) if step < 0 else (tokens[i], tokens[j])
    return tokens[j] if text[a.end():b.start()] == " " else None


@functools.cache
def _before_nouns() -> frozenset[str]:
    from ecl_sim.language_lexicon import OBJECT_ATTRIBUTES, PLACE_ATTRIBUTES, STATE_ADJ
    words = {w for a in (*OBJECT_ATTRIBUTES, *PLACE_ATTRIBUTES) for w in a.split()}
    words |= {w for adjs in STATE_ADJ.values() for a in adjs for w in a.split()}
    return frozenset(words | _DETERMINERS | {str(k) for k in range(10)})


@functools.cache
def _phrase_words() -> frozenset[str]:
    """Words that carry on a noun phrase: those of the seen class phrases and the
    attributes (so an unknown word before them is a modifier, not the noun)."""
    from ecl_sim.catalog import CATALOG
    from ecl_sim.language_lexicon import OBJECT_ATTRIBUTES, PLACE_ATTRIBUTES
    words = {w for p, sense in seen_entries() if sense in CATALOG for w in p.split()}
    words |= {w for a in (*OBJECT_ATTRIBUTES, *PLACE_ATTRIBUTES) for w in a.split()}
    return frozenset(words - _FUNCTION_WORDS)


def _head(word: str) -> str | None:
    """The seen head word ``word`` is (or is a plural of), or None."""
    low = word.lower()
    for w in (low, low[:-1], low[:-2]):
        if w in head_words():
            return w
    return None


@functools.cache
def _head_class(head: str) -> str | None:
    """The class a head word names alone ("bin": GarbageCan), or None ("machine")."""
    return dict(seen_entries()).get(head)


def _kind(span: Span) -> str | None:
    """The entries a span is compared with: noun phrases, for a span with a head word or
    a word in a noun's slot; None (no rewrite) elsewhere. Verbs and adjectives are not
    rewritten: the encoder does not know them well enough (``ecl bench parser-accuracy
    --neighbours``: "refrigerated" nearest "cooked", "great" nearest "cool")."""
    return "noun" if span.head is not None or span.noun_slot else None


def _fits(span: Span, n: Neighbour) -> bool:
    """A rewrite that says something the text did not: a span with a head word becomes
    a phrase of another class than the head alone names, ending in that head
    ("espresso machine" -> "coffee machine"; "recycling bin" stays, "bin" says it)."""
    if span.head is not None:
        return n.nearest.split()[-1] == span.head and n.sense != _head_class(span.head)
    return True


def rewrite_unknown(text: str, vocabulary: frozenset[str], words: SeenWords,
                    similarity: float = SIMILARITY,
                    margin: float = MARGIN) -> tuple[str, list[Neighbour]]:
    """(``text`` with unknown words rewritten to their nearest seen entries, the
    rewrites made). Per unknown word, of its candidates (:func:`rewrite_spans`) that
    keep the sentence's shape (:func:`_fits`) the most similar is taken, and used only
    when sure (``similarity``, ``margin``)."""
    spans = rewrite_spans(text, vocabulary)
    if not spans:
        return text, []
    best: dict[int, tuple[Span, Neighbour]] = {}
    for span in spans:
        if _kind(span) is None:
            continue
        n = words.nearest([span.text], _kind(span))[0]
        if not _fits(span, n):
            continue
        if span.word not in best or n.similarity > best[span.word][1].similarity:
            best[span.word] = (span, n)
    chosen = sorted((v for v in best.values() if _sure(v[1], similarity, margin)),
                    key=lambda v: v[0].start)
    out, last, made = "", 0, []
    for span, n in chosen:
        if span.start < last:
            continue
        out += text[last:span.start] + _inflected(n.nearest, span.text)
        last = span.end
        made.append(n)
    return out + text[last:], made


def _inflected(phrase: str, span: str) -> str:
    """``phrase`` as a plural where ``span`` ends in one ("skillets" -> "pans")."""
    from ecl_sim.language_lexicon import plural
    last = span.split()[-1].lower()
    if last.endswith("s") and not last.endswith("ss") and not phrase.endswith("s"):
        return plural(phrase) or phrase
    return phrase
