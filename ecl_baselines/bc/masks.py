"""The pointer's two ends: a demonstration's interaction mask -> the grid cells it
covers (the training target), and a chosen cell -> a pixel mask of the full frame.

The mask is computed from RGB alone, class-agnostically: the colour region (flood fill
within a fixed colour tolerance of the seed pixel) around a seed in the chosen cell, kept
within a window around the seed when it spills over a large surface. The seed is the
cell's typical pixel (nearest its median colour; a cell is one pixel of the policy's
input, a few pixels of the frame). No ground-truth instance mask is used at inference.
"""

from __future__ import annotations

import cv2
import numpy as np

TARGET_COVER = 0.75  # a cell this covered by the mask is a right answer for the pointer
COLOUR_TOLERANCE = 12  # per channel, 0-255, around the seed pixel's colour
MAX_FRACTION = 0.2  # a region above this share of the frame is cut to the window
WINDOW_FRACTION = 0.12  # the window's half side, share of the frame's longer side
MIN_PIXELS = 4  # below this the region is replaced by the seed's cell


def cell_coverage(mask: np.ndarray, grid: int) -> np.ndarray:
    """float32 [grid, grid]: the share of each cell that ``mask`` [H, W] covers."""
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise ValueError(f"mask: expected [H, W], got shape {mask.shape}")
    return cv2.resize(mask.astype(np.float32), (grid, grid), interpolation=cv2.INTER_AREA)


def target_cells(coverage: np.ndarray) -> np.ndarray:
    """bool [grid, grid]: cells at least TARGET_COVER covered (the best-covered ones if
    none is); all False for an empty mask."""
    cov = np.asarray(coverage, np.float32)
    cells = cov >= TARGET_COVER
    if not cells.any() and cov.max() > 0:
        cells = cov >= cov.max()
    return cells


def cell_bounds(cell: int, grid: int, height: int, width: int) -> tuple[int, int, int, int]:
    """(row0, row1, col0, col1), ends exclusive and at least one pixel past the start."""
    r, c = divmod(int(cell), grid)
    r0, c0 = int(r * height / grid), int(c * width / grid)
    return (r0, max(r0 + 1, int((r + 1) * height / grid)),
            c0, max(c0 + 1, int((c + 1) * width / grid)))


def typical_pixel(rgb: np.ndarray, cell: int, grid: int) -> tuple[int, int]:
    """(row, col) of the cell's pixel nearest in colour to the cell's median colour
    (its majority), the one nearest the centre among near-equals."""
    h, w = rgb.shape[:2]
    r0, r1, c0, c1 = cell_bounds(cell, grid, h, w)
    patch = rgb[r0:r1, c0:c1].astype(np.int16)
    colour = np.abs(patch - np.median(patch.reshape(-1, 3), 0)).max(-1)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    cr, cc = (r0 + r1 - 1) / 2, (c0 + c1 - 1) / 2
    score = colour + 0.5 * np.hypot(rows - cr, cols - cc)
    k = int(score.argmin())
    return r0 + k // (c1 - c0), c0 + k % (c1 - c0)


def region_mask(rgb: np.ndarray, seed: tuple[int, int],
                tolerance: int = COLOUR_TOLERANCE) -> np.ndarray:
    """bool [H, W]: the 4-connected region of pixels within ``tolerance`` of the seed's
    colour, cut to a window around the seed if it covers more than MAX_FRACTION."""
    rgb = np.ascontiguousarray(rgb)
    h, w = rgb.shape[:2]
    r, c = seed
    flood = np.zeros((h + 2, w + 2), np.uint8)
    flags = 4 | cv2.FLOODFILL_FIXED_RANGE | cv2.FLOODFILL_MASK_ONLY | (1 << 8)
    tol = (tolerance,) * 3
    cv2.floodFill(rgb.copy(), flood, (int(c), int(r)), (0, 0, 0), tol, tol, flags)
    mask = flood[1:-1, 1:-1].astype(bool)
    if mask.sum() > MAX_FRACTION * h * w:
        half = max(2, int(WINDOW_FRACTION * max(h, w)))
        window = np.zeros_like(mask)
        window[max(0, r - half):r + half + 1, max(0, c - half):c + half + 1] = True
        mask &= window
    return mask


def cell_mask(rgb: np.ndarray, cell: int, grid: int,
              support: np.ndarray | None = None) -> np.ndarray:
    """bool [H, W]: the pixel mask for flat cell index ``cell`` of a ``grid`` x ``grid``
    pointer over the frame ``rgb``: the colour region at the cell's typical pixel
    (:func:`typical_pixel`), cut to the ``support`` cells (bool [grid, grid], those the
    pointer rates) when that leaves MIN_PIXELS, plus the cell itself when the region is
    smaller than MIN_PIXELS."""
    rgb = np.asarray(rgb)
    mask = region_mask(rgb, typical_pixel(rgb, cell, grid))
    if support is not None:  # keep the part of the region the pointer also rates
        h, w = rgb.shape[:2]
        kept = mask & cv2.resize(np.asarray(support, np.uint8), (w, h),
                                 interpolation=cv2.INTER_NEAREST).astype(bool)
        if kept.sum() >= MIN_PIXELS:
            mask = kept
    if mask.sum() < MIN_PIXELS:
        r0, r1, c0, c1 = cell_bounds(cell, grid, *rgb.shape[:2])
        mask[r0:r1, c0:c1] = True
    return mask
