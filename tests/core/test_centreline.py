"""Strokes one or two lines wide print as a centre line, in both strategies.

Each stroke (straight and slanted, curved, branching) is planned, written by
the real G-code writer and simulated (:func:`~octoprint_impression.core.simulate.simulate`):
what is checked is the bead the simulator lays down, rendered at 10 px/mm,
against the stroke's cells.  Before centre lines, a stroke two lines wide
got a ring along both borders with a bare stripe between them (contour:
72-76 % of it covered) and one a line wide a zig-zag of the walker
(81-84 %) or two overlapping passes at 1.22 layers of material (contour).
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from scipy import ndimage

from harness.plans import PITCH, C, M, plan_from_cells
from octoprint_impression.core.colorplan.model import NO_PAINT
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.gcode.writer import write_gcode
from octoprint_impression.core.simulate import SimParams, simulate
from octoprint_impression.core.toolpath.centreline import thin_regions
from octoprint_impression.core.toolpath.planner import plan_toolpath

ROWS, COLS = 100, 140
PX_PER_MM = 10.0


def _stroke(kind: str, width_cells: float) -> np.ndarray:
    """Cells whose centre lies within half the width of the stroke's axis."""
    rr, cc = np.mgrid[0:ROWS, 0:COLS] + 0.5
    half = width_cells / 2
    if kind == "straight":  # 20° off the rows: a staircase of cells
        a = np.deg2rad(20)
        across = (rr - 50) * np.cos(a) - (cc - 70) * np.sin(a)
        along = (rr - 50) * np.sin(a) + (cc - 70) * np.cos(a)
        return (np.abs(across) <= half) & (np.abs(along) <= 55)
    if kind == "curved":  # an arc of 11 mm radius
        return (np.abs(np.hypot(rr - 85, cc - 70) - 55) <= half) & (rr < 80)
    out = np.zeros((ROWS, COLS), bool)  # a Y: three branches from one point
    for deg in (90, 210, 330):
        t = np.deg2rad(deg)
        ux, uy = np.cos(t), -np.sin(t)
        along = (cc - 70) * ux + (rr - 50) * uy
        across = (cc - 70) * uy - (rr - 50) * ux
        out |= (np.abs(across) <= half) & (along >= 0) & (along <= 40)
    return out


def _simulated(stroke: np.ndarray, strategy: str):
    plan = plan_from_cells(np.where(stroke, 0, NO_PAINT), (C, M))
    settings = settings_from_dict({"toolpath": {"strategy": strategy}, "print": {"layers": 2}})
    tp = plan_toolpath(plan, settings)
    buf = io.StringIO()
    write_gcode(tp, settings, buf)
    bed_w, bed_d = settings.machine.bed_width_mm, settings.machine.bed_depth_mm
    w, h = plan.width_mm, plan.height_mm
    box = (bed_w / 2 - w / 2, bed_d / 2 - h / 2, bed_w / 2 + w / 2, bed_d / 2 + h / 2)
    sim = simulate(buf.getvalue(), settings, SimParams(px_per_mm=PX_PER_MM), box_mm=box)
    return tp, sim


