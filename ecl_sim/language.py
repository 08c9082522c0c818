"""The instruction generator: ALFRED-style language for scripted-expert demonstrations.

``describe`` turns a task (ALFRED's seven task types) and its high-level plan into a
goal sentence and one step instruction per subgoal, the way ALFRED's crowd workers
wrote them. The language is a small probabilistic grammar: every template, noun
phrase, verb and adjective below is data, and a sentence is realised by drawing from
those tables with the caller's ``numpy`` generator, so the same generator state always
gives the same text.

Part of the grammar is held out: the *unseen-only pool* (some object phrases, verbs,
adjectives and a few templates) is produced only for ``valid_unseen`` / ``test_unseen``,
so a model trained on seen splits meets new words and shapes at test time.
``UNSEEN_ONLY_TERMS`` lists the pool; :func:`_check_pools` guarantees at import that no
seen text can contain any of it.

Phrases two classes share (``AMBIGUOUS_PHRASES``: "lamp", "knife", "towel") are mostly
traded for a distinct one (``AMBIGUOUS_AVOID``), so most text says which class it means;
the goal's receptacle is sometimes placed by a landmark fixture ("the drawer next to the
stove", ``LANDMARK_RATE``) so that a reader learns that the first noun is the receptacle.

Names, landmarks and attributes fit the room (:mod:`ecl_sim.language_rooms`): given the
scene (``describe(..., scene=spec)``), or else the room type the task's classes imply, a
bathroom counter is never "the kitchen island" and no landmark is one the room lacks.
As people do, a goal now and then leaves a step unsaid (the cooling, ``UNSAID_STATE_RATE``;
the slicing, ``UNSAID_SLICE_RATE``) and an object goes by a looser name where nothing
else in the room has it ("the cup" for a mug, ``LOOSE_RATE``).

Example:
    >>> import numpy as np
    >>> task = {"task_type": "pick_clean_then_place_in_recep", "object_target": "Mug",
    ...         "parent_target": "Cabinet", "mrecep_target": None,
    ...         "toggle_target": None, "object_sliced": False}
    >>> plan = [{"action": "GotoLocation", "target": "CounterTop"},
    ...         {"action": "PickupObject", "target": "Mug"},
    ...         {"action": "GotoLocation", "target": "SinkBasin"},
    ...         {"action": "CleanObject", "target": "Mug"},
    ...         {"action": "GotoLocation", "target": "Cabinet"},
    ...         {"action": "PutObject", "target": "Mug", "receptacle": "Cabinet"}]
    >>> out = describe(task, plan, np.random.default_rng(0))
    >>> len(out["high_descs"]) == len(plan)
    True
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

import numpy as np

from ecl_sim.catalog import CATALOG
from ecl_sim.language_rooms import ROOM_WORDS, Room, relation_classes, room_from
from ecl_sim.programs import ACTIONS
from ecl_sim.splits import SEEN_SPLITS, SPLITS, UNSEEN_SPLITS  # noqa: F401 (public)
from ecl_sim.task_types import CLASS_PARAMS, GoalLanguage, names, task_type
from ecl_sim.tasks import TASK_TYPES

TYPO_RATE = 0.025     # fraction of sentences that get one character-level typo
DETAIL_RATE = 0.35    # chance an object with given details is referred to by them
AMBIGUOUS_AVOID = 0.6  # chance a drawn shared phrase ("lamp") is replaced by a distinct one
LANDMARK_RATE = 0.12  # chance the goal's receptacle is placed by a landmark ("by the sink")
# People leave out what the task makes obvious to them; chance that
UNSAID_STATE_RATE = 0.06  # a heat / cool / clean goal never says so ("put an egg on the table")
UNSAID_SLICE_RATE = 0.1   # a sliced-object goal names the whole ("put the apple in the fridge")
ROOM_WORD_KEEP = 0.35  # chance a drawn phrase naming the room ("kitchen sink") is kept
LOOSE_RATE = 0.15  # an object goes by a looser name nothing else in the room has ("cup": a mug)

# --------------------------------------------------------------------------------------
# Lexicon: noun phrases per class, (phrases in every split, phrases only in unseen splits)
# --------------------------------------------------------------------------------------

_NOUNS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "Apple": (("apple",), ()),
    "Bread": (("bread", "loaf of bread", "loaf"), ("bread loaf",)),
    "Lettuce": (("lettuce", "head of lettuce", "lettuce head"), ()),
    "Potato": (("potato",), ("spud",)),
    "Tomato": (("tomato",), ()),
    "Egg": (("egg",), ()),
    "Mug": (("mug", "coffee mug"), ("coffee cup",)),
    "Cup": (("cup", "glass", "drinking glass"), ()),
    "Bowl": (("bowl", "mixing bowl"), ()),
    "Plate": (("plate", "dinner plate"), ()),
    "Pan": (("pan", "frying pan"), ("skillet",)),
    "Pot": (("pot", "cooking pot"), ("saucepan",)),
    "Kettle": (("kettle", "tea kettle"), ("teapot",)),
    "Knife": (("knife", "kitchen knife", "sharp knife", "carving knife"), ()),
    "ButterKnife": (("butter knife", "butterknife", "knife", "table knife", "dinner knife"), ()),
    "Fork": (("fork", "dinner fork"), ()),
    "Spoon": (("spoon", "soup spoon"), ()),
    "Spatula": (("spatula",), ("turner",)),
    "Ladle": (("ladle", "soup ladle", "serving ladle"), ()),
    "DishSponge": (("sponge", "dish sponge", "kitchen sponge"), ()),
    "PepperShaker": (("pepper shaker", "pepper"), ("pepper grinder",)),
    "SaltShaker": (("salt shaker", "salt"), ("salt cellar",)),
    "WineBottle": (("wine bottle", "bottle of wine"), ()),
    "SoapBottle": (("soap bottle", "bottle of soap", "soap dispenser", "lotion"), ("pump bottle",)),
    "SprayBottle": (("spray bottle", "bottle of spray", "spray"), ("squirt bottle",)),
    "Vase": (("vase", "flower vase"), ()),
    "Cloth": (("cloth", "rag", "washcloth", "cleaning cloth"), ()),
    "Candle": (("candle",), ("candlestick",)),
    "SoapBar": (("soap bar", "bar of soap", "soap", "bar soap"), ()),
    "ToiletPaper": (("toilet paper", "roll of toilet paper", "toilet paper roll"),
                    ("toilet roll",)),
    "Plunger": (("plunger", "toilet plunger"), ()),
    "ScrubBrush": (("scrub brush", "brush"), ("toilet brush",)),
    "HandTowel": (("hand towel", "towel", "small towel"), ("face towel",)),
    "Towel": (("towel", "bath towel", "big towel"), ()),
    "TissueBox": (("tissue box", "box of tissues", "tissues"), ("kleenex",)),
    "CounterTop": (("counter", "countertop", "counter top", "kitchen counter", "island",
                    "kitchen island", "bathroom counter", "vanity"), ("worktop",)),
    "DiningTable": (("table", "dining table", "kitchen table"), ("dinner table",)),
    "SinkBasin": (("sink", "sink basin", "basin", "kitchen sink", "bathroom sink"),
                  ("washbasin",)),
    "Faucet": (("faucet", "tap"), ("spigot",)),
    "Fridge": (("fridge",), ("refrigerator",)),
    "Microwave": (("microwave", "oven"), ("microwave oven",)),
    "StoveBurner": (("stove", "burner", "stove burner", "stovetop"), ("cooktop",)),
    "Cabinet": (("cabinet", "cupboard", "storage cabinet", "cabinet under the sink",
                 "cupboard below the sink", "kitchen cabinet", "bathroom cabinet"), ()),
    "Drawer": (("drawer", "kitchen drawer", "drawer under the sink", "drawer below the counter",
                "bathroom drawer"), ()),
    "Shelf": (("shelf", "shelving"), ("ledge",)),
    "GarbageCan": (("garbage can", "trash can", "bin", "trash", "garbage", "trash bin",
                    "garbage bin"), ("wastebasket", "recycling bin")),
    "CoffeeMachine": (("coffee machine", "coffee maker"), ("espresso machine",)),
    "Toaster": (("toaster",), ()),
    "Toilet": (("toilet", "toilet tank", "toilet seat", "toilet lid"), ("commode",)),
    "BathtubBasin": (("bathtub", "tub", "bath tub", "bath", "bathtub basin", "tub basin"), ()),
    "TowelHolder": (("towel holder", "towel rack", "towel bar"), ("towel rail",)),
    "HandTowelHolder": (("hand towel holder", "towel ring", "hand towel rack"),
                        ("hand towel rail",)),
    "ToiletPaperHanger": (("toilet paper holder", "toilet paper hanger", "toilet paper dispenser",
                           "paper holder", "toilet paper roller"), ("toilet roll holder",)),
    "DeskLamp": (("desk lamp", "lamp", "table lamp", "light"), ("reading lamp",)),
    "FloorLamp": (("floor lamp", "lamp", "standing lamp", "light"), ("tall lamp",)),
}

# Looser names people use for a class where nothing else in the room goes by them: a mug
# is "the cup" in a kitchen with no cups, a ladle "the spoon" where there is no spoon.
# Their words are all seen words (checked at import).
LOOSE_NAMES: dict[str, tuple[str, ...]] = {
    "Mug": ("cup",), "Ladle": ("spoon",), "Pot": ("pan",),
    "SoapBottle": ("bottle",), "SprayBottle": ("bottle",), "WineBottle": ("bottle",),
}

# Slices are named after their whole ("slice of apple"); {n} is the whole's first noun.
_SLICE_FORMS = (("{n} slice", "slice of {n}", "sliced {n}", "piece of {n}", "chunk of {n}",
                 "section of {n}", "cut {n}"), ("{n} piece",))

# Phrases deliberately shared by several classes (people say "lamp" for either lamp);
# every other phrase names exactly one class. The parser can use this to disambiguate.
AMBIGUOUS_PHRASES = {
    "lamp": ("DeskLamp", "FloorLamp"),
    "light": ("DeskLamp", "FloorLamp"),
    "knife": ("Knife", "ButterKnife"),
    "towel": ("HandTowel", "Towel"),
}


# Referring attributes (colour, material, size; position for fixtures) that a caller may
# give as ``details[cls]["color"]`` (see :func:`referring_details`): the grammar then
# says "the yellow mug", "the bottom drawer".
OBJECT_ATTRIBUTES = ("white", "yellow", "black", "green", "red", "blue", "brown", "grey",
                     "pink", "orange", "purple", "silver", "dark", "light blue", "large",
                     "small", "big", "little", "round", "metal", "wooden", "plastic", "empty",
                     "tall", "short")
PLACE_ATTRIBUTES = ("white", "black", "brown", "grey", "wooden", "round", "square", "small",
                    "large", "left", "right", "bottom", "top", "middle", "corner", "far",
                    "nearest", "kitchen", "dark")


def referring_details(task: dict, rng: np.random.Generator, location: str | None = None,
                      rate: float = 0.5, scene=None) -> dict:
    """Random referring detail for ``task``'s classes, as :func:`describe` takes it:
    each of object, movable receptacle and parent gets an attribute with chance
    ``rate`` (:data:`OBJECT_ATTRIBUTES` / :data:`PLACE_ATTRIBUTES`, less those that
    name another room: no "kitchen drawer" in a bathroom; the room is ``scene``'s, as
    :func:`describe` takes it, or the one the task's classes imply); ``location`` (the
    class the object starts in) is passed on for the object. For training text only:
    the attributes are invented, not read from a scene."""
    out: dict[str, dict] = {}
    room = room_from(scene, [task.get(k) for k in _TASK_CLASS_FIELDS if task.get(k) in CATALOG])
    places = tuple(a for a in PLACE_ATTRIBUTES if room.fits(a))
    for key, pool in (("object_target", OBJECT_ATTRIBUTES), ("mrecep_target", OBJECT_ATTRIBUTES),
                      ("parent_target", places)):
        cls = task.get(key)
        if cls is None or cls in out:
            continue
        d = {}
        if rng.random() < rate:
            d["color"] = _pick(rng, pool)
        if key == "object_target" and location is not None and location != cls:
            d["location"] = location
        if d:
            out[cls] = d
    return out


_TASK_CLASS_FIELDS = ("object_target", "parent_target", "mrecep_target", "toggle_target")


def _slice_nouns(cls: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    whole = cls[: -len("Sliced")]
    n = _NOUNS[whole][0][0]
    return tuple(tuple(f.format(n=n) for f in forms) for forms in _SLICE_FORMS)


def _noun_table(cls: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    if cls in _NOUNS:
        return _NOUNS[cls]
    if CATALOG[cls].kind == "slice":
        return _slice_nouns(cls)
    raise ValueError(f"class {cls!r} has no phrases")  # caught by _check_pools at import


def object_phrases(cls: str, split: str = "train", scene=None) -> list[str]:
    """The noun phrases the grammar may use for ``cls`` in ``split`` (unseen splits add
    the unseen-only phrases): in any room, or, given ``scene`` (as :func:`describe`
    takes it), those that fit that room (no "kitchen island" in a bathroom)."""
    _check_split(split)
    _check_class(cls, "cls")
    shared, unseen = _noun_table(cls)
    phrases = list(shared + unseen) if split in UNSEEN_SPLITS else list(shared)
    if scene is None:
        return phrases
    room = room_from(scene, [])
    return [p for p in phrases if room.fits(p)]


VOCABULARY: dict[str, tuple[str, ...]] = {
    c: tuple(_noun_table(c)[0] + _noun_table(c)[1]) for c in CATALOG}
# Every class a loose name could be taken for: its owners in VOCABULARY and its loose users.
_NAMED_BY: dict[str, tuple[str, ...]] = {
    w: tuple(c for c in CATALOG if w in VOCABULARY[c] or w in LOOSE_NAMES.get(c, ()))
    for ws in LOOSE_NAMES.values() for w in ws}

# --- plurals and articles -----------------------------------------------------------

_PLURAL_PHRASES = {  # mass nouns have no regular plural
    "bread": "loaves of bread", "lettuce": "heads of lettuce", "soap": "bars of soap",
    "toilet paper": "rolls of toilet paper", "salt": "salt shakers",
    "pepper": "pepper shakers", "spray": "spray bottles", "tissues": "boxes of tissues",
    "kleenex": "boxes of kleenex", "lotion": "bottles of lotion",
}
_PLURAL_WORDS = {"knife": "knives", "butterknife": "butterknives", "loaf": "loaves",
                 "shelf": "shelves", "potato": "potatoes", "tomato": "tomatoes",
                 "spud": "spuds"}
_MASS_HEADS = {"bread", "lettuce", "soap", "paper", "salt", "pepper", "spray", "tissues",
               "kleenex", "trash", "garbage", "lotion", "shelving"}


def _plural_word(w: str) -> str:
    if w in _PLURAL_WORDS:
        return _PLURAL_WORDS[w]
    if w.endswith(("s", "x", "ch", "sh", "z")):
        return w + "es"
    if w.endswith("y") and w[-2:-1] not in "aeiou":
        return w[:-1] + "ies"
    return w + "s"


def plural(phrase: str) -> str | None:
    """Plural of a noun phrase ("slice of apple" -> "slices of apple"); None for a mass
    noun that has no natural plural ("sliced bread")."""
    if phrase in _PLURAL_PHRASES:
        return _PLURAL_PHRASES[phrase]
    if " of " in phrase:
        head, rest = phrase.split(" of ", 1)
        words = head.split()
        return " ".join(words[:-1] + [_plural_word(words[-1])]) + " of " + rest
    words = phrase.split()
    if words[-1] in _MASS_HEADS:
        return None
    return " ".join(words[:-1] + [_plural_word(words[-1])])


def _is_mass(phrase: str) -> bool:
    return " of " not in phrase and phrase.split()[-1] in _MASS_HEADS


def _indefinite(phrase: str, mass_article: str = "some") -> str:
    if _is_mass(phrase):
        return f"{mass_article} {phrase}"
    return ("an " if phrase[0] in "aeiou" else "a ") + phrase


# --------------------------------------------------------------------------------------
# Verbs and adjectives, by meaning. Phrasal verbs inflect their first word.
# --------------------------------------------------------------------------------------

_VERBS: dict[str, tuple[str, ...]] = {
    "put": ("put", "put", "place", "set", "drop", "lay"),
    "move": ("move", "bring", "take", "carry", "return"),
    "pick": ("pick up", "pick up", "grab", "take", "get", "retrieve"),
    "store": ("store", "put away", "stash", "keep"),
    "throw": ("throw away", "throw out", "discard", "get rid of"),
    "toss": ("throw", "toss", "drop", "dump"),
    "look": ("look at", "examine", "inspect", "check", "study", "view", "observe"),
    "hold": ("hold", "carry", "hold up"),
    "turn_on": ("turn on", "turn on", "switch on"),
    "turn_off": ("turn off", "switch off"),
    "slice": ("slice", "cut", "cut up", "chop", "slice up"),
    "clean": ("clean", "wash", "rinse", "rinse off", "wash off"),
    "heat": ("heat", "heat up", "warm", "warm up", "cook", "microwave"),
    "cool": ("cool", "cool down", "chill"),
    "go": ("walk", "go", "head", "move"),
    "open": ("open", "pull open"),
    "close": ("close", "shut"),
    "take_out": ("take out", "remove", "pull out"),
}
_UNSEEN_VERBS: dict[str, tuple[str, ...]] = {
    "put": ("deposit",), "look": ("scrutinize",), "clean": ("cleanse",),
    "heat": ("reheat",), "cool": ("refrigerate",),
}
# Adjectives for the state a task leaves its object in.
_STATE_ADJ: dict[str, tuple[str, ...]] = {
    "clean": ("clean", "cleaned", "washed", "rinsed", "clean", "wet", "spotless", "polished",
              "scrubbed"),
    "heat": ("heated", "warm", "warmed", "hot", "cooked", "microwaved", "steaming"),
    "cool": ("cold", "chilled", "cooled", "cool", "frozen", "ice cold"),
}
_UNSEEN_ADJ = {"clean": ("cleansed",), "heat": ("reheated",), "cool": ("refrigerated",)}
_PARTICIPLES = {"put": "put", "set": "set", "cut": "cut", "take": "taken", "get": "gotten",
                "leave": "left", "lay": "laid", "bring": "brought", "throw": "thrown",
                "shut": "shut", "hold": "held", "keep": "kept", "drop": "dropped",
                "chop": "chopped", "stash": "stashed", "dump": "dumped"}
_DOUBLING = {"put", "set", "cut", "get", "drop", "chop", "grab", "shut", "stop"}


def _ing(word: str) -> str:
    if word in _DOUBLING:
        return word + word[-1] + "ing"
    if word.endswith("e") and not word.endswith("ee"):
        return word[:-1] + "ing"
    return word + "ing"


def _pp(word: str) -> str:
    if word in _PARTICIPLES:
        return _PARTICIPLES[word]
    if word in _DOUBLING:
        return word + word[-1] + "ed"
    if word.endswith("e"):
        return word + "d"
    if word.endswith("y") and word[-2] not in "aeiou":
        return word[:-1] + "ied"
    return word + "ed"


def _inflect(verb: str, form: str) -> str:
    """``form`` is "" (base), "ing" or "pp"; "pick up" -> "picking up"."""
    if not form:
        return verb
    first, *rest = verb.split()
    first = _ing(first) if form == "ing" else _pp(first)
    return " ".join([first, *rest])


# --------------------------------------------------------------------------------------
# Templates. Slots in braces are filled by _Realiser; a leading verb slot can be inflected
# ("{put}" -> "{put_ing}") to make gerund forms. Each task type's goal templates live with
# it (ecl_sim.task_types, GoalLanguage); below are the shapes' wrappers, the clauses of
# composed goals and the step templates. "unseen" entries are the unseen-only templates.
# --------------------------------------------------------------------------------------

# Wrappers that turn an imperative core (lower case, no punctuation) into another shape.
_POLITE = ("please {core}", "{core}, please", "could you please {core}?", "can you {core}?",
           "could you {core}?", "would you please {core}?", "will you {core}?", "kindly {core}")
_I_WANT_WRAPPERS = ("I want you to {core}", "I need you to {core}", "I'd like you to {core}")
_GERUND_WRAPPERS = ("{core_ing}", "to {core}")
_UNSEEN_WRAPPERS = {"polite": ("would you mind {core_ing}?",),
                    "i_want": ("it would be great if you could {core}",)}
# Each unseen-only template contains one of these; seen templates contain none.
_UNSEEN_MARKERS = ("supposed to", "would you mind", "would be great", "make your way")

_GOAL_SHAPES = (("imperative", 0.50), ("sequence", 0.19), ("gerund", 0.08), ("polite", 0.06),
                ("terse", 0.06), ("goal_first", 0.05), ("i_want", 0.06))
_UNSEEN_TEMPLATE_RATE = 0.3  # in unseen splits, chance a wrapper/goal-first shape is unseen-only

# Clauses for composed multi-step goals; {ref} is the object reference the composer sets.
_CLAUSES: dict[str, tuple[str, ...]] = {
    "slice": ("{slice} {the_whole}", "{slice} {the_whole} with {a_knife}",
              "{slice} {the_whole} using {the_knife}", "cut {the_whole} into slices"),
    "pick": ("{pick} {ref}", "{pick} {ref} {src}"),
    "state": ("{st_verb} {ref}", "{st_verb} {ref} {st_where}", "{st_verb} {ref} {st_where}",
              "{put} {ref} in {st_device} and take {it} out again",
              "{put} {ref} in {st_device} to {st_verb} {it}",
              "{put} {ref} {st_prep} {st_device}", "{put} {ref} {st_prep} {st_device} for a while"),
    "put": ("{put} {ref} {prep} {the_recep}", "{move} {ref} to {the_recep}",
            "{put} {ref} down {prep} {the_recep}"),
    "mput": ("{put} {ref} {mprep} {a_mrecep}", "{put} {ref} {mprep} {the_mrecep}"),
    "mmove": ("{put} {the_mrecep} {prep} {the_recep}", "{move} {the_mrecep} to {the_recep}",
              "{pick} {the_mrecep} and {put} it {prep} {the_recep}"),
    "lamp": ("{turn_on} {the_lamp}", "turn {the_lamp} on", "switch {the_lamp} on"),
    "look": ("{look} {ref}", "{look} {ref} {light}"),
}
_JOIN2 = ("{0} and {1}", "{0}, then {1}", "{0} and then {1}", "first {0}, then {1}",
          "{0}, and {1}", "{0} then {1}", "{0} as well as {1}")
_JOIN3 = ("{0}, {1} and {2}", "{0}, {1}, then {2}", "first {0}, then {1}, and finally {2}",
          "{0}, {1}, and then {2}")

_LIGHT = ("under {the_lamp}", "by the light of {the_lamp}", "in the light of {the_lamp}",
          "under the light of {the_lamp}", "with {the_lamp} on", "using {the_lamp}",
          "by {the_lamp}", "in {lamp} light", "under the light", "in the light",
          "underneath {the_lamp}", "under the lit {lamp}")
_WITH_OBJ = ("with {a_obj} {in_it_m}", "containing {a_obj}", "holding {a_obj}",
             "with {a_obj}", "that has {a_obj} {in_it_m}", "with {the_obj} {in_it_m}",
             "with {the_obj}")
# Where a receptacle is, by a landmark fixture: "the drawer to the left of the stove".
_LANDMARK_RELATIONS = ("next to", "by", "beside", "near", "to the left of", "to the right of",
                       "left of", "under", "below", "above", "across from", "opposite")
_VERTICAL_RELATIONS = ("under", "below", "above")
_SIDE_RELATIONS = tuple(r for r in _LANDMARK_RELATIONS if r not in _VERTICAL_RELATIONS)
# (receptacle, landmark) pairs a vertical relation fits: cupboards and drawers sit under
# counters and what stands on them, wall cabinets above.
_STACKED = {(r, m) for r in ("Cabinet", "Drawer")
            for m in ("SinkBasin", "StoveBurner", "CounterTop", "Microwave", "CoffeeMachine",
                      "Toaster")}
_LANDMARKS = ("SinkBasin", "StoveBurner", "Fridge", "Microwave", "CoffeeMachine", "Toaster",
              "Toilet", "BathtubBasin", "CounterTop", "DiningTable", "GarbageCan", "Cabinet")

# Step templates, one table per subgoal action.
_STEPS: dict[str, tuple[str, ...]] = {
    "goto": ("{nav}{go} to {the_target}{side}", "{nav}{go} over to {the_target}{side}",
             "{nav}{go} up to {the_target}", "{nav}{go} towards {the_target}",
             "{nav}face {the_target}", "find {the_target}"),
    "goto_object": ("{nav}{go} to {the_target}", "{go} to where {the_target} is",
                    "{nav}{go} to {the_target} {at_loc}", "find {the_target} {at_loc}"),
    "pickup": ("{pick} {the_obj}", "{pick} {the_obj} {at_src}", "{pick} {the_obj} {src}",
               "{pick} {the_obj} {at_src}"),
    "pickup_from_inside": ("{take_out} {the_obj} from {the_loc}",
                           "take {the_obj} out of {the_loc}"),
    "pickup_holder": ("{pick} {the_obj} with {the_content} {in_it_c}",
                      "{pick} {the_obj} holding {the_content}"),
    "put": ("{put} {the_obj} {prep} {the_recep}", "{put} {the_obj} {prep} {the_recep}",
            "{put} {it} {prep} {the_recep}"),
    "put_surface": ("{put} {the_obj} down {prep} {the_recep}", "set {it} down {prep} {the_recep}"),
    "put_closed": ("open {the_recep}, {put} {the_obj} inside and close {it_recep}",
                   "open {the_recep} and {put} {the_obj} inside, then close the door",
                   "{put} {the_obj} {prep} {the_recep} and close the door",
                   "open the door of {the_recep}, {put} {the_obj} in, and shut it"),
    "put_garbage": ("{throw} {the_obj}", "{toss} {the_obj} {prep} {the_recep}"),
    "open": ("{open} {the_target}", "open the door of {the_target}"),
    "close": ("{close} {the_target}", "close the door of {the_target}"),
    "toggle_on": ("{turn_on} {the_target}", "turn {the_target} on", "switch {the_target} on"),
    "toggle_off": ("{turn_off} {the_target}", "turn {the_target} off"),
    "slice": ("{slice} {the_obj}", "{slice} {the_obj} with {the_knife}",
              "cut {the_obj} into slices", "{slice} {the_obj} using {the_knife}"),
    "slice_no_knife": ("{slice} {the_obj}", "cut {the_obj} into slices"),
    "heat": ("{heat} {the_obj} in {the_device}",
             "{heat} {the_obj} in {the_device}, then take {it} out",
             "put {the_obj} in {the_device}, turn it on, then take {the_obj} back out",
             "open {the_device}, {heat} {the_obj} inside and take {it} out again"),
    "heat_stove": ("{heat} {the_obj} on {the_device}", "cook {the_obj} on {the_device}"),
    "cool": ("{cool} {the_obj} in {the_device}",
             "{cool} {the_obj} in {the_device} and take {it} back out",
             "put {the_obj} in {the_device}, close the door, then take {it} out again",
             "open {the_device}, put {the_obj} inside to {cool} {it}, then take {it} out"),
    "clean": ("{clean} {the_obj} in {the_device}",
              "{clean} {the_obj} in {the_device} and pick {it} up again",
              "put {the_obj} in {the_device}, turn the water on and off, then take {it} out",
              "{clean} {the_obj} under {the_faucet}"),
}
_UNSEEN_STEPS = {"goto": ("make your way to {the_target}",)}
_NAV = ("turn around and ", "turn left and ", "turn right and ", "turn left, then ",
        "turn right, then ", "go straight and ", "walk forward and ", "take a step back and ")
_SIDES = (" on your left", " on your right", " ahead", " in front of you", " to your left",
          " to your right")
_STEP_PREFIX = ("then ", "next, ", "now ", "after that, ")

_HOLDERS = ("TowelHolder", "HandTowelHolder", "ToiletPaperHanger")  # things hang on these
_DOORLESS = {"Drawer"}  # openable, but "close the door" would be wrong
# Receptacles things go *in*; everything else takes "on".
_IN_RECEPTACLES = {"Fridge", "Microwave", "Cabinet", "Drawer", "SinkBasin", "GarbageCan",
                   "BathtubBasin", "Bowl", "Mug", "Cup", "Pot", "Pan", "CoffeeMachine"}
_PREPS = {"in": ("in", "in", "into", "inside"), "on": ("on", "on", "onto", "on top of")}
_PREP_OVERRIDES = {"Toilet": ("on", "on", "on top of", "on the back of", "in")}
# Where something *is* (no motion): "should end up in", never "should end up into".
_AT_PREPS = {"in": ("in", "in", "inside"), "on": ("on", "on", "on top of")}
_AT_PREP_OVERRIDES = {"Toilet": ("on", "on top of", "on the back of")}


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------

def _check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"split: unknown split {split!r}; expected one of {list(SPLITS)}")


def _check_class(cls, field: str) -> str:
    if not isinstance(cls, str) or cls not in CATALOG:
        raise ValueError(f"{field}: unknown object class {cls!r}")
    return cls


@dataclass(frozen=True)
class _Task:
    """The task reduced to what language needs (classes are catalog names)."""

    task_type: str
    obj: str               # the object as placed: a slice class when sliced
    whole: str | None      # the whole it was sliced from, if sliced
    parent: str | None
    mrecep: str | None
    toggle: str | None

    @property
    def two(self) -> bool:
        return task_type(self.task_type).objects > 1

    @property
    def state(self) -> str | None:
        change = task_type(self.task_type).state_change
        return change.word if change else None


def _parse_task(task: dict) -> _Task:
    if not isinstance(task, dict):
        raise ValueError(f"task: expected a dict, got {type(task).__name__}")
    tt = task.get("task_type")
    if tt not in TASK_TYPES:
        raise ValueError(f"task_type: unknown task type {tt!r}; expected one of {list(TASK_TYPES)}")
    obj = _check_class(task.get("object_target"), "object_target")
    sliced = task.get("object_sliced", False)
    if not isinstance(sliced, bool):
        raise ValueError(f"object_sliced: expected true or false, got {sliced!r}")
    whole = None
    if CATALOG[obj].kind == "slice":
        whole = obj[: -len("Sliced")]
    elif sliced:
        if not CATALOG[obj].sliceable:
            raise ValueError(f"object_sliced: {obj} cannot be sliced")
        whole, obj = obj, CATALOG[obj].slices_into
    roles = {f: f in task_type(tt).required_params for f in CLASS_PARAMS}
    values = {}
    for field, required in roles.items():
        v = task.get(field)
        if v is None and required:
            raise ValueError(f"{field}: required for {tt}")
        values[field] = None if v is None else _check_class(v, field)
    return _Task(tt, obj, whole, values["parent_target"], values["mrecep_target"],
                 values["toggle_target"])


def _check_plan(plan) -> list[dict]:
    if not isinstance(plan, list):
        raise ValueError(f"plan: expected a list of subgoals, got {type(plan).__name__}")
    for i, sg in enumerate(plan):
        if not isinstance(sg, dict):
            raise ValueError(f"plan[{i}]: expected a dict, got {type(sg).__name__}")
        if sg.get("action") not in ACTIONS:
            raise ValueError(f"plan[{i}].action: unknown action {sg.get('action')!r}")
        _check_class(sg.get("target"), f"plan[{i}].target")
        if sg["action"] == "PutObject":
            _check_class(sg.get("receptacle"), f"plan[{i}].receptacle")
    return plan


def _check_details(details) -> dict:
    if details is None:
        return {}
    if not isinstance(details, dict):
        raise ValueError(f"details: expected a dict, got {type(details).__name__}")
    for cls, d in details.items():
        _check_class(cls, "details")
        if not isinstance(d, dict):
            raise ValueError(f"details[{cls}]: expected a dict, got {type(d).__name__}")
        if d.get("location") is not None:
            _check_class(d["location"], f"details[{cls}].location")
        if d.get("color") is not None and not isinstance(d["color"], str):
            raise ValueError(f"details[{cls}].color: expected a string, got {d['color']!r}")
    return details


# --------------------------------------------------------------------------------------
# Realisation
# --------------------------------------------------------------------------------------

def _pick(rng: np.random.Generator, options):
    return options[int(rng.random() * len(options))]


def _weighted(rng: np.random.Generator, pairs):
    u, acc = rng.random() * sum(w for _, w in pairs), 0.0
    for value, w in pairs:
        acc += w
        if u < acc:
            return value
    return pairs[-1][0]


def _loose_names(cls: str, room: Room) -> tuple[str, ...]:
    """The looser names of ``cls`` that name nothing else the room has (or may have)."""
    return tuple(w for w in LOOSE_NAMES.get(cls, ())
                 if not any(room.has(other) for other in _NAMED_BY[w] if other != cls))


def _for_doors(templates: tuple[str, ...], cls: str) -> tuple[str, ...]:
    """``templates`` less those that speak of a door, for a class without one (a drawer)."""
    if cls not in _DOORLESS:
        return templates
    return tuple(t for t in templates if not re.search(r"\bdoor\b", t)) or templates


def _prep_kind(cls: str) -> str:
    return "in" if cls in _IN_RECEPTACLES else "on"


def _first_verb_ing(template: str) -> str:
    """Inflect a template's first word: "{put} ..." -> "{put_ing} ...", "turn x" -> "turning x"."""
    m = re.match(r"\{(\w+)\}", template)
    if m:
        return "{" + m.group(1) + "_ing}" + template[m.end():]
    first, _, rest = template.partition(" ")
    return _ing(first) + (" " + rest if rest else "")


