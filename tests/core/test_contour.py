"""The "contour" strategy (the paper's FIG. 2): concentric rings, outside in."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from harness.plans import CM_MEASURED, PITCH, C, M, plan_from_cells
from octoprint_impression.core.colorplan.model import NO_PAINT, ColorPlan
from octoprint_impression.core.config import Settings, settings_from_dict
from octoprint_impression.core.toolpath.contour import ring_depth
from octoprint_impression.core.toolpath.planner import plan_toolpath


def _plan(cells: np.ndarray, order: tuple[int, ...] | None = None) -> ColorPlan:
    return plan_from_cells(cells, (C, M, CM_MEASURED), order)


def _contour(layers: int = 1) -> Settings:
    return settings_from_dict({"print": {"layers": layers}, "toolpath": {"strategy": "contour"}})


def _square(n: int = 40, margin: int = 5) -> ColorPlan:
    cells = np.full((n + 2 * margin, n + 2 * margin), NO_PAINT)
    cells[margin : margin + n, margin : margin + n] = 0
    return _plan(cells)


def _cheb_from_square(pts: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Chessboard distance of points inside the square [lo, hi]² from its edge."""
    return np.minimum.reduce([pts[:, 0] - lo, hi - pts[:, 0], pts[:, 1] - lo, hi - pts[:, 1]])


def test_ring_depth_counts_cells_from_outside():
    mask = np.zeros((7, 7), bool)
    mask[1:6, 1:6] = True
    depth = ring_depth(mask)
    assert depth[1, 1] == 1 and depth[2, 2] == 2 and depth[3, 3] == 3
    assert depth[0, 0] == 0
    # The painting's edge counts as outside.
    assert ring_depth(np.ones((3, 3), bool))[1, 1] == 2


@pytest.mark.parametrize("seed", range(4))
def test_ring_depth_is_scipys_exact_transform_to_the_bit(seed: int) -> None:
    # The depths place every ring: a last-bit difference moves a ring's cells.
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(20, 400)), int(rng.integers(20, 400)))
    noisy = rng.random(shape) < rng.uniform(0.5, 0.99)
    masks = [noisy, ndimage.binary_opening(noisy, iterations=2), np.ones(shape, bool)]
    for mask in masks:
        expected = ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1]
        assert np.array_equal(ring_depth(mask), expected)


def _coverage(plan: ColorPlan, settings: Settings) -> float:
    """Share of the painted area under a 0.4 mm line, measured independently.

    Every painted cell is sampled 8 × 8 times; a sample is covered when it
    lies within half a line width of a path (the paths resampled every 10 µm).
    """
    tp = plan_toolpath(plan, settings)
    half = tp.line_width_mm / 2
    pts = []
    for p in tp.layers[0].sections[0].paths:
        for a, b in zip(p.points[:-1], p.points[1:]):
            t = np.linspace(0, 1, max(2, int(np.hypot(*(b - a)) / 0.01) + 2))[:, None]
            pts.append(a + t * (b - a))
    tree = cKDTree(np.concatenate(pts))
    rows, cols = np.nonzero(plan.cells >= 0)
    off = (np.arange(8) + 0.5) / 8
    oy, ox = (o.ravel() for o in np.meshgrid(off, off, indexing="ij"))
    x = ((cols[:, None] + ox[None]) * PITCH).ravel()
    y = (plan.height_mm - (rows[:, None] + oy[None]) * PITCH).ravel()
    d, _ = tree.query(np.stack([x, y], 1), distance_upper_bound=2 * half)
    # A micrometre of slack: the resampled paths are a little farther from a
    # sample than the segments, and lines exactly one width apart just touch.
    return float((d <= half + 1e-3).mean())


