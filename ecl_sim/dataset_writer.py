"""Writing one trajectory atomically: :class:`TrajectoryWriter` fills a temporary
folder, hashing every file, and :func:`commit_trajectory` renames it into place and
then appends its manifest line (see :mod:`ecl_sim.dataset`)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

from ecl_sim.dataset_format import (DEPTH_DIR, FORMAT_VERSION, INSTANCE_DIR, MANIFEST,
                                    META_JSON, POSES_JSON, RGB_DIR, RGB_FORMATS,
                                    TMP_PREFIX, TRAJ_JSON, _dump_json, _fsync_dir,
                                    encode_rgb, encode_u16, frame_names, quantize_depth,
                                    sha256_bytes)
from ecl_sim.dataset_split import read_manifest


# --------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------

FRAME_DIRS = (RGB_DIR, DEPTH_DIR, INSTANCE_DIR)


def _check_rel_path(path: str) -> tuple[str, str]:
    parts = path.split("/") if isinstance(path, str) else []
    if len(parts) != 2 or any(not p or p.startswith(".") or p in ("..",) for p in parts):
        raise ValueError(f"trajectory path: expected '<task folder>/<trial>', got {path!r}")
    return parts[0], parts[1]


class TrajectoryWriter:
    """Writes one trajectory into a temporary folder, hashing every file it writes.

    ``path`` is ``"<task folder>/<trial>"`` (see the module docstring). Files are written
    with their sha256 recorded in ``self.files``; nothing is visible under the final name
    until :func:`commit_trajectory` renames the folder.
    """

    def __init__(self, split_dir: str | Path, path: str, rgb_format: str = "png"):
        if rgb_format not in RGB_FORMATS:
            raise ValueError(f"rgb_format: expected one of {RGB_FORMATS}, got {rgb_format!r}")
        self.task_folder, self.task_id = _check_rel_path(path)
        self.path = path
        self.split_dir = Path(split_dir)
        self.rgb_format = rgb_format
        self.tmp = self.split_dir / f"{TMP_PREFIX}{self.task_id}-{os.getpid()}"
        self.files: dict[str, str] = {}
        self.bytes = 0
        self.frame_bytes = 0
        self.frames = 0
        self.split_dir.mkdir(parents=True, exist_ok=True)
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        for d in FRAME_DIRS:
            (self.tmp / d).mkdir(parents=True)

    def _write(self, rel: str, data: bytes) -> None:
        path = self.tmp / rel
        with open(path, "wb") as fh:
            fh.write(data)
        self.files[rel] = sha256_bytes(data)
        self.bytes += len(data)

    def add_frame(self, rgb: np.ndarray, depth: np.ndarray, instance: np.ndarray) -> int:
        """Append frame ``self.frames``; returns its index."""
        i = self.frames
        names = frame_names(i, self.rgb_format)
        before = self.bytes
        self._write(names["rgb"], encode_rgb(rgb, self.rgb_format))
        self._write(names["depth"], encode_u16(quantize_depth(depth)))
        self._write(names["instance"], encode_u16(np.asarray(instance)))
        self.frame_bytes += self.bytes - before
        self.frames += 1
        return i

    def add_frame_files(self, files: dict[str, bytes]) -> int:
        """Append frame ``self.frames`` from already-encoded bytes (``{"rgb", "depth",
        "instance"}``, as stored); for conversions."""
        i = self.frames
        names = frame_names(i, self.rgb_format)
        before = self.bytes
        for key in ("rgb", "depth", "instance"):
            self._write(names[key], files[key])
        self.frame_bytes += self.bytes - before
        self.frames += 1
        return i

    def finish(self, traj_data: dict, meta: dict, poses: dict) -> dict:
        """Write the JSON files, fsync everything; returns the manifest entry."""
        if meta.get("frames") != self.frames:
            raise ValueError(f"ecl_meta.frames = {meta.get('frames')} but "
                             f"{self.frames} frames were written")
        if traj_data.get("task_id") != self.task_id:
            raise ValueError(f"traj_data.task_id = {traj_data.get('task_id')!r} but the "
                             f"trial folder is {self.task_id!r}")
        self._write(POSES_JSON, _dump_json(poses))
        self._write(META_JSON, _dump_json(meta))
        self._write(TRAJ_JSON, _dump_json(traj_data))
        for rel in self.files:
            fd = os.open(self.tmp / rel, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        for d in FRAME_DIRS:
            _fsync_dir(self.tmp / d)
        _fsync_dir(self.tmp)
        return {"task_id": self.task_id, "path": self.path,
                "files": dict(sorted(self.files.items())),
                "bytes": self.bytes, "frame_bytes": self.frame_bytes, "frames": self.frames}

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)


ALFRED_KEYS = ("images", "pddl_params", "plan", "scene", "task_id", "task_type",
               "turk_annotations")


def write_trajectory(split_dir: str | Path, traj_data: dict, frames, poses: dict,
                     rgb_format: str = "png", path: str | None = None) -> tuple[Path, dict]:
    """Write a whole trajectory into a temporary folder (not yet visible).

    ``traj_data`` is one dict: ALFRED's keys go to ``traj_data.json``, every other key
    (``image_size``, ``instance_table``, ...) to ``ecl_meta.json`` (with
    ``format_version``, ``frames`` and ``rgb_format`` filled in). ``frames`` iterates
    ``(rgb, depth, instance)``; ``path`` defaults to ``<task_type>/<task_id>``. Returns
    ``(tmp_dir, entry)`` for :func:`commit_trajectory`. If anything raises, the temporary
    folder is removed.
    """
    path = path or f"{traj_data.get('task_type') or 'task'}/{traj_data['task_id']}"
    w = TrajectoryWriter(split_dir, path, rgb_format)
    try:
        for rgb, depth, instance in frames:
            w.add_frame(rgb, depth, instance)
        alfred = {k: v for k, v in traj_data.items() if k in ALFRED_KEYS}
        meta = {k: v for k, v in traj_data.items() if k not in ALFRED_KEYS}
        meta.update(format_version=FORMAT_VERSION, frames=w.frames, rgb_format=rgb_format)
        entry = w.finish(alfred, meta, poses)
    except BaseException:
        w.abort()
        raise
    return w.tmp, entry


def append_manifest(split_dir: str | Path, entry: dict) -> None:
    """Append one manifest line, flushed and fsynced."""
    path = Path(split_dir) / MANIFEST
    line = json.dumps(entry, sort_keys=True, separators=(",", ":")) + "\n"
    with open(path, "a") as fh:
        try:
            import fcntl
            fcntl.flock(fh, fcntl.LOCK_EX)
        except (ImportError, OSError):
            pass
        fh.write(line)
        fh.flush()
        os.fsync(fh.fileno())


def commit_trajectory(tmp_dir: str | Path, entry: dict) -> Path:
    """Rename the temporary folder to ``<split>/<task>/<trial>``, then append the
    manifest line."""
    tmp_dir = Path(tmp_dir)
    split_dir = tmp_dir.parent
    task_folder, trial = _check_rel_path(entry["path"])
    if trial in read_manifest(split_dir):
        raise FileExistsError(f"{split_dir}: a trajectory with task id {trial} already exists")
    final = split_dir / task_folder / trial
    if final.exists():
        raise FileExistsError(f"{final}: a trajectory with this task id already exists")
    final.parent.mkdir(exist_ok=True)
    os.rename(tmp_dir, final)
    _fsync_dir(final.parent)
    _fsync_dir(split_dir)
    append_manifest(split_dir, entry)
    return final