class _Slots(dict):
    """A format_map mapping that asks the realiser for each slot the first time it is used."""

    def __init__(self, realiser: "_Realiser", fixed: dict):
        super().__init__(fixed)
        self.realiser = realiser

    def __missing__(self, key: str) -> str:
        value = self.realiser.slot(key, self)
        self[key] = value
        return value


class _Realiser:
    """Draws the words of one description. Noun choices are fixed per description so the
    goal and the steps call each thing the same way."""

    def __init__(self, task: _Task, plan: list[dict], rng: np.random.Generator,
                 unseen: bool, details: dict, room: Room = Room()):
        self.task, self.plan, self.rng, self.unseen = task, plan, rng, unseen
        self.details, self.room = details, room
        self._nouns: dict[str, str] = {}
        self._detail: dict[str, tuple[str | None, str | None]] = {}
        self.source = self._source()
        self.knife = next((sg["target"] for sg in plan if sg["action"] == "PickupObject"
                           and sg["target"] in ("Knife", "ButterKnife")), "Knife")
        self.device = self._devices()
        self._slot_table = self._build_slot_table()

    # --- what the plan tells us ----------------------------------------------------------
    def _source(self) -> str | None:
        """Where the task's object is picked up, from the plan (the Goto before its Pickup)."""
        place = None
        for sg in self.plan:
            if sg["action"] == "GotoLocation":
                place = sg["target"]
            elif sg["action"] == "PickupObject" and sg["target"] in (self.task.obj,
                                                                      self.task.whole):
                usable = place and place != sg["target"] and CATALOG[place].receptacle
                return place if usable else None
        return None

    def _devices(self) -> dict[str, str]:
        """The appliance used for each state change: the fixture visited before it."""
        devices = {"heat": "Microwave", "cool": "Fridge", "clean": "SinkBasin"}
        place = None
        for sg in self.plan:
            if sg["action"] == "GotoLocation":
                place = sg["target"]
            state = {"HeatObject": "heat", "CoolObject": "cool", "CleanObject": "clean"}.get(
                sg["action"])
            if state and place and CATALOG[place].kind == "fixture":
                devices[state] = place
        return devices

    # --- lexical choice ------------------------------------------------------------------
    def options(self, table: dict, key: str, unseen_table: dict | None = None) -> tuple:
        extra = unseen_table.get(key, ()) if (self.unseen and unseen_table) else ()
        return tuple(table[key]) + tuple(extra)

    def verb(self, meaning: str) -> str:
        options = self.options(_VERBS, meaning, _UNSEEN_VERBS)
        if meaning == "heat" and self.device["heat"] != "Microwave":
            options = tuple(v for v in options if v != "microwave")
        return _pick(self.rng, options)

    def noun(self, cls: str) -> str:
        """The phrase for ``cls`` in this description (countable where it may be plural)."""
        if cls not in self._nouns:
            shared, unseen = _noun_table(cls)
            options = shared + unseen if self.unseen else shared
            options = tuple(p for p in options if self.room.fits(p)) or options
            if self.task.two and cls == self.task.obj:
                options = tuple(p for p in options if plural(p)) or options
            loose = _loose_names(cls, self.room)
            if loose and self.rng.random() < LOOSE_RATE:
                self._nouns[cls] = _pick(self.rng, loose)
            else:
                phrase = self._plain(_pick(self.rng, options), options)
                self._nouns[cls] = self._distinct(phrase, options)
        return self._nouns[cls]

    def _plain(self, phrase: str, options: tuple[str, ...]) -> str:
        """Mostly trade a phrase that names the room ("the kitchen counter", "the island")
        for a plain one: people seldom say which room they are in (:data:`ROOM_WORD_KEEP`)."""
        if not set(phrase.split()) & set(ROOM_WORDS) or self.rng.random() < ROOM_WORD_KEEP:
            return phrase
        plain = tuple(p for p in options if not set(p.split()) & set(ROOM_WORDS))
        return _pick(self.rng, plain) if plain else phrase

    def _distinct(self, phrase: str, options: tuple[str, ...]) -> str:
        """Mostly trade a phrase two classes share ("lamp") for one naming only ``cls``."""
        if phrase not in AMBIGUOUS_PHRASES or self.rng.random() >= AMBIGUOUS_AVOID:
            return phrase
        distinct = tuple(p for p in options if p not in AMBIGUOUS_PHRASES)
        return _pick(self.rng, distinct) if distinct else phrase

    def detail(self, cls: str) -> tuple[str | None, str | None]:
        """(colour, location class) to refer to ``cls`` by, decided once per description."""
        if cls not in self._detail:
            d = self.details.get(cls)
            if d is None and cls == self.task.obj and self.task.whole:
                d = self.details.get(self.task.whole)
            use = bool(d) and self.rng.random() < DETAIL_RATE
            colour = d.get("color") if use else None
            if colour is not None and not self.room.fits(colour):
                colour = None  # "the kitchen drawer" in a bathroom
            self._detail[cls] = (colour, d.get("location") if use else None)
        return self._detail[cls]

    # --- noun phrases --------------------------------------------------------------------
    def bare(self, cls: str, plural_form: bool = False) -> str:
        colour, _ = self.detail(cls)
        noun = self.noun(cls)
        if plural_form:
            noun = plural(noun) or noun
        return f"{colour} {noun}" if colour else noun

    def np(self, cls: str, definite: bool, adj: str = "", two: bool = False) -> str:
        """"the red mug", "a clean mug", "both apples", "a pair of heated apples"."""
        words = " ".join(w for w in (adj, self.bare(cls, plural_form=two)) if w)
        if two:
            quant = ("the two", "both", "both of the", "the two", "the") if definite else \
                ("two", "two", "a pair of", "2", "")
            return f"{_pick(self.rng, quant)} {words}".strip()
        return "the " + words if definite else _indefinite(words)

    def the_place(self, cls: str) -> str:
        colour = self.detail(cls)[0] if CATALOG[cls].kind == "fixture" else None
        return "the " + (f"{colour} " if colour else "") + self.noun(cls)

    def landmark(self, cls: str) -> str:
        """Sometimes " next to the sink": a fixture near ``cls`` that is none of the task's
        classes (so the parser learns that the first noun is the receptacle) and that the
        room has (or, with no scene, may have)."""
        if self.rng.random() >= LANDMARK_RATE:
            return ""
        t = self.task
        taken = {t.obj, t.whole, t.parent, t.mrecep, t.toggle, self.source}
        options = [c for c in _LANDMARKS if c not in taken and self.room.has(c)]
        if not options:
            return ""
        relation = _pick(self.rng, _LANDMARK_RELATIONS)
        mark = _pick(self.rng, options)
        if relation in _VERTICAL_RELATIONS and (cls, mark) not in _STACKED:
            relation = _pick(self.rng, _SIDE_RELATIONS)  # no "the counter above the tub"
        return f" {relation} {self.the_place(mark)}"

    def place_phrase(self, cls: str | None, lead: str) -> str:
        """"from the counter" (lead="from") or "on the counter" (lead="at"); "" if unknown."""
        if cls is None:
            return ""
        if lead == "at":
            lead = "in" if _prep_kind(cls) == "in" else _pick(self.rng, ("on", "on", "off"))
        return f"{lead} {self.the_place(cls)}"

    def prep(self, cls: str, n: int = 4) -> str:
        return _pick(self.rng, _PREP_OVERRIDES.get(cls, _PREPS[_prep_kind(cls)])[:n])

    def light_phrases(self) -> tuple[str, ...]:
        """_LIGHT, less "by the light of the light" when the lamp is called "light"."""
        if self.noun(self.task.toggle) != "light":
            return _LIGHT
        return tuple(p for p in _LIGHT if "light" not in p)

    def src_class(self) -> str | None:
        """Where the goal may say the object comes from (never its destination)."""
        _, loc = self.detail(self.task.obj)
        src = loc or self.source
        return None if src in (self.task.parent, self.task.mrecep) else src

    # --- slots ---------------------------------------------------------------------------
    def _build_slot_table(self) -> dict:
        """Slot name -> function of the sentence's slots (so slots can build on slots)."""
        t, rng, two = self.task, self.rng, self.task.two
        in_it = {"in": "in it", "on": "on it"}
        return {
            "obj": lambda s: self.bare(t.obj, plural_form=two),
            "objs": lambda s: self.bare(t.obj, plural_form=True),
            "a_obj": lambda s: self.np(t.obj, False, two=two),
            "the_obj": lambda s: self.np(t.obj, True, two=two),
            "st_obj": lambda s: " ".join(w for w in ("two" if two else "", s["st_adj"],
                                                     self.bare(t.obj, plural_form=two)) if w),
            "a_st_obj": lambda s: self.np(t.obj, False, s["st_adj"], two),
            "the_st_obj": lambda s: self.np(t.obj, True, s["st_adj"], two),
            "st_adj": lambda s: _pick(rng, self.options(_STATE_ADJ, t.state, _UNSEEN_ADJ))
            if t.state else "",
            "st_where": lambda s: _pick(rng, ("", "in " + self.the_place(self.device[t.state]))),
            "st_device": lambda s: self.the_place(self.device[t.state]),
            "st_prep": lambda s: self.prep(self.device[t.state], n=3),
            "it": lambda s: "them" if two else "it",
            "is": lambda s: "are" if two else "is",
            "s": lambda s: "" if two else "s",
            "es": lambda s: "" if two else "es",
            "es_m": lambda s: "es",
            "recep": lambda s: self.noun(t.parent),
            "the_recep": lambda s: self.the_place(t.parent) + self.landmark(t.parent),
            "a_recep": lambda s: _indefinite(self.noun(t.parent), mass_article="the"),
            "prep": lambda s: self.prep(t.parent),
            "at": lambda s: _pick(rng, _AT_PREP_OVERRIDES.get(
                t.parent, _AT_PREPS[_prep_kind(t.parent)])),
            "in_it": lambda s: in_it[_prep_kind(t.parent)],
            "mrecep": lambda s: self.bare(t.mrecep),
            "the_mrecep": lambda s: self.np(t.mrecep, True),
            "a_mrecep": lambda s: self.np(t.mrecep, False),
            "mprep": lambda s: self.prep(t.mrecep, n=3),
            "in_it_m": lambda s: in_it[_prep_kind(t.mrecep)],
            "with_obj": lambda s: self.fill(_pick(rng, _WITH_OBJ), s),
            "lamp": lambda s: self.noun(t.toggle),
            "the_lamp": lambda s: self.the_place(t.toggle),
            "light": lambda s: self.fill(_pick(rng, self.light_phrases()), s),
            "the_whole": lambda s: self.np(t.whole or t.obj, True),
            "the_knife": lambda s: self.the_place(self.knife),
            "a_knife": lambda s: _indefinite(self.noun(self.knife)),
            "src": lambda s: self.place_phrase(self.src_class(), "from"),
            "src_bare": lambda s: f"from {self.noun(self.src_class())}" if self.src_class()
            else "",
        }

    def slot(self, key: str, slots: _Slots) -> str:
        if key in self._slot_table:
            return self._slot_table[key](slots)
        base, form = key, ""
        for suffix in ("_ing", "_pp"):
            if key.endswith(suffix):
                base, form = key[: -len(suffix)], suffix[1:]
        if base == "st_verb":
            return _inflect(self.verb(self.task.state), form)
        if base in _VERBS:
            return _inflect(self.verb(base), form)
        raise KeyError(f"template slot {{{key}}} is not defined")

    def fill(self, template: str, slots: _Slots | None = None, **fixed) -> str:
        if slots is None:
            slots = _Slots(self, fixed)
        else:
            slots.update(fixed)
        return template.format_map(slots)

    # --- goal ----------------------------------------------------------------------------
    def goal(self) -> tuple[str, str]:
        """(goal sentence without final punctuation, the shape it was drawn as); now and
        then it leaves out a step, as people do (:data:`UNSAID_STATE_RATE`,
        :data:`UNSAID_SLICE_RATE`)."""
        said = self._said_task()
        if said is self.task:
            return self._goal()
        full, self.task = self.task, said
        self._slot_table = self._build_slot_table()
        try:
            return self._goal()
        finally:
            self.task = full
            self._slot_table = self._build_slot_table()

    def _said_task(self) -> _Task:
        """The task as the goal will say it: sometimes without its state change (a
        plain place task) or with the whole where the slice is meant."""
        t = self.task
        if t.state and self.rng.random() < UNSAID_STATE_RATE:
            t = replace(t, task_type="pick_and_place_simple")
        if t.whole and self.rng.random() < UNSAID_SLICE_RATE:
            t = replace(t, obj=t.whole, whole=None)
        return t

    def _goal(self) -> tuple[str, str]:
        table = self.wording().templates
        shape = _weighted(self.rng, _GOAL_SHAPES)
        held_out = self.unseen and self.rng.random() < _UNSEEN_TEMPLATE_RATE
        if shape == "sequence":
            if self.rng.random() < 0.3:
                return self.fill(_pick(self.rng, table["sequence"])), shape
            return self.composed(), shape
        if shape == "goal_first" and held_out:
            return self.fill(_pick(self.rng, table["unseen_goal_first"])), shape
        if shape in ("terse", "goal_first") or (shape == "i_want" and self.rng.random() < 0.5):
            return self.fill(_pick(self.rng, table[shape])), shape
        core = self.core_template()
        if shape == "imperative":
            return self.fill(core), shape
        wrappers = {"polite": _POLITE, "i_want": _I_WANT_WRAPPERS,
                    "gerund": _GERUND_WRAPPERS}[shape]
        if held_out and shape in _UNSEEN_WRAPPERS:
            wrappers = _UNSEEN_WRAPPERS[shape]
        wrapper = _pick(self.rng, wrappers)
        if "{core_ing}" in wrapper:
            return wrapper.format(core_ing=self.fill(_first_verb_ing(core))), shape
        return wrapper.format(core=self.fill(core)), shape

    def wording(self) -> GoalLanguage:
        """The goal wording of the task type as said (:mod:`ecl_sim.task_types`)."""
        return task_type(self.task.task_type).language

    def core_template(self) -> str:
        """An imperative template for the goal (garbage and storage verbs where they fit)."""
        wording = self.wording()
        options = wording.templates["imperative"]
        own_verbs = wording.receptacle_verbs
        if own_verbs and self.task.parent == "GarbageCan":
            options = options + ("{throw} {the_st_obj}", "{toss} {the_st_obj} {prep} {the_recep}")
        elif own_verbs and self.task.parent in ("Fridge", "Cabinet", "Drawer"):
            options = options + ("{store} {the_st_obj} {prep} {the_recep}",)
        elif own_verbs and self.task.parent in _HOLDERS:
            options = options + ("hang {the_st_obj} {prep} {the_recep}",
                                 "hang {the_st_obj} up {prep} {the_recep}")
        return _pick(self.rng, options)

    def composed(self) -> str:
        """A multi-clause goal built from the task's steps: "wash the mug, then put it away"."""
        clauses = [self.fill(c) for c in self.clause_templates()]
        if len(clauses) > 3:
            return ", ".join(clauses[:-1]) + " and " + clauses[-1]
        return _pick(self.rng, _JOIN2 if len(clauses) == 2 else _JOIN3).format(*clauses)

    def clause_templates(self) -> list[str]:
        t, rng = self.task, self.rng
        steps: list[str] = []
        if t.whole and not t.two and rng.random() < 0.6:
            steps.append("slice")
        steps += self.wording().clauses(rng)
        out, mentioned = [], False
        for step in steps:
            template = _pick(rng, _CLAUSES[step])
            if "{ref}" in template:
                ref = self.reference(mentioned, after_slice="slice" in steps)
                template = template.replace("{ref}", ref)
                mentioned = True
            out.append(template)
        return out

    def reference(self, mentioned: bool, after_slice: bool) -> str:
        """How a composed clause refers to the object: a noun phrase first, then a pronoun."""
        if mentioned:
            return _pick(self.rng, ("{it}", "{it}", "{the_obj}"))
        if after_slice:
            return _pick(self.rng, ("a slice", "a piece", "one slice", "a slice of it", "{a_obj}"))
        return _pick(self.rng, ("{a_obj}", "{the_obj}"))

    # --- steps ---------------------------------------------------------------------------
    def steps(self) -> list[str]:
        """One instruction per subgoal, tracking what is held, inside what, and switched on."""
        out, last_goto, held, last_handled = [], None, None, None
        contents: dict[str, str] = {}
        opened: set[str] = set()
        switched_on: set[str] = set()
        for sg in self.plan:
            act, target = sg["action"], sg["target"]
            handled = last_handled  # the object of the last non-walking subgoal
            if act != "GotoLocation":
                last_handled = target
            if act == "GotoLocation":
                out.append(self.step_goto(target))
                last_goto = target
            elif act == "PickupObject":
                out.append(self.step_pickup(target, last_goto, contents))
                held = target
            elif act == "PutObject":
                rec = sg["receptacle"]
                out.append(self.step_put(target, rec, handled == target, opened))
                contents[rec] = target
                held = None if held == target else held
            elif act in ("OpenObject", "CloseObject"):
                (opened.add if act == "OpenObject" else opened.discard)(target)
                out.append(self.step_simple("open" if act == "OpenObject" else "close", target))
            elif act == "ToggleObject":
                key = "toggle_off" if target in switched_on else "toggle_on"
                switched_on ^= {target}
                out.append(self.step_simple(key, target))
            elif act == "SliceObject":
                key = "slice" if held in ("Knife", "ButterKnife") else "slice_no_knife"
                out.append(self.fill(_pick(self.rng, _STEPS[key]), the_obj=self.np(target, True)))
            else:
                out.append(self.step_state(act[: -len("Object")].lower(), target))
        return out

    def step_simple(self, key: str, target: str) -> str:
        return self.fill(_pick(self.rng, _for_doors(_STEPS[key], target)),
                         the_target=self.np(target, True))

    def step_goto(self, target: str) -> str:
        if CATALOG[target].kind != "fixture":
            _, loc = self.detail(target)
            return self.fill(_pick(self.rng, _STEPS["goto_object"]), nav=self.nav(),
                             the_target=self.np(target, True), at_loc=self.place_phrase(loc, "at"))
        side = _pick(self.rng, _SIDES) if self.rng.random() < 0.3 else ""
        options = self.options(_STEPS, "goto", _UNSEEN_STEPS)
        return self.fill(_pick(self.rng, options), nav=self.nav(), side=side,
                         the_target=self.np(target, True))

    def nav(self) -> str:
        return _pick(self.rng, _NAV) if self.rng.random() < 0.45 else ""

    def step_pickup(self, target: str, last_goto: str | None, contents: dict) -> str:
        _, loc = self.detail(target)
        if loc is None and last_goto and last_goto != target and CATALOG[last_goto].receptacle:
            loc = last_goto
        sliced = CATALOG[target].kind == "slice"
        the_obj = self.np(target, definite=not sliced or self.rng.random() < 0.5)
        if target in contents:
            return self.fill(_pick(self.rng, _STEPS["pickup_holder"]), the_obj=the_obj,
                             the_content=self.np(contents[target], True),
                             in_it_c="in it" if _prep_kind(target) == "in" else "on it")
        if loc and CATALOG[loc].openable and self.rng.random() < 0.5:
            return self.fill(_pick(self.rng, _STEPS["pickup_from_inside"]), the_obj=the_obj,
                             the_loc=self.the_place(loc))
        return self.fill(_pick(self.rng, _STEPS["pickup"]), the_obj=the_obj,
                         at_src=self.place_phrase(loc, "at"), src=self.place_phrase(loc, "from"))

    def step_put(self, target: str, rec: str, just_handled: bool, opened: set[str]) -> str:
        """``just_handled``: the last thing done (past any walking) was to this object, so
        "it" is unambiguous."""
        key = "put"
        if CATALOG[rec].openable and rec not in opened and self.rng.random() < 0.6:
            key = "put_closed"
        elif rec == "GarbageCan" and self.rng.random() < 0.4:
            key = "put_garbage"
        elif _prep_kind(rec) == "on" and self.rng.random() < 0.25:
            key = "put_surface"
        the_obj = self.np(target, True)
        return self.fill(_pick(self.rng, _for_doors(_STEPS[key], rec)), the_obj=the_obj,
                         it="it" if just_handled else the_obj, the_recep=self.the_place(rec),
                         prep=self.prep(rec), it_recep="it")

    def step_state(self, state: str, target: str) -> str:
        device = self.device[state]
        key = "heat_stove" if state == "heat" and device == "StoveBurner" else state
        return self.fill(_pick(self.rng, _STEPS[key]), the_obj=self.np(target, True), it="it",
                         the_device=self.the_place(device), the_faucet=self.the_place("Faucet"))

    def step_prefix(self) -> str:
        return _pick(self.rng, _STEP_PREFIX) if self.rng.random() < 0.15 else ""


