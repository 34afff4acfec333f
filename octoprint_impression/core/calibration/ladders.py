"""The retraction ladder and the switch-ahead ladders.

The paper found its 15 points of early retraction and its 15 / 35 points of
switch-ahead "by trial and error".  A ladder prints the trials side by side:
rows of small squares (concentric rings, as in a painting), each row with
another setting, and beside row ``n`` a tally of ``n`` short ticks (every
fifth one longer) so the rows can be told apart on the plate.  Row 1 is at
the back of the bed.

*Retraction ladder.*  One mix; each row is a few squares joined by travels
longer than 2 mm (so every square ends with an early retraction), with its
own ``(points, length)``.  The cleanest row (no strings, no blobs at the
square ends, full corners) is the setting to keep.

*Switch-ahead ladders.*  Each row is a lead-in square and a square of mix A,
then a square of mix B; B is commanded the row's number of points before A's
end, so the transition lands at the centre of A's square (switched too
early) or on the outer rings of B's (too late).  The ``"single"`` ladder
switches into a single filament (``switch_ahead.points_single``), the
``"blend"`` ladder into a blend (``points_mixed``).  Between rows the switch
back to A is commanded at B's end, so its transition lands in the next row's
lead-in square and ticks, not in the squares being judged.

Both return a :class:`~.job.CalibrationJob` whose key has, per row, the
setting and ``apply``: the dotted settings to store when the user picks it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from ..colorplan.model import ColorPlan, PlanMix
from ..config import Mix, Settings
from ..errors import ConfigError
from ..palette import plan_mixes
from ..toolpath.model import ExtrusionPath, Layer, Section, Toolpath
from ..toolpath.planner import plan_toolpath
from .job import CalibrationJob, bed_box, bed_transform
from .swatches import CALIBRATION_LAYERS, _calibration_settings

__all__ = [
    "DEFAULT_RETRACTION_LENGTHS_MM",
    "DEFAULT_RETRACTION_POINTS",
    "DEFAULT_SWITCH_POINTS",
    "retraction_ladder",
    "switch_ladder",
    "transition_volume_mm3",
]

DEFAULT_RETRACTION_POINTS = (5, 10, 15, 20, 25)
DEFAULT_RETRACTION_LENGTHS_MM = (2.0, 4.0, 6.0)
DEFAULT_SWITCH_POINTS = (5, 10, 15, 20, 25, 30, 35, 40, 45)

#: Tally ticks: spacing, and lengths (every fifth tick is the full row height).
TICK_PITCH_MM = 0.8
TICK_SHORT = 0.6
MARKER_GAP_MM = 2.0
ROW_GAP_MM = 3.0


def transition_volume_mm3(points: int, settings: Settings, point_pitch_mm: float) -> float:
    """The melt volume of ``points`` points at the regular layer height.

    ``points × line_width × layer_height × point_pitch``: the inverse of the
    writer's ``switch_ahead.transition_volume_mm3`` (which divides the volume
    by the same product and rounds up).
    """
    p = settings.print
    return float(points * p.line_width_mm * p.layer_height_mm * point_pitch_mm)


@lru_cache(maxsize=16)
def _square_paths(side_cells: int, pitch: float) -> tuple[ExtrusionPath, ...]:
    """The painting planner's concentric rings of one square, origin at its corner."""
    cells = np.zeros((side_cells, side_cells), np.int16)
    dummy = PlanMix(Mix("square", (1.0,)), (50.0, 0.0, 0.0), "#777777")
    side = side_cells * pitch
    plan = ColorPlan(cells, np.zeros_like(cells, bool), (dummy,), (0,), pitch, side, side)
    one_layer = Settings()
    one_layer = dataclasses.replace(
        one_layer,
        print=dataclasses.replace(one_layer.print, layers=1, line_width_mm=2 * pitch),
    )
    tp = plan_toolpath(plan, one_layer)
    return tp.layers[0].sections[0].paths


def _moved(paths: Sequence[ExtrusionPath], dx: float, dy: float) -> tuple[ExtrusionPath, ...]:
    # replace keeps what the planner said about each path (hops, flow)
    return tuple(dataclasses.replace(p, points=p.points + (dx, dy)) for p in paths)


def _ticks(n: int, x0: float, y0: float, height: float, pitch: float) -> tuple[ExtrusionPath, ...]:
    """``n`` vertical ticks from ``x0``; every fifth is ``height`` long, the others shorter."""
    out = []
    for k in range(n):
        h = height if (k + 1) % 5 == 0 else height * TICK_SHORT
        steps = max(2, int(round(h / pitch)))
        x = x0 + k * TICK_PITCH_MM
        out.append(
            ExtrusionPath(np.array([[x, y0], [x, y0 + steps * pitch]]), np.array([0, steps]))
        )
    return tuple(out)


