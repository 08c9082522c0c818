"""The on-disk demonstration format (version 2): ALFRED's layout and ``traj_data.json``.

Layout of a dataset root::

    <root>/dataset_card.json, DATASET_CARD.md    counts by split, task type, room type; format version
    <root>/splits.json                           ALFRED's splits file: {split: [{"repeat_idx", "task"}]}
    <root>/<split>/manifest.jsonl                one line per *completed* trajectory
    <root>/<split>/<task>/<trial>/traj_data.json ALFRED's schema exactly (ecl_sim.alfred_format)
    <root>/<split>/<task>/<trial>/raw_images/000000000.png   RGB (8-bit PNG, lossless)
    <root>/<split>/<task>/<trial>/ecl_meta.json   this suite's extras (below)
    <root>/<split>/<task>/<trial>/poses.json      per-frame pose / odometry, per-action success
    <root>/<split>/<task>/<trial>/ecl_depth/000000000.png     depth, millimetres, 16-bit PNG
    <root>/<split>/<task>/<trial>/ecl_instance/000000000.png  instance ids, 16-bit PNG

``<task>`` is ALFRED's ``{task_type}-{object}-{mrecep}-{parent}-{scene_num}`` and
``<trial>`` the ``task_id`` (``trial_<scene_id>_s<seed>``), so ALFRED's
``os.path.join(data, split, task, 'traj_data.json')`` with ``splits.json``'s ``task``
and E.T.'s ``glob('*/*/*/traj_data.json')`` find every trajectory. The ``ecl_*`` names
and ``poses.json`` are this suite's own: neither loader looks at them.

Frames: frame ``i`` is the observation after the first ``i`` low-level actions. With
``T`` low actions (ALFRED's convention: the final ``Stop`` is not one of them; the
expert did stop, and the frame after it equals frame ``T``) there are ``T + 1`` frames:
``images`` lists frames ``0 .. T-1`` (the input of each action) and frame ``T``, the
final view, is the file numbered one past the last listed, as E.T. reads it. Depth is
stored as ``round(depth_m * 1000)`` (uint16, so anything up to 65.535 m; the camera's
far plane is 12 m): exact to 0.5 mm, below what the renderer resolves. RGB is PNG by
default because self-supervised depth needs faithful pixels; ``rgb_format="jpg"``
(quality 95) writes ``.jpg`` files while ``images`` keeps ALFRED's ``.png`` names
(E.T.'s reader falls back to ``.jpg`` files of the same names).

``ecl_meta.json`` holds: ``format_version``, ``split``, ``episode``, ``attempt``,
``seed``, ``task`` (this suite's task dict), ``expert_steps`` (actions including the
final Stop, the expert's path length), ``stop`` (the Stop's success), ``goal_conditions``,
``frames``, ``image_size``, ``rgb_format``, ``depth_scale``, ``frame_files``,
``renderer``, the start / final world-state sha256s, ``final_state`` and
``instance_table`` (instance id -> [object id, class]; privileged, for evaluation and
oracles). :func:`load_trajectory` returns ``traj_data.json`` with these keys merged in,
plus ``"poses"`` and ``"dir"``.

Writing is atomic: :class:`TrajectoryWriter` fills ``<split>/.tmp-<trial>-<pid>``,
hashing every file as it is written, and :func:`commit_trajectory` renames the folder to
``<split>/<task>/<trial>`` and then appends its manifest line (flush + fsync). A
trajectory is *complete* only once its manifest line exists; :func:`prepare_split` (run
by generation on start) deletes ``.tmp-*`` leftovers, trial folders without a manifest
line, and a torn last manifest line, so an interrupted run resumes cleanly.

Reading: :func:`load_trajectory` (checks sha256s against the manifest and raises
:class:`DatasetError` naming the file at fault; a version-1 trajectory is refused with
the command that converts it), :func:`iter_trajectories`, :func:`load_frame`.

Interaction masks are ALFRED's run-length pairs at the frame's own size
(:func:`encode_mask` / :func:`decode_mask`).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections import Counter
from pathlib import Path
from typing import Any, Iterator

import cv2
import numpy as np

FORMAT_VERSION = 2
MANIFEST = "manifest.jsonl"
TRAJ_JSON = "traj_data.json"
META_JSON = "ecl_meta.json"
POSES_JSON = "poses.json"
RGB_DIR = "raw_images"  # ALFRED's folder of a trial's frames
DEPTH_DIR = "ecl_depth"
INSTANCE_DIR = "ecl_instance"
SPLITS_JSON = "splits.json"
CARD_JSON = "dataset_card.json"
CARD_MD = "DATASET_CARD.md"
TMP_PREFIX = ".tmp-"
RGB_FORMATS = ("png", "jpg")
JPEG_QUALITY = 95
PNG_COMPRESSION = 6  # zlib level: 10 % smaller than 3 for +0.7 ms; 9 saves 3 % more at 8x the time
DEPTH_SCALE = 1000.0  # stored units per metre (millimetres)
MAX_INSTANCE = 65535
CONVERT_HINT = "convert it with `ecl dataset convert OLD_ROOT NEW_ROOT`"


class DatasetError(RuntimeError):
    """A trajectory on disk is malformed, incomplete or corrupted; the message names the file."""

    def __init__(self, path: str | Path, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = str(path)
        self.problem = problem


# --------------------------------------------------------------------------------------
# Run-length encoded masks
# --------------------------------------------------------------------------------------

def encode_mask(mask: np.ndarray) -> list[list[int]]:
    """ALFRED's ``[[start, length], ...]`` of the True runs of a flattened [H, W] mask.

    Row-major order (``mask.reshape(-1)``: pixel (r, c) is index ``r * W + c``), starts
    ascending, runs maximal, as ALFRED's ``compress_mask``. An empty mask encodes to
    ``[]``. Exact: ``decode_mask(encode_mask(m), m.shape) == m``.
    """
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f"mask: expected a [H, W] array, got shape {m.shape}")
    flat = m.reshape(-1).astype(bool)
    if not flat.any():
        return []
    padded = np.concatenate(([False], flat, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    starts, ends = edges[0::2], edges[1::2]
    return np.stack([starts, ends - starts], axis=1).astype(np.int64).tolist()


def decode_mask(rle: list | None, shape: tuple[int, int]) -> np.ndarray:
    """Inverse of :func:`encode_mask` (``None``: an empty mask); raises ValueError on a
    malformed encoding."""
    h, w = (int(s) for s in shape)
    flat = np.zeros(h * w, dtype=bool)
    if rle is None:
        return flat.reshape(h, w)
    pos = 0
    for k, run in enumerate(rle):
        if not isinstance(run, (list, tuple)) or len(run) != 2:
            raise ValueError(f"mask rle: run {k} is {run!r}; expected [start, length] pairs")
        start, length = int(run[0]), int(run[1])
        if start < pos or length <= 0 or start + length > h * w:
            raise ValueError(f"mask rle: bad run {k} (start {start}, length {length}) "
                             f"for a {h}x{w} mask")
        flat[start:start + length] = True
        pos = start + length
    return flat.reshape(h, w)


# --------------------------------------------------------------------------------------
# Frame codecs
# --------------------------------------------------------------------------------------

def frame_names(i: int, rgb_format: str = "png") -> dict[str, str]:
    """Relative paths of frame ``i``'s three files."""
    stem = f"{int(i):09d}"
    return {"rgb": f"{RGB_DIR}/{stem}.{rgb_format}",
            "depth": f"{DEPTH_DIR}/{stem}.png",
            "instance": f"{INSTANCE_DIR}/{stem}.png"}


