"""Migration of a version-1 demonstration dataset to version 2 (ALFRED's layout and schema).

Version 1 (before ALFRED's loaders could read it) kept ``<split>/<task_id>/`` with
``frames/rgb_00000.png`` (and ``depth_``, ``instance_``), a flat ``[start, length,
...]`` mask list, ``"mask": null`` on navigation steps, the final ``Stop`` as a low
action followed by one more frame, the terminal subgoal as ``planner_action
{"action": "NoOp"}``, ``api_action.object_id`` and this suite's metadata inside
``traj_data.json``. :func:`convert` rewrites each trajectory as version 2
(:mod:`ecl_sim.dataset`, :mod:`ecl_sim.alfred_format`):

* the Stop leaves the low actions (its success goes to ``ecl_meta.json``'s ``stop``);
  the frame after it, which must be byte-identical to the one before, is dropped;
* masks become run-length pairs with ``bbox`` and ``point``; navigation steps get
  ``args: {}``; action names, ``objectId`` / ``receptacleObjectId`` and the lower-cased
  subgoal arguments follow ALFRED;
* frames are copied byte for byte to ``raw_images/``, ``ecl_depth/``, ``ecl_instance/``
  under ALFRED's numeric names;
* ``scene`` gains ALFRED's keys (``object_poses`` from the scene spec in ``scenes/``
  when its sha256 matches the recorded one, else ``[]``).

Every source file is checked against its manifest first. The output is written
atomically per trajectory and the conversion resumes: trajectories already in the new
manifest are skipped. ``<split>/generation.json`` is carried over at version 2, so
``ecl generate`` can extend a converted split with the same settings. Recordings
(``recordings/``) are not copied.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ecl_sim import alfred_format as af
from ecl_sim import dataset as ds

OLD_VERSION = 1
_OLD_FRAMES = "frames"
_OLD_KEYS = ("task_id", "task_type", "pddl_params", "scene", "plan", "images",
             "turk_annotations", "frames", "image_size", "poses", "dir")
_REBUILT = ("format_version", "frames", "frame_files", "expert_steps")


class ConversionError(ValueError):
    """A version-1 trajectory that cannot be converted; the message names it."""


def decode_flat_mask(rle: list | None, shape: tuple[int, int]) -> np.ndarray:
    """Version 1's ``[start, length, start, length, ...]`` mask."""
    if rle is None:
        return np.zeros(shape, bool)
    if len(rle) % 2:
        raise ValueError(f"mask rle: expected [start, length] pairs, got {len(rle)} numbers")
    return ds.decode_mask([rle[k:k + 2] for k in range(0, len(rle), 2)], shape)


def old_frame_names(i: int, rgb_format: str) -> dict[str, str]:
    return {"rgb": f"{_OLD_FRAMES}/rgb_{i:05d}.{rgb_format}",
            "depth": f"{_OLD_FRAMES}/depth_{i:05d}.png",
            "instance": f"{_OLD_FRAMES}/instance_{i:05d}.png"}


# --------------------------------------------------------------------------------------
# One trajectory
# --------------------------------------------------------------------------------------

def _read_old(traj_dir: Path, entry: dict) -> tuple[dict, dict]:
    ds.verify_trajectory(traj_dir, entry)
    try:
        old = json.loads((traj_dir / ds.TRAJ_JSON).read_text())
        poses = json.loads((traj_dir / ds.POSES_JSON).read_text())
    except (OSError, ValueError) as e:
        raise ConversionError(f"{traj_dir}: unreadable ({e})") from None
    version = old.get("format_version", OLD_VERSION)
    if version != OLD_VERSION:
        raise ConversionError(f"{traj_dir}: format version {version}, expected {OLD_VERSION}")
    lows = old["plan"]["low_actions"]
    if not lows or lows[-1]["discrete_action"]["action"] != "Stop":
        raise ConversionError(f"{traj_dir}: the last low action is not Stop")
    if old["frames"] != len(lows) + 1 or len(poses["pose"]) != old["frames"]:
        raise ConversionError(f"{traj_dir}: {old['frames']} frames for {len(lows)} actions")
    return old, poses