def _marker_width(rows: int, pitch: float) -> float:
    return (rows - 1) * TICK_PITCH_MM + 2 * pitch


def _layers(settings: Settings, sections: tuple[Section, ...]) -> tuple[Layer, ...]:
    """Every layer prints the same sections in the same order (row 1 first)."""
    pr = settings.print
    layers, z = [], 0.0
    for i in range(pr.layers):
        h = pr.first_layer_height_mm if i == 0 else pr.layer_height_mm
        z += h
        layers.append(Layer(i, round(z, 6), h, sections))
    return tuple(layers)


def _toolpath_stats(layers: tuple[Layer, ...]) -> dict[str, Any]:
    paths = [p for layer in layers for s in layer.sections for p in s.paths]
    return {
        "paths": len(paths),
        "points_extruded": int(sum(p.n_points for p in paths)),
        "extruded_length_mm": round(sum(p.length_mm for p in paths), 3),
    }


def _find_mix(settings: Settings, name: str) -> Mix:
    for mix in settings.palette.mixes:
        if mix.name == name:
            return mix
    known = ", ".join(m.name for m in settings.palette.mixes)
    raise ConfigError("mix", f"no mix named {name!r} in the palette (known: {known})")


def _is_blend(mix: Mix) -> bool:
    return sum(1 for r in mix.ratios if r > 0) >= 2


def _positive_points(points: Sequence[int], what: str) -> tuple[int, ...]:
    pts = tuple(int(p) for p in points)
    if not pts:
        raise ConfigError(what, "give at least one number of points")
    if any(p < 0 or p > 1000 for p in pts):
        raise ConfigError(what, "points must be within 0..1000")
    return pts


def _retraction_lengths(
    settings: Settings, lengths_mm: Sequence[float] | None, spacing_mm: float, squares: int
) -> tuple[float, ...]:
    """The retraction ladder's lengths (the settings' one for ``None``), its arguments checked."""
    lengths = (settings.retraction.length_mm,) if lengths_mm is None else tuple(lengths_mm)
    if not lengths or any(not 0 < length <= 20 for length in lengths):
        raise ConfigError("lengths_mm", "retraction lengths must be within (0, 20] mm")
    if spacing_mm <= 2.0:
        raise ConfigError("spacing_mm", "must exceed 2 mm, or the travels are not retracted")
    if not 1 <= squares <= 20:
        raise ConfigError("squares", "must be within 1..20")
    return lengths


def _ladder_toolpath(
    settings: Settings,
    eff: Settings,
    mixes: Sequence[Mix],
    sections: tuple[Section, ...],
    width_mm: float,
    height_mm: float,
) -> Toolpath:
    """A ladder's toolpath: the same sections on every layer of ``eff``, in the mixes given."""
    planned = plan_mixes(settings.palette, list(mixes))
    layer_list = _layers(eff, sections)
    pitch = eff.print.line_width_mm / 2.0
    return Toolpath(
        layer_list, planned, np.zeros((0, 2)), round(width_mm, 6), round(height_mm, 6),
        eff.print.line_width_mm, pitch, _toolpath_stats(layer_list),
    )  # fmt: skip


