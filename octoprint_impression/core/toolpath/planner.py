"""ColorPlan → Toolpath: paths per mix, their order, and the layers.

The colour plan does not change with Z, but the layers do not repeat one
another's paths: the mix order alternates (the plan's
:meth:`~..colorplan.model.ColorPlan.order_for_layer`, so a layer starts with the mix the
previous one ended with), and each mix's paths are ordered again from where
the head arrives, so odd layers enter the regions elsewhere and their starts,
links and retraction points do not pile up on those below.  The walker also
steps on the other subgrid on odd layers (half a line diagonally beside).
Layers of the same parity share their paths (the preview sees identical
sections).

Per path the planner also decides what only it can know (the writer sees no
mask): whether the travel to the next path of the section is a short hop over
the mix's own area (:attr:`~.model.ExtrusionPath.hop_after`; every other travel is
retracted), and, for the walker, the flow of diagonal segments
(:attr:`~.model.ExtrusionPath.flow`: one layer of material over the area each path
stands for, the painted cells nearest to it).  A path whose deliberately extruded part would
be shorter than half a line width (:func:`_too_short`) is not printed: its
cells are excluded (the paper's black spots, "print areas too small to be
meaningfully printed").
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy import ndimage

from ..colorplan.model import ColorPlan
from ..config import Settings
from ..errors import NothingToPrint
from ..progress import Progress
from . import centreline
from .contour import contour_items, seam_shifted
from .model import (
    MAX_WIPE_SHARE,
    SHORT_HOP_MM,
    ExtrusionPath,
    Layer,
    Section,
    Toolpath,
    layer_heights_mm,
)
from .path_order import GridPath, order_items

__all__ = ["plan_toolpath"]

_3X3 = np.ones((3, 3), bool)

#: Most travel (cells, 2 mm) an odd layer adds to run a centre line the
#: other way than the layer below (its seams then do not stack).
LINE_FLIP_CELLS = 10.0

#: Bounds of a path's flow scale (area it stands for over line width × length):
#: beyond them a line would be a thread or a blob; a few tiny scraps hit them.
FLOW_MIN, FLOW_MAX = 0.6, 1.5


class _MixPaths:
    """The paths of one mix after another, and what carries over between them.

    The head's position (each mix starts where the previous one ended), the cells
    left unprinted, the centre lines' starts of the even layers (the odd ones run
    them the other way) and the counts for the stats; each mix's centre lines and
    contour rings are traced once for both parities.
    """

    def __init__(self, plan: ColorPlan, settings: Settings) -> None:
        self.toolpath = settings.toolpath
        self.print = settings.print
        self.plan = plan
        self.pitch = float(plan.cell_pitch_mm)
        self.walk = self.toolpath.strategy == "walk"
        self.point_pitch = self.pitch * 2 if self.walk else self.pitch
        self.excluded = np.asarray(plan.excluded, bool).copy()
        self.counts = {"breaks": 0, "back_steps": 0, "rings": 0, "too_short": 0, "centre_lines": 0}
        self._contours: dict[int, Any] = {}
        self._thin: dict[int, Any] = {}
        self._starts: dict[int, set[tuple[float, float]]] = {}  # centre lines' starts, even layers
        self._nearest: dict[int, dict[str, Any]] = {}  # _areas_mm2's transform, even layers
        self.head: np.ndarray | None = np.zeros(2)

    def _items(self, m: int, mask: np.ndarray, parity: int) -> list[Any]:
        """The mix's pieces of path for the strategy, unordered (rings or walks, and lines)."""
        tp, layers = self.toolpath, _layers_of(parity, self.print.layers)
        if m not in self._thin:
            self._thin[m] = centreline.centre_lines(mask, self.point_pitch / self.pitch)
        lines, wide = self._thin[m]
        if self.walk:
            from .walk import walk_items

            items, wstats = walk_items(
                wide,
                lookahead=tp.walk_lookahead,
                max_back_steps=tp.walk_max_back_steps,
                offset=parity,
            )
            self.counts["breaks"] += wstats["breaks"] * layers
            self.counts["back_steps"] += wstats["back_steps"] * layers
            items += centreline.line_items(lines)
        else:
            if m not in self._contours:
                # Among the rings: the nearest next path may be a line.
                self._contours[m] = contour_items(wide, lines)
            items, n_rings = self._contours[m]
            if parity:
                items = seam_shifted(items)
            self.counts["rings"] += n_rings * layers
        self.counts["centre_lines"] += len(lines) * layers
        return items

    def section(self, m: int, mask: np.ndarray, parity: int) -> Section | None:
        """Mix ``m``'s section on layers of this parity (None when nothing of it prints)."""
        pr = self.print
        items = self._items(m, mask, parity)
        # Each mix starts where the previous one ended.
        gpaths = order_items(items, start=self.head)
        if parity:
            gpaths = centreline.alternate_lines(gpaths, self._starts.get(m, set()), LINE_FLIP_CELLS)
        else:
            self._starts[m] = centreline.line_starts(gpaths)
        kept = [gp for gp in gpaths if not _too_short(gp, self.point_pitch, pr.line_width_mm)]
        self.counts["too_short"] += len(gpaths) - len(kept)
        if kept:
            self.head = kept[-1].end
        # On the mix's bounding box: its paths lie on its cells, so what they
        # cover (their cells and the 3 x 3 around them, on the mix) is inside.
        box = _bounding_box(mask)
        sub = mask[box]
        origin = np.array([box[0].start, box[1].start])
        owner = np.full(sub.shape, -1, np.int32)
        if kept:
            every = np.concatenate([gp.cells for gp in kept]) - origin
            # A cell off the box would wrap to its other edge without a word.
            assert every.min() >= 0 and (every < sub.shape).all() and sub[tuple(every.T)].all()
        for k, gp in enumerate(kept):
            cells = gp.cells - origin
            owner[cells[:, 0], cells[:, 1]] = k
        printed = owner >= 0
        covered = ndimage.binary_dilation(printed, _3X3) & sub
        self.excluded[box] |= sub & ~covered
        if not kept:
            return None
        # The first parity's transform, for the second (then let go: memory).  A walk's
        # parities step on different subgrids, so it never prints the same cells twice.
        seen = None
        if not self.walk:
            seen = self._nearest.setdefault(m, {}) if parity == 0 else self._nearest.pop(m, None)
        areas = _areas_mm2(owner, covered, len(kept), self.pitch, seen)
        paths = _section_paths(
            kept, areas, mask, self.pitch, self.plan.height_mm, pr.line_width_mm, self.walk
        )
        return Section(m, paths)


