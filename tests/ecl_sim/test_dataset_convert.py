"""`ecl dataset convert`: a version-1 dataset (flat masks, Stop as a low action, one extra
frame, ``<split>/<task_id>/frames/``) becomes version 2 (ALFRED's layout and schema)
with every frame's bytes and every mask kept."""

import json

import numpy as np
import pytest

from ecl_sim import alfred_format as af
from ecl_sim import dataset as ds
from ecl_sim.dataset_convert import convert, decode_flat_mask

H = W = 20


def _flat(mask):
    """Version 1's mask encoding: [start, length, start, length, ...]."""
    return [v for run in ds.encode_mask(mask) for v in run]


def write_v1(split_dir, tid, seed, rng, stop_frame_differs=False):
    """One version-1 trajectory as the old writer laid it out: MoveAhead, PickupObject,
    RotateLeft, PutObject, Stop; five frames after the first, the last after the Stop."""
    names = ["MoveAhead", "PickupObject", "RotateLeft", "PutObject", "Stop"]
    frames = [(rng.integers(0, 256, (H, W, 3), dtype=np.uint8),
               rng.uniform(0.5, 4.0, (H, W)), rng.integers(0, 5, (H, W)).astype(np.int32))
              for _ in range(len(names))]
    frames.append(frames[-1] if not stop_frame_differs else
                  (frames[-1][0] ^ 1, frames[-1][1], frames[-1][2]))  # the view after Stop
    d = split_dir / tid
    (d / "frames").mkdir(parents=True)
    files = {}

    def put(rel, data):
        (d / rel).write_bytes(data)
        files[rel] = ds.sha256_bytes(data)
    for i, (rgb, depth, inst) in enumerate(frames):
        put(f"frames/rgb_{i:05d}.png", ds.encode_rgb(rgb))
        put(f"frames/depth_{i:05d}.png", ds.encode_u16(ds.quantize_depth(depth)))
        put(f"frames/instance_{i:05d}.png", ds.encode_u16(inst))
    targets = {"PickupObject": "Apple_0", "PutObject": "CounterTop_1"}
    lows = []
    for t, n in enumerate(names):
        mask = frames[t][2] == 3 if n in targets else None
        lows.append({"high_idx": min(t, 3) if n != "Stop" else 4,
                     "api_action": {"action": n, "object_id": targets.get(n)},
                     "discrete_action": {"action": n,
                                         "args": {"mask": _flat(mask) if mask is not None
                                                  else None}}})
    program = [{"action": "GotoLocation", "target": "Apple"},
               {"action": "PickupObject", "target": "Apple"},
               {"action": "GotoLocation", "target": "CounterTop"},
               {"action": "PutObject", "target": "Apple", "receptacle": "CounterTop"}]
    high = [{"high_idx": k, "discrete_action": {"action": sg["action"],
                                                 "args": [sg["target"]] + ([sg["receptacle"]]
                                                                           if "receptacle" in sg else [])},
             "planner_action": dict(sg)} for k, sg in enumerate(program)]
    high.append({"high_idx": 4, "discrete_action": {"action": "NoOp", "args": []},
                 "planner_action": {"action": "NoOp"}})
    task = {"task_type": "pick_and_place_simple", "object_target": "Apple",
            "parent_target": "CounterTop", "mrecep_target": None, "toggle_target": None,
            "object_sliced": False}
    traj = {"task_id": tid, "task_type": task["task_type"],
            "pddl_params": {k: task[k] for k in ("object_target", "parent_target",
                                                  "mrecep_target", "toggle_target",
                                                  "object_sliced")},
            "scene": {"scene_id": "kitchen_0003_p1", "room_type": "kitchen",
                      "layout_id": "kitchen_0003",
                      "agent_start": {"x": 1.0, "y": 2.0, "yaw": 90.0, "horizon": 30.0}},
            "plan": {"high_pddl": high, "low_actions": lows},
            "images": [{"low_idx": i, "high_idx": 0, "image_name": f"rgb_{i:05d}.png"}
                       for i in range(len(frames))],
            "turk_annotations": {"anns": [{"task_desc": "Put an apple on the counter.",
                                           "high_descs": ["a", "b", "c", "d"]}]},
            "format_version": 1, "split": "train", "episode": int(seed), "attempt": 0,
            "seed": int(seed), "task": task, "expert_steps": len(names),
            "goal_conditions": [1, 1], "frames": len(frames),
            "image_size": {"height": H, "width": W}, "rgb_format": "png",
            "depth_scale": 1000.0, "instance_table": {"3": ["Apple_0", "Apple"]},
            "final_state_sha256": "f" * 64, "renderer": "tiny"}
    poses = {"pose": [[1.0, 2.0, 90.0, 30.0]] * len(frames),
             "odometry": [[0.0, 0.0, 0.0, 0.0]] * len(frames),
             "success": [True] * len(names), "error": [None] * len(names)}
    put("traj_data.json", json.dumps(traj).encode())
    put("poses.json", json.dumps(poses).encode())
    ds.append_manifest(split_dir, {"task_id": tid, "files": files, "frames": len(frames),
                                   "episode": int(seed), "seed": int(seed),
                                   "task_type": task["task_type"], "room_type": "kitchen",
                                   "scene_id": "kitchen_0003_p1"})
    return d, frames, lows


