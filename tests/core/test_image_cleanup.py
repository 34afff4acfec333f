"""Small-region merging and thin-strand removal on hand-made grids."""

from __future__ import annotations

import numpy as np
from skimage.measure import label

from octoprint_impression.core.colorplan.model import NO_PAINT
from octoprint_impression.core.image.cleanup import merge_small_regions, remove_strands, thin_cells


def _regions(cells: np.ndarray):
    lab = label(cells.astype(int) + 1, background=0, connectivity=1)
    return lab, np.bincount(lab.ravel())


def test_speck_takes_the_colour_around_it():
    cells = np.zeros((30, 30), int)
    cells[10:13, 10:13] = 1
    out, merged = merge_small_regions(cells, 25)
    assert merged == 1
    assert (out == 0).all()


def test_small_region_joins_the_neighbour_with_the_longest_border():
    cells = np.zeros((20, 20), int)
    cells[:, 10:] = 2
    cells[5:8, 8:12] = 1  # 2 columns in mix 0, 2 in mix 2 ...
    cells[5:8, 12] = 1  # ... and one more in mix 2: longer border with 2
    out, merged = merge_small_regions(cells, 25)
    assert merged == 1
    assert (out[5:8, 8:13] == 2).all()


def test_no_region_below_the_minimum_survives_unless_isolated():
    rng = np.random.default_rng(7)
    for _ in range(5):
        coarse = rng.integers(0, 4, (12, 12))
        cells = np.kron(coarse, np.ones((3, 3), int))  # 3×3 blocks: many small regions
        cells[rng.random(cells.shape) < 0.05] = NO_PAINT
        out, merged = merge_small_regions(cells, 20)
        assert merged > 0
        assert ((out == NO_PAINT) == (cells == NO_PAINT)).all()  # no paint stays no paint
        lab, area = _regions(out)
        for region in range(1, lab.max() + 1):
            if area[region] >= 20:
                continue
            mask = lab == region
            grown = np.zeros_like(mask)
            grown[1:] |= mask[:-1]
            grown[:-1] |= mask[1:]
            grown[:, 1:] |= mask[:, :-1]
            grown[:, :-1] |= mask[:, 1:]
            border = grown & ~mask
            assert (out[border] == NO_PAINT).all(), (
                "a small region with painted neighbours survived"
            )


def test_island_in_transparency_stays():
    cells = np.full((20, 20), NO_PAINT)
    cells[5:8, 5:8] = 3
    out, merged = merge_small_regions(cells, 25)
    assert merged == 0 and (out == cells).all()


def test_thin_strand_is_merged_into_its_neighbours():
    cells = np.zeros((20, 20), int)
    cells[:, 10:] = 1
    cells[3:17, 5] = 2  # a one-cell-wide line of mix 2 inside mix 0
    out, excluded = remove_strands(cells)
    assert not (out == 2).any()
    assert not excluded.any()
    assert not thin_cells(out).any()
    assert (out[:, 12:] == 1).all()


def test_lone_thin_line_in_transparency_is_excluded():
    cells = np.full((10, 10), NO_PAINT)
    cells[2:8, 4] = 0
    cells[2:6, 7:9] = 1  # two cells wide: printable
    out, excluded = remove_strands(cells)
    assert excluded[2:8, 4].all() and excluded.sum() == 6
    assert (out[2:8, 4] == NO_PAINT).all()
    assert (out[2:6, 7:9] == 1).all()


def test_diagonal_staircase_is_not_a_strand():
    rows, cols = np.indices((12, 12))
    cells = (cols > rows).astype(int)
    thin = thin_cells(cells)
    assert not thin[2:-2].any()  # only the two sharp tips of the triangles are thin