def _mixes_in_order(plan: ColorPlan, cells: np.ndarray) -> list[int]:
    """The mixes painted, in the plan's order; painted ones it misses are printed last."""
    used = [m for m in dict.fromkeys(plan.order) if 0 <= m < len(plan.mixes)]
    present = [int(m) for m in np.unique(cells) if m >= 0 and m < len(plan.mixes)]
    used += [m for m in present if m not in used]
    return [m for m in used if m in present]


def plan_toolpath(plan: ColorPlan, settings: Settings, progress: Progress = Progress()) -> Toolpath:
    """Paths for every mix of a colour plan, in print order, for every layer.

    Parameters
    ----------
    plan
        The colour plan (cell pitch half the line width).
    settings
        ``settings.toolpath.strategy`` picks "contour" (concentric rings, the
        paper's FIG. 2) or "walk" (the neighbourhood walker, FIG. 3);
        ``settings.print`` gives the layers and the line width.
    progress
        Progress slice; checked for cancellation between mixes.

    Returns
    -------
    Toolpath
        Coordinates in painting mm.  ``point_pitch_mm`` is the nominal
        length of one point: the cell pitch for "contour" (one step from
        cell to cell), the line width for "walk" (which steps on a subgrid of
        every other cell, so its lines are one line width apart).

        ``stats`` (JSON): ``paths``, ``points_extruded``,
        ``extruded_length_mm``, ``travel_length_mm`` (straight jumps between
        consecutive paths of a layer, across sections) and ``travel_ratio``,
        summed over all layers, with ``per_layer`` figures; ``hops`` (travels
        left unretracted: short hops over the mix's own area); ``breaks`` and
        ``back_steps`` (walk) and ``rings`` (contour: ring chains traced),
        summed over all layers; ``points_excluded`` (cells left unprinted on
        any layer) and ``paths_too_short`` (paths left out, one of each
        parity of layers); ``strategy``, ``grid``, ``seconds``.

    Raises
    ------
    NothingToPrint
        If no cell of the plan can be printed.
    """
    t0 = time.perf_counter()
    pr = settings.print
    strategy = settings.toolpath.strategy
    rows, cols = plan.grid
    cells = np.asarray(plan.cells)
    used = _mixes_in_order(plan, cells)
    masks = {m: cells == m for m in used}

    mix_paths = _MixPaths(plan, settings)
    parities = min(pr.layers, 2)
    by_parity: list[tuple[Section, ...]] = []
    done, total = 0, max(len(used) * parities, 1)
    for parity in range(parities):
        order = [m for m in plan.order_for_layer(parity) if m in masks]
        order += [m for m in used if m not in order]
        sections: list[Section] = []
        for m in order:
            progress.report(done / total)
            done += 1
            section = mix_paths.section(m, masks[m], parity)
            if section is not None:
                sections.append(section)
        by_parity.append(tuple(sections))
    progress.report(1.0)

    if not any(by_parity[0]):
        raise NothingToPrint("the colour plan leaves no area large enough to print")

    layers = _stacked(by_parity, settings)

    excluded, counts = mix_paths.excluded, mix_paths.counts
    er, ec = np.nonzero(excluded)
    ex, ey = plan.cell_center_mm(er, ec)
    excluded_mm = np.stack([ex, ey], axis=1).astype(float) if len(er) else np.zeros((0, 2))

    stats = _stats(layers)
    stats.update(
        strategy=strategy,
        breaks=counts["breaks"] if strategy == "walk" else 0,
        back_steps=counts["back_steps"] if strategy == "walk" else 0,
        rings=counts["rings"] if strategy != "walk" else 0,
        centre_lines=counts["centre_lines"],
        points_excluded=int(excluded.sum()),
        paths_too_short=counts["too_short"],
        grid=[rows, cols],
        seconds=round(time.perf_counter() - t0, 3),
    )
    return Toolpath(
        layers=tuple(layers),
        mixes=tuple(plan.mixes),
        excluded_mm=excluded_mm,
        width_mm=float(plan.width_mm),
        height_mm=float(plan.height_mm),
        line_width_mm=float(pr.line_width_mm),
        point_pitch_mm=mix_paths.point_pitch,
        stats=stats,
    )


