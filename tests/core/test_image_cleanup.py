"""Small-region merging and thin-strand removal on hand-made grids and pictures."""

from __future__ import annotations

import numpy as np
import pytest
from skimage.measure import label

from octoprint_impression.core.colorplan.model import NO_PAINT
from octoprint_impression.core.colorplan.planner import make_color_plan
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.errors import ConfigError
from octoprint_impression.core.image.cleanup import (
    RenderError,
    fold_small_mixes,
    merge_small_regions,
    remove_strands,
    thin_cells,
)
from octoprint_impression.core.image.io import LoadedImage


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


# --------------------------------------------------------------------------- merge judged by the picture


def _error_per_cell(cells: np.ndarray, table: np.ndarray) -> RenderError:
    """Every cell its own colour ``i`` (a row of ``table``: its error in each mix)."""
    index = np.arange(cells.size).reshape(cells.shape)
    return RenderError(index, table)


def test_look_alike_speck_merges_and_a_star_stays():
    # Mix 0 (sky) everywhere; a speck of mix 1 whose cells mix 0 renders nearly as
    # well (quantisation noise), a star of mix 2 that mix 0 would render badly.
    cells = np.zeros((30, 30), int)
    cells[3:9, 3:9] = 1  # 36 cells: above min_cells = 25
    cells[18:24, 18:24] = 2
    err = np.zeros((cells.size, 3))
    err[:, 0], err[:, 1], err[:, 2] = 10.0, 30.0, 60.0  # sky cells: mix 0 is best
    speck = (cells == 1).ravel()
    err[speck] = (12.0, 9.0, 60.0)  # +3 per cell in the sky's mix
    star = (cells == 2).ravel()
    err[star] = (70.0, 50.0, 5.0)  # +65 per cell in the sky's mix
    rule = {"render_error": _error_per_cell(cells, err), "merge_cells": 100}
    out, merged = merge_small_regions(cells, 25, max_mean_error=6.0, **rule)
    assert merged == 1
    assert not (out == 1).any()  # the speck went
    assert (out[18:24, 18:24] == 2).all()  # the star stayed
    # A stricter limit keeps both; without the rule only the minimum applies.
    out, merged = merge_small_regions(cells, 25, max_mean_error=2.0, **rule)
    assert merged == 0 and (out == cells).all()
    out, merged = merge_small_regions(cells, 25)
    assert merged == 0 and (out == cells).all()


def test_merge_takes_the_neighbour_that_renders_the_region_best():
    cells = np.zeros((20, 30), int)
    cells[:, 15:] = 2
    cells[8:14, 10:16] = 1  # borders mix 0 on 5 sides' worth and mix 2 on fewer cells
    err = np.full((cells.size, 3), 20.0)
    region = (cells == 1).ravel()
    err[region] = (15.0, 10.0, 11.0)  # mix 2 renders it better than mix 0
    out, merged = merge_small_regions(
        cells, 4, render_error=_error_per_cell(cells, err), merge_cells=100, max_mean_error=6.0
    )
    assert merged == 1 and (out[8:14, 10:16] == 2).all()


def test_regions_below_the_minimum_merge_whatever_they_cost():
    cells = np.zeros((20, 20), int)
    cells[5:8, 5:8] = 1  # 9 cells < 25
    err = np.zeros((cells.size, 2))
    err[(cells == 1).ravel()] = (100.0, 0.0)
    out, merged = merge_small_regions(
        cells, 25, render_error=_error_per_cell(cells, err), merge_cells=100, max_mean_error=1.0
    )
    assert merged == 1 and (out == 0).all()