def _stroke_on_pixels(stroke: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The stroke's cells at the render's pixels (the box is the painting)."""
    y = (np.arange(shape[0]) + 0.5) / PX_PER_MM
    x = (np.arange(shape[1]) + 0.5) / PX_PER_MM
    r = np.minimum((y / PITCH).astype(int), ROWS - 1)
    c = np.minimum((x / PITCH).astype(int), COLS - 1)
    return stroke[r[:, None], c[None, :]]


@pytest.mark.parametrize("strategy", ["contour", "walk"])
@pytest.mark.parametrize("kind", ["straight", "curved", "branching"])
@pytest.mark.parametrize("lines", [1, 2])
def test_thin_stroke_is_covered_by_extrusion_along_its_length_and_nothing_outside(
    strategy, kind, lines
):
    stroke = _stroke(kind, 2 * lines)  # two cells per line width
    tp, sim = _simulated(stroke, strategy)
    assert tp.stats["centre_lines"] >= 2  # one per layer at least
    for key in ("first", "top"):
        covered = sim.renders[key].covered
        inside = _stroke_on_pixels(stroke, covered.shape)
        # Measured: 0.92-0.97 (one line), 0.97-0.995 (two lines).
        assert covered[inside].mean() >= (0.9 if lines == 1 else 0.95), key
        # Material more than one cell (half a line) beside the stroke: a bead
        # follows a staircase of cells only so closely.  Measured: ≤ 1.3 %.
        beside = ndimage.distance_transform_edt(~inside) > PITCH * PX_PER_MM
        assert (covered & beside).sum() <= 0.02 * inside.sum(), key
    # Along its whole length: every tenth of the stroke's cells is covered.
    rows, cols = np.nonzero(stroke)
    order = np.argsort(cols if kind != "curved" else np.arctan2(rows - 85, cols - 70))
    covered = sim.renders["top"].covered
    inside = _stroke_on_pixels(stroke, covered.shape)
    yy, xx = np.nonzero(inside)
    cell_of_px = (yy / PX_PER_MM / PITCH).astype(int) * COLS + (xx / PX_PER_MM / PITCH).astype(int)
    for part in np.array_split(order, 10):
        keys = rows[part] * COLS + cols[part]
        sel = np.isin(cell_of_px, keys)
        assert covered[yy[sel], xx[sel]].mean() >= 0.8


@pytest.mark.parametrize("strategy", ["contour", "walk"])
@pytest.mark.parametrize("lines", [1, 2])
def test_a_centre_line_lays_one_layer_of_material_over_its_stroke(strategy, lines):
    stroke = _stroke("curved", 2 * lines)
    tp, sim = _simulated(stroke, strategy)
    mv = sim.moves
    area_mm2 = float(stroke.sum()) * PITCH**2
    for layer in tp.layers:
        sel = (mv.e > 0) & (mv.layer == layer.index) & (mv.xy_length > 0)
        volume = float(mv.e[sel].sum()) * mv.filament_area_mm2
        # Before: 1.22-1.27 for one line wide (contour).
        assert volume / (area_mm2 * layer.height_mm) == pytest.approx(1.0, abs=0.03)


def test_thin_regions_are_those_at_most_two_lines_wide():
    for width_cells, thin in ((1, True), (2, True), (3, True), (4, True), (5, False), (8, False)):
        stroke = _stroke("straight", width_cells)
        _, flags, _ = thin_regions(stroke)
        assert flags[1:].tolist() == [thin], width_cells
    blob = np.zeros((40, 40), bool)
    blob[5:35, 5:35] = True
    assert not thin_regions(blob)[1][1]


@pytest.mark.parametrize("strategy", ["contour", "walk"])
def test_a_wide_region_with_a_separate_stroke_keeps_its_rings_or_walk(strategy):
    cells = np.full((ROWS, COLS), NO_PAINT)
    cells[5:30, 5:30] = 0  # clear of the arc
    cells[_stroke("curved", 4)] = 0
    plan = plan_from_cells(cells, (C, M))
    settings = settings_from_dict({"toolpath": {"strategy": strategy}, "print": {"layers": 1}})
    tp = plan_toolpath(plan, settings)
    assert tp.stats["centre_lines"] >= 1
    assert tp.stats["points_excluded"] <= 2
    flows = [p.flow for p in tp.layers[0].sections[0].paths if p.flow is not None]
    # The stroke's line is about two lines wide; the square's paths are not.
    assert any(f.mean() > 1.7 for f in flows)


@pytest.mark.parametrize("strategy", ["contour", "walk"])
@pytest.mark.parametrize("shape", [(2, 2), (2, 3), (3, 3)])
def test_a_dot_one_line_square_prints_in_both_strategies(strategy, shape):
    # A star the cleanup keeps below its minimum area: 2 × 2 cells is one line
    # square.  Its smoothed centre line is shorter than a point, which printed
    # nothing; it is laid as a dash of at least a point.
    dots = np.zeros((ROWS, COLS), bool)
    centres = [(20, 20), (50, 70), (80, 110)]
    for r, c in centres:
        dots[r : r + shape[0], c : c + shape[1]] = True
    tp, sim = _simulated(dots, strategy)
    assert tp.stats["points_excluded"] == 0
    covered = sim.renders["top"].covered
    inside = _stroke_on_pixels(dots, covered.shape)
    lab, n = ndimage.label(inside)
    for k in range(1, n + 1):
        assert covered[lab == k].mean() >= 0.5, k
    mv = sim.moves
    area_mm2 = float(dots.sum()) * PITCH**2
    for layer in tp.layers:
        sel = (mv.e > 0) & (mv.layer == layer.index) & (mv.xy_length > 0)
        volume = float(mv.e[sel].sum()) * mv.filament_area_mm2
        # The flow is clipped at FLOW_MAX (2.2 lines): a dot gets at least half its volume.
        assert volume / (area_mm2 * layer.height_mm) >= 0.5
