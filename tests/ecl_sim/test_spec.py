"""SceneSpec parsing: structure errors name the offending field."""

import copy
import json

import pytest

from ecl_sim.spec import SceneSpec, SpecError


def _minimal() -> dict:
    return {
        "version": 1, "scene_id": "kitchen_9999_p0", "layout_id": "kitchen_9999",
        "room_type": "kitchen", "layout_seed": 9999, "placement_seed": 0,
        "footprint": [[0, 0], [4, 0], [4, 3], [0, 3]], "wall_height": 2.6, "materials": {},
        "fixtures": [{"id": "CounterTop_0", "cls": "CounterTop",
                      "pose": {"x": 2, "y": 0.3, "z": 0.86, "yaw": 0}, "size": [2, 0.6, 0.04]}],
        "objects": [{"id": "Apple_0", "cls": "Apple", "pose": {"x": 2, "y": 0.3, "z": 0.9, "yaw": 0},
                     "size": [0.08, 0.08, 0.08], "receptacle": "CounterTop_0"}],
        "agent_start": {"x": 2, "y": 1.5, "yaw": 0, "horizon": 30},
    }


def test_round_trip_is_byte_identical():
    spec = SceneSpec.from_dict(_minimal())
    text = spec.to_json()
    assert SceneSpec.from_json(text).to_json() == text


@pytest.mark.parametrize("mutate, path", [
    (lambda d: d["fixtures"][0].pop("pose"), "fixtures[0].pose: missing field"),
    (lambda d: d["objects"][0]["pose"].pop("yaw"), "objects[0].pose.yaw: missing field"),
    (lambda d: d["objects"][0].update(cls="Banana"), "objects[0].cls: unknown object class 'Banana'"),
    (lambda d: d["objects"][0].update(receptacle="Nowhere_0"), "objects[0].receptacle: no fixture"),
    (lambda d: d["objects"][0]["size"].append(1), "objects[0].size: expected 3 numbers"),
    (lambda d: d.update(room_type="garage"), "room_type: expected one of"),
    (lambda d: d.pop("agent_start"), "agent_start: missing field"),
    (lambda d: d["fixtures"][0].update(size=[1, -1, 1]), "fixtures[0].size: sizes must be positive"),
    (lambda d: d["objects"][0].update(id="CounterTop_0"), "objects[0].id: duplicate id"),
])
def test_malformed_specs_name_the_field(mutate, path):
    d = copy.deepcopy(_minimal())
    mutate(d)
    with pytest.raises(SpecError) as e:
        SceneSpec.from_dict(d)
    assert str(e.value).startswith(path)


def test_receptacle_must_accept_object():
    d = _minimal()
    d["fixtures"].append({"id": "CoffeeMachine_0", "cls": "CoffeeMachine",
                          "pose": {"x": 1, "y": 0.3, "z": 0.9, "yaw": 0}, "size": [0.3, 0.3, 0.4]})
    d["objects"][0]["receptacle"] = "CoffeeMachine_0"
    with pytest.raises(SpecError, match="does not accept Apple"):
        SceneSpec.from_dict(d)


def test_invalid_json_names_the_source():
    with pytest.raises(SpecError, match="bad.json: not valid JSON"):
        SceneSpec.from_json("{", source="bad.json")
    with pytest.raises(SpecError, match="x.json: version: missing field"):
        SceneSpec.from_json(json.dumps({"a": 1}), source="x.json")