def test_a_thin_stroke_too_short_for_its_travel_merges_and_a_long_one_stays():
    # Two strokes two lines (4 cells) wide of a colour far from the ground's: one
    # 10 cells long (2 mm at 0.2 mm cells), one 40 long (8 mm).  Both are above
    # the minimum area and far too costly for the merge by colour.
    cells = np.zeros((40, 60), int)
    cells[5:9, 5:15] = 1
    cells[25:29, 5:45] = 1
    err = np.zeros((cells.size, 2))
    err[(cells == 1).ravel()] = (80.0, 0.0)
    rule = {"render_error": _error_per_cell(cells, err), "merge_cells": 750}
    out, merged = merge_small_regions(cells, 25, max_mean_error=6.0, **rule)
    assert merged == 0 and (out == cells).all()  # no minimum length: both stay
    out, merged = merge_small_regions(cells, 25, max_mean_error=6.0, min_stroke_cells=25, **rule)
    assert merged == 1
    assert (out[5:9, 5:15] == 0).all()  # the short one went: a travel for a 2 mm bead
    assert (out[25:29, 5:45] == 1).all()  # the long one stayed
    # A region as short but wider than two lines is no centre line: it stays.
    cells[5:15, 5:15] = 1
    out, merged = merge_small_regions(cells, 25, max_mean_error=6.0, min_stroke_cells=25, **rule)
    assert merged == 0 and (out[5:15, 5:15] == 1).all()


def _night_and_ground() -> tuple[np.ndarray, list[tuple[int, int]]]:
    """A dark sky with six bright 3 mm² stars beside a noisy two-tone ground (60 mm wide)."""
    rng = np.random.default_rng(3)
    rows, cols = 200, 300
    img = np.zeros((rows, cols, 3), np.float32)
    img[:, :150] = (0.08, 0.08, 0.14)
    yy, xx = np.mgrid[:rows, :cols]
    stars = [(30, 30), (60, 100), (100, 50), (150, 120), (170, 20), (120, 80)]
    for r, c in stars:
        img[(yy - r) ** 2 + (xx - c) ** 2 <= 25] = (1.0, 0.97, 0.85)
    t = np.clip((xx - 150) / 150.0, 0, 1)[..., None]
    ground = (1 - t) * (0.75, 0.45, 0.25) + t * (0.55, 0.55, 0.3)
    ground += rng.normal(0, 0.03, ground.shape)
    img[:, 150:] = np.clip(ground[:, 150:], 0, 1)
    return img, stars


def _count(cells: np.ndarray) -> int:
    return int(label(cells.astype(int) + 1, background=0, connectivity=1).max())


def test_plan_merges_noise_at_a_colour_boundary_and_keeps_the_stars():
    img, stars = _night_and_ground()
    image = LoadedImage.from_array(img)
    plans = {
        area: make_color_plan(
            image,
            settings_from_dict(
                # the smoothing off, to see the merge alone
                {"placement": {"width_mm": 60}, "image": {"merge_area_mm2": area, "border_cost": 0}}
            ),
        )
        for area in (0.0, 30.0)  # 0: only the 1 mm² minimum, as before
    }
    before, after = plans[0.0], plans[30.0]
    assert settings_from_dict({}).image.merge_area_mm2 == 30.0  # the default is the rule
    ground_before, ground_after = _count(before.cells[:, 150:]), _count(after.cells[:, 150:])
    assert ground_after <= ground_before / 3, (ground_before, ground_after)
    assert _count(after.cells) < _count(before.cells)
    for plan in (before, after):
        light = np.array([m.lab[0] for m in plan.mixes])[plan.cells]
        sky = np.median(light[:, :150])
        for r, c in stars:
            assert light[r - 2 : r + 3, c - 2 : c + 3].min() > sky + 10, (r, c)
    # The merges cost the picture nothing measurable.
    assert after.stats["mean_delta_e00"] <= before.stats["mean_delta_e00"] + 0.2


