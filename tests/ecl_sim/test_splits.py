"""The frozen benchmark: committed scene files are exactly what the generator produces."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from ecl_sim.builder import Builder
from ecl_sim.splits import (SCENES_DIR, SPLITS, find_scene, list_scenes, load_scene, manifest,
                            split_refs, generate_ref, scene_path)
from ecl_sim.validate import check_settled


def test_manifest_matches_committed_files():
    recorded = json.loads((SCENES_DIR / "MANIFEST.json").read_text())
    assert recorded == manifest(SCENES_DIR)
    expected = {f"{r.split}/{r.scene_id}.json" for s in SPLITS for r in split_refs(s)}
    assert set(recorded["files"]) == expected


def test_split_sizes_and_disjoint_layouts():
    refs = {s: split_refs(s) for s in SPLITS}
    for room in ("kitchen", "bathroom"):
        assert sum(r.room_type == room for r in refs["train"]) >= 60
        for s in ("valid_unseen", "test_unseen"):
            assert sum(r.room_type == room for r in refs[s]) >= 10
    train_layouts = {(r.room_type, r.layout_seed) for r in refs["train"]}
    for s in ("valid_unseen", "test_unseen"):
        assert not train_layouts & {(r.room_type, r.layout_seed) for r in refs[s]}
    for s in ("valid_seen", "test_seen"):
        assert {(r.room_type, r.layout_seed) for r in refs[s]} <= train_layouts
        assert all(r.placement_seed != 0 for r in refs[s])  # new object placements
    assert not ({r.layout_seed for r in refs["valid_unseen"]}
                & {r.layout_seed for r in refs["test_unseen"]})


def test_seen_scene_shares_layout_but_not_objects():
    ref = split_refs("valid_seen")[0]
    seen = load_scene(ref.scene_id)
    train = load_scene(f"{ref.room_type}_{ref.layout_seed:04d}_p0")
    assert seen.to_dict()["fixtures"] == train.to_dict()["fixtures"]
    assert seen.to_dict()["objects"] != train.to_dict()["objects"]


@pytest.mark.parametrize("split", SPLITS)
def test_committed_scenes_regenerate_identically_sample(split):
    """Two scenes per split (one per room type) regenerate byte for byte."""
    refs = split_refs(split)
    for ref in (refs[0], refs[-1]):
        assert generate_ref(ref).to_json() == scene_path(split, ref.scene_id).read_text()


@pytest.mark.slow
def test_all_committed_scenes_regenerate_identically(tmp_path):
    from ecl_sim.splits import regenerate
    regenerate(tmp_path, workers=2)
    assert manifest(tmp_path) == manifest(SCENES_DIR)


@pytest.mark.parametrize("split", SPLITS)
def test_every_committed_scene_builds_and_settles(split):
    builder = Builder()
    try:
        for scene_id in list_scenes(split):
            world = builder.build(load_scene(scene_id), settle=True)
            check_settled(world)  # nothing moved > 3 cm or left its receptacle
            assert world.triangles <= 50_000
    finally:
        builder.close()


_RENDER_SNIPPET = """
import hashlib, sys
from ecl_sim.scene_sampler import sample_scene
from ecl_sim.builder import Builder
from ecl_sim.camera import CameraPose, Renderer
spec = sample_scene("kitchen", 7, 3)
world = Builder().build(spec)
a = spec.agent_start
rgb, depth, seg = Renderer(world.client).render(CameraPose(a.x, a.y, a.yaw, a.horizon), 96, 96)
print(hashlib.sha256(spec.to_json().encode()).hexdigest(),
      hashlib.sha256(rgb.tobytes() + depth.tobytes()).hexdigest())
"""


def test_same_seed_same_spec_and_frames_in_fresh_processes():
    outs = [subprocess.run([sys.executable, "-c", _RENDER_SNIPPET], capture_output=True,
                           text=True, check=True).stdout.split() for _ in range(2)]
    assert outs[0] == outs[1] and len(outs[0]) == 2


def test_find_scene_unknown_id_names_it():
    with pytest.raises(FileNotFoundError, match="kitchen_9999_p0"):
        find_scene("kitchen_9999_p0")