def retraction_ladder(
    settings: Settings,
    *,
    points: Sequence[int] = DEFAULT_RETRACTION_POINTS,
    lengths_mm: Sequence[float] | None = DEFAULT_RETRACTION_LENGTHS_MM,
    mix: str | None = None,
    squares: int = 4,
    square_mm: float = 4.0,
    spacing_mm: float = 5.0,
    layers: int = CALIBRATION_LAYERS,
) -> CalibrationJob:
    """Rows of squares joined by travels, one early-retraction setting per row.

    Parameters
    ----------
    settings
        The user's settings (retraction speed and z-hop stay theirs).
    points, lengths_mm
        Rows are every ``(points, length)`` pair, lengths outer: row 1 is
        ``(points[0], lengths_mm[0])``.  ``lengths_mm=None`` keeps the
        settings' length.
    mix
        The mix printed (default: the palette's first).
    squares, square_mm, spacing_mm
        Squares per row, their side, and the travel between them (above
        2 mm, so every square is retracted).
    layers
        Layers printed.

    Returns
    -------
    CalibrationJob
        ``key`` rows: ``row`` (1-based, = ticks), ``points``, ``length_mm``,
        ``bed_mm`` and ``apply`` = ``{"retraction.points": p,
        "retraction.length_mm": l}``.

    Raises
    ------
    ConfigError, PlacementError
    """
    eff = _calibration_settings(settings, layers)
    pts = _positive_points(points, "points")
    lengths = _retraction_lengths(settings, lengths_mm, spacing_mm, squares)
    chosen = _find_mix(settings, mix) if mix else settings.palette.mixes[0]
    pitch = eff.print.line_width_mm / 2.0
    side = max(8, int(round(square_mm / pitch)))
    side_mm = side * pitch
    rows = [(p, float(length)) for length in lengths for p in pts]
    n = len(rows)
    marker = _marker_width(n, pitch)
    x_sq = marker + MARKER_GAP_MM
    width = x_sq + squares * side_mm + (squares - 1) * spacing_mm
    height = n * side_mm + (n - 1) * ROW_GAP_MM

    paths: list[ExtrusionPath] = []
    boxes = []
    for r, (p, length) in enumerate(rows):
        y0 = height - side_mm - r * (side_mm + ROW_GAP_MM)
        row_paths = list(_ticks(r + 1, pitch, y0, side_mm, pitch))
        for k in range(squares):
            row_paths += _moved(_square_paths(side, pitch), x_sq + k * (side_mm + spacing_mm), y0)
        # The row's own retraction, as data the writer reads.
        paths += [
            dataclasses.replace(path, retract_points=p, retract_mm=length) for path in row_paths
        ]
        boxes.append((0.0, y0, width, y0 + side_mm))

    toolpath = _ladder_toolpath(settings, eff, [chosen], (Section(0, tuple(paths)),), width, height)
    transform = bed_transform(toolpath, eff)
    key = []
    comments = [
        f"CALIBRATION: retraction ladder, mix {chosen.name}, {n} rows of {squares} squares of "
        f"{side_mm:g} mm, {spacing_mm:g} mm travels; row n has n ticks at its left, row 1 at the back"
    ]
    for r, ((p, length), box) in enumerate(zip(rows, boxes)):
        bed = bed_box(transform, *box)
        key.append(
            {
                "row": r + 1,
                "ticks": r + 1,
                "points": p,
                "length_mm": length,
                "bed_mm": bed,
                "apply": {"retraction.points": p, "retraction.length_mm": length},
            }
        )
        comments.append(
            f"ROW:{r + 1} retraction {p} points, {length:g} mm at Y{bed[1]:.2f}..{bed[3]:.2f}"
        )
    summary = {"rows": n, "mix": chosen.name, "squares_per_row": squares, "layers": layers,
               "size_mm": [toolpath.width_mm, toolpath.height_mm]}  # fmt: skip
    return CalibrationJob("retraction", toolpath, eff, tuple(key), tuple(comments), summary)


def _default_pair(settings: Settings, kind: str) -> tuple[Mix, Mix]:
    singles = [m for m in settings.palette.mixes if not _is_blend(m)]
    blends = [m for m in settings.palette.mixes if _is_blend(m)]
    if kind == "single":
        if len(singles) < 2:
            raise ConfigError(
                "palette.mixes", "the single-filament switch ladder needs two single-filament mixes"
            )
        return singles[0], singles[1]
    if not blends or not (singles or len(blends) >= 2):
        raise ConfigError("palette.mixes", "the blend switch ladder needs a blend and another mix")
    target = blends[0]
    source = singles[0] if singles else blends[1]
    return source, target


def _switch_pair(settings: Settings, kind: str, mixes: tuple[str, str] | None) -> tuple[Mix, Mix]:
    """Mixes A and B of a switch ladder: the ones named, checked against ``kind``, or the defaults."""
    if not mixes:
        return _default_pair(settings, kind)
    a, b = (_find_mix(settings, name) for name in mixes)
    if a.name == b.name:
        raise ConfigError("mixes", "the two mixes must differ")
    if _is_blend(b) != (kind == "blend"):
        want = "a blend" if kind == "blend" else "a single filament"
        raise ConfigError("mixes", f"the {kind} ladder switches into {want}; {b.name} is not")
    return a, b


def _switch_key(
    kind: str,
    a: Mix,
    b: Mix,
    pts: tuple[int, ...],
    beds: list[Any],
    eff: Settings,
) -> tuple[list[dict[str, Any]], list[str]]:
    """The switch ladder's key rows and G-code comments, one per row on the bed."""
    pitch = eff.print.line_width_mm / 2.0
    setting = _switch_setting(kind)
    key = []
    comments = [
        f"CALIBRATION: switch-ahead ladder ({kind}), {a.name} to {b.name}, {len(pts)} rows; each row: "
        f"ticks, lead-in and square of {a.name}, then a square of {b.name}; row n has n ticks"
    ]
    for r, (p, bed) in enumerate(zip(pts, beds)):
        volume = transition_volume_mm3(p, eff, pitch)
        key.append(
            {
                "row": r + 1,
                "ticks": r + 1,
                "points": p,
                "from": a.name,
                "to": b.name,
                "transition_volume_mm3": round(volume, 4),
                "bed_mm": bed,
                "apply": {setting: p},
            }
        )
        comments.append(
            f"ROW:{r + 1} switch {p} points ahead ({volume:.3f} mm3) at Y{bed[1]:.2f}..{bed[3]:.2f}"
        )
    return key, comments


