"""The grammar's words: noun phrases per class (seen and unseen-only), looser names,
slice forms, shared phrases, referring attributes, plurals and articles, verbs and state
adjectives and their inflection. Plain data and small word functions; the grammar
(:mod:`ecl_sim.language`) draws from them.
"""

from __future__ import annotations

from ecl_sim.catalog import CATALOG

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


def _slice_nouns(cls: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    whole = cls[: -len("Sliced")]
    n = _NOUNS[whole][0][0]
    return tuple(tuple(f.format(n=n) for f in forms) for forms in _SLICE_FORMS)


def noun_table(cls: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    if cls in _NOUNS:
        return _NOUNS[cls]
    if CATALOG[cls].kind == "slice":
        return _slice_nouns(cls)
    raise ValueError(f"class {cls!r} has no phrases")  # caught by _check_pools at import


VOCABULARY: dict[str, tuple[str, ...]] = {
    c: tuple(noun_table(c)[0] + noun_table(c)[1]) for c in CATALOG}
# Every class a loose name could be taken for: its owners in VOCABULARY and its loose users.
NAMED_BY: dict[str, tuple[str, ...]] = {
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


def indefinite(phrase: str, mass_article: str = "some") -> str:
    if _is_mass(phrase):
        return f"{mass_article} {phrase}"
    return ("an " if phrase[0] in "aeiou" else "a ") + phrase


# --------------------------------------------------------------------------------------
# Verbs and adjectives, by meaning. Phrasal verbs inflect their first word.
# --------------------------------------------------------------------------------------

VERBS: dict[str, tuple[str, ...]] = {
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
UNSEEN_VERBS: dict[str, tuple[str, ...]] = {
    "put": ("deposit",), "look": ("scrutinize",), "clean": ("cleanse",),
    "heat": ("reheat",), "cool": ("refrigerate",),
}
# Adjectives for the state a task leaves its object in.
STATE_ADJ: dict[str, tuple[str, ...]] = {
    "clean": ("clean", "cleaned", "washed", "rinsed", "clean", "wet", "spotless", "polished",
              "scrubbed"),
    "heat": ("heated", "warm", "warmed", "hot", "cooked", "microwaved", "steaming"),
    "cool": ("cold", "chilled", "cooled", "cool", "frozen", "ice cold"),
}
UNSEEN_ADJ = {"clean": ("cleansed",), "heat": ("reheated",), "cool": ("refrigerated",)}
_PARTICIPLES = {"put": "put", "set": "set", "cut": "cut", "take": "taken", "get": "gotten",
                "leave": "left", "lay": "laid", "bring": "brought", "throw": "thrown",
                "shut": "shut", "hold": "held", "keep": "kept", "drop": "dropped",
                "chop": "chopped", "stash": "stashed", "dump": "dumped"}
_DOUBLING = {"put", "set", "cut", "get", "drop", "chop", "grab", "shut", "stop"}


def ing(word: str) -> str:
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


def inflect(verb: str, form: str) -> str:
    """``form`` is "" (base), "ing" or "pp"; "pick up" -> "picking up"."""
    if not form:
        return verb
    first, *rest = verb.split()
    first = ing(first) if form == "ing" else _pp(first)
    return " ".join([first, *rest])
