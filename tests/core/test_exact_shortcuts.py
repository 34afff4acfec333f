"""Shortcuts the plan takes for speed give the long way's values to the bit.

A last-bit difference in a colour or a distance can flip a choice between two
mixes, so each shortcut is checked against the computation it replaces.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import sparse

from octoprint_impression.core import color
from octoprint_impression.core.image.mapping import distance
from octoprint_impression.core.image.segment import superpixels_from_labels
from octoprint_impression.core.image.smooth import border_contrast, border_matrix


def test_8bit_srgb_to_lab_is_the_float_conversion_of_the_same_codes() -> None:
    rng = np.random.default_rng(3)
    every_level = np.repeat(np.arange(256)[:, None], 3, axis=1)
    for codes in (every_level, rng.integers(0, 256, (5000, 3)), rng.integers(0, 256, (7, 9, 3))):
        assert np.array_equal(color.srgb8_to_lab(codes), color.srgb_to_lab(codes / 255.0))


@pytest.mark.parametrize("weight", [0.0, 1.5])
def test_border_contrast_computes_each_border_once_and_gives_both_directions(
    weight: float,
) -> None:
    rng = np.random.default_rng(4)
    labels = rng.integers(0, 40, (30, 30))
    labels[:3] = -1  # off the paint
    w = border_matrix(labels, 40).tocoo()
    colours = np.c_[rng.uniform(0, 100, 40), rng.normal(0, 40, (40, 2))]
    expected = distance(colours[w.row], colours[w.col], weight)
    assert np.array_equal(border_contrast(w, colours, weight), expected)


def test_border_contrast_of_a_one_way_matrix_is_still_every_entry() -> None:
    colours = np.random.default_rng(5).normal(50, 20, (5, 3))
    w = sparse.coo_matrix((np.ones(3), ([0, 1, 3], [1, 2, 0])), shape=(5, 5))
    assert np.array_equal(
        border_contrast(w, colours, 1.5), distance(colours[w.row], colours[w.col], 1.5)
    )
    empty = sparse.coo_matrix((5, 5))
    assert border_contrast(empty, colours, 1.5).shape == (0,)


def test_superpixel_means_of_an_opaque_grid_are_those_through_the_mask() -> None:
    rng = np.random.default_rng(6)
    raw = rng.integers(0, 50, (40, 60))
    lab = np.c_[rng.uniform(0, 100, 2400), rng.normal(0, 30, (2400, 2))].reshape(40, 60, 3)
    opaque = superpixels_from_labels(raw, lab, np.ones((40, 60), bool))
    # The same cells, with a column of transparency beside them that holds nothing.
    wide_raw = np.c_[raw, np.full((40, 1), -1)]
    wide_lab = np.concatenate([lab, np.zeros((40, 1, 3))], axis=1)
    wide_paint = np.c_[np.ones((40, 60), bool), np.zeros((40, 1), bool)]
    masked = superpixels_from_labels(wide_raw, wide_lab, wide_paint)
    assert np.array_equal(opaque.sizes, masked.sizes)
    assert np.array_equal(opaque.mean_lab, masked.mean_lab)
