"""SLIC superpixels in bands: the same on any number of cores, as good as one pass."""

from __future__ import annotations

import numpy as np
import pytest
import skimage.data

from octoprint_impression.core import color
from octoprint_impression.core.colorplan.planner import make_color_plan
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.image import segment
from octoprint_impression.core.image.io import LoadedImage


def _lab(rows: int, cols: int) -> np.ndarray:
    rgb = skimage.data.coffee().astype(np.float32) / 255
    r = np.linspace(0, rgb.shape[0] - 1, rows).astype(int)
    c = np.linspace(0, rgb.shape[1] - 1, cols).astype(int)
    return color.srgb_to_lab(rgb[r][:, c])


def _segment(lab: np.ndarray, **kw) -> segment.Superpixels:
    paint = np.ones(lab.shape[:2], bool)
    return segment.superpixels(lab, paint, size_px=23.0, compactness=10.0, **kw)


def test_a_grid_of_many_rows_gets_the_same_superpixels_on_one_core_as_on_many(monkeypatch):
    lab = _lab(3 * segment.SLIC_BAND_ROWS + 40, 200)  # three bands: 1, 2 or 3 threads
    results = []
    for cores in (1, 2, 3):
        monkeypatch.setattr(segment.os, "cpu_count", lambda cores=cores: cores)
        results.append(_segment(lab).labels)
    for labels in results[1:]:
        assert np.array_equal(labels, results[0])


def test_a_grid_under_two_bands_is_one_slic_pass_as_before():
    lab = _lab(2 * segment.SLIC_BAND_ROWS - 1, 200)
    assert np.array_equal(_segment(lab).labels, _segment(lab, bands=False).labels)


def test_bands_number_the_superpixels_on_and_keep_their_size():
    lab = _lab(3 * segment.SLIC_BAND_ROWS, 240)
    banded, one = _segment(lab), _segment(lab, bands=False)
    labels = banded.labels
    assert labels.min() == 0 and labels.max() == banded.count - 1
    assert set(np.unique(labels)) == set(range(banded.count))
    # No superpixel lies in two bands, and the count is the one pass's within 2 %.
    for k in (1, 2):
        seam = k * segment.SLIC_BAND_ROWS
        assert not set(np.unique(labels[seam - 1])) & set(np.unique(labels[seam]))
    assert banded.count == pytest.approx(one.count, rel=0.02)


@pytest.mark.parametrize("aspect", ["3:2", "16:9"])
def test_a_photograph_planned_in_bands_is_as_faithful_as_in_one_pass(monkeypatch, aspect):
    rgb = skimage.data.coffee().astype(np.float32) / 255
    if aspect == "16:9":
        rgb = rgb[: rgb.shape[1] * 9 // 16]
    image = LoadedImage.from_array(rgb)
    # The default size: a 900 × 600 grid, two bands of rows; 16:9 is 900 × 505,
    # too short for two bands of rows: three bands of columns.
    settings = settings_from_dict({})
    banded = make_color_plan(image, settings)
    rows, cols = banded.grid
    if aspect == "3:2":
        assert rows >= 2 * segment.SLIC_BAND_ROWS
    else:
        assert rows < 2 * segment.SLIC_BAND_ROWS <= cols
    real = segment.superpixels
    monkeypatch.setattr(
        "octoprint_impression.core.colorplan.planner.superpixels",
        lambda *a, **kw: real(*a, **{**kw, "bands": False}),
    )
    one = make_color_plan(image, settings)
    assert banded.stats["mean_delta_e00"] <= one.stats["mean_delta_e00"] * 1.01
    assert len(banded.mixes) == len(one.mixes)


def test_bands_segment_only_the_painted_cells_of_a_picture_with_a_transparent_part():
    lab = _lab(2 * segment.SLIC_BAND_ROWS + 100, 120)
    paint = np.ones(lab.shape[:2], bool)
    paint[: segment.SLIC_BAND_ROWS + 50] = False  # the first band and part of the second
    paint[:, :10] = False
    banded = segment.superpixels(lab, paint, size_px=23.0, compactness=10.0)
    one = segment.superpixels(lab, paint, size_px=23.0, compactness=10.0, bands=False)
    assert (banded.labels[~paint] == -1).all() and (banded.labels[paint] >= 0).all()
    assert banded.sizes.sum() == paint.sum()
    assert banded.count == pytest.approx(one.count, rel=0.03)


def test_the_edge_split_in_each_band_cuts_as_one_split_over_the_whole_grid():
    """The split and the cut to painted parts run in the bands' threads; a
    superpixel lies in one band, so the superpixels are those of one split after."""
    from scipy import ndimage
    from skimage.measure import label as connected

    from octoprint_impression.core.image.edges import split_across_edges

    lab = _lab(2 * segment.SLIC_BAND_ROWS + 60, 180)
    paint = np.ones(lab.shape[:2], bool)
    paint[40:90, :30] = False  # a transparent part: the cut to painted parts too
    # SLIC's input as superpixels() makes it: unpainted cells take the nearest colour.
    lab32 = np.ascontiguousarray(lab, np.float32)
    span = float(lab32[paint].max() - lab32[paint].min())
    near = ndimage.distance_transform_edt(~paint, return_distances=False, return_indices=True)
    filled = lab32[near[0], near[1]]
    n_segments = round(round(paint.sum() / 23.0) * paint.size / paint.sum())
    raw = segment._slic_in_bands(filled, n_segments, 10.0, span)  # bands, nothing after
    raw = connected(np.where(paint, raw, -1), background=-1, connectivity=1) - 1
    raw, split = split_across_edges(raw, lab, min_contrast=12.0)
    assert split > 0
    after = segment.superpixels_from_labels(raw, lab, paint)
    banded = segment.superpixels(lab, paint, size_px=23.0, compactness=10.0, edge_contrast=12.0)
    assert np.array_equal(banded.labels, after.labels)
    np.testing.assert_array_equal(banded.mean_lab, after.mean_lab)


def test_a_wide_grid_too_short_for_bands_of_rows_gets_bands_of_columns(monkeypatch):
    # A 16:9 photograph fitted to the default bed is about 900 × 506 cells.
    rows, cols = 2 * segment.SLIC_BAND_ROWS - 94, 3 * segment.SLIC_BAND_ROWS
    lab = _lab(rows, cols)
    paint = np.ones((rows, cols), bool)
    paint[:60, :80] = False  # a transparent corner
    results = []
    for cores in (1, 3):
        monkeypatch.setattr(segment.os, "cpu_count", lambda cores=cores: cores)
        results.append(
            segment.superpixels(lab, paint, size_px=23.0, compactness=10.0, edge_contrast=12.0)
        )
    assert np.array_equal(results[0].labels, results[1].labels)
    banded = results[0]
    one = segment.superpixels(
        lab, paint, size_px=23.0, compactness=10.0, edge_contrast=12.0, bands=False
    )
    labels = banded.labels
    assert (labels[~paint] == -1).all() and (labels[paint] >= 0).all()
    assert set(np.unique(labels[paint])) == set(range(banded.count))
    for k in (1, 2):  # no superpixel lies in two bands of columns
        seam = k * segment.SLIC_BAND_ROWS
        assert not set(np.unique(labels[:, seam - 1])) & set(np.unique(labels[:, seam])) - {-1}
    assert banded.count == pytest.approx(one.count, rel=0.03)