def _check_stop_frame(traj_dir: Path, entry: dict, n: int, fmt: str) -> None:
    """Frames ``n - 1`` (after the last real action) and ``n`` (after the Stop) must
    hold the same bytes: dropping the second loses nothing."""
    before, after = old_frame_names(n - 1, fmt), old_frame_names(n, fmt)
    for key in before:
        if entry["files"].get(before[key]) != entry["files"].get(after[key]):
            raise ConversionError(f"{traj_dir / after[key]}: the view after the Stop differs "
                                  f"from the one before it")


def _convert_lows(old_lows: list[dict], shape: tuple[int, int]) -> list[dict]:
    out, held = [], None
    for low in old_lows:
        name = low["discrete_action"]["action"]
        oid = (low.get("api_action") or {}).get("object_id")
        flat = (low["discrete_action"].get("args") or {}).get("mask")
        if name in af.DISCRETE_NAMES:
            out.append(af.low_action(name, low["high_idx"]))
            continue
        mask = decode_flat_mask(flat, shape)
        out.append(af.low_action(name, low["high_idx"], ds.encode_mask(mask), mask, oid, held))
        held = oid if name == "PickupObject" else (None if name == "PutObject" else held)
    return out


def _scene_keys(old_scene: dict, scenes_root: Path | None) -> tuple[dict, list[dict]]:
    """This suite's scene keys (layout / placement seeds parsed from the id when a
    version-1 file lacks them) and the movable objects' start poses from the spec."""
    scene = dict(old_scene)
    parts = scene["scene_id"].split("_")
    if "layout_seed" not in scene:
        ok = len(parts) == 3 and parts[1].isdigit() and parts[2][1:].isdigit()
        scene["layout_seed"] = int(parts[1]) if ok else 0
        scene["placement_seed"] = int(parts[2][1:]) if ok else 0
    if scene.get("room_type") not in af.ROOM_DIGIT:
        scene["room_type"] = "kitchen"
    return scene, _spec_objects(scene, scenes_root)


def _spec_objects(scene: dict, scenes_root: Path | None) -> list[dict]:
    from ecl_sim.splits import SCENES_DIR, find_scene, load_scene
    try:
        find_scene(scene["scene_id"], scenes_root or SCENES_DIR)
        spec = load_scene(scene["scene_id"], scenes_root or SCENES_DIR)
    except (FileNotFoundError, OSError, ValueError):  # ValueError: SpecError
        return []
    if ds.sha256_bytes(spec.to_json().encode()) != scene.get("spec_sha256"):
        return []
    return [{"id": o.id, "x": o.pose.x, "y": o.pose.y, "z": o.pose.z, "yaw": o.pose.yaw}
            for o in spec.objects]


