"""The object catalog: ALFRED's object classes and their interaction properties.

Class names are spelled exactly as AI2-THOR / ALFRED spell them (``ButterKnife``,
``SinkBasin``). Each class records what an agent can do with it; geometry and
appearance live in :mod:`ecl_sim.meshes`, placement rules in :mod:`ecl_sim.layout`.

Example:
    >>> from ecl_sim.catalog import get_class
    >>> get_class("Apple").sliceable
    True
    >>> "Apple" in get_class("Fridge").accepts
    True
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

ROOM_TYPES = ("kitchen", "bathroom")

# Kinds: "small" objects are pickupable and dynamic; "fixture" objects are static
# parts of the room (some articulated); "slice" objects only appear after slicing.
KINDS = ("small", "fixture", "slice")


class UnknownClassError(KeyError):
    """Raised for a class name the catalog does not define."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable.
        return str(self.args[0])


@dataclass(frozen=True)
class ObjectClass:
    """Interaction properties of one object class (ALFRED's semantics)."""

    name: str
    kind: str
    pickupable: bool = False
    receptacle: bool = False
    accepts: tuple[str, ...] = ()
    openable: bool = False
    toggleable: bool = False
    sliceable: bool = False
    heatable: bool = False
    coolable: bool = False
    cleanable: bool = False
    dirtyable: bool = False
    slices_into: str | None = None
    room_types: tuple[str, ...] = ROOM_TYPES

    @property
    def movable_receptacle(self) -> bool:
        return self.pickupable and self.receptacle

    def to_dict(self) -> dict:
        d = asdict(self)
        d["accepts"] = list(self.accepts)
        d["room_types"] = list(self.room_types)
        d["movable_receptacle"] = self.movable_receptacle
        return d


FOOD = ("Apple", "Bread", "Lettuce", "Potato", "Tomato", "Egg")
SLICES = ("AppleSliced", "BreadSliced", "LettuceSliced", "PotatoSliced", "TomatoSliced")
DISHES = ("Mug", "Cup", "Bowl", "Plate")
COOKWARE = ("Pan", "Pot", "Kettle")
CUTLERY = ("Knife", "ButterKnife", "Fork", "Spoon", "Spatula", "Ladle")
KITCHEN_MISC = ("DishSponge", "PepperShaker", "SaltShaker", "WineBottle", "SoapBottle")
BATH_SMALL = ("SoapBar", "Cloth", "Candle", "ToiletPaper", "Plunger", "ScrubBrush",
              "HandTowel", "Towel", "TissueBox", "SprayBottle", "Vase")

_K = ("kitchen",)
_B = ("bathroom",)


def _small(name: str, rooms=ROOM_TYPES, **props) -> ObjectClass:
    return ObjectClass(name=name, kind="small", pickupable=True, room_types=rooms, **props)


def _fixture(name: str, rooms=ROOM_TYPES, **props) -> ObjectClass:
    return ObjectClass(name=name, kind="fixture", room_types=rooms, **props)


def _slice(name: str) -> ObjectClass:
    return ObjectClass(name=name, kind="slice", pickupable=True, heatable=True,
                       coolable=True, cleanable=True, room_types=_K)


_FOOD_IN = FOOD + SLICES
_SURFACE_ALL = (FOOD + SLICES + DISHES + COOKWARE + CUTLERY + KITCHEN_MISC + BATH_SMALL)
_SHELF = ("Vase", "Candle", "SoapBottle", "SprayBottle", "TissueBox", "ToiletPaper", "Cloth",
          "Mug", "Cup", "Bowl", "Plate", "WineBottle", "SaltShaker", "PepperShaker",
          "SoapBar", "HandTowel", "Kettle", "DishSponge")
_CABINET = ("Mug", "Cup", "Bowl", "Plate", "Pan", "Pot", "Kettle", "SoapBottle", "SprayBottle",
            "DishSponge", "Cloth", "ToiletPaper", "Candle", "SaltShaker", "PepperShaker",
            "WineBottle", "Vase", "TissueBox", "SoapBar", "HandTowel", "ScrubBrush", "Plunger")
_DRAWER = ("Knife", "ButterKnife", "Fork", "Spoon", "Spatula", "Ladle", "DishSponge", "Cloth",
           "SoapBar", "Candle", "ToiletPaper", "SaltShaker", "PepperShaker", "HandTowel")
_SINK = (FOOD + SLICES + DISHES + COOKWARE + CUTLERY +
         ("DishSponge", "SoapBar", "Cloth", "WineBottle"))
_FRIDGE = FOOD + SLICES + DISHES + ("Pan", "Pot", "WineBottle")
_MICROWAVE = ("Apple", "Bread", "Potato", "Tomato", "Egg", "Mug", "Cup", "Bowl", "Plate") + SLICES
_GARBAGE = (FOOD + SLICES + ("DishSponge", "Cloth", "SoapBar", "SoapBottle", "SprayBottle",
                            "ToiletPaper", "TissueBox", "WineBottle", "Candle",
                            "PepperShaker", "SaltShaker"))
_BATH_SURFACE = ("SoapBar", "SoapBottle", "SprayBottle", "ToiletPaper", "Candle", "Cloth",
                 "DishSponge", "TissueBox", "HandTowel", "ScrubBrush", "Vase")
_HEAT = ("Apple", "Bread", "Potato", "Tomato", "Egg", "Mug", "Cup", "Plate", "Bowl")
_COOL = FOOD + DISHES + ("Pan", "Pot", "WineBottle")
_CLEAN = ("Apple", "Tomato", "Potato", "Lettuce", "Egg") + DISHES + COOKWARE + CUTLERY + (
    "DishSponge", "Cloth", "SoapBar")
