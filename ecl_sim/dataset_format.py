"""The demonstration format's vocabulary (version 2; :mod:`ecl_sim.dataset` describes
the layout): file and folder names, the format version and depth scale, the error a
malformed trajectory raises, ALFRED's run-length masks, the frame codecs (PNG / JPEG
RGB, 16-bit PNG depth and instance ids), and the hashing and JSON helpers every file
goes through."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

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