def _stacked(by_parity: list[tuple[Section, ...]], settings: Settings) -> list[Layer]:
    """The layers, each with the sections of its parity, at their heights."""
    return [
        Layer(i, z, h, by_parity[i % 2])
        for i, (z, h) in enumerate(layer_heights_mm(settings.print))
    ]


def _layers_of(parity: int, layers: int) -> int:
    """How many of ``layers`` layers have this parity."""
    return (layers - parity + 1) // 2


def _too_short(gp: GridPath, point_pitch_mm: float, line_width_mm: float) -> bool:
    """True when the path's deliberately extruded part would be under half a line width.

    Its wipe may take :data:`~.model.MAX_WIPE_SHARE` of it; what is left
    (a contour path of one cell step: 0.15 mm) would be a dot between a 4 mm
    push and a 4 mm pull, not a line.
    """
    steps = float(gp.index[-1])
    return steps * point_pitch_mm * (1.0 - MAX_WIPE_SHARE) < 0.5 * line_width_mm - 1e-9


def _bounding_box(mask: np.ndarray) -> tuple[slice, slice]:
    """The rows and columns that hold cells of ``mask`` (the whole grid when none)."""
    box = ndimage.find_objects(mask.astype(np.int8))
    if not box or box[0] is None:
        return slice(0, mask.shape[0]), slice(0, mask.shape[1])
    return box[0]


def _areas_mm2(
    owner: np.ndarray, covered: np.ndarray, n: int, pitch: float, seen: dict[str, Any] | None = None
) -> np.ndarray:
    """Painted area each path stands for: the covered cells nearest its own cells.

    On the bounding box of the covered cells and the paths' cells (the paths
    lie on their mix's cells, so this is the mix's box): the nearest path
    cell of a covered cell is the same, and a small mix costs its box only.
    ``seen`` keeps the nearest path cell of every cell for the next call: the
    other parity of layers of a contour mix prints the same cells (its seams
    shifted), so the transform, a third of the toolpath stage, is not made again.
    """
    box = ndimage.find_objects((covered | (owner >= 0)).astype(np.int8))
    if not box or box[0] is None:
        return np.zeros(n)
    sub_owner, sub_covered = owner[box[0]], covered[box[0]]
    off_path = sub_owner < 0
    if seen and seen["box"] == box[0] and np.array_equal(seen["off_path"], off_path):
        ir, ic = seen["ir"], seen["ic"]
    else:
        # Only the indices: the distances would be another float per cell (peak memory).
        ir, ic = ndimage.distance_transform_edt(
            off_path, return_distances=False, return_indices=True
        )
        if seen is not None:
            seen.update(box=box[0], off_path=off_path, ir=ir, ic=ic)
    nearest = sub_owner[ir, ic]
    return np.bincount(nearest[sub_covered], minlength=n)[:n] * pitch * pitch


