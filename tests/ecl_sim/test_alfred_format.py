"""Trajectories as ALFRED documents them, field by field.

The expectations below are written from ALFRED's released ``traj_data.json`` files and
from what ALFRED's (``data/preprocess.py``, ``models/model/seq2seq_im_mask.py``,
``gen/utils/image_util.py``) and the Episodic Transformer's (``alfred/data/create_lmdb.py``,
``alfred/utils/data_util.py``, ``alfred/data/preprocessor.py``) loaders read; the
decoders here follow their documented semantics (run-length pairs over the 300 x 300
frame flattened row-major; one image per low action, the final frame numbered one past
the last listed; ``<<stop>>`` appended by the loader).
"""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from ecl_sim import alfred_format as af
from ecl_sim import dataset as ds
from ecl_sim.generate import SyntheticProducer, generate

NAV = {"MoveAhead": "MoveAhead_25", "RotateLeft": "RotateLeft_90",
       "RotateRight": "RotateRight_90", "LookUp": "LookUp_15", "LookDown": "LookDown_15"}
INTERACT = {"PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn",
            "ToggleObjectOff", "SliceObject"}
TASK_TYPES = {"pick_and_place_simple", "pick_two_obj_and_place", "look_at_obj_in_light",
              "pick_clean_then_place_in_recep", "pick_heat_then_place_in_recep",
              "pick_cool_then_place_in_recep", "pick_and_place_with_movable_recep"}