def convert_trajectory(traj_dir: Path, entry: dict, new_split: Path,
                       scenes_root: Path | None = None) -> tuple[Path, dict]:
    """Write one version-1 trajectory as version 2 into ``new_split`` (a temporary
    folder, for :func:`ecl_sim.dataset.commit_trajectory`); returns ``(tmp, entry)``."""
    from ecl_sim.demonstration import trajectory_path
    old, poses = _read_old(traj_dir, entry)
    fmt = old.get("rgb_format", "png")
    n = len(old["plan"]["low_actions"])  # Stop included: frames 0..n-1 are kept
    _check_stop_frame(traj_dir, entry, n, fmt)
    shape = (old["image_size"]["height"], old["image_size"]["width"])
    lows = _convert_lows(old["plan"]["low_actions"][:-1], shape)
    scene, objects = _scene_keys(old["scene"], scenes_root)
    seed = int(old["seed"])
    ann = old["turk_annotations"]["anns"][0]
    program = [h["planner_action"] for h in old["plan"]["high_pddl"][:-1]]
    path = trajectory_path(old["task"], scene, seed)
    traj = af.traj_data(task_id=path.split("/")[1], task=old["task"],
                        scene=af.scene_block(scene, seed, objects), program=program,
                        low_actions=lows, task_desc=ann["task_desc"],
                        high_descs=ann["high_descs"])
    meta = {k: v for k, v in old.items() if k not in _OLD_KEYS and k not in _REBUILT}
    meta.update(format_version=ds.FORMAT_VERSION, frames=n, image_size=old["image_size"],
                rgb_format=fmt, expert_steps=n,
                stop={"success": bool(poses["success"][-1]), "error": poses["error"][-1]},
                frame_files={k: v.replace("000000000", "%09d")
                             for k, v in ds.frame_names(0, fmt).items()},
                converted_from={"format_version": OLD_VERSION, "task_id": old["task_id"]})
    new_poses = dict(poses, pose=poses["pose"][:n], odometry=poses["odometry"][:n],
                     success=poses["success"][:n - 1], error=poses["error"][:n - 1])
    w = ds.TrajectoryWriter(new_split, path, fmt)
    try:
        for i in range(n):
            w.add_frame_files({k: (traj_dir / rel).read_bytes()
                               for k, rel in old_frame_names(i, fmt).items()})
        new_entry = w.finish(traj, meta, new_poses)
    except BaseException:
        w.abort()
        raise
    for k in ("episode", "attempt", "seed", "scene_id", "room_type", "task_type",
              "goal_conditions"):
        if k in entry:
            new_entry[k] = entry[k]
    new_entry["expert_steps"] = n
    return w.tmp, new_entry


# --------------------------------------------------------------------------------------
# A dataset
# --------------------------------------------------------------------------------------

def _carry_settings(old_split: Path, new_split: Path) -> None:
    src = old_split / "generation.json"
    if not src.exists() or (new_split / "generation.json").exists():
        return
    settings = json.loads(src.read_text())
    settings["format_version"] = ds.FORMAT_VERSION
    tmp = new_split / f"{ds.TMP_PREFIX}generation-{os.getpid()}"
    tmp.write_text(json.dumps(settings, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, new_split / "generation.json")


def convert_split(old_split: Path, new_split: Path, scenes_root: Path | None = None) -> dict:
    """Convert every trajectory of one split; ``{"converted", "skipped", "failed"}``."""
    converted, skipped, failed = 0, 0, []
    with ds.SplitLock(new_split):
        entries = ds.prepare_split(new_split)["entries"]
        done = {e.get("converted_from") for e in entries.values()}
        for tid, entry in ds.read_manifest(old_split).items():
            if tid in done:
                skipped += 1
                continue
            try:
                tmp, new_entry = convert_trajectory(old_split / tid, entry, new_split,
                                                    scenes_root)
                new_entry["converted_from"] = tid
                ds.commit_trajectory(tmp, new_entry)
                converted += 1
            except (ConversionError, ds.DatasetError, FileExistsError, KeyError) as e:
                failed.append({"task_id": tid, "error": f"{type(e).__name__}: {e}"})
        _carry_settings(old_split, new_split)
    return {"converted": converted, "skipped": skipped, "failed": failed}


def convert(old_root: str | Path, new_root: str | Path,
            scenes_root: str | Path | None = None) -> dict:
    """Convert a version-1 dataset root to version 2 at ``new_root`` (another folder);
    ``{"splits": {split: {"converted", "skipped", "failed"}}, "card": ...}``."""
    old_root, new_root = Path(old_root), Path(new_root)
    if old_root.resolve() == new_root.resolve():
        raise ValueError(f"convert: NEW ({new_root}) must differ from OLD ({old_root})")
    splits = sorted(p for p in old_root.iterdir() if (p / ds.MANIFEST).exists()) \
        if old_root.is_dir() else []
    if not splits:
        raise ValueError(f"{old_root}: no split with a {ds.MANIFEST} (not a dataset root)")
    out = {}
    for old_split in splits:
        out[old_split.name] = convert_split(old_split, new_root / old_split.name,
                                            Path(scenes_root) if scenes_root else None)
    card = ds.write_dataset_card(new_root)
    return {"old": str(old_root), "new": str(new_root), "format_version": ds.FORMAT_VERSION,
            "splits": out, "trajectories": card["trajectories"]}