def _shape(kind: str, n: int = 81) -> ColorPlan:
    rr, cc = np.mgrid[0 : n + 4, 0 : n + 4] - (n // 2 + 2)
    if kind == "diamond":  # borders at 45°
        inside = np.abs(rr) + np.abs(cc) <= n // 2
    elif kind == "disk":  # every direction
        inside = rr**2 + cc**2 <= (n // 2) ** 2
    else:  # a square turned by atan(1/2), 26.6°
        inside = (np.abs(2 * rr + cc) <= n * 0.8) & (np.abs(2 * cc - rr) <= n * 0.8)
    return _plan(np.where(inside, 0, NO_PAINT))


@pytest.mark.parametrize("kind", ["diamond", "disk", "slanted square"])
def test_slanted_and_round_regions_are_covered_like_straight_ones(kind):
    # Stored rings must be one line width apart perpendicular to the border
    # in every direction; whole-cell rings across a 45° border were 0.57 mm
    # apart and left bare stripes (80 % coverage on a diamond).
    plan = _shape(kind)
    assert _coverage(plan, _contour()) >= 0.96  # before the fix: 80 %, 94.8 %, 90.9 %
    # ...without packing the rings: extruded length ≈ area / line width.
    tp = plan_toolpath(plan, _contour())
    area = (plan.cells == 0).sum() * PITCH**2
    assert tp.stats["extruded_length_mm"] == pytest.approx(area / 0.4, rel=0.08)


def test_filled_square_gives_concentric_rings_one_line_apart_outside_in():
    n, margin = 40, 5
    tp = plan_toolpath(_square(n, margin), _contour())
    (layer,) = tp.layers
    (section,) = layer.sections
    lo, hi = margin * PITCH, (margin + n) * PITCH
    pts = np.concatenate([p.points for p in section.paths])
    # Every vertex lies inside the square, on a cell centre.
    assert (pts > lo).all() and (pts < hi).all()
    # Ring distances from the edge: half a cell, then one line (two cells) more each.
    depth = _cheb_from_square(pts, lo, hi) / PITCH
    levels = np.unique(np.round(depth * 2) / 2)
    ring_depths = levels[np.isclose(levels % 2, 0.5)]
    assert ring_depths[0] == pytest.approx(0.5)
    assert np.allclose(np.diff(ring_depths), 2.0)
    assert len(ring_depths) == n // 4  # 40 cells: rings at 0.5, 2.5, …, 18.5
    # Outside in: the depth of successive vertices never goes back outwards by a ring.
    for p in section.paths:
        d = _cheb_from_square(p.points, lo, hi) / PITCH
        assert (np.diff(d) > -1.0).all()
    # Joined by short links: one square is very few paths, and little travel.
    assert len(section.paths) <= 2
    assert tp.stats["travel_length_mm"] < 0.02 * tp.stats["extruded_length_mm"]
    assert tp.stats["points_excluded"] == 0


def test_square_is_covered_by_lines_one_width_apart():
    n, margin = 30, 3
    plan = _square(n, margin)
    tp = plan_toolpath(plan, _contour())
    # Every painted cell centre lies within half a line (one cell) of a path segment.
    rows, cols = np.nonzero(plan.cells == 0)
    x, y = plan.cell_center_mm(rows, cols)
    cells = np.stack([x, y], 1)
    best = np.full(len(cells), np.inf)
    for p in tp.layers[0].sections[0].paths:
        a, b = p.points[:-1], p.points[1:]
        ab = b - a
        t = ((cells[:, None, :] - a[None]) * ab[None]).sum(-1) / np.maximum((ab**2).sum(-1), 1e-12)
        q = a[None] + np.clip(t, 0, 1)[..., None] * ab[None]
        best = np.minimum(best, np.hypot(*(cells[:, None, :] - q).transpose(2, 0, 1)).min(1))
    assert best.max() <= PITCH * 1.01
    # Extruded length ≈ area / line width (lines one width apart, no double passes).
    area = (n * PITCH) ** 2
    assert tp.stats["extruded_length_mm"] == pytest.approx(area / 0.4, rel=0.12)


def test_region_with_hole_rings_stay_in_region():
    cells = np.full((50, 50), NO_PAINT)
    cells[5:45, 5:45] = 1
    cells[20:30, 20:30] = 0  # an island of another mix
    plan = _plan(cells)
    tp = plan_toolpath(plan, _contour())
    for section in tp.layers[0].sections:
        for p in section.paths:
            col = np.round(p.points[:, 0] / PITCH - 0.5).astype(int)
            row = np.round((plan.height_mm - p.points[:, 1]) / PITCH - 0.5).astype(int)
            assert (plan.cells[row, col] == section.mix).all()
            # Links and segments do not cross the other mix: points a quarter
            # and three quarters along each segment lie on the mix too.
            for t in (0.25, 0.75):
                q = p.points[:-1] + t * (p.points[1:] - p.points[:-1])
                qc = np.floor(q[:, 0] / PITCH).astype(int)
                qr = np.floor((plan.height_mm - q[:, 1]) / PITCH).astype(int)
                assert (plan.cells[qr, qc] == section.mix).all()


def test_isolated_cells_and_single_cell_gaps_are_excluded_points():
    cells = np.full((30, 30), NO_PAINT)
    cells[5:25, 5:25] = 0
    cells[2, 2] = 0  # a lone cell: no line fits
    cells[27, 10] = 0
    tp = plan_toolpath(_plan(cells), _contour())
    ex = {tuple(np.round(e, 2)) for e in tp.excluded_mm}
    assert (round(2.5 * PITCH, 2), round(30 * PITCH - 2.5 * PITCH, 2)) in ex
    assert tp.stats["points_excluded"] == 2 == len(tp.excluded_mm)


def test_one_cell_strand_is_traced_once_not_there_and_back():
    cells = np.full((20, 40), NO_PAINT)
    cells[10, 5:35] = 0  # a strand one cell (half a line) wide
    tp = plan_toolpath(_plan(cells), _contour())
    (section,) = tp.layers[0].sections
    total = sum(p.length_mm for p in section.paths)
    assert total == pytest.approx(29 * PITCH, abs=1e-6)


def test_round_region_rings_stay_one_line_apart():
    # A disk 16 mm across: slanted borders peel at the same depth as straight
    # ones, so the extruded length is area / line width (pixel-by-pixel
    # peeling would put rings 1.4 line widths apart on the diagonals).
    n = 81
    rr, cc = np.mgrid[0:n, 0:n]
    cells = np.where((rr - 40) ** 2 + (cc - 40) ** 2 <= 40**2, 0, NO_PAINT)
    tp = plan_toolpath(_plan(cells), _contour())
    area = (cells == 0).sum() * PITCH**2
    assert tp.stats["extruded_length_mm"] == pytest.approx(area / 0.4, rel=0.08)
    assert tp.stats["points_excluded"] <= 2
    assert tp.stats["travel_length_mm"] < 0.01 * tp.stats["extruded_length_mm"]