def alfred_decompress(rle, width=300, height=300):
    """A mask as ALFRED's loaders rebuild it: ``mask[idx // W, idx % H] = 1`` for every
    index of every ``[start, length]`` run."""
    mask = np.zeros((height, width), bool)
    for start, length in rle:  # a flat list fails here, as it does in ALFRED
        for idx in range(start, start + length):
            mask[idx // width, idx % height] = True
    return mask


def et_image_names(traj):
    """The frames E.T.'s ``read_traj_images`` opens: the first image of each low action,
    then the one numbered after the last listed."""
    names = [None] * len(traj["plan"]["low_actions"])
    for im in traj["images"]:
        if names[im["low_idx"]] is None:
            names[im["low_idx"]] = im["image_name"]
    last = int(traj["images"][-1]["image_name"].split(".")[0]) + 1
    return names + [f"{last:09d}.png"]


@pytest.fixture(scope="module")
def synth300(tmp_path_factory):
    root = tmp_path_factory.mktemp("alfred300")
    s = generate("train", 2, root, workers=0, progress=False,
                 producer=SyntheticProducer(width=300, height=300, steps=10))
    assert s["accepted"] == 2
    return root, ds.trajectory_dirs(root, "train")


def _on_disk(d: Path) -> dict:
    return json.loads((d / ds.TRAJ_JSON).read_text())


def check_alfred_fields(d: Path, split_root: Path) -> dict:
    """Every field ALFRED's and E.T.'s loaders read, asserted as ALFRED writes it (masks
    decoded at the frame's size: ALFRED's own 300 x 300 in the default)."""
    traj = _on_disk(d)
    size = json.loads((d / ds.META_JSON).read_text())["image_size"]
    # top level: ALFRED's keys and nothing else
    assert set(traj) == {"images", "pddl_params", "plan", "scene", "task_id", "task_type",
                         "turk_annotations"}
    assert traj["task_type"] in TASK_TYPES
    # layout: <split>/<task_type>-<object>-<mrecep>-<parent>-<scene_num>/<trial>/traj_data.json
    assert d.name == traj["task_id"] and d.name.startswith("trial_")
    assert d.parent.parent == split_root
    p = traj["pddl_params"]
    obj = p["object_target"] + ("Sliced" if p["object_sliced"] else "")
    place = p["parent_target"] or p["toggle_target"]
    assert d.parent.name == f"{traj['task_type']}-{obj}-{p['mrecep_target'] or 'None'}-" \
                           f"{place}-{traj['scene']['scene_num']}"
    # pddl_params: strings, "" when unused; object_sliced a bool
    assert set(p) == {"mrecep_target", "object_sliced", "object_target", "parent_target",
                      "toggle_target"}
    assert isinstance(p["object_sliced"], bool)
    assert all(isinstance(p[k], str) for k in p if k != "object_sliced")
    # plan.high_pddl: subgoals with lower-case args, then NoOp / End
    high = traj["plan"]["high_pddl"]
    assert [h["high_idx"] for h in high] == list(range(len(high)))
    assert high[-1] == {"discrete_action": {"action": "NoOp", "args": []},
                        "high_idx": len(high) - 1,
                        "planner_action": {"action": "End", "value": 1}}
    for h in high[:-1]:
        assert set(h) == {"discrete_action", "high_idx", "planner_action"}
        assert h["discrete_action"]["args"] and \
            all(a == a.lower() for a in h["discrete_action"]["args"])
        assert h["planner_action"]["action"] == h["discrete_action"]["action"]
    # plan.low_actions: no Stop; ALFRED's names; masks only on interactions
    lows = traj["plan"]["low_actions"]
    held = None
    for a in lows:
        assert set(a) == {"api_action", "discrete_action", "high_idx"}
        assert 0 <= a["high_idx"] < len(high) - 1  # the NoOp gets only <<stop>>
        name, disc = a["api_action"]["action"], a["discrete_action"]
        if name in NAV:
            assert disc == {"action": NAV[name], "args": {}}
            want = {"action": name, "forceAction": True}
            if name == "MoveAhead":
                want["moveMagnitude"] = 0.25
            assert a["api_action"] == want
            continue
        assert name in INTERACT and disc["action"] == name
        args = disc["args"]
        assert set(args) == {"bbox", "mask", "point"}
        assert all(isinstance(r, list) and len(r) == 2 for r in args["mask"])
        mask = alfred_decompress(args["mask"], size["width"], size["height"]) \
            if len(args["mask"]) else None
        if mask is not None:
            rows, cols = np.nonzero(mask)
            assert args["bbox"] == [cols.min(), rows.min(), cols.max(), rows.max()]
            x, y = args["point"]
            assert mask[y, x]
        if name == "PutObject":
            assert a["api_action"]["objectId"] == held
            assert a["api_action"]["receptacleObjectId"]
            assert a["api_action"]["placeStationary"] and a["api_action"]["forceAction"]
            held = None
        else:
            assert a["api_action"]["objectId"]
        if name == "PickupObject":
            held = a["api_action"]["objectId"]
    # images: one per low action (ALFRED's names), the final frame right after
    assert traj["images"] == [{"high_idx": a["high_idx"], "image_name": f"{i:09d}.png",
                               "low_idx": i} for i, a in enumerate(lows)]
    names = et_image_names(traj)
    assert len(names) == len(lows) + 1 and all((d / "raw_images" / n).is_file() for n in names)
    # scene: ALFRED's keys and types
    sc = traj["scene"]
    assert isinstance(sc["scene_num"], int) and isinstance(sc["random_seed"], int)
    assert isinstance(sc["floor_plan"], str) and sc["dirty_and_empty"] is False
    assert sc["object_toggles"] == []
    ia = sc["init_action"]
    assert ia["action"] == "TeleportFull" and ia["rotateOnTeleport"] is True
    assert set(ia) == {"action", "horizon", "rotateOnTeleport", "rotation", "x", "y", "z"}
    for pose in sc["object_poses"]:
        assert set(pose) == {"objectName", "position", "rotation"}
        assert set(pose["position"]) == set(pose["rotation"]) == {"x", "y", "z"}
    # annotations: ALFRED's keys, one description per subgoal
    for ann in traj["turk_annotations"]["anns"]:
        assert set(ann) == {"assignment_id", "high_descs", "task_desc", "votes"}
        assert len(ann["high_descs"]) == len(high) - 1
    assert af.schema_problems(traj) == []
    return traj


def test_synthetic_trajectory_is_alfreds_format_field_by_field(synth300):
    root, dirs = synth300
    for d in dirs:
        check_alfred_fields(d, root / "train")
    # E.T. finds trajectories with */*/*/traj_data.json from the root; ALFRED joins
    # <data>/<split>/<task> from splits.json
    assert sorted(root.glob("*/*/*/traj_data.json")) == sorted(d / "traj_data.json"
                                                               for d in dirs)
    splits = json.loads((root / "splits.json").read_text())
    assert {(root / "train" / t["task"]) for t in splits["train"]} == set(dirs)


def test_masks_decode_in_place_with_alfreds_decoder_at_300(synth300):
    """At the default 300 x 300, ALFRED's decompress_mask rebuilds exactly the interaction
    mask, which is the object's instance mask on the frame the action was taken from."""
    _, dirs = synth300
    checked = 0
    for d in dirs:
        traj = _on_disk(d)
        for i, a in enumerate(traj["plan"]["low_actions"]):
            if "mask" not in a["discrete_action"]["args"]:
                continue
            rle = a["discrete_action"]["args"]["mask"]
            np.testing.assert_array_equal(alfred_decompress(rle), ds.decode_mask(rle, (300, 300)))
            inst = ds.load_frame(d, i)["instance"]
            m = alfred_decompress(rle)
            assert m.any() and len(np.unique(inst[m])) == 1
            checked += 1
    assert checked >= 2


def test_alfreds_preprocessing_counts_line_up(synth300):
    """What ALFRED's preprocessing derives: low actions + <<stop>> grouped by subgoal
    (the End gets only the stop), as many segments as high_descs + 1 (so nothing is
    merged), as many masks as interactions (the mask loss's target and input agree)."""
    _, dirs = synth300
    for d in dirs:
        traj = _on_disk(d)
        high = traj["plan"]["high_pddl"]
        segments = [[] for _ in high]
        for a in traj["plan"]["low_actions"]:
            segments[a["high_idx"]].append(a["discrete_action"]["action"])
        segments[high[-1]["high_idx"]].append("<<stop>>")
        assert segments[-1] == ["<<stop>>"]
        assert len(segments) == len(traj["turk_annotations"]["anns"][0]["high_descs"]) + 1
        flat = [x for seg in segments for x in seg]
        interactive = [x for x in flat if not any(k in x for k in
                                                  ("MoveAhead", "Rotate", "Look", "<<stop>>"))]
        masks = [a for a in traj["plan"]["low_actions"] if "mask" in a["discrete_action"]["args"]]
        assert len(interactive) == len(masks)
        meta = json.loads((d / ds.META_JSON).read_text())
        assert meta["frames"] == len(flat)  # one frame per low action + the stop frame


@pytest.mark.parametrize("breakage, problem", [
    (lambda t: t["plan"]["low_actions"][5]["discrete_action"]["args"].update(mask=[3, 4]),
     "mask: expected"),
    (lambda t: t["plan"]["low_actions"][0]["discrete_action"]["args"].update(mask=None),
     "MoveAhead_25 with args {}"),
    (lambda t: t["plan"]["low_actions"].append(
        {"api_action": {"action": "Stop"}, "discrete_action": {"action": "Stop", "args": {}},
         "high_idx": 4}), "high_idx"),
    (lambda t: t["plan"]["high_pddl"][-1].update(planner_action={"action": "NoOp"}),
     "NoOp / End"),
    (lambda t: t["images"].append({"high_idx": 4, "image_name": "000000099.png",
                                   "low_idx": 99}), "images"),
    (lambda t: t["pddl_params"].update(mrecep_target=None), "pddl_params.mrecep_target"),
    (lambda t: t["scene"].pop("scene_num"), "scene: missing 'scene_num'"),
    (lambda t: t["turk_annotations"]["anns"][0].pop("votes"), "missing 'votes'"),
    (lambda t: t["plan"]["high_pddl"][0]["discrete_action"].update(args=["Apple"]),
     "lower-case"),
])
def test_schema_check_names_each_break_alfreds_loaders_hit(synth300, breakage, problem):
    _, dirs = synth300
    traj = _on_disk(dirs[0])
    assert traj["plan"]["low_actions"][5]["api_action"]["action"] == "PickupObject"
    breakage(traj)
    assert any(problem in p for p in af.schema_problems(traj)), af.schema_problems(traj)


def test_field_helpers():
    assert af.scene_num("kitchen", 3, 2) == 100032 and af.scene_num("bathroom", 2009, 0) == 420090
    with pytest.raises(ValueError, match="room_type"):
        af.scene_num("attic", 0, 0)
    assert af.thor_rotation(0) == 90.0 and af.thor_rotation(90) == 0.0  # +x, +y(=THOR +z)
    assert af.thor_rotation(270) == 180.0
    assert af.arg_class("countertop") == "CounterTop" and af.arg_class("SinkBasin") == "SinkBasin"
    with pytest.raises(ValueError, match="unicorn"):
        af.arg_class("unicorn")
    assert af.object_class("Apple_12") == "Apple"
    task = {"task_type": "look_at_obj_in_light", "object_target": "Book", "parent_target": None,
            "mrecep_target": None, "toggle_target": "DeskLamp", "object_sliced": False}
    assert af.task_folder(task, 301) == "look_at_obj_in_light-Book-None-DeskLamp-301"
    assert af.pddl_params(task)["parent_target"] == ""
    with pytest.raises(ValueError, match="Stop is implied"):
        af.low_action("Stop", 0)
    m = np.zeros((5, 6), bool)
    m[1:3, 2:5] = True
    assert af.mask_bbox(m) == [2, 1, 4, 2] and m[af.mask_point(m)[1], af.mask_point(m)[0]]


# --- the real expert ----------------------------------------------------------------------

def test_real_expert_trajectory_is_alfreds_format(tmp_path):
    """One demonstration of the scripted expert (small frames): the same fields, and the
    objects a PutObject names are the held object and the receptacle."""
    from ecl_sim.splits import SCENES_DIR, scene_path
    scene = "bathroom_0002_p0"
    if not scene_path("train", scene).exists():
        pytest.skip("benchmark scenes not present")
    s = generate("train", 1, tmp_path, workers=0, width=64, height=64, scenes=[scene],
                 scenes_root=SCENES_DIR, progress=False)
    assert s["accepted"] == 1, s
    d = ds.trajectory_dirs(tmp_path, "train")[0]
    traj = check_alfred_fields(d, tmp_path / "train")
    assert af.schema_problems(traj, (64, 64)) == []
    meta = json.loads((d / ds.META_JSON).read_text())
    assert meta["stop"] == {"success": True, "error": None}
    assert meta["expert_steps"] == len(traj["plan"]["low_actions"]) + 1
    table = {v[0]: v[1] for v in meta["instance_table"].values()}
    puts = [a for a in traj["plan"]["low_actions"] if a["api_action"]["action"] == "PutObject"]
    assert puts
    for a in puts:
        obj, recep = a["api_action"]["objectId"], a["api_action"]["receptacleObjectId"]
        assert af.object_class(obj) == table[obj] and af.object_class(recep) == table[recep]
    poses = traj["scene"]["object_poses"]
    assert poses and all(re.fullmatch(r"[A-Za-z]+_\d+", p["objectName"]) for p in poses)