def _switch_setting(kind: str) -> str:
    return "switch_ahead.points_single" if kind == "single" else "switch_ahead.points_mixed"


def switch_ladder(
    settings: Settings,
    *,
    kind: str = "blend",
    points: Sequence[int] = DEFAULT_SWITCH_POINTS,
    mixes: tuple[str, str] | None = None,
    square_mm: float = 6.0,
    lead_mm: float = 3.0,
    gap_mm: float = 1.0,
    layers: int = CALIBRATION_LAYERS,
) -> CalibrationJob:
    """Rows switching from mix A to mix B, one switch-ahead point count per row.

    Parameters
    ----------
    settings
        The user's settings.
    kind
        ``"single"``: B is one filament (default A, B: the palette's first two
        single-filament mixes), the row's points go to
        ``switch_ahead.points_single``; ``"blend"``: B is a blend (default:
        the first single filament to the first blend), to ``points_mixed``.
    points
        One row per value (row 1 first).
    mixes
        ``(A, B)`` mix names instead of the defaults; B must match ``kind``.
    square_mm, lead_mm, gap_mm
        The squares judged, the lead-in square and the gap between squares.
    layers
        Layers printed.

    Returns
    -------
    CalibrationJob
        ``key`` rows: ``row``, ``ticks``, ``points``, ``from``, ``to``,
        ``transition_volume_mm3`` (the points' melt volume at the regular
        layer height), ``bed_mm`` and ``apply`` =
        ``{"switch_ahead.points_single" or "switch_ahead.points_mixed": p}``.
        The volume is reported, not applied: stored as
        ``switch_ahead.transition_volume_mm3`` it would replace *both* point
        counts.

    Raises
    ------
    ConfigError, PlacementError
    """
    if kind not in ("single", "blend"):
        raise ConfigError("kind", f"must be single or blend, got {kind!r}")
    eff = _calibration_settings(settings, layers)
    pts = _positive_points(points, "points")
    a, b = _switch_pair(settings, kind, mixes)
    pitch = eff.print.line_width_mm / 2.0
    side = max(8, int(round(square_mm / pitch)))
    lead = max(6, int(round(lead_mm / pitch)))
    side_mm, lead_mm_ = side * pitch, lead * pitch
    gap = max(0.0, gap_mm)
    n = len(pts)
    marker = _marker_width(n, pitch)
    x_lead = marker + MARKER_GAP_MM
    x_a = x_lead + lead_mm_ + gap
    x_b = x_a + side_mm + gap
    width = x_b + side_mm
    height = n * side_mm + (n - 1) * ROW_GAP_MM

    sections: list[Section] = []
    boxes = []
    for r, p in enumerate(pts):
        y0 = height - side_mm - r * (side_mm + ROW_GAP_MM)
        a_paths = (
            _ticks(r + 1, pitch, y0, side_mm, pitch)
            + _moved(_square_paths(lead, pitch), x_lead, y0 + (side_mm - lead_mm_) / 2)
            + _moved(_square_paths(side, pitch), x_a, y0)
        )
        b_paths = _moved(_square_paths(side, pitch), x_b, y0)
        # The row's switch-ahead, as data the writer reads; back to A at B's
        # end with none: that transition lands in the next row's lead-in.
        sections += [Section(0, a_paths, switch_points=p), Section(1, b_paths, switch_points=0)]
        boxes.append((0.0, y0, width, y0 + side_mm))

    toolpath = _ladder_toolpath(settings, eff, [a, b], tuple(sections), width, height)
    transform = bed_transform(toolpath, eff)
    setting = _switch_setting(kind)
    key, comments = _switch_key(kind, a, b, pts, [bed_box(transform, *box) for box in boxes], eff)
    summary = {"rows": n, "kind": kind, "from": a.name, "to": b.name, "layers": layers,
               "size_mm": [toolpath.width_mm, toolpath.height_mm], "setting": setting}  # fmt: skip
    return CalibrationJob("switch", toolpath, eff, tuple(key), tuple(comments), summary)
