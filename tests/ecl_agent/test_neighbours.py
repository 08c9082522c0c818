"""The nearest-seen-word fallback: what the pretrained encoder knows of unknown words, and
rewriting an unknown noun to its nearest seen phrase only where the encoder is sure."""
import hashlib

import numpy as np
import pytest
import torch

from ecl_agent import neighbours as N


class ScriptedEncoder:
    """Every text a random unit vector of its own (near-orthogonal in 256-d), except the
    scripted ones, placed at a chosen mix of seen entries."""

    def __init__(self, script: dict[str, dict[str, float]]):
        self.script = script

    @staticmethod
    def _base(text: str) -> torch.Tensor:
        seed = int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big")
        return torch.tensor(np.random.default_rng(seed).normal(size=256), dtype=torch.float32)

    def embed(self, texts):
        rows = []
        for t in texts:
            mix = self.script.get(t)
            v = self._base(t) if mix is None else sum(w * self._base(p) / self._base(p).norm()
                                                     for p, w in mix.items())
            rows.append(v / v.norm())
        return torch.stack(rows)


SCRIPT = {
    "skillet": {"pan": 1.0, "skillet": 0.3},                   # sure: Pan
    "skillets": {"pan": 1.0, "skillets": 0.3},
    "saucepan": {"pan": 0.8, "cooking pot": 0.75},              # near two classes: not sure
    "gizmo": {"gizmo": 1.0, "fork": 0.2},                       # far from everything
    "squirt bottle": {"spray bottle": 1.0, "squirt": 0.3},      # a head-word span
    "squirt": {"squirt": 1.0},
    "frosty": {"fridge": 1.0},                                  # a modifier, never a noun
}
VOCAB = frozenset("put the a in on to then it pan bottle fridge sink apple counter two".split())


@pytest.fixture()
def words():
    return N.SeenWords(ScriptedEncoder(SCRIPT))


def test_the_neighbour_names_its_sense_similarity_and_margin(words):
    skillet, saucepan = words.nearest(["skillet", "Saucepan"])
    assert (skillet.nearest, skillet.sense) == ("pan", "Pan")
    assert skillet.similarity > 0.9 and skillet.margin > N.MARGIN
    assert {saucepan.sense, saucepan.runner_up_sense} == {"Pan", "Pot"}
    assert saucepan.margin < N.MARGIN


def test_a_sure_unknown_noun_is_rewritten_and_an_unsure_one_left(words):
    text, made = N.rewrite_unknown("Put the skillet in the sink.", VOCAB, words)
    assert text == "Put the pan in the sink." and [m.phrase for m in made] == ["skillet"]
    assert N.rewrite_unknown("Put the saucepan in the sink.", VOCAB, words)[0] == \
        "Put the saucepan in the sink."
    assert N.rewrite_unknown("Put the gizmo in the sink.", VOCAB, words)[1] == []


def test_plurals_and_head_word_spans(words):
    assert N.rewrite_unknown("put two skillets on the counter", VOCAB, words)[0] == \
        "put two pans on the counter"
    assert N.rewrite_unknown("put the squirt bottle in the sink", VOCAB, words)[0] == \
        "put the spray bottle in the sink"


def test_no_noun_is_made_where_none_may_stand(words):
    # before more of a noun phrase (a modifier) or in a verb's place
    for text in ("put the frosty apple in the sink", "then frosty it",
                 "put the apple in the sink then skillet"):
        assert N.rewrite_unknown(text, VOCAB, words) == (text, []), text


def test_known_words_and_an_empty_vocabulary_change_nothing(words):
    assert N.rewrite_unknown("put the pan in the fridge", VOCAB, words) == \
        ("put the pan in the fridge", [])
    assert N.rewrite_unknown("put the skillet in the sink", frozenset(), words)[1] == []


def test_the_diagnostic_marks_right_and_sure(words):
    rows = N.neighbour_table(words, [("skillet", "Pan"), ("saucepan", "Pot")])
    assert [(r["phrase"], r["right"], r["sure"]) for r in rows][0] == ("skillet", True, True)
    assert rows[1]["sure"] is False
    assert {p for p, _ in N.unseen_only_entries()} >= {"saucepan", "turner", "refrigerated"}
    with pytest.raises(ValueError, match="kind"):
        words.nearest(["skillet"], "verbs")


def test_the_parser_rewrites_only_with_the_fallback_on(words):
    from ecl_agent.parser import ParserModel
    m = ParserModel.__new__(ParserModel)  # normalise needs no network
    m.vocabulary, m.neighbours, m._seen_words = VOCAB, False, words
    assert m.normalise("put the skillet in the sink") == "put the skillet in the sink"
    m.neighbours = True
    assert m.normalise("put the skillet in the sink") == "put the pan in the sink"


def test_the_pretrained_encoder_places_skillet_by_the_pan():
    torch.set_num_threads(1)
    from ecl_agent.language_model import load_encoder
    real = N.SeenWords(load_encoder())
    n = real.nearest(["skillet"])[0]
    assert n.sense == "Pan" and N._sure(n, N.SIMILARITY, N.MARGIN)