# --------------------------------------------------------------------------------------
# Surface: spacing, capitals, punctuation, typos
# --------------------------------------------------------------------------------------

# Phrasal verbs put a pronoun object before the particle: "warm up it" -> "warm it up".
_PARTICLE_PRONOUN = re.compile(r"\b(\w+) (up|off|down|out|away|on) (it|them)\b")
_PHRASAL_HEADS = {"pick", "warm", "heat", "cool", "rinse", "wash", "throw", "take", "pull",
                  "cut", "slice", "chop", "hold", "put", "set", "get", "turn", "switch",
                  "picking", "warming", "heating", "cooling", "rinsing", "washing", "throwing",
                  "taking", "pulling", "cutting", "slicing", "chopping", "holding", "putting",
                  "setting", "getting", "turning", "switching"}


def _particle_order(m: re.Match) -> str:
    verb, particle, pronoun = m.groups()
    if verb not in _PHRASAL_HEADS or (particle == "on" and not verb.startswith(("turn", "switch"))):
        return m[0]
    return f"{verb} {pronoun} {particle}"


def _tidy(text: str) -> str:
    """Collapse spaces left by empty slots and fix particle order."""
    text = re.sub(r"\s+", " ", text).strip()
    text = _PARTICLE_PRONOUN.sub(_particle_order, text)
    return re.sub(r" ([,?])", r"\1", text)