_DIRTY = ("Mug", "Cup", "Bowl", "Plate", "Pan", "Pot", "Cloth")


def _food(name: str) -> ObjectClass:
    sliceable = name != "Egg"
    return _small(name, _K, sliceable=sliceable,
                  slices_into=f"{name}Sliced" if sliceable else None,
                  heatable=name in _HEAT, coolable=name in _COOL, cleanable=name in _CLEAN)


def _item(name: str, rooms=ROOM_TYPES, accepts: tuple[str, ...] = ()) -> ObjectClass:
    return _small(name, rooms, receptacle=bool(accepts), accepts=accepts,
                  heatable=name in _HEAT, coolable=name in _COOL, cleanable=name in _CLEAN,
                  dirtyable=name in _DIRTY)


_UTENSILS = ("Knife", "ButterKnife", "Fork", "Spoon", "Spatula", "Ladle")
_CLASSES: list[ObjectClass] = [
    *(_food(n) for n in FOOD),
    *(_slice(n) for n in SLICES),
    _item("Mug", _K, accepts=("Spoon", "Fork", "ButterKnife")),
    _item("Cup", _K, accepts=("Spoon", "Fork", "ButterKnife")),
    _item("Bowl", _K, accepts=FOOD + SLICES + ("Spoon", "Fork", "DishSponge")),
    _item("Plate", _K, accepts=FOOD + SLICES + _UTENSILS + ("Mug", "Cup", "DishSponge")),
    _item("Pan", _K, accepts=FOOD + SLICES + ("Spatula", "Spoon", "Fork", "ButterKnife")),
    _item("Pot", _K, accepts=FOOD + SLICES + ("Ladle", "Spoon", "Spatula")),
    _item("Kettle", _K),
    *(_item(n, _K) for n in CUTLERY),
    _item("DishSponge"), _item("SoapBottle"), _item("SprayBottle"),
    _item("PepperShaker", _K), _item("SaltShaker", _K), _item("WineBottle", _K),
    _item("Vase"), _item("Cloth"), _item("Candle"),
    _item("SoapBar", _B), _item("ToiletPaper", _B), _item("Plunger", _B),
    _item("ScrubBrush", _B), _item("HandTowel", _B), _item("Towel", _B),
    _item("TissueBox", _B),
    # Fixtures and receptacles.
    _fixture("CounterTop", receptacle=True, accepts=_SURFACE_ALL),
    _fixture("DiningTable", _K, receptacle=True, accepts=_SURFACE_ALL),
    _fixture("SinkBasin", receptacle=True, accepts=_SINK),
    _fixture("Faucet", toggleable=True),
    _fixture("Fridge", _K, receptacle=True, accepts=_FRIDGE, openable=True),
    _fixture("Microwave", _K, receptacle=True, accepts=_MICROWAVE, openable=True,
             toggleable=True),
    _fixture("StoveBurner", _K, receptacle=True, accepts=("Pan", "Pot", "Kettle"),
             toggleable=True),
    _fixture("Cabinet", receptacle=True, accepts=_CABINET, openable=True),
    _fixture("Drawer", receptacle=True, accepts=_DRAWER, openable=True),
    _fixture("Shelf", receptacle=True, accepts=_SHELF),
    _fixture("GarbageCan", receptacle=True, accepts=_GARBAGE),
    _fixture("CoffeeMachine", _K, receptacle=True, accepts=("Mug", "Cup"), toggleable=True),
    _fixture("Toaster", _K, toggleable=True),
    _fixture("Toilet", _B, receptacle=True, accepts=_BATH_SURFACE),
    _fixture("BathtubBasin", _B, receptacle=True, accepts=_BATH_SURFACE),
    _fixture("TowelHolder", _B, receptacle=True, accepts=("Towel",)),
    _fixture("HandTowelHolder", _B, receptacle=True, accepts=("HandTowel",)),
    _fixture("ToiletPaperHanger", _B, receptacle=True, accepts=("ToiletPaper",)),
    _fixture("DeskLamp", toggleable=True),
    _fixture("FloorLamp", toggleable=True),
]

CATALOG: dict[str, ObjectClass] = {c.name: c for c in _CLASSES}
LAMPS = ("DeskLamp", "FloorLamp")
KNIVES = ("Knife", "ButterKnife")


def get_class(name: str) -> ObjectClass:
    """Return the class called ``name``; raise :class:`UnknownClassError` naming it."""
    try:
        return CATALOG[name]
    except KeyError:
        raise UnknownClassError(f"unknown object class {name!r}") from None


def class_names(kind: str | None = None, room_type: str | None = None) -> list[str]:
    """Class names, optionally filtered by kind and room type, in catalog order."""
    return [c.name for c in _CLASSES
            if (kind is None or c.kind == kind)
            and (room_type is None or room_type in c.room_types)]


def catalog_json() -> list[dict]:
    """The catalog as plain data (what ``ecl catalog --json`` prints)."""
    return [c.to_dict() for c in _CLASSES]


def _check_catalog() -> None:
    for c in _CLASSES:
        for a in c.accepts:
            if a not in CATALOG:
                raise AssertionError(f"{c.name}.accepts names unknown class {a!r}")
        if c.slices_into and c.slices_into not in CATALOG:
            raise AssertionError(f"{c.name}.slices_into names unknown class {c.slices_into!r}")


_check_catalog()
