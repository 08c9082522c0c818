"""The object catalog: ALFRED's names and properties."""

import json
import subprocess
import sys

import pytest

from ecl_sim.catalog import CATALOG, UnknownClassError, catalog_json, class_names, get_class

ALFRED_NAMES = """Apple Bread Lettuce Potato Tomato Egg Mug Cup Bowl Plate Pan Pot Kettle Knife
ButterKnife Fork Spoon Spatula Ladle DishSponge SoapBottle SoapBar PepperShaker SaltShaker
WineBottle Vase SprayBottle Cloth Candle ToiletPaper Plunger ScrubBrush HandTowel Towel TissueBox
CounterTop SinkBasin Fridge Microwave StoveBurner Cabinet Drawer Shelf DiningTable GarbageCan
CoffeeMachine Toilet BathtubBasin HandTowelHolder TowelHolder ToiletPaperHanger Faucet DeskLamp
FloorLamp AppleSliced BreadSliced LettuceSliced PotatoSliced TomatoSliced""".split()


def test_covers_alfred_kitchen_and_bathroom_classes():
    assert set(ALFRED_NAMES) <= set(CATALOG)


@pytest.mark.parametrize("name, prop", [
    ("Fridge", "openable"), ("Microwave", "toggleable"), ("Apple", "sliceable"),
    ("Faucet", "toggleable"), ("Drawer", "openable"), ("Mug", "pickupable"),
])
def test_alfred_properties(name, prop):
    assert getattr(get_class(name), prop)


def test_movable_receptacles_and_accepts():
    assert get_class("Bowl").movable_receptacle
    assert not get_class("Fridge").pickupable
    assert "Pan" in get_class("StoveBurner").accepts
    assert "Apple" not in get_class("StoveBurner").accepts
    assert get_class("Apple").slices_into == "AppleSliced"


def test_unknown_class_names_the_culprit():
    with pytest.raises(UnknownClassError, match="'Banana'"):
        get_class("Banana")


def test_filters():
    assert "Toilet" not in class_names(room_type="kitchen")
    assert set(class_names(kind="slice")) == {n for n in ALFRED_NAMES if n.endswith("Sliced")}


def test_cli_catalog_json():
    out = subprocess.run([sys.executable, "-m", "tools.cli", "catalog", "--json"],
                         capture_output=True, text=True, check=True).stdout
    data = json.loads(out)
    assert data == catalog_json()
    fridge = next(c for c in data if c["name"] == "Fridge")
    assert {"name", "pickupable", "receptacle", "accepts", "openable", "toggleable",
            "sliceable"} <= set(fridge)