def _finish(text: str, rng: np.random.Generator, casual: bool = False,
            exclaim: bool = True) -> str:
    """Capitalise and punctuate the way people type: mostly, not always."""
    text = _tidy(text)
    question = text.endswith("?")
    text = text.rstrip("?")
    if rng.random() < (0.45 if casual else 0.85):
        text = text[0].upper() + text[1:]
    end = rng.random()
    if question:
        text += "?" if end < 0.85 else ""
    elif end < (0.3 if casual else 0.75):
        text += "."
    elif exclaim and end < (0.32 if casual else 0.78):
        text += "!"
    return text


def _typo(text: str, rng: np.random.Generator) -> str:
    """One character-level typo (swap, drop or duplicate) inside a word of 3+ letters."""
    words = list(re.finditer(r"[A-Za-z]{3,}", text))
    if not words:
        return text
    m = _pick(rng, words)
    w, op = m.group(), _pick(rng, ("swap", "drop", "duplicate"))
    i = 1 + int(rng.random() * (len(w) - 1))  # never the first letter
    if op == "swap" and i < len(w) - 1 and w[i] != w[i + 1]:
        w = w[:i] + w[i + 1] + w[i] + w[i + 2:]
    elif op == "drop":
        w = w[:i] + w[i + 1:]
    else:
        w = w[:i] + w[i] + w[i:]
    return text[: m.start()] + w + text[m.end():]


