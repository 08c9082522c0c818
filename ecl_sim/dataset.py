"""The on-disk demonstration format: ALFRED-style trajectories, frames, manifests.

Layout of a dataset root::

    <root>/dataset_card.json, DATASET_CARD.md     counts by split, task type, room type
    <root>/<split>/manifest.jsonl                 one line per *completed* trajectory
    <root>/<split>/<task_id>/traj_data.json       ALFRED's schema + ECL-Sim extras
    <root>/<split>/<task_id>/poses.json           per-frame pose/odometry, per-step success
    <root>/<split>/<task_id>/frames/rgb_00000.png     RGB (8-bit PNG, lossless)
    <root>/<split>/<task_id>/frames/depth_00000.png   depth, millimetres, 16-bit PNG
    <root>/<split>/<task_id>/frames/instance_00000.png instance ids, 16-bit PNG

Frames: frame ``i`` is the observation after the first ``i`` low-level actions, so frame
0 is the initial view, frame ``i < T`` is the input to action ``i`` and frame ``T`` (T =
number of actions) follows the final ``Stop``: ``frames = T + 1``. Depth is stored as
``round(depth_m * 1000)`` (uint16, so anything up to 65.535 m; the camera's far plane is
12 m): exact to 0.5 mm, which is below what the renderer resolves. RGB is PNG by default
because self-supervised depth needs faithful pixels; ``rgb_format="jpg"`` (quality 95)
exists for size-bound uses (``ecl bench generate`` measures both).

Writing is atomic: :func:`write_trajectory` fills ``<split>/.tmp-<task_id>-<pid>``,
hashing every file as it is written, and :func:`commit_trajectory` renames the folder into
place and then appends its manifest line (flush + fsync). A trajectory is *complete* only
once its manifest line exists; :func:`prepare_split` (run by generation on start) deletes
``.tmp-*`` leftovers, trajectory folders without a manifest line, and a torn last
manifest line, so an interrupted run resumes cleanly.

Reading: :func:`load_trajectory` (checks sha256s against the manifest and raises
:class:`DatasetError` naming the file at fault), :func:`iter_trajectories`,
:func:`load_frame`.

Interaction masks are run-length encoded (:func:`encode_mask` / :func:`decode_mask`).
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

FORMAT_VERSION = 1
MANIFEST = "manifest.jsonl"
TRAJ_JSON = "traj_data.json"
POSES_JSON = "poses.json"
FRAMES_DIR = "frames"
CARD_JSON = "dataset_card.json"
CARD_MD = "DATASET_CARD.md"
TMP_PREFIX = ".tmp-"
RGB_FORMATS = ("png", "jpg")
JPEG_QUALITY = 95
PNG_COMPRESSION = 6  # zlib level: 10 % smaller than 3 for +0.7 ms; 9 saves 3 % more at 8x the time
DEPTH_SCALE = 1000.0  # stored units per metre (millimetres)
MAX_INSTANCE = 65535


class DatasetError(RuntimeError):
    """A trajectory on disk is malformed, incomplete or corrupted; the message names the file."""

    def __init__(self, path: str | Path, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = str(path)
        self.problem = problem


# --------------------------------------------------------------------------------------
# Run-length encoded masks
# --------------------------------------------------------------------------------------

def encode_mask(mask: np.ndarray) -> list[int]:
    """``[start, length, start, length, ...]`` of the True runs of a flattened [H, W] mask.

    Row-major order (``mask.reshape(-1)``), starts ascending, runs maximal. An empty
    mask encodes to ``[]``. Exact: ``decode_mask(encode_mask(m), m.shape) == m``.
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
    out = np.empty(2 * len(starts), dtype=np.int64)
    out[0::2], out[1::2] = starts, ends - starts
    return out.tolist()


def decode_mask(rle: list[int] | None, shape: tuple[int, int]) -> np.ndarray:
    """Inverse of :func:`encode_mask`; raises ValueError on a malformed encoding."""
    h, w = (int(s) for s in shape)
    flat = np.zeros(h * w, dtype=bool)
    if rle is None:
        return flat.reshape(h, w)
    if len(rle) % 2:
        raise ValueError(f"mask rle: expected [start, length] pairs, got {len(rle)} numbers")
    pos = 0
    for k in range(0, len(rle), 2):
        start, length = int(rle[k]), int(rle[k + 1])
        if start < pos or length <= 0 or start + length > h * w:
            raise ValueError(f"mask rle: bad run {k // 2} (start {start}, length {length}) "
                             f"for a {h}x{w} mask")
        flat[start:start + length] = True
        pos = start + length
    return flat.reshape(h, w)