def _section_paths(
    gpaths: list[GridPath],
    areas_mm2: np.ndarray,
    mask: np.ndarray,
    pitch: float,
    height_mm: float,
    line_width_mm: float,
    walk: bool,
) -> tuple[ExtrusionPath, ...]:
    """The section's paths in mm, with their hops and flow."""
    hop_cells = SHORT_HOP_MM / pitch
    out = []
    for k, gp in enumerate(gpaths):
        hop = False
        if k + 1 < len(gpaths):
            a, b = gp.end, gpaths[k + 1].start
            hop = float(np.hypot(*(b - a))) <= hop_cells and _over(mask, a, b)
        out.append(_to_mm(gp, pitch, height_mm, walk, hop, float(areas_mm2[k]), line_width_mm))
    return tuple(out)


def _over(mask: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """True when the straight move ``a``→``b`` (grid units) stays over cells of ``mask``.

    Sampled every quarter cell, each sample with a margin of a tenth of a
    cell (rounding of the written coordinates): a hop that leaves the mix's
    own area even for one cell must be retracted.
    """
    n = max(int(np.ceil(4 * float(np.hypot(*(b - a))))), 1) + 1
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = a + t * (b - a)
    rows, cols = mask.shape
    for dr, dc in ((-0.1, -0.1), (-0.1, 0.1), (0.1, -0.1), (0.1, 0.1)):
        q = np.floor(pts + (dr + 0.5, dc + 0.5)).astype(int)
        inside = (q[:, 0] >= 0) & (q[:, 0] < rows) & (q[:, 1] >= 0) & (q[:, 1] < cols)
        if not inside.all() or not mask[q[:, 0], q[:, 1]].all():
            return False
    return True


def _to_mm(
    gp: GridPath,
    pitch: float,
    height_mm: float,
    walk: bool,
    hop: bool,
    area_mm2: float,
    line_width_mm: float,
) -> ExtrusionPath:
    v = gp.verts
    pts = np.empty((len(v), 2), float)
    pts[:, 0] = (v[:, 1] + 0.5) * pitch
    pts[:, 1] = height_mm - (v[:, 0] + 0.5) * pitch
    idx = np.asarray(gp.index, np.int64)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    flow = np.ones(len(seg))
    if gp.flow is not None:
        # A centre line is as wide as its stroke (one or two lines).
        flow = np.asarray(gp.flow, float)
    elif walk:
        # One subgrid cell per step: a diagonal step is √2 long, so it gets
        # 1/√2 of the flow per mm (the volume of one point per step).
        per_step = np.diff(idx) * 2 * pitch
        flow = np.minimum(per_step / np.maximum(seg, 1e-12), 1.0)
    # One layer of material over the area the path stands for: lines that
    # overlap (rings of a narrow region, links, strands at a neck) or leave a
    # little bare beside them get a flow that puts the area's volume down.
    extruded_mm2 = float((seg * flow).sum()) * line_width_mm
    if extruded_mm2 > 0 and area_mm2 > 0:
        scale = area_mm2 / extruded_mm2
        if gp.flow is not None:
            flow = np.clip(flow * scale, centreline.FLOW_MIN, centreline.FLOW_MAX)
        else:
            flow = flow * min(max(scale, FLOW_MIN), FLOW_MAX)
    if np.abs(flow - 1.0).max() < 1e-3:
        flow = None
    centre = gp.flow is not None
    return ExtrusionPath(pts, idx, bool(gp.closed), flow=flow, hop_after=hop, centre_line=centre)


def _stats(layers: list[Layer]) -> dict[str, Any]:
    per_layer = []
    for layer in layers:
        paths = [p for s in layer.sections for p in s.paths]
        extruded = sum(p.length_mm for p in paths)
        travel = 0.0
        for a, b in zip(paths, paths[1:]):
            travel += float(np.hypot(*(b.points[0] - a.points[-1])))
        per_layer.append(
            {
                "paths": len(paths),
                "points_extruded": int(sum(p.n_points for p in paths)),
                "extruded_length_mm": round(extruded, 3),
                "travel_length_mm": round(travel, 3),
            }
        )
    ext = sum(pl["extruded_length_mm"] for pl in per_layer)
    trav = sum(pl["travel_length_mm"] for pl in per_layer)
    return {
        "paths": sum(pl["paths"] for pl in per_layer),
        "points_extruded": sum(pl["points_extruded"] for pl in per_layer),
        "extruded_length_mm": round(ext, 3),
        "travel_length_mm": round(trav, 3),
        "travel_ratio": round(trav / ext, 4) if ext > 0 else 0.0,
        "per_layer": per_layer,
    }
