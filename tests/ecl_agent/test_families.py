"""Class families: words several classes share, and whether a sentence names a class."""

from __future__ import annotations

import pytest

from ecl_agent.families import (family_of, family_token, families, mentions, names_class,
                                parse_family, token_members)
from ecl_sim.catalog import CATALOG
from ecl_sim.language import UNSEEN_ONLY_TERMS, VOCABULARY


def test_the_families_are_the_words_the_text_cannot_decide():
    fam = families()
    assert fam["lamp"] == fam["light"] == ("DeskLamp", "FloorLamp")
    assert fam["knife"] == ("Knife", "ButterKnife")
    assert fam["towel"] == ("HandTowel", "Towel")
    assert set(fam["cup"]) == {"Cup", "Mug"} and set(fam["spoon"]) == {"Spoon", "Ladle"}
    assert set(fam["pan"]) == {"Pan", "Pot"}
    assert set(fam["bottle"]) == {"SoapBottle", "SprayBottle", "WineBottle"}
    for word, members in fam.items():  # each is a phrase (or a loose name) of every member
        assert len(members) > 1 and all(m in CATALOG for m in members), word
    assert family_of("Fork") is None and family_of("FloorLamp") == ("DeskLamp", "FloorLamp")


def test_a_family_token_is_no_class_and_reads_back():
    token = family_token(("FloorLamp", "DeskLamp"))
    assert token == "DeskLamp|FloorLamp" and token not in CATALOG
    assert token_members(token) == ("DeskLamp", "FloorLamp")
    assert token_members("Fork") == ("Fork",)
    with pytest.raises(ValueError, match="'Sofa'"):
        token_members("DeskLamp|Sofa")


def test_noun_phrases_are_read_longest_first():
    assert mentions("Put the butter knife in the drawer") == [
        frozenset({"ButterKnife"}), frozenset({"Drawer"})]
    assert mentions("hang the towel on the hand towel holder")[1] == {"HandTowelHolder"}
    assert mentions("put two knives away")[0] == {"Knife", "ButterKnife"}  # plurals too


@pytest.mark.parametrize("text, cls, family", [
    ("Turn on the lamp and look at the vase", "FloorLamp", ("DeskLamp", "FloorLamp")),
    ("examine the vase by the light", "DeskLamp", ("DeskLamp", "FloorLamp")),
    ("Turn on the floor lamp", "FloorLamp", None),
    ("put the knife in the drawer", "ButterKnife", ("Knife", "ButterKnife")),
    ("put the butter knife in the drawer", "ButterKnife", None),
    ("hang the towel on the hand towel holder", "Towel", ("HandTowel", "Towel")),
    ("rinse the cup and put it away", "Mug", ("Mug", "Cup")),
    ("put a fork in the sink", "Fork", None),
    ("put the thing away", "Knife", None),  # no phrase of the family at all
])
def test_the_parser_reads_a_family_where_only_a_shared_word_names_the_class(text, cls, family):
    assert parse_family(text, cls) == family


def test_the_parser_never_reads_the_unseen_only_pool():
    """"tall lamp" is an unseen-only name of FloorLamp: the parser sees only "lamp";
    evaluation knows the phrase names the class."""
    assert "tall lamp" in UNSEEN_ONLY_TERMS and "tall lamp" in VOCABULARY["FloorLamp"]
    assert parse_family("turn on the tall lamp", "FloorLamp") == ("DeskLamp", "FloorLamp")
    assert names_class("turn on the tall lamp", "FloorLamp")
    assert not names_class("turn on the lamp", "FloorLamp")
    assert names_class("put the fork away", "Fork")  # no family: a class names itself