def _maybe_typo(text: str, rng: np.random.Generator) -> str:
    return _typo(text, rng) if rng.random() < TYPO_RATE else text


# --------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------

def describe(task: dict, plan: list[dict], rng: np.random.Generator, split: str = "train",
             details: dict | None = None, scene=None) -> dict:
    """Goal and step language for one task.

    Args:
        task: ALFRED task parameters (task_type, object_target, parent_target,
            mrecep_target, toggle_target, object_sliced).
        plan: high-level subgoals, e.g. ``{"action": "PutObject", "target": "Apple",
            "receptacle": "Fridge"}``.
        rng: the only source of randomness; equal states give equal text.
        split: unseen splits (``UNSEEN_SPLITS``) may use the unseen-only pool.
        details: optional ``{cls: {"color": str, "location": cls}}`` referring detail.
        scene: the room the task is in, so that names, landmarks and attributes fit it
            (no "kitchen island" in a bathroom, no "by the stove" where there is none):
            a :class:`~ecl_sim.spec.SceneSpec` or its
            :func:`~ecl_sim.language_rooms.scene_summary`. None: the room type the
            task's classes imply, if any, with anything that room type may hold.

    Returns:
        ``{"task_desc": str, "high_descs": [str, one per subgoal]}``.

    Raises:
        ValueError: naming the bad field (``task_type``, ``object_target``,
            ``plan[2].target``, ``split``, ``details[Apple].location``,
            ``scene.room_type`` ...).
    """
    parsed = _parse_task(task)
    _check_split(split)
    details = _check_details(details)
    plan = _check_plan(plan)
    room = room_from(scene, _named_classes(parsed, plan))
    # Typos come from their own stream so they never shift the words drawn after them.
    typo_rng = np.random.default_rng(int(rng.integers(2**63)))
    r = _Realiser(parsed, plan, rng, split in UNSEEN_SPLITS, details, room)
    goal_text, shape = r.goal()
    goal = _maybe_typo(_finish(goal_text, rng, casual=shape == "terse"), typo_rng)
    steps = [_maybe_typo(_finish(r.step_prefix() + s, rng, exclaim=False), typo_rng)
             for s in r.steps()]
    return {"task_desc": goal, "high_descs": steps}


