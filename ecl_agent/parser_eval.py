"""How well the parser reads: exact match over a set of examples, strict and under the
family rule (:mod:`ecl_agent.families`: a family answer counts only where the sentence
does not name the class), with and without the words only the unseen splits use.

``ecl bench parser-accuracy`` prints these figures (:mod:`tools.parse_cmd`).
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

import numpy as np

from ecl_agent.families import names_class, token_members
from ecl_agent.parser_data import check_examples, task_key
from ecl_sim.tasks import TASK_KEYS

if TYPE_CHECKING:
    from ecl_agent.parser import ParserModel

def _same_up_to_ambiguity(pred: dict, gold: dict) -> bool:
    """Equal except for classes the grammar names by one shared phrase ("lamp":
    DeskLamp / FloorLamp, "knife", "towel"; :data:`ecl_sim.language.AMBIGUOUS_PHRASES`),
    which text alone cannot tell apart."""
    from ecl_sim.language import AMBIGUOUS_PHRASES
    groups = [set(g) for g in AMBIGUOUS_PHRASES.values()]
    return all(pred[k] == gold[k] or any({pred[k], gold[k]} <= g for g in groups)
               for k in TASK_KEYS)


def right_by_family(pred: dict, gold: dict, text: str) -> bool:
    """Exact match under the family rule: every field equal, except that an argument
    the parse gives as a family (``pred["families"]``) is right when the family holds
    the gold class and ``text`` does not name that class itself
    (:func:`ecl_agent.families.names_class`, with every phrase the grammar has)."""
    families = pred.get("families", {})
    for k in TASK_KEYS:
        if pred[k] == gold[k]:
            continue
        token = families.get(k)
        if token is None or gold[k] not in token_members(token) or names_class(text, gold[k]):
            return False
    return True


def term_breakdown(texts: list[str], hits: list[bool], terms: tuple[str, ...],
                   family_hits: list[bool] | None = None) -> dict:
    """Exact match per ``term`` over the texts containing it (whole words, plurals too,
    any case), over the texts containing any of ``terms`` and over those containing
    none: ``{"per_term": {term: {"n", "exact_match"}}, "n_with_terms",
    "exact_match_with_terms", "n_without_terms", "exact_match_without_terms"}`` (terms no
    text contains are left out); with ``family_hits`` (the family rule's verdicts) also
    ``exact_match_family`` per term and ``exact_match_{with,without}_terms_family``."""
    patterns = {t: re.compile(rf"\b{re.escape(t)}(s|es)?\b") for t in terms}
    family_hits = hits if family_hits is None else family_hits
    per_term: dict[str, list[tuple[bool, bool]]] = {}
    with_terms: list[tuple[bool, bool]] = []
    without: list[tuple[bool, bool]] = []
    for text, hit, fam in zip(texts, hits, family_hits):
        low = text.lower()
        found = [t for t, pat in patterns.items() if pat.search(low)]
        for t in found:
            per_term.setdefault(t, []).append((hit, fam))
        (with_terms if found else without).append((hit, fam))

    def rate(pairs, k):
        return float(np.mean([p[k] for p in pairs])) if pairs else None
    return {"per_term": {t: {"n": len(v), "exact_match": rate(v, 0),
                             "exact_match_family": rate(v, 1)} for t, v in per_term.items()},
            "n_with_terms": len(with_terms),
            "exact_match_with_terms": rate(with_terms, 0),
            "exact_match_with_terms_family": rate(with_terms, 1),
            "n_without_terms": len(without),
            "exact_match_without_terms": rate(without, 0),
            "exact_match_without_terms_family": rate(without, 1)}


def evaluate(model: ParserModel, examples: list[dict], max_failures: int = 50,
             terms: tuple[str, ...] | None = None) -> dict:
    """Exact match (type and every argument) and per-field accuracy over ``examples``.

    Returns ``{"n", "exact_match" (strict: the parser's class of every field),
    "exact_match_family" (the family rule, :func:`right_by_family`), "n_family_parses"
    (parses with a family), "exact_match_lenient" (either member of a shared phrase
    counts, an upper bound; see :func:`_same_up_to_ambiguity`), "per_field": {field:
    acc}, "per_type": {type: acc},
    "mean_confidence", "failures": [{"text", "expected", "predicted", "confidence"}]}``;
    with ``terms`` (e.g. :data:`ecl_sim.language.UNSEEN_ONLY_TERMS`) also
    :func:`term_breakdown`'s keys.
    """
    examples = check_examples(examples)
    preds = model.parse_batch([e["text"] for e in examples])
    hits = [task_key(p) == task_key(e["task"]) for p, e in zip(preds, examples)]
    lenient = [_same_up_to_ambiguity(p, e["task"]) for p, e in zip(preds, examples)]
    family = [right_by_family(p, e["task"], e["text"]) for p, e in zip(preds, examples)]
    per_type: dict[str, list[bool]] = {}
    for e, h in zip(examples, hits):
        per_type.setdefault(e["task"]["task_type"], []).append(h)
    failures = [{"text": e["text"], "expected": {k: e["task"][k] for k in TASK_KEYS},
                 "predicted": {k: p[k] for k in TASK_KEYS}, "families": p["families"],
                 "right_by_family": f, "confidence": p["confidence"]}
                for e, p, h, f in zip(examples, preds, hits, family) if not h]
    return {
        "n": len(examples),
        "exact_match": float(np.mean(hits)),
        "exact_match_lenient": float(np.mean(lenient)),
        "exact_match_family": float(np.mean(family)),
        "n_family_parses": sum(bool(p["families"]) for p in preds),
        "per_field": {k: float(np.mean([p[k] == e["task"][k] for p, e in zip(preds, examples)]))
                      for k in TASK_KEYS},
        "per_type": {t: float(np.mean(v)) for t, v in sorted(per_type.items())},
        "mean_confidence": float(np.mean([p["confidence"] for p in preds])),
        "failures": failures[:max_failures],
        "n_failures": len(failures),
        **(term_breakdown([e["text"] for e in examples], hits, tuple(terms), family)
           if terms else {}),
    }


# --------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------