def quantize_depth(depth_m: np.ndarray) -> np.ndarray:
    """Metres (float) -> millimetres (uint16), as stored."""
    d = np.nan_to_num(np.asarray(depth_m, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(np.rint(d * DEPTH_SCALE), 0, 65535).astype(np.uint16)


def encode_rgb(rgb: np.ndarray, fmt: str = "png") -> bytes:
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb: expected [H, W, 3] uint8, got {rgb.shape} {rgb.dtype}")
    bgr = np.ascontiguousarray(rgb[:, :, ::-1])
    if fmt == "png":
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])
    elif fmt == "jpg":
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    else:
        raise ValueError(f"rgb_format: expected one of {RGB_FORMATS}, got {fmt!r}")
    if not ok:
        raise RuntimeError("cv2 could not encode an RGB frame")
    return buf.tobytes()


def encode_u16(img: np.ndarray) -> bytes:
    img = np.asarray(img)
    if img.ndim != 2:
        raise ValueError(f"expected a [H, W] image, got shape {img.shape}")
    if img.dtype != np.uint16:
        if img.size and (img.min() < 0 or img.max() > MAX_INSTANCE):
            raise ValueError(f"values outside uint16 range [{img.min()}, {img.max()}]")
        img = img.astype(np.uint16)
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])
    if not ok:
        raise RuntimeError("cv2 could not encode a 16-bit frame")
    return buf.tobytes()


