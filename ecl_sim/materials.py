"""Procedural surface materials for floors, walls and ceilings.

A material is plain data (pattern, base colour, tile size, seed). :func:`texture_file`
turns it into a PNG sized to the surface it covers, so tiles keep their metric
size on any wall, and caches it under a content-hashed name. The patterns carry
real texture (grout lines, plank seams, speckle), which self-supervised depth
learning needs: a flat colour gives the photometric loss nothing to match.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import cv2
import numpy as np

PATTERNS = ("tiles", "planks", "paint")
PX_PER_M = 96  # texture resolution; about 1 cm per texel
MAX_PX = 768

_FLOOR = {"kitchen": ("tiles", "planks"), "bathroom": ("tiles",)}
_WALL = {"kitchen": ("paint", "paint", "tiles"), "bathroom": ("tiles", "paint")}


def _color(rng, lo: int, hi: int) -> list[int]:
    return [int(v) for v in rng.integers(lo, hi, size=3)]


def sample_materials(rng: np.random.Generator, room_type: str) -> dict:
    """Floor, wall and ceiling materials for one room."""
    def mat(pattern: str, lo: int, hi: int) -> dict:
        tile = {"tiles": float(rng.choice([0.2, 0.3, 0.4, 0.5])), "planks": 0.15,
                "paint": 0.5}[pattern]
        return {"pattern": pattern, "color": _color(rng, lo, hi), "tile": tile,
                "seed": int(rng.integers(1 << 30))}

    return {
        "floor": mat(str(rng.choice(_FLOOR[room_type])), 60, 190),
        "wall": mat(str(rng.choice(_WALL[room_type])), 150, 235),
        "ceiling": mat("paint", 215, 245),
    }


def texture_image(material: dict, width_m: float, height_m: float) -> np.ndarray:
    """RGB uint8 image of ``material`` covering a ``width_m`` x ``height_m`` surface."""
    pattern = material["pattern"]
    if pattern not in PATTERNS:
        raise ValueError(f"material.pattern: expected one of {PATTERNS}, got {pattern!r}")
    scale = min(PX_PER_M, MAX_PX / max(width_m, height_m, 1e-3))
    w = max(8, int(round(width_m * scale)))
    h = max(8, int(round(height_m * scale)))
    rng = np.random.default_rng(material["seed"])
    base = np.array(material["color"], dtype=np.float32)
    img = np.empty((h, w, 3), dtype=np.float32)
    img[:] = base
    cell = max(2, int(round(material["tile"] * scale)))
    if pattern == "tiles":
        _tiles(img, rng, cell, base)
    elif pattern == "planks":
        _planks(img, rng, cell, base)
    img += rng.normal(0, 6.0, size=(h, w, 1)).astype(np.float32)  # speckle
    blobs = cv2.resize(rng.normal(0, 10.0, size=(max(2, h // 16), max(2, w // 16), 1))
                       .astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
    img += blobs[..., None] if blobs.ndim == 2 else blobs
    return np.clip(img, 0, 255).astype(np.uint8)


def _tiles(img: np.ndarray, rng, cell: int, base: np.ndarray) -> None:
    h, w, _ = img.shape
    for y in range(0, h, cell):
        for x in range(0, w, cell):
            img[y:y + cell, x:x + cell] = base * rng.uniform(0.88, 1.12)
    grout = base * 0.55
    img[::cell, :] = grout
    img[:, ::cell] = grout
    if cell > 6:
        img[1::cell, :] = grout
        img[:, 1::cell] = grout


def _planks(img: np.ndarray, rng, cell: int, base: np.ndarray) -> None:
    h, w, _ = img.shape
    length = cell * 6
    for y in range(0, h, cell):
        shift = int(rng.integers(0, length))
        for x in range(-shift, w, length):
            x0 = max(x, 0)
            img[y:y + cell, x0:x + length] = base * rng.uniform(0.8, 1.15)
            if 0 <= x < w:
                img[y:y + cell, x] = base * 0.5
    grain = rng.normal(0, 8.0, size=(h, 1, 1)).astype(np.float32)
    img += grain
    img[::cell, :] = base * 0.45


def texture_file(material: dict, width_m: float, height_m: float,
                 cache_dir: str | Path) -> Path:
    """Write (once) and return the PNG for ``material`` on a surface of that size."""
    key = json.dumps([material, round(width_m, 3), round(height_m, 3)], sort_keys=True)
    name = hashlib.sha256(key.encode()).hexdigest()[:24] + ".png"
    path = Path(cache_dir) / name
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        img = texture_image(material, width_m, height_m)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.png")
        cv2.imwrite(str(tmp), img[:, :, ::-1])
        os.replace(tmp, path)
    return path
