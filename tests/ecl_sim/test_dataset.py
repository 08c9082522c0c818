"""The on-disk format (version 2: ALFRED's layout): run-length masks, frame codecs, atomic
writes, manifests, corruption errors, and the PyTorch views. Uses the env-free
SyntheticProducer (fast, same format)."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from ecl_sim import dataset as ds
from ecl_sim.generate import SyntheticProducer, generate


# --- RLE --------------------------------------------------------------------------------

@pytest.mark.parametrize("density", [0.0, 0.02, 0.5, 0.98, 1.0])
def test_rle_round_trip_random_masks(density):
    rng = np.random.default_rng(int(density * 100))
    for _ in range(20):
        h, w = rng.integers(1, 60, size=2)
        m = rng.random((h, w)) < density
        rle = ds.encode_mask(m)
        assert all(isinstance(r, list) and len(r) == 2 for r in rle)  # ALFRED's pairs
        starts, lengths = [r[0] for r in rle], [r[1] for r in rle]
        assert all(b > a for a, b in zip(starts, starts[1:]))  # ascending
        assert all(l > 0 for l in lengths)
        # maximal runs: consecutive runs never touch
        assert all(s2 > s1 + l1 for s1, l1, s2 in zip(starts, lengths, starts[1:]))
        assert sum(lengths) == int(m.sum())
        np.testing.assert_array_equal(ds.decode_mask(rle, m.shape), m)


def test_rle_known_values_and_blobs():
    m = np.zeros((3, 4), bool)
    m[0, 1:3] = True
    m[1, 3] = m[2, 0] = True  # wraps across the row end: one run of 2
    assert ds.encode_mask(m) == [[1, 2], [7, 2]]
    assert ds.encode_mask(np.zeros((5, 5), bool)) == []
    assert ds.encode_mask(np.ones((2, 3), bool)) == [[0, 6]]
    blob = np.zeros((300, 300), bool)
    blob[100:180, 50:140] = True  # an object mask: one run per row
    rle = ds.encode_mask(blob)
    assert len(rle) == 80 and rle[0] == [100 * 300 + 50, 90]
    np.testing.assert_array_equal(ds.decode_mask(rle, blob.shape), blob)
    assert not ds.decode_mask(None, (4, 4)).any()


@pytest.mark.parametrize("bad", [[0], [[5, 0]], [[3, 2], [1, 1]], [[0, 17]], [0, 17],
                                 [[1, 2, 3]]])
def test_rle_decode_rejects_malformed(bad):
    with pytest.raises(ValueError, match="mask rle"):
        ds.decode_mask(bad, (4, 4))


# --- codecs -------------------------------------------------------------------------------

def test_depth_and_instance_codecs_exact():
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.05, 12.0, (20, 30)).astype(np.float32)
    mm = ds.quantize_depth(depth)
    back = ds.decode_u16(Path("d.png"), ds.encode_u16(mm))
    np.testing.assert_array_equal(back, mm)
    assert np.abs(back / 1000.0 - depth).max() <= 0.0005 + 1e-6
    inst = rng.integers(0, 3000, (20, 30)).astype(np.int32)
    np.testing.assert_array_equal(ds.decode_u16(Path("i.png"), ds.encode_u16(inst)), inst)
    rgb = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    np.testing.assert_array_equal(ds.decode_rgb(Path("r.png"), ds.encode_rgb(rgb, "png")), rgb)
    with pytest.raises(ValueError, match="uint16"):
        ds.encode_u16(np.full((2, 2), 70000, np.int32))


# --- writing and reading ------------------------------------------------------------------

@pytest.fixture
def synth(tmp_path):
    s = generate("train", 3, tmp_path, workers=0, producer=SyntheticProducer(steps=8),
                 progress=False)
    assert s["accepted"] == 3
    dirs = ds.trajectory_dirs(tmp_path, "train")
    assert len(dirs) == 3
    return tmp_path, dirs


def test_round_trip(synth):
    root, dirs = synth
    d = dirs[0]
    data = ds.load_trajectory(d)
    # 7 actions and the Stop: 7 low actions, one image each, and the final frame
    assert data["frames"] == len(data["images"]) + 1 == data["expert_steps"] == 8
    assert data["stop"] == {"success": True, "error": None}
    assert data["task_id"] == d.name and d.name.startswith("trial_")
    assert d.parent.name == "pick_and_place_simple-Apple-None-CounterTop-" + \
        str(data["scene"]["scene_num"])
    assert d.parent.parent == root / "train"
    assert json.loads((d / ds.TRAJ_JSON).read_text()).keys() == set(ds.ALFRED_KEYS)
    assert set(data["pddl_params"]) == {"object_target", "parent_target", "mrecep_target",
                                        "toggle_target", "object_sliced"}
    assert set(data["scene"]) >= {"scene_id", "room_type", "layout_id", "agent_start"}
    high = data["plan"]["high_pddl"]
    assert [h["high_idx"] for h in high] == list(range(len(high)))
    assert high[-1]["discrete_action"]["action"] == "NoOp"
    ann = data["turk_annotations"]["anns"]
    assert len(ann) == 1 and len(ann[0]["high_descs"]) == len(high) - 1
    lows = data["plan"]["low_actions"]
    masked = [a for a in lows if "mask" in a["discrete_action"]["args"]]
    assert masked and all(a["api_action"]["objectId"] for a in masked)
    # frames decode to what the format promises
    f = ds.load_frame(d, 3)
    h, w = data["image_size"]["height"], data["image_size"]["width"]
    assert f["rgb"].shape == (h, w, 3) and f["rgb"].dtype == np.uint8
    assert f["depth"].dtype == np.float32 and 0.29 <= f["depth"].min() <= f["depth"].max() <= 6.01
    assert f["instance"].dtype == np.int32
    # the recorded mask is the instance mask of the frame the action was taken from
    t = lows.index(masked[0])
    mask = ds.decode_mask(masked[0]["discrete_action"]["args"]["mask"], (h, w))
    inst = ds.load_frame(d, t)["instance"]
    assert mask.any() and len(np.unique(inst[mask])) == 1 and (inst[~mask] != inst[mask][0]).all()
    # manifest lists every file with its real checksum
    entry = ds.read_manifest(d.parent.parent)[d.name]
    assert set(entry["files"]) == {str(p.relative_to(d)) for p in d.rglob("*") if p.is_file()}
    assert entry["bytes"] == sum(p.stat().st_size for p in d.rglob("*") if p.is_file())
    assert [x["task_id"] for x in ds.iter_trajectories(root, "train")] == [p.name for p in dirs]
    # the final frame is the file after the last listed image (E.T.'s convention)
    last = int(data["images"][-1]["image_name"].split(".")[0]) + 1
    assert (d / ds.RGB_DIR / f"{last:09d}.png").is_file() and last == data["frames"] - 1


def test_dataset_card(synth):
    root, _ = synth
    card = json.loads((root / ds.CARD_JSON).read_text())
    assert card["splits"]["train"]["trajectories"] == 3
    assert card["splits"]["train"]["by_task_type"] == {"pick_and_place_simple": 3}
    assert card["splits"]["train"]["by_room_type"] == {"kitchen": 2, "bathroom": 1}
    assert card["format_version"] == ds.FORMAT_VERSION == 2
    md = (root / ds.CARD_MD).read_text()
    assert "| train | 3 |" in md and "Format version 2" in md
    # ALFRED's splits file lists every trajectory as <task>/<trial>, as its loader joins it
    splits = json.loads((root / ds.SPLITS_JSON).read_text())
    assert [(t["repeat_idx"], root / "train" / t["task"]) for t in splits["train"]] == \
        [(0, d) for d in ds.trajectory_dirs(root, "train")]


def test_truncated_json_names_file(synth):
    _, dirs = synth
    p = dirs[0] / ds.TRAJ_JSON
    p.write_bytes(p.read_bytes()[: 200])
    with pytest.raises(ds.DatasetError, match="traj_data.json") as e:
        ds.load_trajectory(dirs[0])
    assert e.value.path == str(p)
    with pytest.raises(ds.DatasetError, match="traj_data.json: not valid JSON"):
        ds.load_trajectory(dirs[0], verify=False)


def test_missing_frame_names_file(synth):
    _, dirs = synth
    p = dirs[1] / ds.DEPTH_DIR / "000000004.png"
    p.unlink()
    with pytest.raises(ds.DatasetError, match="ecl_depth/000000004.png: missing"):
        ds.load_trajectory(dirs[1])
    with pytest.raises(ds.DatasetError, match="000000004.png: missing frame"):
        ds.load_frame(dirs[1], 4)


def test_bad_checksum_names_file(synth):
    _, dirs = synth
    p = dirs[2] / ds.RGB_DIR / "000000002.png"
    data = bytearray(p.read_bytes())
    data[-20] ^= 0xFF  # one flipped byte, same size
    p.write_bytes(bytes(data))
    with pytest.raises(ds.DatasetError, match=r"raw_images/000000002.png: checksum mismatch"):
        ds.load_trajectory(dirs[2])
    ds.load_trajectory(dirs[1])  # the others are fine


def test_unlisted_trajectory_is_incomplete(synth):
    root, dirs = synth
    lines = (root / "train" / ds.MANIFEST).read_text().splitlines(keepends=True)
    (root / "train" / ds.MANIFEST).write_text("".join(lines[:2]))
    with pytest.raises(ds.DatasetError, match="not listed"):
        ds.load_trajectory(dirs[2])


def test_atomic_write_leaves_nothing_when_writer_raises(tmp_path):
    prod = SyntheticProducer(steps=8, fail_after_frames=4)
    s = generate("train", 2, tmp_path, workers=0, producer=prod, progress=False)
    assert s["crashed"] == 2 and s["accepted"] == 0
    assert "injected write failure" in s["crashes"][0]["error"]
    split = tmp_path / "train"
    assert sorted(p.name for p in split.iterdir()) == [".lock", "generation.json"]
    assert ds.read_manifest(split) == {}
    # and directly through the writer API
    def frames():
        for k in range(3):
            yield np.zeros((4, 4, 3), np.uint8), np.ones((4, 4)), np.zeros((4, 4), np.int32)
        raise RuntimeError("boom")
    with pytest.raises(RuntimeError, match="boom"):
        ds.write_trajectory(split, {"task_id": "t0"}, frames(), {})
    assert not any(p.name.startswith(".tmp") or p.name == "task" for p in split.iterdir())


def test_commit_is_rename_then_manifest(tmp_path):
    split = tmp_path / "valid_seen"
    frames = [(np.zeros((4, 4, 3), np.uint8), np.ones((4, 4)), np.zeros((4, 4), np.int32))]
    tmp, entry = ds.write_trajectory(split, {"task_id": "t1"}, frames, {"pose": []},
                                     path="look-x/t1")
    assert tmp.name.startswith(".tmp-t1-") and not (split / "look-x").exists()
    assert ds.read_manifest(split) == {}
    ds.commit_trajectory(tmp, entry)
    assert (split / "look-x" / "t1" / ds.TRAJ_JSON).exists() and not tmp.exists()
    assert list(ds.read_manifest(split)) == ["t1"]
    assert ds.read_manifest(split)["t1"]["path"] == "look-x/t1"
    # a trial id is unique in its split, whichever task folder it would go to
    tmp2, entry2 = ds.write_trajectory(split, {"task_id": "t1"}, frames, {}, path="other-y/t1")
    with pytest.raises(FileExistsError):
        ds.commit_trajectory(tmp2, entry2)
    with pytest.raises(ValueError, match="trajectory path"):
        ds.write_trajectory(split, {"task_id": "t2"}, frames, {}, path="t2")


def test_prepare_split_cleans_leftovers(synth):
    root, dirs = synth
    split = root / "train"
    (split / ".tmp-foo-123" / ds.RGB_DIR).mkdir(parents=True)
    lines = (split / ds.MANIFEST).read_text().splitlines(keepends=True)
    # kill during the append: the last line is torn
    (split / ds.MANIFEST).write_text("".join(lines[:2]) + lines[2][:30])
    assert list(ds.read_manifest(split)) == [dirs[0].name, dirs[1].name]
    with pytest.raises(ds.DatasetError, match="manifest.jsonl: line 3"):
        ds.read_manifest(split, strict=True)
    r = ds.prepare_split(split)
    assert r["removed_tmp"] == [".tmp-foo-123"]
    assert r["removed_orphans"] == [f"{dirs[2].parent.name}/{dirs[2].name}"]
    assert r["manifest_repaired"]
    assert (split / ds.MANIFEST).read_text() == "".join(lines[:2])
    assert not dirs[2].exists() and dirs[0].exists()
    assert not dirs[2].parent.exists()  # its task folder held nothing else
    # a folder that is not a trajectory is never deleted
    (split / "notes").mkdir()
    (split / "notes" / "readme.txt").write_text("mine")
    assert ds.prepare_split(split)["ignored"] == ["notes"]
    assert (split / "notes" / "readme.txt").exists()
    # a malformed line that is not the last one is an error
    (split / ds.MANIFEST).write_text("garbage\n" + "".join(lines[:2]))
    with pytest.raises(ds.DatasetError, match="line 1"):
        ds.read_manifest(split)


# --- PyTorch views ------------------------------------------------------------------------

def test_torch_frames_random_access(synth):
    import torch
    from ecl_sim.actions import ACTIONS
    from ecl_sim.torch_dataset import Frames
    root, dirs = synth
    fr = Frames(root, "train")
    assert len(fr) == 24 and fr.trajectories == 3
    rng = np.random.default_rng(1)
    for idx in rng.permutation(len(fr))[:10]:
        item = fr[int(idx)]
        t, i = int(item["traj"]), int(item["frame"])
        assert t * 8 + i == idx
        raw = ds.load_frame(dirs[t], i)
        assert torch.equal(item["rgb"], torch.from_numpy(raw["rgb"]))
        assert torch.equal(item["depth"], torch.from_numpy(raw["depth"]))
        data = ds.load_trajectory(dirs[t], verify=False)
        assert item["pose"].tolist() == pytest.approx(data["poses"]["pose"][i])
        lows = data["plan"]["low_actions"]
        if i < len(lows):
            assert ACTIONS[int(item["action"])] == lows[i]["api_action"]["action"]
            assert int(item["high_idx"]) == lows[i]["high_idx"]
            assert bool(item["action_mask"].any()) == ("mask" in lows[i]["discrete_action"]["args"])
        else:  # the final frame: the implied Stop, the terminal NoOp
            assert int(item["action"]) == -1
            assert int(item["high_idx"]) == len(data["plan"]["high_pddl"]) - 1
        s, e = int(item["subgoal_start"]), int(item["subgoal_end"])
        hi = ds.frame_high_idx(data).tolist()
        assert s <= i <= e and set(hi[s:e + 1]) == {hi[i]}
        assert (s == 0 or hi[s - 1] != hi[i]) and (e == len(hi) - 1 or hi[e + 1] != hi[i])
        assert item["task_desc"] == data["turk_annotations"]["anns"][0]["task_desc"]
    assert fr[-1]["frame"] == 7
    with pytest.raises(IndexError):
        fr[len(fr)]
    chw = Frames(root, "train", rgb="float_chw")[4]["rgb"]
    assert chw.shape == (3, 24, 32) and chw.dtype == torch.float32 and chw.max() <= 1.0


def test_torch_frames_reads_on_demand(synth):
    from ecl_sim.torch_dataset import Frames
    root, dirs = synth
    fr = Frames(root, "train")
    os.unlink(dirs[1] / ds.RGB_DIR / "000000003.png")  # indexing did not read it ...
    fr[0]
    with pytest.raises(ds.DatasetError, match="000000003.png"):  # ... a lookup does
        fr[8 + 3]


def test_version_1_trajectory_is_refused_with_the_conversion(tmp_path):
    old = tmp_path / "train" / "pick_and_place_simple-Apple-None-CounterTop-kitchen_0000_p0-s1"
    (old / "frames").mkdir(parents=True)
    (old / ds.TRAJ_JSON).write_text(json.dumps({"format_version": 1, "frames": 1}))
    with pytest.raises(ds.DatasetError, match="format version 1.*ecl dataset convert"):
        ds.load_trajectory(old)


def test_frame_high_idx_gives_the_final_frame_the_noop():
    traj = {"images": [{"high_idx": 0}, {"high_idx": 0}, {"high_idx": 1}],
            "plan": {"high_pddl": [{}, {}, {}]}}
    assert ds.frame_high_idx(traj).tolist() == [0, 0, 1, 2]
