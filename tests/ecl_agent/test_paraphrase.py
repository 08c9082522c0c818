"""Paraphrase augmentation: class phrases redrawn among their seen synonyms, the label kept,
deterministic per (seed, step)."""
import numpy as np
import pytest

from ecl_agent import parser as P
from ecl_agent.paraphrase import paraphrase, phrase_spans
from ecl_sim.language import UNSEEN_ONLY_TERMS
from ecl_sim.language_lexicon import noun_table

TEXT = "Put the cooking pot and two dinner plates in a trash can, by the lamp."


def _draws(text, n=200, seed=0):
    rng = np.random.default_rng(seed)
    return [paraphrase(text, rng, rate=1.0) for _ in range(n)]


def test_spans_find_the_longest_phrase_naming_one_class():
    spans = [(TEXT[a:b], cls, form) for a, b, cls, form in phrase_spans(TEXT)]
    # "lamp" is shared by two lamps: not a span; "dinner plates" is one phrase, plural
    assert spans == [("cooking pot", "Pot", "count"), ("dinner plates", "Plate", "plural"),
                     ("trash can", "GarbageCan", "count")]


def test_phrases_are_redrawn_among_the_same_class_and_form_only():
    pots = {p for p in noun_table("Pot")[0]}
    plates = {"plates", "dinner plates"}
    bins = {p for p in noun_table("GarbageCan")[0]}
    seen = set()
    for out in _draws(TEXT):
        head, rest = out.split(" and two ", 1)
        pot = head[len("Put the "):]
        plate, rest = rest.split(" in ", 1)
        assert pot in pots and plate in plates, out
        article, bin_ = rest.split(", by")[0].split(" ", 1)
        assert bin_ in bins and bin_ not in ("trash", "garbage"), out  # no "a trash"
        assert article == ("an" if bin_[0] in "aeiou" else "a"), out
        assert out.endswith(", by the lamp."), out
        seen.add((pot, plate, bin_))
    assert len(seen) > 5  # it does vary


def test_only_seen_phrases_fitting_every_room_come_in():
    words = " ".join(_draws("Put the mug on the counter in the drawer.", n=300)).lower()
    assert "kitchen" not in words and "island" not in words and "vanity" not in words
    assert not any(f" {t} " in f" {words} " for t in UNSEEN_ONLY_TERMS if " " in t)
    assert "under the sink" not in words


def test_capitals_and_untouched_text_stay():
    outs = _draws("Cooking pot to the fridge", n=50)
    assert all(o[0].isupper() and o.endswith(" to the fridge") for o in outs)
    assert _draws("Turn on the lamp.", n=5) == ["Turn on the lamp."] * 5


def test_rate_zero_changes_nothing_and_a_bad_rate_is_refused():
    rng = np.random.default_rng(0)
    assert paraphrase(TEXT, rng, rate=0.0) == TEXT
    with pytest.raises(ValueError, match="rate"):
        paraphrase(TEXT, rng, rate=1.5)


def test_augmentation_is_deterministic_per_seed_and_step():
    texts = [TEXT, "Move the trash can to the cabinet.", "put a cooking pot in the sink"] * 4
    cfg = P.TrainConfig(paraphrase_rate=0.7, seed=3)
    a = P._paraphrased(texts, 5, cfg)
    assert a == P._paraphrased(texts, 5, cfg)
    assert a != texts
    others = [P._paraphrased(texts, s, cfg) for s in range(6, 12)]
    assert any(o != a for o in others)
    assert P._paraphrased(texts, 5, P.TrainConfig(paraphrase_rate=0.7, seed=4)) != a
    assert P._paraphrased(texts, 5, P.TrainConfig()) == texts  # off by default


def test_train_parser_refuses_a_bad_paraphrase_rate(tmp_path):
    with pytest.raises(ValueError, match="paraphrase_rate"):
        P.train_parser(tmp_path, steps=1, examples=[], paraphrase_rate=-0.1, progress=False)
