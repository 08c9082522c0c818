"""The parser's training vocabulary, and compounds outside it read as two known words.

A word the parser never read in training ("washbasin", "cooktop") is cut into word
pieces that may lead it astray ("wash" says *clean*). When such a word is two words it
did read, side by side ("wash" + "basin"), it is given to the parser as those two words:
the second names the thing, as in English compounds. Nothing else is changed: words in
the vocabulary, their plurals, and words with no such split (typos, true unknowns) pass
through as written.

The vocabulary is the set of lower-case alphabetic words of the training instructions
(:func:`training_vocabulary`); the trained parser keeps it in its checkpoint.

Example:
    >>> vocab = training_vocabulary(["rinse the mug in the sink basin", "wash a cup"])
    >>> split_compounds("Put the mugs in the washbasin.", vocab)
    'Put the mugs in the wash basin.'
"""

from __future__ import annotations

import re
from collections.abc import Iterable

MIN_PART = 3  # letters: shorter parts ("a" + "pple") are not taken for words
_WORD = re.compile(r"[A-Za-z]+")


def training_vocabulary(texts: Iterable[str]) -> frozenset[str]:
    """The lower-case alphabetic words of ``texts``."""
    return frozenset(w.lower() for t in texts for w in _WORD.findall(t))


def known(word: str, vocabulary: frozenset[str]) -> bool:
    """``word`` (lower case) or its singular (less a final "s") is in ``vocabulary``."""
    return word in vocabulary or (word.endswith("s") and word[:-1] in vocabulary)


def split_word(word: str, vocabulary: frozenset[str]) -> str | None:
    """``word`` (lower case) as two known words "a b" (the second may be a plural of a
    known word), the first split point from the left that works; None when ``word`` is
    known itself or has no such split."""
    if known(word, vocabulary):
        return None
    for i in range(MIN_PART, len(word) - MIN_PART + 1):
        head, tail = word[:i], word[i:]
        if head in vocabulary and known(tail, vocabulary):
            return f"{head} {tail}"
    return None


def split_compounds(text: str, vocabulary: frozenset[str]) -> str:
    """``text`` with each unknown word that is two known words written as those two;
    the rest of the text as it was. An empty vocabulary changes nothing."""
    if not vocabulary:
        return text

    def sub(m: re.Match) -> str:
        split = split_word(m.group(0).lower(), vocabulary)
        return m.group(0) if split is None else split
    return _WORD.sub(sub, text)
