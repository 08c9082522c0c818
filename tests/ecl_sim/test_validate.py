"""Validation rejects hand-broken specs with a message naming the field."""

from __future__ import annotations

import copy
import json
import subprocess
import sys

import pytest

from ecl_sim.spec import SceneSpec, SpecError
from ecl_sim.splits import load_scene
from ecl_sim.validate import ValidationError, check_scene, check_static


@pytest.fixture(scope="module")
def good() -> dict:
    return load_scene("kitchen_0001_p0").to_dict()


def test_committed_scene_passes(good):
    check_scene(SceneSpec.from_dict(good))


def _broken(good, edit):
    d = copy.deepcopy(good)
    edit(d)
    return d


def test_object_outside_room(good):
    d = _broken(good, lambda d: d["objects"][0]["pose"].update(x=-3.0))
    with pytest.raises(ValidationError, match=r"^objects\[0\]\.pose: .* outside the room"):
        check_static(SceneSpec.from_dict(d))


def test_overlapping_fixtures(good):
    def edit(d):
        f0 = d["fixtures"][0]
        clone = copy.deepcopy(f0)
        clone["id"] = "Intruder_0"
        d["fixtures"].append(clone)
    d = _broken(good, edit)
    n = len(d["fixtures"]) - 1
    with pytest.raises(ValidationError, match=rf"^fixtures\[{n}\]: Intruder_0 overlaps"):
        check_static(SceneSpec.from_dict(d))


def test_unknown_class_and_missing_field(good):
    with pytest.raises(SpecError, match=r"^fixtures\[2\]\.cls: unknown object class 'Oven'"):
        SceneSpec.from_dict(_broken(good, lambda d: d["fixtures"][2].update(cls="Oven")))
    with pytest.raises(SpecError, match=r"^objects\[1\]\.size: missing field"):
        SceneSpec.from_dict(_broken(good, lambda d: d["objects"][1].pop("size")))


def test_agent_start_off_grid(good):
    d = _broken(good, lambda d: d["agent_start"].update(x=d["agent_start"]["x"] + 0.1))
    with pytest.raises(ValidationError, match=r"^agent_start: .* not a free navigable cell"):
        check_static(SceneSpec.from_dict(d))


def test_floating_object_fails_settling(good):
    def edit(d):
        d["objects"][0]["pose"]["z"] += 0.3
    with pytest.raises(ValidationError, match=r"objects\[0\]"):
        check_scene(SceneSpec.from_dict(_broken(good, edit)))


def test_cli_prints_message_not_traceback(good, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_broken(good, lambda d: d["objects"][0].update(cls="Banana"))))
    r = subprocess.run([sys.executable, "-m", "tools.cli", "scenes", "validate", str(bad)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "objects[0].cls: unknown object class 'Banana'" in r.stdout
    assert "Traceback" not in r.stdout + r.stderr
    r = subprocess.run([sys.executable, "-m", "tools.cli", "scenes", "render", "nope_0000_p0",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and "nope_0000_p0" in r.stderr and "Traceback" not in r.stderr