# --------------------------------------------------------------------------------------
# Frame codecs
# --------------------------------------------------------------------------------------

def frame_names(i: int, rgb_format: str = "png") -> dict[str, str]:
    """Relative paths of frame ``i``'s three files."""
    return {"rgb": f"{FRAMES_DIR}/rgb_{i:05d}.{rgb_format}",
            "depth": f"{FRAMES_DIR}/depth_{i:05d}.png",
            "instance": f"{FRAMES_DIR}/instance_{i:05d}.png"}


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

class TrajectoryWriter:
    """Writes one trajectory into a temporary folder, hashing every file it writes.

    Use :func:`write_trajectory` for the common case. Files are written with their
    sha256 recorded in ``self.files``; nothing is visible under the final name until
    :func:`commit_trajectory` renames the folder.
    """

    def __init__(self, split_dir: str | Path, task_id: str, rgb_format: str = "png"):
        if rgb_format not in RGB_FORMATS:
            raise ValueError(f"rgb_format: expected one of {RGB_FORMATS}, got {rgb_format!r}")
        if not task_id or "/" in task_id or task_id.startswith("."):
            raise ValueError(f"task_id: not usable as a folder name: {task_id!r}")
        self.split_dir = Path(split_dir)
        self.task_id = task_id
        self.rgb_format = rgb_format
        self.tmp = self.split_dir / f"{TMP_PREFIX}{task_id}-{os.getpid()}"
        self.files: dict[str, str] = {}
        self.bytes = 0
        self.frame_bytes = 0
        self.frames = 0
        self.split_dir.mkdir(parents=True, exist_ok=True)
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        (self.tmp / FRAMES_DIR).mkdir(parents=True)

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

    def finish(self, traj_data: dict, poses: dict) -> dict:
        """Write the JSON files, fsync everything; returns the manifest entry."""
        if traj_data.get("frames") != self.frames:
            raise ValueError(f"traj_data.frames = {traj_data.get('frames')} but "
                             f"{self.frames} frames were written")
        self._write(POSES_JSON, _dump_json(poses))
        self._write(TRAJ_JSON, _dump_json(traj_data))
        for rel in self.files:
            fd = os.open(self.tmp / rel, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        _fsync_dir(self.tmp / FRAMES_DIR)
        _fsync_dir(self.tmp)
        return {"task_id": self.task_id, "files": dict(sorted(self.files.items())),
                "bytes": self.bytes, "frame_bytes": self.frame_bytes, "frames": self.frames}

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)


def write_trajectory(split_dir: str | Path, traj_data: dict, frames, poses: dict,
                     rgb_format: str = "png") -> tuple[Path, dict]:
    """Write a whole trajectory into a temporary folder (not yet visible).

    ``frames`` iterates ``(rgb, depth, instance)``. Returns ``(tmp_dir, entry)`` for
    :func:`commit_trajectory`. If anything raises, the temporary folder is removed.
    """
    w = TrajectoryWriter(split_dir, traj_data["task_id"], rgb_format)
    try:
        for rgb, depth, instance in frames:
            w.add_frame(rgb, depth, instance)
        entry = w.finish(traj_data, poses)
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
    """Rename the temporary folder into place, then append the manifest line."""
    tmp_dir = Path(tmp_dir)
    split_dir = tmp_dir.parent
    final = split_dir / entry["task_id"]
    if final.exists():
        raise FileExistsError(f"{final}: a trajectory with this task id already exists")
    os.rename(tmp_dir, final)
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
    deletes trajectory folders (those holding ``traj_data.json`` or ``frames/``) that
    have no manifest line (a crash between the rename and the append: such a trajectory
    was never complete); other folders are left alone and listed as ``ignored``. Returns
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
    ignored = []
    for child in sorted(split_dir.iterdir()):
        if child.is_dir() and not child.name.startswith(".") and child.name not in entries:
            if (child / TRAJ_JSON).exists() or (child / FRAMES_DIR).is_dir():
                shutil.rmtree(child)
                removed_orphans.append(child.name)
            else:  # not ours: leave it alone
                ignored.append(child.name)
    return {"removed_tmp": removed_tmp, "removed_orphans": removed_orphans,
            "manifest_repaired": repaired, "ignored": ignored, "entries": entries}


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
    split_dir = traj_dir.parent
    mpath = split_dir / MANIFEST
    if not mpath.exists():
        raise DatasetError(mpath, "missing manifest (cannot verify checksums)")
    entries = read_manifest(split_dir)
    if traj_dir.name not in entries:
        raise DatasetError(traj_dir, f"not listed in {mpath} (incomplete trajectory)")
    return entries[traj_dir.name]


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