def _named_classes(task: _Task, plan: list[dict]) -> list[str]:
    """Every class the task and its plan name (all of them are in the room)."""
    named = [task.obj, task.whole, task.parent, task.mrecep, task.toggle]
    named += [c for sg in plan for c in (sg["target"], sg.get("receptacle"))]
    return list(dict.fromkeys(c for c in named if c is not None))


# --------------------------------------------------------------------------------------
# The unseen-only pool, and the import-time check that seen text cannot contain it
# --------------------------------------------------------------------------------------

def _unseen_only_terms() -> tuple[str, ...]:
    terms = [p for c in CATALOG for p in _noun_table(c)[1]]
    terms += [v for vs in _UNSEEN_VERBS.values() for v in vs]
    terms += [a for a_s in _UNSEEN_ADJ.values() for a in a_s]
    return tuple(dict.fromkeys(terms + list(_UNSEEN_MARKERS)))


UNSEEN_ONLY_TERMS = _unseen_only_terms()


def _goal_templates() -> list:
    """Each registered task type's goal templates (:mod:`ecl_sim.task_types`)."""
    return [task_type(n).language.templates for n in names()]


def _seen_text() -> str:
    """Every literal a seen split can produce, one per line (for the pool check)."""
    parts = [p for c in CATALOG for p in _noun_table(c)[0]]
    parts += [plural(p) or p for p in parts]
    parts += [v for vs in _VERBS.values() for v in vs]
    parts += [a for a_s in _STATE_ADJ.values() for a in a_s]
    parts += [_inflect(v, f) for vs in _VERBS.values() for v in vs for f in ("ing", "pp")]
    for templates in _goal_templates():
        parts += [t for shape, ts in templates.items() if not shape.startswith("unseen")
                  for t in ts]
    parts += [*_POLITE, *_I_WANT_WRAPPERS, *_GERUND_WRAPPERS, *_LIGHT, *_WITH_OBJ, *_NAV, *_SIDES,
              *_LANDMARK_RELATIONS,
              *_STEP_PREFIX, *_JOIN2, *_JOIN3]
    parts += [t for ts in (*_STEPS.values(), *_CLAUSES.values()) for t in ts]
    return "\n".join(parts).lower()