def _decode(path: Path, data: bytes, flags: int) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    if img is None:
        raise DatasetError(path, "not a decodable image (truncated or corrupted)")
    return img


def decode_rgb(path: Path, data: bytes) -> np.ndarray:
    img = _decode(path, data, cv2.IMREAD_COLOR)
    return np.ascontiguousarray(img[:, :, ::-1])


def decode_u16(path: Path, data: bytes) -> np.ndarray:
    img = _decode(path, data, cv2.IMREAD_UNCHANGED)
    if img.dtype != np.uint16 or img.ndim != 2:
        raise DatasetError(path, f"expected a 16-bit single-channel PNG, got {img.dtype} "
                                 f"with shape {img.shape}")
    return img


# --------------------------------------------------------------------------------------
# Hashing and JSON helpers
# --------------------------------------------------------------------------------------

def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def canonical_json(obj: Any) -> str:
    """Deterministic JSON (sorted keys, compact) for hashing states."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def state_hash(state: dict) -> str:
    return sha256_bytes(canonical_json(state).encode())


def _dump_json(obj: Any) -> bytes:
    return (json.dumps(obj, indent=1) + "\n").encode()


def _read_json(path: Path) -> Any:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DatasetError(path, "missing file") from None
    except OSError as e:
        raise DatasetError(path, f"unreadable ({e})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise DatasetError(path, f"not valid JSON (truncated or corrupted: {e})") from None


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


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


# --------------------------------------------------------------------------------------
# Manifests
# --------------------------------------------------------------------------------------

def read_manifest(split_dir: str | Path, strict: bool = False) -> dict[str, dict]:
    """``{task_id: entry}`` of a split (later lines win). A torn last line (an append
    cut short by a crash) is ignored; ``strict`` raises on it instead. A malformed line
    elsewhere raises :class:`DatasetError`."""
    path = Path(split_dir) / MANIFEST
    if not path.exists():
        return {}
    text = path.read_text()
    lines = text.split("\n")
    out: dict[str, dict] = {}
    for n, line in enumerate(lines):
        if not line.strip():
            continue
        last = n == len(lines) - 1  # no trailing newline: the append was cut short
        try:
            entry = json.loads(line)
            if not isinstance(entry, dict) or not isinstance(entry.get("task_id"), str) \
                    or not isinstance(entry.get("files"), dict):
                raise ValueError("not a manifest entry")
        except ValueError as e:
            if last and not strict:
                continue
            raise DatasetError(path, f"line {n + 1}: malformed manifest entry ({e})") from None
        if last and not strict:
            continue  # complete JSON but no newline: treat as torn as well
        out[entry["task_id"]] = entry
    return out


def prepare_split(split_dir: str | Path) -> dict:
    """Make a split folder consistent before (re)generating into it.

    Deletes ``.tmp-*`` leftovers, rewrites the manifest without a torn last line, and
    deletes trial folders (``<task>/<trial>`` holding ``traj_data.json``,
    ``ecl_meta.json`` or ``raw_images/``) that have no manifest line (a crash between the
    rename and the append: such a trajectory was never complete), and task folders left
    empty; other folders are left alone and listed as ``ignored``. Returns
    what it did and the manifest ``{task_id: entry}``. Hold a :class:`SplitLock`.
    """
    split_dir = Path(split_dir)
    split_dir.mkdir(parents=True, exist_ok=True)
    removed_tmp, removed_orphans, repaired = [], [], False
    for child in sorted(split_dir.iterdir()):
        if child.name.startswith(TMP_PREFIX):
            shutil.rmtree(child, ignore_errors=True)
            removed_tmp.append(child.name)
    path = split_dir / MANIFEST
    entries = read_manifest(split_dir)
    if path.exists():
        expected = "".join(json.dumps(e, sort_keys=True, separators=(",", ":")) + "\n"
                           for e in entries.values())
        if path.read_text() != expected:
            tmp = split_dir / f"{TMP_PREFIX}manifest-{os.getpid()}"
            tmp.write_text(expected)
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, path)
            _fsync_dir(split_dir)
            repaired = True
    listed = {e.get("path", tid) for tid, e in entries.items()}
    ignored = []
    for child in sorted(split_dir.iterdir()):
        if not child.is_dir() or child.name.startswith("."):
            continue
        if not _is_task_folder(child):  # not ours (or a version-1 folder): leave it alone
            ignored.append(child.name)
            continue
        for trial in sorted(child.iterdir()):
            rel = f"{child.name}/{trial.name}"
            if rel not in listed:
                shutil.rmtree(trial)
                removed_orphans.append(rel)
        if not any(child.iterdir()):
            child.rmdir()
    return {"removed_tmp": removed_tmp, "removed_orphans": removed_orphans,
            "manifest_repaired": repaired, "ignored": ignored, "entries": entries}


def _is_trial_folder(path: Path) -> bool:
    return path.is_dir() and ((path / TRAJ_JSON).exists() or (path / META_JSON).exists()
                              or (path / RGB_DIR).is_dir())


def _is_task_folder(path: Path) -> bool:
    """A folder of trial folders (or an emptied one left by a crash: ``task-...-N`` with
    nothing else in it)."""
    children = list(path.iterdir())
    return all(_is_trial_folder(c) for c in children) if children else "-" in path.name


class SplitLock:
    """An exclusive ``flock`` on ``<split>/.lock`` for one writer at a time. The kernel
    drops it when the holder dies, so a ``kill -9`` never leaves a stale lock."""

    def __init__(self, split_dir: str | Path):
        self.path = Path(split_dir) / ".lock"
        self._fh = None

    def __enter__(self):
        import fcntl
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.close()
            raise RuntimeError(f"{self.path.parent}: another generation is writing this split "
                               f"(lock {self.path} is held)") from None
        self._fh = fh
        return self

    def __exit__(self, *exc):
        if self._fh is not None:
            self._fh.close()
            self._fh = None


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


# --------------------------------------------------------------------------------------
# Dataset card
# --------------------------------------------------------------------------------------

def dataset_card(root: str | Path) -> dict:
    """Counts by split, task type and room type, from the manifests alone."""
    root = Path(root)
    splits = {}
    for split_dir in sorted(p for p in root.iterdir() if (p / MANIFEST).exists()) \
            if root.exists() else []:
        entries = read_manifest(split_dir).values()
        frames = sum(int(e.get("frames", 0)) for e in entries)
        frame_bytes = sum(int(e.get("frame_bytes", 0)) for e in entries)
        splits[split_dir.name] = {
            "trajectories": len(entries),
            "frames": frames,
            "bytes": sum(int(e.get("bytes", 0)) for e in entries),
            "bytes_per_frame": round(frame_bytes / frames, 1) if frames else None,
            "by_task_type": dict(sorted(Counter(e.get("task_type") for e in entries).items())),
            "by_room_type": dict(sorted(Counter(e.get("room_type") for e in entries).items())),
            "scenes": len({e.get("scene_id") for e in entries}),
        }
    total = Counter()
    for s in splits.values():
        total.update(s["by_task_type"])
    return {"format_version": FORMAT_VERSION, "format": "alfred-traj_data", "splits": splits,
            "trajectories": sum(s["trajectories"] for s in splits.values()),
            "by_task_type": dict(sorted(total.items()))}


def alfred_splits(root: str | Path) -> dict:
    """ALFRED's splits file of a root: ``{split: [{"repeat_idx": 0, "task":
    "<task>/<trial>"}, ...]}`` (one annotation per trajectory), in episode order (so the
    file does not depend on which worker finished first)."""
    root = Path(root)
    out = {}
    for split_dir in sorted(p for p in root.iterdir() if (p / MANIFEST).exists()) \
            if root.exists() else []:
        entries = sorted(read_manifest(split_dir).items(),
                         key=lambda kv: (kv[1].get("episode", float("inf")),
                                         kv[1].get("path", kv[0])))
        out[split_dir.name] = [{"repeat_idx": 0, "task": e.get("path", tid)}
                               for tid, e in entries]
    return out


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.parent / f"{TMP_PREFIX}{path.name}-{os.getpid()}"
    tmp.write_text(text)
    os.replace(tmp, path)


def write_dataset_card(root: str | Path, extra: dict | None = None) -> dict:
    """Write ``dataset_card.json``, ``DATASET_CARD.md`` and ALFRED's ``splits.json``
    (atomically); returns the card."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    card = dataset_card(root)
    if extra:
        card.update(extra)
    md = ["# ECL-Sim demonstration dataset", "",
          f"Format version {card['format_version']}: scripted-expert demonstrations in "
          "ALFRED's layout (`<split>/<task>/<trial>/traj_data.json`, frames in "
          "`raw_images/000000000.png`, `splits.json` at the root) and ALFRED's "
          "`traj_data.json` schema, which ALFRED's and the Episodic Transformer's loaders "
          "read. Where this world has no THOR equivalent (`objectId`, `scene_num`, "
          "`floor_plan`, `init_action` / `object_poses` axes, `assignment_id`, `votes`, "
          "`planner_action`), the field's meaning here is given in "
          "`ecl_sim/alfred_format.py`. Depth (`ecl_depth/`, millimetres), instance ids "
          "(`ecl_instance/`), poses (`poses.json`) and this suite's metadata "
          "(`ecl_meta.json`) lie beside them; `ecl_sim/dataset.py` describes them. "
          "Masks are run-length pairs at the frame's size "
          "(ALFRED's decoder assumes 300 x 300, the default).", "",
          f"Trajectories: {card['trajectories']}", "",
          "| split | trajectories | frames | bytes/frame | scenes |",
          "|---|---|---|---|---|"]
    for name, s in card["splits"].items():
        md.append(f"| {name} | {s['trajectories']} | {s['frames']} | "
                  f"{s['bytes_per_frame']} | {s['scenes']} |")
    for key, title in (("by_task_type", "task type"), ("by_room_type", "room type")):
        md += ["", f"## By {title}", "", "| split | " + title + " | trajectories |", "|---|---|---|"]
        for name, s in card["splits"].items():
            md += [f"| {name} | {k} | {v} |" for k, v in s[key].items()]
    _write_atomic(root / SPLITS_JSON, json.dumps(alfred_splits(root), indent=1) + "\n")
    _write_atomic(root / CARD_JSON, json.dumps(card, indent=1, sort_keys=True) + "\n")
    _write_atomic(root / CARD_MD, "\n".join(md) + "\n")
    return card