def _check_traj_data(path: Path, data: Any) -> dict:
    if not isinstance(data, dict):
        raise DatasetError(path, "expected a JSON object")
    for key in ("task_id", "task_type", "pddl_params", "scene", "plan", "images",
                "turk_annotations", "frames", "image_size"):
        if key not in data:
            raise DatasetError(path, f"missing key {key!r}")
    if len(data["images"]) != data["frames"]:
        raise DatasetError(path, f"images lists {len(data['images'])} frames but "
                                 f"frames = {data['frames']}")
    return data


def load_trajectory(traj_dir: str | Path, verify: bool = True, entry: dict | None = None) -> dict:
    """``traj_data.json`` plus ``"poses"`` (poses.json) and ``"dir"``.

    With ``verify`` every file is checked against the split's manifest and every frame
    listed in ``images`` must exist. Raises :class:`DatasetError` naming the file.
    ``entry`` (the manifest entry, when the caller already read the manifest) saves
    re-reading it.
    """
    traj_dir = Path(traj_dir)
    if not traj_dir.is_dir():
        raise DatasetError(traj_dir, "no such trajectory folder")
    entry = verify_trajectory(traj_dir, entry) if verify else None
    tpath = traj_dir / TRAJ_JSON
    data = _check_traj_data(tpath, _read_json(tpath))
    poses = _read_json(traj_dir / POSES_JSON)
    if not isinstance(poses, dict) or len(poses.get("pose", [])) != data["frames"]:
        raise DatasetError(traj_dir / POSES_JSON,
                           f"expected {data['frames']} poses, got "
                           f"{len(poses.get('pose', [])) if isinstance(poses, dict) else '?'}")
    fmt = data.get("rgb_format", "png")
    if verify:
        listed = set(entry["files"])
        for i in range(data["frames"]):
            for rel in frame_names(i, fmt).values():
                if rel not in listed or not (traj_dir / rel).is_file():
                    raise DatasetError(traj_dir / rel, "missing frame")
    data["poses"] = poses
    data["dir"] = str(traj_dir)
    return data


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
    return [split_dir / tid for tid in read_manifest(split_dir)]


def iter_trajectories(root: str | Path, split: str, verify: bool = True) -> Iterator[dict]:
    """Yield :func:`load_trajectory` of every completed trajectory of a split."""
    split_dir = Path(root) / split
    for tid, entry in read_manifest(split_dir).items():
        yield load_trajectory(split_dir / tid, verify=verify, entry=entry)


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
    return {"format_version": FORMAT_VERSION, "splits": splits,
            "trajectories": sum(s["trajectories"] for s in splits.values()),
            "by_task_type": dict(sorted(total.items()))}


def write_dataset_card(root: str | Path, extra: dict | None = None) -> dict:
    """Write ``dataset_card.json`` and ``DATASET_CARD.md`` (atomically); returns the card."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    card = dataset_card(root)
    if extra:
        card.update(extra)
    md = ["# ECL-Sim demonstration dataset", "",
          "Scripted-expert demonstrations in ALFRED's `traj_data.json` schema "
          "(see `ecl_sim/dataset.py` for the format).", "",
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
    for name, text in ((CARD_JSON, json.dumps(card, indent=1, sort_keys=True) + "\n"),
                       (CARD_MD, "\n".join(md) + "\n")):
        tmp = root / f"{TMP_PREFIX}{name}-{os.getpid()}"
        tmp.write_text(text)
        os.replace(tmp, root / name)
    return card