@pytest.fixture
def v1(tmp_path):
    rng = np.random.default_rng(0)
    split = tmp_path / "old" / "train"
    split.mkdir(parents=True)
    made = [write_v1(split, f"pick_and_place_simple-Apple-None-CounterTop-kitchen_0003_p1-s{s}",
                     s, rng) for s in (11, 12)]
    (split / "generation.json").write_text(json.dumps({"format_version": 1, "seed": 0}))
    return tmp_path, made


def test_convert_keeps_frames_masks_and_moves_the_stop(v1):
    root, made = v1
    summary = convert(root / "old", root / "new")
    assert summary["splits"]["train"] == {"converted": 2, "skipped": 0, "failed": []}
    dirs = ds.trajectory_dirs(root / "new", "train")
    assert [d.name for d in dirs] == ["trial_kitchen_0003_p1_s11", "trial_kitchen_0003_p1_s12"]
    for d, (old_dir, frames, old_lows) in zip(dirs, made):
        data = ds.load_trajectory(d)  # every checksum verified
        assert d.parent.name == "pick_and_place_simple-Apple-None-CounterTop-100031"
        raw = json.loads((d / ds.TRAJ_JSON).read_text())
        assert af.schema_problems(raw, (H, W)) == []
        lows = data["plan"]["low_actions"]
        assert [a["api_action"]["action"] for a in lows] == \
            ["MoveAhead", "PickupObject", "RotateLeft", "PutObject"]  # no Stop
        assert data["stop"] == {"success": True, "error": None}
        assert data["frames"] == 5 and data["expert_steps"] == 5
        # frames: the same bytes under ALFRED's names, the view after the Stop dropped
        for i in range(5):
            for key, rel in ds.frame_names(i).items():
                old_rel = {"rgb": f"frames/rgb_{i:05d}.png",
                           "depth": f"frames/depth_{i:05d}.png",
                           "instance": f"frames/instance_{i:05d}.png"}[key]
                assert (d / rel).read_bytes() == (old_dir / old_rel).read_bytes()
        # masks: the same pixels, now as pairs; PutObject names the held object
        for new, old in zip(lows, old_lows):
            flat = old["discrete_action"]["args"]["mask"]
            if flat is None:
                assert new["discrete_action"]["args"] == {}
                continue
            np.testing.assert_array_equal(
                ds.decode_mask(new["discrete_action"]["args"]["mask"], (H, W)),
                decode_flat_mask(flat, (H, W)))
        assert lows[3]["api_action"]["objectId"] == "Apple_0"
        assert lows[3]["api_action"]["receptacleObjectId"] == "CounterTop_1"
        assert data["plan"]["high_pddl"][-1]["planner_action"] == {"action": "End", "value": 1}
        assert data["plan"]["high_pddl"][3]["discrete_action"]["args"] == ["apple", "countertop"]
        assert len(data["poses"]["pose"]) == 5 and len(data["poses"]["success"]) == 4
        assert data["converted_from"]["task_id"] == old_dir.name
        assert data["instance_table"] == {"3": ["Apple_0", "Apple"]}
    gen = json.loads((root / "new" / "train" / "generation.json").read_text())
    assert gen["format_version"] == ds.FORMAT_VERSION
    card = json.loads((root / "new" / ds.CARD_JSON).read_text())
    assert card["format_version"] == 2 and card["trajectories"] == 2
    # the old dataset is refused by the reader, naming the command
    with pytest.raises(ds.DatasetError, match="ecl dataset convert"):
        ds.load_trajectory(made[0][0])


def test_convert_resumes_and_reports_a_trajectory_it_cannot_convert(v1):
    root, made = v1
    write_v1(root / "old" / "train", "pick_and_place_simple-Apple-None-CounterTop-x-s13", 13,
             np.random.default_rng(1), stop_frame_differs=True)
    first = convert(root / "old", root / "new")["splits"]["train"]
    assert first["converted"] == 2 and len(first["failed"]) == 1
    assert "view after the Stop differs" in first["failed"][0]["error"]
    again = convert(root / "old", root / "new")["splits"]["train"]
    assert again["converted"] == 0 and again["skipped"] == 2 and len(again["failed"]) == 1
    assert len(ds.read_manifest(root / "new" / "train")) == 2


def test_convert_refuses_a_corrupt_source_and_a_bad_root(v1):
    root, made = v1
    p = made[1][0] / "frames" / "rgb_00002.png"
    p.write_bytes(p.read_bytes()[:-3] + b"xyz")
    r = convert(root / "old", root / "new")["splits"]["train"]
    assert r["converted"] == 1 and "rgb_00002.png: checksum mismatch" in r["failed"][0]["error"]
    with pytest.raises(ValueError, match="must differ"):
        convert(root / "old", root / "old")
    with pytest.raises(ValueError, match="not a dataset root"):
        convert(root / "nothing", root / "x")


def test_cli_dataset_convert(v1, capsys):
    from tools.cli import main
    root, _ = v1
    assert main(["dataset", "convert", str(root / "old"), str(root / "new"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["splits"]["train"]["converted"] == 2 and out["format_version"] == 2
    assert main(["dataset", "convert", str(root / "old"), str(root / "new")]) == 0
    assert "already there 2" in capsys.readouterr().out
