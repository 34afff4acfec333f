"""Planned toolpaths written to G-code and read back: the paper's intent where the printer meets it.

Each test plans a painting (flat shapes, or a photo-like plan of many
regions), writes it with the default settings and reads the G-code back with
the simulator's reader (:func:`~octoprint_impression.core.simulate.reader.read_gcode`),
which executes it as the firmware would: what is checked is what the nozzle
does, not what the planner meant.
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import cKDTree
from skimage.measure import label

from harness.plans import CM, PITCH, C, M, Y, plan_from_cells
from octoprint_impression.core.calibration.job import bed_transform
from octoprint_impression.core.colorplan.model import NO_PAINT, ColorPlan
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.gcode.writer import write_gcode
from octoprint_impression.core.simulate.reader import Moves, read_gcode
from octoprint_impression.core.toolpath.model import MAX_WIPE_SHARE
from octoprint_impression.core.toolpath.planner import plan_toolpath
from octoprint_impression.core.toolpath_json import toolpath_to_preview

STRATEGIES = ("contour", "walk")
MIXES = (C, M, Y, CM)


def _blobs(shape=(150, 180), seed=3, sigma=7.0) -> np.ndarray:
    """A photo-like plan: many regions of four mixes."""
    rng = np.random.default_rng(seed)
    fields = np.stack([ndimage.gaussian_filter(rng.normal(size=shape), sigma) for _ in MIXES])
    return np.argmax(fields, axis=0).astype(np.int16)


def _shapes() -> dict[str, np.ndarray]:
    """Flat one-mix regions (100 x 100 cells, 20 mm)."""
    rr, cc = np.mgrid[0:100, 0:100]
    out = {}
    sq = np.full((100, 100), NO_PAINT)
    sq[10:90, 10:90] = 0
    out["square"] = sq
    out["disk"] = np.where((rr - 50) ** 2 + (cc - 50) ** 2 <= 42**2, 0, NO_PAINT)
    out["diamond"] = np.where(np.abs(rr - 50) + np.abs(cc - 50) <= 45, 0, NO_PAINT)
    ring = ((rr - 50) ** 2 + (cc - 50) ** 2 <= 45**2) & ((rr - 50) ** 2 + (cc - 50) ** 2 >= 20**2)
    out["annulus"] = np.where(ring, 0, NO_PAINT)
    ell = np.full((100, 100), NO_PAINT)
    ell[5:95, 5:35] = 0
    ell[65:95, 5:95] = 0
    out["L"] = ell
    return out


def _write(plan: ColorPlan, strategy: str, **groups):
    settings = settings_from_dict({"toolpath": {"strategy": strategy}, **groups})
    tp = plan_toolpath(plan, settings)
    buf = io.StringIO()
    stats = write_gcode(tp, settings, buf)
    return tp, settings, stats, read_gcode(buf.getvalue())


def _fill(mv: Moves) -> np.ndarray:
    return np.array([k >= 0 and mv.kinds[k] == "FILL" for k in mv.kind])


@pytest.mark.parametrize("strategy", STRATEGIES)
@pytest.mark.parametrize("shape", sorted(_shapes()))
def test_one_layer_of_material_per_painted_area_on_flat_regions(strategy, shape):
    cells = _shapes()[shape]
    tp, settings, _, mv = _write(plan_from_cells(cells, MIXES), strategy)
    painted_mm2 = float((cells >= 0).sum()) * PITCH**2
    area_fil = mv.filament_area_mm2
    fill = _fill(mv)
    for layer in tp.layers:
        sel = fill & (mv.layer == layer.index) & (mv.e > 0) & (mv.xy_length > 0)
        volume = float(mv.e[sel].sum()) * area_fil
        # E of the extruding moves only: the wipes pull filament back, their
        # points are laid down by the melt extruded before them.
        assert volume / (painted_mm2 * layer.height_mm) == pytest.approx(1.0, abs=0.05), layer


def _switches(mv: Moves) -> list[tuple[int, int]]:
    """``(move, section)`` of every mix switch inside the painting."""
    fill = np.flatnonzero(_fill(mv))
    return [
        (int(b), int(mv.section[a])) for a, b in zip(fill[:-1], fill[1:]) if mv.mix[b] != mv.mix[a]
    ]


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_every_switch_extrudes_its_points_inside_the_area_being_finished(strategy):
    tp, settings, stats, mv = _write(plan_from_cells(_blobs(), MIXES), strategy)
    sa = settings.switch_ahead
    ext = _fill(mv) & (mv.e > 0) & (mv.xy_length > 0)
    switches = _switches(mv)
    assert len(switches) == stats.switches >= 9  # 4 mixes, 3 layers
    short = 0
    for b, sec in switches:
        rest = np.flatnonzero(mv.section[b:] != sec)
        stop = b + (int(rest[0]) if len(rest) else mv.n - b)
        after = float(mv.xy_length[b:stop][ext[b:stop]].sum())
        blend = sum(1 for r in mv.mixes[mv.mix[b]] if r > 1e-9) >= 2
        points = sa.points_mixed if blend else sa.points_single
        wanted = points * tp.point_pitch_mm
        if after < 0.9 * wanted:
            short += 1
            continue
        # A point is a cell step: a diagonal one or a link is longer.
        assert after <= 1.6 * wanted, (b, after, wanted)
    # Only sections extruding fewer points than asked may be short, and they are counted.
    assert short == stats.switches_short


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_no_travel_crosses_another_mix_without_retraction(strategy):
    plan = plan_from_cells(_blobs(seed=5), MIXES)
    tp, settings, stats, mv = _write(plan, strategy)
    off_x, sign_x, off_y = bed_transform(tp, settings)
    fill = _fill(mv)
    fed = np.cumsum(mv.e)
    behind = np.concatenate(([0.0], (np.maximum.accumulate(fed) - fed)[:-1]))
    travel = fill & (mv.e == 0) & (mv.xy_length > 0)
    unretracted = travel & (behind < 0.5 * settings.retraction.length_mm)
    names = [m.name for m in tp.mixes]
    rows, cols = plan.grid
    hops = 0
    for i in np.flatnonzero(unretracted):
        hops += 1
        assert mv.xy_length[i] <= 2.0 + 1e-9
        t = np.linspace(0.0, 1.0, int(20 * mv.xy_length[i] / PITCH) + 2)[:, None]
        xy = mv.start[i, :2] + t * (mv.end[i, :2] - mv.start[i, :2])
        col = np.clip(((xy[:, 0] - off_x) * sign_x / PITCH).astype(int), 0, cols - 1)
        row = np.clip(((plan.height_mm - (xy[:, 1] - off_y)) / PITCH).astype(int), 0, rows - 1)
        own = names.index(mv.section_names[mv.section[i]])
        assert (plan.cells[row, col] == own).all(), f"line {mv.line[i]} leaves its mix unretracted"
    # Short hops over the own mix exist (the walker's back steps, a ring's next
    # strand), and they are the exception.
    assert 0 < hops < 0.5 * int(travel.sum())
    assert stats.travels_over_2mm_without_retraction == 0


def _seams(mv: Moves, layer: int) -> np.ndarray:
    fill = _fill(mv) & (mv.layer == layer)
    push = fill & (mv.e > 0) & (mv.xy_length == 0)
    wipe = fill & (mv.e < 0) & (mv.xy_length > 0)
    first = wipe & ~np.concatenate(([False], wipe[:-1]))
    return mv.start[push | first, :2]


@pytest.mark.parametrize(("strategy", "most"), [("contour", 0.3), ("walk", 0.1)])
def test_seams_do_not_pile_up_through_the_layers(strategy, most):
    plan = plan_from_cells(_blobs(seed=8), MIXES)
    tp, settings, _, mv = _write(plan, strategy)
    # A region under 1 mm² (the cleanup's minimum area; this plan had none) is
    # printed as a dot a line or two long, whose ends every layer shares.
    lab = label(plan.cells.astype(int) + 1, background=0, connectivity=1)
    small = np.bincount(lab.ravel()) < 25
    off_x, sign_x, off_y = bed_transform(tp, settings)
    rows, cols = plan.cells.shape

    def seams(layer: int) -> np.ndarray:
        xy = _seams(mv, layer)
        col = np.clip(((xy[:, 0] - off_x) * sign_x / PITCH).astype(int), 0, cols - 1)
        row = np.clip(((plan.height_mm - (xy[:, 1] - off_y)) / PITCH).astype(int), 0, rows - 1)
        return xy[~small[lab[row, col]]]

    # Where filament is pushed back and where the wipe-retraction begins: the
    # marks that show when every layer repeats them (before: all of them did).
    for layer in (1, 2):
        below = cKDTree(seams(layer - 1))
        d, _ = below.query(seams(layer))
        assert (d <= tp.line_width_mm / 2).mean() <= most
    # Layers of one parity share their paths; odd ones have their own.
    assert tp.layers[2].sections is tp.layers[0].sections
    assert tp.layers[1].sections is not tp.layers[0].sections


@pytest.mark.parametrize("strategy", STRATEGIES)
def test_no_path_is_only_its_wipe(strategy):
    tp, settings, stats, mv = _write(plan_from_cells(_blobs(seed=4), MIXES), strategy)
    # Per path (from one push-back to the next): mostly extruded on purpose,
    # however short.  15 % of the points at most are wiped; in length a
    # point varies (a diagonal step, a link), so allow half.
    fill = _fill(mv)
    pushes = np.flatnonzero(fill & (mv.e > 0) & (mv.xy_length == 0))
    for a, b in zip(pushes, list(pushes[1:]) + [mv.n]):
        seg = slice(int(a), int(b))
        xy, e = mv.xy_length[seg], mv.e[seg]
        extruded, wiped = float(xy[e > 0].sum()), float(xy[e < 0].sum())
        assert extruded > 0
        assert wiped <= 0.5 * extruded + 1e-3
    assert stats.wipe_length_mm <= MAX_WIPE_SHARE * (stats.wipe_length_mm + stats.extrude_length_mm)


def test_paths_too_short_to_extrude_are_excluded_and_drawn_black():
    cells = np.full((40, 40), NO_PAINT)
    cells[5:30, 5:30] = 0
    cells[35, 10:12] = 1  # two cells: one step, a dot between push and pull
    tp = plan_toolpath(plan_from_cells(cells, MIXES), settings_from_dict({"print": {"layers": 1}}))
    assert tp.stats["paths_too_short"] >= 1
    assert [s.mix for s in tp.layers[0].sections] == [0]
    ex = {(round(float(x), 2), round(float(y), 2)) for x, y in tp.excluded_mm}
    assert {(2.1, 0.9), (2.3, 0.9)} <= ex  # the two cells' centres
    # The preview draws them as the paper's black spots.
    assert len(toolpath_to_preview(tp)["excluded"]) == 2 * len(tp.excluded_mm)