def _unseen_templates() -> list[str]:
    return ([t for templates in _goal_templates() for t in templates["unseen_goal_first"]]
            + [t for ts in (*_UNSEEN_WRAPPERS.values(), *_UNSEEN_STEPS.values()) for t in ts])


def _check_rooms() -> None:
    """Every class has a seen phrase in every room it may be in (and, if it may be in
    any room, one that fits wherever it is); every reference point is known."""
    for c, info in CATALOG.items():
        for phrase in VOCABULARY[c]:
            relation_classes(phrase)  # raises for an unknown reference point
        rooms = [Room(r) for r in info.room_types] + [Room(None)]
        for room in rooms:
            if room.has(c) and not any(room.fits(p) for p in _noun_table(c)[0]):
                raise AssertionError(f"class {c} has no seen phrase for room {room.room_type}")


def _check_pools() -> None:
    for c in CATALOG:
        _noun_table(c)
    _check_rooms()
    seen_words = {w for c in CATALOG for p in _noun_table(c)[0] for w in p.split()}
    for c, names in LOOSE_NAMES.items():
        for name in names:
            if not set(name.split()) <= seen_words:
                raise AssertionError(f"loose name {name!r} of {c} brings a new word")
    for t in _unseen_templates():
        if not any(m in t.lower() for m in _UNSEEN_MARKERS):
            raise AssertionError(f"unseen-only template {t!r} has none of _UNSEEN_MARKERS")
    seen = _seen_text()
    for term in UNSEEN_ONLY_TERMS:
        if re.search(rf"\b{re.escape(term)}\b", seen):
            raise AssertionError(f"unseen-only term {term!r} also occurs in the seen grammar")
    for phrase, classes in AMBIGUOUS_PHRASES.items():
        users = tuple(c for c in CATALOG if phrase in VOCABULARY[c])
        if users != classes:
            raise AssertionError(f"AMBIGUOUS_PHRASES[{phrase!r}] lists {classes}, used by {users}")
    owners: dict[str, str] = {}
    for c, phrases in VOCABULARY.items():
        for p in phrases:
            if p in owners and p not in AMBIGUOUS_PHRASES:
                raise AssertionError(f"phrase {p!r} names both {owners[p]} and {c}")
            owners[p] = c


_check_pools()
