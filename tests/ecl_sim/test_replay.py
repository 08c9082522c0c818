"""Replaying generated demonstrations in a fresh env reproduces every frame and the final
state; tampered recordings are caught at the right frame."""

import json
import shutil

import numpy as np
import pytest

from ecl_sim import dataset as ds
from ecl_sim.generate import generate
from ecl_sim.replay import expand_dirs, replay, replay_many

SCENES = ["bathroom_0002_p0", "kitchen_0001_p0"]
SIZE = 64


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    from ecl_sim.splits import SCENES_DIR, generate_ref, scene_path, split_refs
    if all(scene_path("train", s).exists() for s in SCENES):
        root = SCENES_DIR
    else:
        root = tmp_path_factory.mktemp("scenes")
        refs = {r.scene_id: r for r in split_refs("train")}
        for s in SCENES:
            p = scene_path("train", s, root)
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(generate_ref(refs[s]).to_json())
    out = tmp_path_factory.mktemp("demos")
    s = generate("train", len(SCENES), out, workers=0, width=SIZE, height=SIZE, scenes=SCENES,
                 scenes_root=root, progress=False, record=True)
    assert s["accepted"] == len(SCENES), s
    return root, out, ds.trajectory_dirs(out, "train")


def _copy(src, tmp_path):
    """A writable copy of one trajectory (with its manifest line) to tamper with."""
    dst = tmp_path / "train" / src.parent.name / src.name
    shutil.copytree(src, dst)
    ds.append_manifest(tmp_path / "train", ds.read_manifest(src.parent.parent)[src.name])
    return dst


def test_generated_trajectories_replay_exactly(real):
    root, _, dirs = real
    r = replay_many(dirs, scenes_root=root)
    assert r == {"checked": len(dirs), "matched": len(dirs), "mismatched": [], "errors": []}
    one = replay(dirs[0], scenes_root=root)
    assert one["matched"] and one["first_mismatch"] is None
    assert one["frames_checked"] == ds.load_trajectory(dirs[0])["frames"]


def test_expand_dirs_reads_trajectories_split_folders_and_roots(real, tmp_path):
    _, out, dirs = real
    assert expand_dirs([dirs[1]]) == [dirs[1]]
    assert sorted(expand_dirs([out / "train"])) == sorted(dirs)  # the manifest's trajectories
    assert sorted(expand_dirs([out])) == sorted(dirs)  # every split of a dataset root
    missing = tmp_path / "nothing here"
    assert expand_dirs([missing, dirs[0]]) == [missing, dirs[0]]  # kept, for replay to report
    assert replay_many(expand_dirs([missing]))["errors"][0]["dir"] == str(missing)


def test_replay_uses_masks_not_object_ids(real, tmp_path):
    root, _, dirs = real
    d = _copy(dirs[0], tmp_path)
    p = d / ds.TRAJ_JSON
    data = json.loads(p.read_text())
    n = 0
    for low in data["plan"]["low_actions"]:
        for key in ("objectId", "receptacleObjectId"):
            if low["api_action"].get(key):
                low["api_action"][key] = "NoSuchObject_99"
                n += 1
    assert n > 0
    p.write_text(json.dumps(data))
    assert replay(d, scenes_root=root, verify=False)["matched"]


def test_tampered_frame_is_reported(real, tmp_path):
    root, _, dirs = real
    d = _copy(dirs[1], tmp_path)
    rel = ds.frame_names(3)["depth"]
    depth = ds.load_frame_raw(d, 3)["depth"].copy()
    depth[10, 20] += 7
    (d / rel).write_bytes(ds.encode_u16(depth))
    with pytest.raises(ds.DatasetError, match="ecl_depth/000000003.png: checksum mismatch"):
        replay(d, scenes_root=root)
    r = replay(d, scenes_root=root, verify=False)
    assert not r["matched"]
    assert r["first_mismatch"]["frame"] == 3 and r["first_mismatch"]["field"] == "depth"
    assert "(row 10, col 20)" in r["first_mismatch"]["detail"]


def test_wrong_mask_is_reported(real, tmp_path):
    root, _, dirs = real
    d = _copy(dirs[0], tmp_path)
    p = d / ds.TRAJ_JSON
    data = json.loads(p.read_text())
    lows = data["plan"]["low_actions"]
    t = next(i for i, a in enumerate(lows) if a["discrete_action"]["args"].get("mask"))
    # point the first interaction at a single room-shell pixel: the action must fail
    inst = ds.load_frame(d, t)["instance"]
    r0, c0 = np.argwhere(inst == 0)[0]
    lows[t]["discrete_action"]["args"]["mask"] = [[int(r0 * SIZE + c0), 1]]
    p.write_text(json.dumps(data))
    r = replay(d, scenes_root=root, verify=False)
    assert not r["matched"]
    assert r["first_mismatch"]["field"] == "success" and r["first_mismatch"]["frame"] == t + 1


def test_the_implied_stop_is_replayed_and_checked(real, tmp_path):
    """ALFRED's format has no Stop low action: replay issues it, checks its success
    against ``ecl_meta.stop`` and the view after it against the final frame."""
    root, _, dirs = real
    d = _copy(dirs[0], tmp_path)
    data = ds.load_trajectory(d, verify=False)
    assert data["stop"]["success"] and data["expert_steps"] == len(data["plan"]["low_actions"]) + 1
    p = d / ds.META_JSON
    meta = json.loads(p.read_text())
    meta["stop"]["success"] = False
    p.write_text(json.dumps(meta))
    r = replay(d, scenes_root=root, verify=False)
    assert r["first_mismatch"]["field"] == "success"
    assert "(Stop)" in r["first_mismatch"]["detail"]
    assert r["frames_checked"] == data["frames"]  # every stored frame matched before it


def test_record_writes_one_rerun_file_per_trajectory(real):
    from ecl_sim.recording import read_recording
    _, out, dirs = real
    rrds = sorted((out / "recordings" / "train").iterdir())
    assert [p.name for p in rrds] == sorted(f"{d.name}.rrd" for d in dirs)  # no leftovers
    data = ds.load_trajectory(dirs[0], verify=False)
    rec = read_recording(out / "recordings" / "train" / f"{dirs[0].name}.rrd")
    assert rec["frames"] == data["frames"]
    texts = [t for _, path, t in rec["text"] if path.endswith("instruction")]
    assert texts == [data["turk_annotations"]["anns"][0]["task_desc"]]
    # recordings live outside the trajectory folders: the checksummed files are unchanged
    assert not any(p.suffix == ".rrd" for d in dirs for p in d.rglob("*"))
