"""The viewer's library side: bind addresses, and what an ALFRED action acted on."""

from __future__ import annotations

from ecl_sim.viewer import acted_on, check_bind


def test_check_bind_normalises_addresses():
    assert check_bind("::1") == "::1"
    assert check_bind("[::1]") == "::1"
    assert check_bind("0:0::0") == "::"
    assert check_bind("127.0.0.1") == "127.0.0.1"


def test_acted_on_reads_alfreds_api_action():
    assert acted_on({"action": "PutObject", "objectId": "Apple_1",
                     "receptacleObjectId": "Fridge_0"}) == "Fridge_0"
    assert acted_on({"action": "PickupObject", "objectId": "Apple_1"}) == "Apple_1"
    assert acted_on({"action": "MoveAhead", "forceAction": True}) is None
    assert acted_on({"action": "OpenObject", "objectId": ""}) is None
