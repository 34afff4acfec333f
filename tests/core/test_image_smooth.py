"""Smoothing of the superpixels' mixes (colour error against border length)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter
from skimage.measure import label

from octoprint_impression.core.colorplan.planner import make_color_plan
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.errors import ConfigError
from octoprint_impression.core.image.io import LoadedImage
from octoprint_impression.core.image.smooth import border_matrix, smooth_assignment


def _blocks(n_rows: int, n_cols: int, size: int = 4) -> np.ndarray:
    """Square superpixels of ``size`` cells a side, numbered in raster order."""
    r, c = np.mgrid[: n_rows * size, : n_cols * size]
    return (r // size) * n_cols + (c // size)


def test_border_matrix_counts_shared_cell_edges():
    labels = _blocks(2, 2)  # four 4x4 blocks
    labels[3, 0] = -1  # off the paint: no border there
    w = border_matrix(labels, 4).toarray()
    assert (w == w.T).all()
    assert w[0, 1] == 4 and w[0, 2] == 3 and w[0, 3] == 0  # the cut corner lost one edge


def test_speckle_between_two_near_equal_mixes_becomes_one_region_and_a_star_stays():
    rng = np.random.default_rng(0)
    labels = _blocks(10, 10)
    n = 100
    # Greys halfway between two mixes (L* 40 and 50), each superpixel a little
    # either side: the nearest mix alone paints a checker of specks.
    target = np.zeros((n, 3))
    target[:, 0] = 45 + rng.uniform(-2, 2, n)
    star = 55
    target[star, 0] = 95  # a bright star: only the light mix renders it
    mixes = np.array([[40.0, 0, 0], [50.0, 0, 0], [95.0, 0, 0]])
    nearest = np.argmin(np.abs(target[:, None, 0] - mixes[None, :, 0]), axis=1)
    sizes = np.full(n, 16)
    out = smooth_assignment(labels, sizes, target, mixes, nearest, 25.0, seed=1)
    regions = label(out[labels] + 1, connectivity=1)
    assert label(nearest[labels] + 1, connectivity=1).max() > 10
    sizes_cells = np.bincount(regions.ravel())[1:]
    # A few grey regions and the star (one superpixel): no lone grey superpixel.
    assert len(sizes_cells) <= 4, sizes_cells
    assert sorted(sizes_cells)[1] >= 4 * 16, sizes_cells
    assert out[star] == 2
    # Colour error grows by a few ΔE at most where the specks gave way.
    err = lambda a: np.abs(target[:, 0] - mixes[a, 0])  # noqa: E731
    assert err(out)[np.arange(n) != star].mean() <= err(nearest).mean() + 5
    # Deterministic for a seed; no border cost changes nothing.
    assert (smooth_assignment(labels, sizes, target, mixes, nearest, 25.0, seed=1) == out).all()
    assert (smooth_assignment(labels, sizes, target, mixes, nearest, 0.0) == nearest).all()


def _sky_and_dunes() -> tuple[np.ndarray, list[tuple[int, int]]]:
    """A night sky with bright stars over dunes: a soft gradient with blotchy noise (60 mm).

    The noise is blurred to about a superpixel's size, so the superpixels'
    means wander across the boundaries between mixes, as in sand or foliage.
    """
    rng = np.random.default_rng(5)
    rows, cols = 200, 300
    yy, xx = np.mgrid[:rows, :cols]
    img = np.zeros((rows, cols, 3), np.float32)
    img[:100] = (0.06, 0.07, 0.15)
    stars = [(20, 40), (50, 120), (30, 200), (70, 260), (80, 70)]
    for r, c in stars:
        img[(yy - r) ** 2 + (xx - c) ** 2 <= 16] = (1.0, 0.98, 0.9)
    t = (xx[100:] / (cols - 1.0))[..., None]
    dunes = (1 - t) * (0.80, 0.62, 0.40) + t * (0.55, 0.38, 0.22)
    noise = gaussian_filter(rng.normal(0, 1, (100, cols)), 2)
    img[100:] = np.clip(dunes + (noise * 0.06 / noise.std())[..., None], 0, 1)
    return img, stars


def _count(cells: np.ndarray) -> int:
    return int(label(cells.astype(int) + 1, background=0, connectivity=1).max())


def test_plan_loses_the_speckle_of_a_gradient_but_not_its_stars():
    img, stars = _sky_and_dunes()
    image = LoadedImage.from_array(img)
    plans = {
        cost: make_color_plan(
            image,
            settings_from_dict(
                {
                    "placement": {"width_mm": 60},
                    # the look-alike merge off, to see the smoothing alone
                    "image": {"border_cost": cost, "merge_area_mm2": 0.0},
                }
            ),
        )
        for cost in (0.0, 25.0)
    }
    before, after = plans[0.0], plans[25.0]
    assert settings_from_dict({}).image.border_cost == 25.0  # the default is the rule
    assert after.stats["superpixels_smoothed"] > 0
    dunes_before, dunes_after = _count(before.cells[100:]), _count(after.cells[100:])
    assert dunes_after <= dunes_before / 2, (dunes_before, dunes_after)
    for plan in (before, after):
        light = np.array([m.lab[0] for m in plan.mixes])[plan.cells]
        sky = np.median(light[:100])
        for r, c in stars:
            assert light[r - 1 : r + 2, c - 1 : c + 2].min() > sky + 10, (r, c)
    # Against the picture itself the plan is no worse than the speckle.
    assert after.stats["mean_delta_e00"] <= before.stats["mean_delta_e00"] + 0.3


def _distinct_plan(image: LoadedImage, **opts: float):
    return make_color_plan(
        image,
        settings_from_dict(
            {"placement": {"width_mm": 60}, "image": {"palette_mode": "distinct", **opts}}
        ),
    )


def test_distinct_mode_keeps_one_mix_per_cluster_when_smoothed():
    img, _ = _sky_and_dunes()
    image = LoadedImage.from_array(img)
    plans = [_distinct_plan(image, border_cost=cost, merge_area_mm2=0.0) for cost in (0.0, 25.0)]
    # The same mixes (one per cluster, all different), in fewer regions.
    assert [m.name for m in plans[0].mixes] == [m.name for m in plans[1].mixes]
    assert len({m.name for m in plans[1].mixes}) == len(plans[1].mixes)
    assert _count(plans[1].cells) < _count(plans[0].cells)


def test_distinct_mode_merges_look_alike_specks_into_their_cluster_and_keeps_the_stars():
    img, stars = _sky_and_dunes()
    image = LoadedImage.from_array(img)
    unmerged = _distinct_plan(image, merge_area_mm2=0.0)
    merged = _distinct_plan(image)  # the default look-alike merge
    # Judged by the clusters' own colours, not the mixes' (which "distinct"
    # chose not to be the nearest): the mixes stay one per cluster.
    assert [m.name for m in merged.mixes] == [m.name for m in unmerged.mixes]
    assert _count(merged.cells) <= _count(unmerged.cells) / 2
    light = np.array([m.lab[0] for m in merged.mixes])[merged.cells]
    sky = np.median(light[:100])
    for r, c in stars:
        assert light[r - 1 : r + 2, c - 1 : c + 2].min() > sky + 10, (r, c)


@pytest.mark.parametrize("value", [-1.0, 1001.0])
def test_border_cost_out_of_range_is_refused_by_name(value):
    with pytest.raises(ConfigError) as err:
        settings_from_dict({"image": {"border_cost": value}})
    assert err.value.field == "image.border_cost"
