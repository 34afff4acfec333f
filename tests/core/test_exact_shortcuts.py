"""Shortcuts the plan takes for speed give the long way's values to the bit.

A last-bit difference in a colour or a distance can flip a choice between two
mixes, so each shortcut is checked against the computation it replaces.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import sparse

from octoprint_impression.core import color
from octoprint_impression.core.image import cleanup
from octoprint_impression.core.image.mapping import distance, distances_from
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


@pytest.mark.parametrize("weight", [0.0, 1.5])
def test_distances_from_one_colour_in_floats_are_the_array_distances(weight: float) -> None:
    rng = np.random.default_rng(6)
    for n in (1, 3, 16):
        a = np.r_[rng.uniform(0, 100), rng.normal(0, 40, 2)]
        others = np.c_[rng.uniform(0, 100, n), rng.normal(0, 40, (n, 2))]
        floats = distances_from(a.tolist(), others.tolist(), weight)
        assert np.array_equal(floats, distance(a[None], others, weight))


def test_merge_structure_cost_in_floats_is_the_array_cost(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(7)
    n_regions, n_mixes = 30, 5
    render = cleanup.RenderError(
        index=np.zeros((1, 1), np.int64),
        error=np.zeros((1, n_mixes)),
        mix_lab=np.c_[rng.uniform(20, 90, n_mixes), rng.normal(0, 30, (n_mixes, 2))],
        lightness_weight=1.5,
        structure_weight=0.7,
    )
    area = rng.integers(1, 60, n_regions + 1).tolist()
    sums = np.c_[rng.uniform(0, 100, n_regions + 1), rng.normal(0, 40, (n_regions + 1, 2))]
    sums = np.c_[sums, rng.uniform(0, 5, n_regions + 1)] * np.asarray(area)[:, None]
    structure = cleanup._Structure(render, sums)
    mix = rng.integers(0, n_mixes, n_regions + 1).tolist()
    cases = []
    for r in range(1, n_regions + 1):
        k = int(rng.integers(1, 5))
        nbrs = rng.choice([s for s in range(1, n_regions + 1) if s != r], k, replace=False)
        cases.append(
            (r, int(rng.integers(0, n_mixes)), {int(s): int(rng.integers(1, 9)) for s in nbrs})
        )
    floats = [structure.cost(r, m, b, mix, area, texture_scale=4.0) for r, m, b in cases]
    # The cost's numpy branch (the means as arrays, one distance() call) for every region.
    monkeypatch.setattr(cleanup, "FEW_PAIRS", 0)
    arrays = [structure.cost(r, m, b, mix, area, texture_scale=4.0) for r, m, b in cases]
    assert floats == arrays
    assert any(v != 0 for v in floats)


def test_hull_chroma_is_the_nearest_exit_of_the_ray_through_every_facet() -> None:
    from scipy.spatial import ConvexHull

    from octoprint_impression.core.image.mapping import _hull_chroma

    rng = np.random.default_rng(8)
    hull = ConvexHull(np.c_[rng.uniform(20, 90, 40), rng.normal(0, 35, (40, 2))]).equations
    lightness, hue = rng.uniform(0, 100, 3000), rng.uniform(-np.pi, np.pi, 3000)
    n, o = hull[:, :3], hull[:, 3]
    start = lightness[:, None] * n[None, :, 0] + o[None, :]
    slope = np.cos(hue)[:, None] * n[None, :, 1] + np.sin(hue)[:, None] * n[None, :, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        exits = np.where(slope > 1e-12, -start / np.where(slope > 1e-12, slope, 1.0), np.inf)
    inside = (start <= 1e-9).all(axis=1)
    expected = np.where(inside, np.maximum(exits.min(axis=1), 0.0), 0.0)
    assert inside.any() and not inside.all()
    assert np.array_equal(_hull_chroma(hull, lightness, hue), expected)


def test_the_perceptual_map_rays_only_the_hues_that_reach_beyond_the_hull() -> None:
    from octoprint_impression.core.image import mapping

    rng = np.random.default_rng(9)
    gamut = np.c_[rng.uniform(25, 85, 30), rng.normal(0, 25, (30, 2))]
    # Near-greys, and a strong red that reaches beyond the gamut in its hues only.
    picture = np.c_[rng.uniform(5, 98, 4000), rng.normal(0, 3, (4000, 2))]
    picture[:800, 1:] = rng.normal([70.0, 25.0], 5.0, (800, 2))
    pmap = mapping.fit_perceptual(picture, np.ones(len(picture)), gamut)
    assert pmap.reach is not None and (pmap.reach > 1).any() and (pmap.reach == 1).any()
    # The long way: the hull's limit for every colour.
    lightness = pmap._lightness(picture[:, 0])
    chroma = np.hypot(picture[:, 1], picture[:, 2])
    hue = np.arctan2(picture[:, 2], picture[:, 1])
    limit = mapping._hull_chroma(pmap.hull, lightness, hue)
    a, b, wa = mapping._sector_weights(hue)
    reach = wa * pmap.reach[a] + (1 - wa) * pmap.reach[b]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where(limit > 1e-6, chroma / np.where(limit > 1e-6, limit, 1.0), 0.0)
    knee = mapping.CHROMA_KNEE
    squeezed = knee + (1 - knee) * (np.minimum(x, reach) - knee) / np.maximum(reach - knee, 1e-9)
    chroma = np.where((reach > 1) & (x > knee) & (limit > 1e-6), squeezed * limit, chroma)
    expected = np.stack([lightness, chroma * np.cos(hue), chroma * np.sin(hue)], axis=1)
    assert np.array_equal(pmap(picture), expected)


def test_rings_placed_on_their_level_sets_at_once_are_placed_one_by_one() -> None:
    from scipy import ndimage

    from octoprint_impression.core.toolpath import contour

    rng = np.random.default_rng(10)
    mask = ndimage.gaussian_filter(rng.normal(size=(120, 160)), 6) > 0.02
    depth = contour.ring_depth(mask)
    pieces = contour._trace_pieces(mask, depth)
    assert len(pieces) > 20 and len({p.level for p in pieces}) > 2
    contour._place_on_level_sets(pieces, depth)
    # The long way: each piece on its own (as before all were done at once).
    signed = np.pad(depth, 1)
    g_r, g_c = np.gradient(signed)
    for p in pieces:
        r, c = p.cells[:, 0] + 1, p.cells[:, 1] + 1
        gr, gc = g_r[r, c], g_c[r, c]
        g2 = gr * gr + gc * gc
        gn = np.sqrt(g2)
        m_inf = np.where(gn > 0.9, np.maximum(np.abs(gr), np.abs(gc)) / np.maximum(gn, 1e-9), 1.0)
        d = 0.5 * m_inf if p.level == 0 else signed[r, c] - 0.5 * m_inf
        delta = 0.5 + contour.RING_PITCH_CELLS * p.level - d
        k = np.where(g2 > 0.25, delta / np.maximum(g2, 1e-9), 0.0)
        shift = np.stack([k * gr, k * gc], axis=1)
        n = np.hypot(shift[:, 0], shift[:, 1])
        shift *= (np.minimum(n, contour.MAX_SHIFT_CELLS) / np.maximum(n, 1e-9))[:, None]
        assert np.array_equal(p.shift, shift)


def test_the_edge_splits_distances_in_place_are_the_plain_sums() -> None:
    from octoprint_impression.core.image import edges

    rng = np.random.default_rng(12)
    values = np.ascontiguousarray(rng.normal(40, 30, (3, 5000)))
    means = np.ascontiguousarray(rng.normal(40, 30, (3, 90)))
    group = rng.integers(0, 90, 5000)
    d = values - means[:, group]
    plain = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    assert np.array_equal(edges._sq_dist(values, means, group), plain)
