"""Splitting words the parser never read into two it did."""

from __future__ import annotations

from ecl_agent.vocabulary import split_compounds, split_word, training_vocabulary

VOCAB = training_vocabulary(["Rinse the mug in the sink basin.", "wash the top cups",
                             "cook it on the stove", "put an apple in the bowl"])


def test_the_vocabulary_is_the_lower_case_words_of_the_texts():
    assert {"rinse", "basin", "wash", "cups", "apple"} <= VOCAB
    assert "Rinse" not in VOCAB and "basin." not in VOCAB


def test_an_unknown_word_made_of_two_known_ones_is_split_in_two():
    assert split_word("washbasin", VOCAB) == "wash basin"
    assert split_word("cooktop", VOCAB) == "cook top"
    assert split_word("washbasins", VOCAB) == "wash basins"  # the second part a plural


def test_known_words_plurals_typos_and_unknowns_are_left_alone():
    assert split_word("basin", VOCAB) is None
    assert split_word("basins", VOCAB) is None      # a plural of a known word
    assert split_word("bsain", VOCAB) is None       # a typo: no split into known words
    assert split_word("saucepan", VOCAB) is None    # "sauce" and "pan" are both unknown
    assert split_word("theapple", VOCAB) == "the apple"
    assert split_word("anapple", VOCAB) is None     # "an": too short to count as a word


def test_the_text_keeps_its_case_punctuation_and_spacing_elsewhere():
    assert split_compounds("Put the Mug in the Washbasin, please!", VOCAB) \
        == "Put the Mug in the wash basin, please!"
    assert split_compounds("Put the mug in the washbasin", frozenset()) \
        == "Put the mug in the washbasin"  # no vocabulary: nothing is changed