def test_stars_smaller_than_the_minimum_area_stay_and_specks_on_a_cluttered_ground_go():
    # 60 mm wide on 0.2 mm cells: each star a disc of 13 cells (0.5 mm², under
    # the 1 mm² minimum) on a smooth dark sky; the same specks, as bright, on a
    # noisy ground, where they are clutter, not stars.
    img, _ = _night_and_ground()
    yy, xx = np.mgrid[: img.shape[0], : img.shape[1]]
    img[:, :150] = (0.08, 0.08, 0.14)
    stars = [(20, 20), (40, 110), (90, 60), (140, 30), (180, 120), (110, 130)]
    specks = [(30, 200), (80, 260), (150, 220), (180, 280)]
    rng = np.random.default_rng(1)
    img[:, 150:] = np.clip(
        img[:, 150:] + rng.normal(0, 0.25, (img.shape[0], 150, 1)).astype(np.float32), 0, 1
    )
    for r, c in stars + specks:
        img[(yy - r) ** 2 + (xx - c) ** 2 <= 4] = (1.0, 0.97, 0.85)
    plan = make_color_plan(
        LoadedImage.from_array(img), settings_from_dict({"placement": {"width_mm": 60}})
    )
    assert plan.grid == (200, 300)
    light = np.array([m.lab[0] for m in plan.mixes])[plan.cells]
    sky = np.median(light[:, :150])
    for r, c in stars:
        assert light[r - 1 : r + 2, c - 1 : c + 2].max() > sky + 20, (r, c)
    lab, sizes = _regions(plan.cells)
    for r, c in stars:
        assert sizes[lab[r, c]] < 25, (r, c)  # a region below the minimum area
    kept = [sizes[lab[r, c]] < 25 for r, c in specks]
    assert not any(kept), kept


@pytest.mark.parametrize(
    "field, value", [("merge_area_mm2", -1.0), ("merge_max_error", -0.5), ("merge_max_error", 101)]
)
def test_merge_settings_out_of_range_are_refused_by_name(field, value):
    with pytest.raises(ConfigError) as err:
        settings_from_dict({"image": {field: value}})
    assert err.value.field == f"image.{field}"


def test_a_mix_too_small_to_hold_its_switch_is_folded_into_its_neighbours():
    cells = np.zeros((40, 60), int)
    cells[:, 30:] = 1
    cells[10:14, 5:9] = 2  # 16 cells of mix 2 inside mix 0 ...
    cells[20:23, 40:43] = 2  # ... and 9 inside mix 1: 25 in all
    cells[30:36, 50:56] = 3  # 36 cells of mix 3
    out, folded = fold_small_mixes(cells, 30)
    assert folded == [2]
    assert (out[10:14, 5:9] == 0).all() and (out[20:23, 40:43] == 1).all()
    assert (out[30:36, 50:56] == 3).all()  # big enough: stays
    assert (out[cells != 2] == cells[cells != 2]).all()
    # A painting of tiny mixes only keeps its largest.
    out, folded = fold_small_mixes(cells[28:38, 48:58], 1000)
    assert set(np.unique(out[out >= 0])) == {1}  # 64 cells against mix 3's 36


def test_the_plan_drops_a_mix_that_would_paint_almost_nothing():
    # The paper's six on the astronaut: the plain smoothing left magenta a few
    # specks (under 4 mm²), too little to hold the switch-ahead into the
    # next mix, so the plan printed without it.  Since the smoothing and the
    # merge weigh the picture's contrast, magenta keeps regions that stand
    # out from their surround (87 mm² measured); whichever way, no mix
    # paints less than the switch needs, and a folded mix paints nothing.
    from skimage import data

    image = LoadedImage.from_array(data.astronaut()[..., :3].astype(np.float32) / 255.0)
    settings = settings_from_dict(
        {
            "placement": {"width_mm": 100},
            "image": {"palette_mode": "nearest", "intent": "colorimetric"},
        }
    )
    plan = make_color_plan(image, settings)
    areas = plan.stats["area_mm2"]
    assert min(areas.values()) >= 4.0, areas
    assert not set(plan.stats.get("mixes_folded", [])) & set(areas), areas
