"""The word phrase of every catalog class, as a person would say it.

The concept learner grounds the object words of subgoal programs; a program names a
class (``SinkBasin``), the language model embeds its phrase (``"sink"``).

Example:
    >>> phrase("StoveBurner")
    'stove burner'
"""

from __future__ import annotations

from ecl_sim.catalog import CATALOG, UnknownClassError

PHRASES: dict[str, str] = {
    "Apple": "apple", "Bread": "bread", "Lettuce": "lettuce", "Potato": "potato",
    "Tomato": "tomato", "Egg": "egg",
    "AppleSliced": "apple slice", "BreadSliced": "bread slice",
    "LettuceSliced": "lettuce slice", "PotatoSliced": "potato slice",
    "TomatoSliced": "tomato slice",
    "Mug": "mug", "Cup": "cup", "Bowl": "bowl", "Plate": "plate", "Pan": "pan", "Pot": "pot",
    "Kettle": "kettle", "Knife": "knife", "ButterKnife": "butter knife", "Fork": "fork",
    "Spoon": "spoon", "Spatula": "spatula", "Ladle": "ladle", "DishSponge": "sponge",
    "SoapBottle": "soap bottle", "SprayBottle": "spray bottle",
    "PepperShaker": "pepper shaker", "SaltShaker": "salt shaker",
    "WineBottle": "wine bottle", "Vase": "vase", "Cloth": "cloth", "Candle": "candle",
    "SoapBar": "bar of soap", "ToiletPaper": "toilet paper", "Plunger": "plunger",
    "ScrubBrush": "scrub brush", "HandTowel": "hand towel", "Towel": "towel",
    "TissueBox": "tissue box",
    "CounterTop": "countertop", "DiningTable": "dining table", "SinkBasin": "sink",
    "Faucet": "faucet", "Fridge": "fridge", "Microwave": "microwave",
    "StoveBurner": "stove burner", "Cabinet": "cabinet", "Drawer": "drawer",
    "Shelf": "shelf", "GarbageCan": "garbage can", "CoffeeMachine": "coffee machine",
    "Toaster": "toaster", "Toilet": "toilet", "BathtubBasin": "bathtub",
    "TowelHolder": "towel rack", "HandTowelHolder": "hand towel holder",
    "ToiletPaperHanger": "toilet paper holder", "DeskLamp": "desk lamp",
    "FloorLamp": "floor lamp",
}


def phrase(cls: str) -> str:
    """The phrase of catalog class ``cls``; :class:`UnknownClassError` naming it if none."""
    try:
        return PHRASES[cls]
    except KeyError:
        raise UnknownClassError(f"no word phrase for object class {cls!r}") from None


def phrases(classes) -> list[str]:
    return [phrase(c) for c in classes]


def vocabulary() -> list[str]:
    """Every catalog class, in catalog order (the concept learner's output classes)."""
    return list(CATALOG)
