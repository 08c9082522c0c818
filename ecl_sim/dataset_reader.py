"""Reading trajectories back, verified: sha256s against the manifest, the format
version (a version-1 trajectory is refused with the command that converts it), the
shape of ``ecl_meta.json`` and ``traj_data.json``; frames one at a time."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ecl_sim.dataset_format import (CONVERT_HINT, DEPTH_SCALE, DatasetError,
                                    FORMAT_VERSION, MANIFEST, META_JSON, POSES_JSON,
                                    TRAJ_JSON, _read_json, decode_rgb, decode_u16,
                                    frame_names, sha256_file)
from ecl_sim.dataset_split import read_manifest


# --------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------

def _manifest_entry(traj_dir: Path) -> dict:
    split_dir = traj_dir.parent.parent
    mpath = split_dir / MANIFEST
    if not mpath.exists():
        raise DatasetError(mpath, "missing manifest (cannot verify checksums)")
    entries = read_manifest(split_dir)
    entry = entries.get(traj_dir.name)
    if entry is None or entry.get("path") != f"{traj_dir.parent.name}/{traj_dir.name}":
        raise DatasetError(traj_dir, f"not listed in {mpath} (incomplete trajectory)")
    return entry


def verify_trajectory(traj_dir: str | Path, entry: dict | None = None) -> dict:
    """Check every file of a trajectory against its manifest sha256; returns the entry."""
    traj_dir = Path(traj_dir)
    entry = entry or _manifest_entry(traj_dir)
    for rel, digest in entry["files"].items():
        path = traj_dir / rel
        if not path.is_file():
            raise DatasetError(path, "missing file (listed in the manifest)")
        actual = sha256_file(path)
        if actual != digest:
            raise DatasetError(path, f"checksum mismatch (sha256 {actual[:12]}..., "
                                     f"manifest says {digest[:12]}...)")
    return entry


def _refuse_old_format(traj_dir: Path) -> None:
    """A version-1 trajectory (``<split>/<task_id>/`` with ``frames/``) gets an error that
    names the conversion."""
    if (traj_dir / META_JSON).exists():
        return
    old = traj_dir / TRAJ_JSON
    if (traj_dir / "frames").is_dir() or old.exists():
        version = None
        try:
            version = json.loads(old.read_text()).get("format_version")
        except (OSError, ValueError, AttributeError):
            pass
        if version != FORMAT_VERSION:
            raise DatasetError(traj_dir, f"dataset format version {version or 1}, this reader "
                                         f"reads version {FORMAT_VERSION}: {CONVERT_HINT}")


def _check_meta(path: Path, meta: Any) -> dict:
    if not isinstance(meta, dict):
        raise DatasetError(path, "expected a JSON object")
    if meta.get("format_version") != FORMAT_VERSION:
        raise DatasetError(path, f"format_version {meta.get('format_version')!r}, this reader "
                                 f"reads version {FORMAT_VERSION}: {CONVERT_HINT}")
    for key in ("frames", "image_size", "rgb_format"):
        if key not in meta:
            raise DatasetError(path, f"missing key {key!r}")
    return meta


def _check_traj_data(path: Path, data: Any, frames: int) -> dict:
    if not isinstance(data, dict):
        raise DatasetError(path, "expected a JSON object")
    for key in ("task_id", "task_type", "pddl_params", "scene", "plan", "images",
                "turk_annotations"):
        if key not in data:
            raise DatasetError(path, f"missing key {key!r}")
    if len(data["images"]) > frames:
        raise DatasetError(path, f"images lists {len(data['images'])} frames but "
                                 f"{frames} were written")
    return data


def load_trajectory(traj_dir: str | Path, verify: bool = True, entry: dict | None = None) -> dict:
    """``traj_data.json`` with ``ecl_meta.json``'s keys merged in, plus ``"poses"``
    (poses.json) and ``"dir"``.

    With ``verify`` every file is checked against the split's manifest and every frame
    must exist. Raises :class:`DatasetError` naming the file. ``entry`` (the manifest
    entry, when the caller already read the manifest) saves re-reading it.
    """
    traj_dir = Path(traj_dir)
    if not traj_dir.is_dir():
        raise DatasetError(traj_dir, "no such trajectory folder")
    _refuse_old_format(traj_dir)
    entry = verify_trajectory(traj_dir, entry) if verify else None
    mpath = traj_dir / META_JSON
    meta = _check_meta(mpath, _read_json(mpath))
    tpath = traj_dir / TRAJ_JSON
    data = _check_traj_data(tpath, _read_json(tpath), meta["frames"])
    clash = set(meta) & set(data)
    if clash:
        raise DatasetError(mpath, f"keys {sorted(clash)} shadow traj_data.json's")
    poses = _read_json(traj_dir / POSES_JSON)
    if not isinstance(poses, dict) or len(poses.get("pose", [])) != meta["frames"]:
        raise DatasetError(traj_dir / POSES_JSON,
                           f"expected {meta['frames']} poses, got "
                           f"{len(poses.get('pose', [])) if isinstance(poses, dict) else '?'}")
    if verify:
        listed = set(entry["files"])
        for i in range(meta["frames"]):
            for rel in frame_names(i, meta["rgb_format"]).values():
                if rel not in listed or not (traj_dir / rel).is_file():
                    raise DatasetError(traj_dir / rel, "missing frame")
    data.update(meta)
    data["poses"] = poses
    data["dir"] = str(traj_dir)
    return data


def frame_high_idx(traj: dict) -> np.ndarray:
    """int64 [frames]: the subgoal each frame belongs to (``images[i].high_idx`` for the
    frames that are inputs of an action; the final frame gets the terminal NoOp's)."""
    high = [int(im["high_idx"]) for im in traj["images"]]
    return np.array(high + [len(traj["plan"]["high_pddl"]) - 1], np.int64)


def load_frame(traj_dir: str | Path, i: int, rgb_format: str | None = None) -> dict:
    """Frame ``i``: ``{"rgb": [H,W,3] uint8, "depth": [H,W] float32 m, "instance": [H,W] int32}``."""
    traj_dir = Path(traj_dir)
    if rgb_format is None:
        rgb_format = "jpg" if (traj_dir / frame_names(i, "jpg")["rgb"]).exists() else "png"
    names = frame_names(i, rgb_format)
    raw = {}
    for key, rel in names.items():
        path = traj_dir / rel
        try:
            raw[key] = (path, path.read_bytes())
        except FileNotFoundError:
            raise DatasetError(path, "missing frame") from None
    rgb = decode_rgb(*raw["rgb"])
    depth = decode_u16(*raw["depth"]).astype(np.float32) / np.float32(DEPTH_SCALE)
    inst = decode_u16(*raw["instance"]).astype(np.int32)
    return {"rgb": rgb, "depth": depth, "instance": inst}


def load_frame_raw(traj_dir: str | Path, i: int, rgb_format: str = "png") -> dict:
    """Frame ``i`` as stored: rgb uint8, depth uint16 millimetres, instance uint16."""
    traj_dir = Path(traj_dir)
    names = frame_names(i, rgb_format)
    out = {}
    for key, rel in names.items():
        path = traj_dir / rel
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise DatasetError(path, "missing frame") from None
        out[key] = decode_rgb(path, data) if key == "rgb" else decode_u16(path, data)
    return out


def trajectory_dirs(root: str | Path, split: str) -> list[Path]:
    """Completed trajectories of a split (manifest order)."""
    split_dir = Path(root) / split
    return [split_dir / e.get("path", tid) for tid, e in read_manifest(split_dir).items()]


def iter_trajectories(root: str | Path, split: str, verify: bool = True) -> Iterator[dict]:
    """Yield :func:`load_trajectory` of every completed trajectory of a split."""
    split_dir = Path(root) / split
    for tid, entry in read_manifest(split_dir).items():
        yield load_trajectory(split_dir / entry.get("path", tid), verify=verify, entry=entry)
