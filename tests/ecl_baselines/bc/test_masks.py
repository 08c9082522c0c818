"""The pointer's ends: demonstration masks -> target cells, and a cell -> a pixel mask
from RGB alone (the colour region around the cell's typical pixel)."""

from __future__ import annotations

import numpy as np
import pytest

from ecl_baselines.bc.masks import (MAX_FRACTION, cell_coverage, cell_mask, region_mask,
                                    target_cells, typical_pixel)


def _scene() -> np.ndarray:
    """A grey 40x40 frame with a red 10x10 square and a 1x2 blue sliver."""
    rgb = np.full((40, 40, 3), 128, np.uint8)
    rgb[5:15, 20:30] = (200, 30, 30)
    rgb[30, 5:7] = (20, 20, 220)
    return rgb


def test_target_cells_are_the_well_covered_ones():
    mask = np.zeros((40, 40), bool)
    mask[5:15, 20:30] = True
    cov = cell_coverage(mask, 8)  # cells of 5x5 pixels
    assert cov.shape == (8, 8) and cov[1, 4] == 1.0 and cov[0, 0] == 0.0
    assert target_cells(cov).sum() == 4  # rows 1-2, cols 4-5 fully covered


def test_a_tiny_mask_still_has_a_target_cell_and_an_empty_one_none():
    mask = np.zeros((40, 40), bool)
    mask[30, 5:7] = True
    cells = target_cells(cell_coverage(mask, 8))
    assert cells.sum() >= 1 and cells[6, 1]
    assert not target_cells(cell_coverage(np.zeros((40, 40), bool), 8)).any()


def test_cell_mask_is_the_colour_region_at_full_resolution():
    rgb = _scene()
    want = np.zeros((40, 40), bool)
    want[5:15, 20:30] = True
    for cell in (1 * 8 + 4, 2 * 8 + 5):  # any cell inside the square
        assert np.array_equal(cell_mask(rgb, cell, 8), want)


def test_the_typical_pixel_of_a_mixed_cell_is_its_majority_colour():
    rgb = _scene()
    rgb[10:15, 25:27] = (128, 128, 128)  # the cell (2, 5) is now 3/5 red, 2/5 grey
    r, c = typical_pixel(rgb, 2 * 8 + 5, 8)
    assert tuple(rgb[r, c]) == (200, 30, 30)


def test_a_region_spilling_over_a_surface_is_cut_to_a_window():
    rgb = _scene()
    mask = region_mask(rgb, (35, 35))  # the grey background
    assert mask[35, 35] and mask.sum() < MAX_FRACTION * 40 * 40 + 1
    assert not mask[10, 25]  # never into the red square


@pytest.mark.parametrize("shape", [(40, 40), (64, 48)])
def test_masks_have_the_frame_shape(shape):
    rgb = np.random.default_rng(0).integers(0, 255, (*shape, 3), dtype=np.uint8)
    mask = cell_mask(rgb, 5, 8)
    assert mask.shape == shape and mask.dtype == bool and mask.any()


def test_the_pointers_support_cuts_a_region_that_bleeds_onto_a_neighbour():
    rgb = np.full((40, 40, 3), 128, np.uint8)
    rgb[10:20, 10:30] = (240, 240, 240)  # a white bar on a white basin: one colour region
    support = np.zeros((8, 8), bool)
    support[2:4, 2:4] = True  # the pointer rates only the left 10x10 part
    whole = cell_mask(rgb, 2 * 8 + 2, 8)
    cut = cell_mask(rgb, 2 * 8 + 2, 8, support)
    assert whole[10:20, 10:30].all()
    assert cut[10:20, 10:20].all() and not cut[:, 20:].any()
    assert np.array_equal(cell_mask(rgb, 2 * 8 + 2, 8, np.zeros((8, 8), bool)), whole)
