"""The swatch card: one square per palette mix, printed like a painting.

The paper's test print is "a set of squares next to each other".  The card is
a :class:`~..colorplan.model.ColorPlan` with one square region per mix (small gaps of no
paint between them), in the palette's colour order (the least summed ΔE00
order of :func:`~..image.color_order.color_order`, as a painting orders its mixes),
planned with concentric rings and three layers and written by the painting
writer, so the same switch-ahead lands where it lands in a painting.

The card's layout (:class:`CardLayout`) is also what the photo measurement
(:mod:`.measure`) samples: square ``i`` is the ``i``-th in print order, laid
out row by row from the top left.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import color
from ..colorplan.model import NO_PAINT, ColorPlan
from ..config import MARLIN_INPLACE, MARLIN_VTOOLS, Mix, Settings
from ..errors import ConfigError, PlacementError
from ..gcode.dialects import MARLIN_MIXING_VIRTUAL_TOOLS, get_dialect
from ..image.color_order import color_order
from ..palette import gamut_mixes, gamut_size, plan_mixes, predict_lab
from ..toolpath.planner import plan_toolpath
from .job import CalibrationJob, bed_box, bed_transform

__all__ = [
    "CardLayout",
    "SwatchSquare",
    "card_layout",
    "check_gamut_fits",
    "gamut_card",
    "swatch_card",
]

#: The paper prints three layers: one is too brittle to take off the bed.
CALIBRATION_LAYERS = 3


@dataclass(frozen=True)
class SwatchSquare:
    """One square of a card, in painting mm (origin bottom-left, y up)."""

    index: int
    name: str
    ratios: tuple[float, ...]
    row: int
    col: int
    box_mm: tuple[float, float, float, float]  # x0, y0, x1, y1
    predicted_lab: tuple[float, float, float]  # the mixing model, ignoring any measurement
    plan_lab: tuple[float, float, float]  # what a painting assumes (a measurement wins)
    measured_color: str | None = None

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["ratios"] = list(self.ratios)
        d["box_mm"] = list(self.box_mm)
        d["predicted_lab"] = [round(v, 3) for v in self.predicted_lab]
        d["plan_lab"] = [round(v, 3) for v in self.plan_lab]
        d["predicted_hex"] = color.lab_to_hex(self.predicted_lab)
        return d


@dataclass(frozen=True)
class CardLayout:
    """Where each square of a swatch card is.

    Attributes
    ----------
    width_mm, height_mm
        The printed card (its outer corners are the photo's four corners).
    square_mm, gap_mm
        Square side and the gap between squares (both whole cells).
    columns, rows
        The grid of squares.
    squares
        In print order, row by row from the top left.
    """

    width_mm: float
    height_mm: float
    square_mm: float
    gap_mm: float
    columns: int
    rows: int
    cell_pitch_mm: float
    squares: tuple[SwatchSquare, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "width_mm": self.width_mm,
            "height_mm": self.height_mm,
            "square_mm": self.square_mm,
            "gap_mm": self.gap_mm,
            "columns": self.columns,
            "rows": self.rows,
            "cell_pitch_mm": self.cell_pitch_mm,
            "squares": [s.to_dict() for s in self.squares],
        }


def _rounded(lab: Sequence[float]) -> tuple[float, float, float]:
    # Rounded once here, so a layout survives its JSON unchanged.
    return (round(float(lab[0]), 3), round(float(lab[1]), 3), round(float(lab[2]), 3))


def _calibration_settings(settings: Settings, layers: int) -> Settings:
    """The user's settings with the calibration's layers and concentric rings."""
    if not 1 <= layers <= 50:
        raise ConfigError("layers", f"must be within 1..50, got {layers}")
    return dataclasses.replace(
        settings,
        print=dataclasses.replace(settings.print, layers=layers),
        toolpath=dataclasses.replace(settings.toolpath, strategy="contour"),
    )


def _cells(length_mm: float, pitch: float, what: str, minimum: int) -> int:
    n = int(round(length_mm / pitch))
    if n < minimum:
        raise ConfigError(what, f"must be at least {minimum * pitch:g} mm, got {length_mm:g}")
    return n


#: Above this many mixes the card is ordered by one greedy chain: the painting's
#: order search (every start, then 2-opt) grows as n⁴ and takes most of a minute
#: at 66 mixes, a 0.1 grid of three inlets.
GREEDY_ORDER_ABOVE = 16


def _order(lab: np.ndarray) -> tuple[int, ...]:
    n = len(lab)
    if n <= GREEDY_ORDER_ABOVE:
        return color_order(lab)
    dist = color.delta_e00(lab[:, None, :], lab[None, :, :])
    path = [int(np.argmax(lab[:, 0]))]  # lighter end first, as color_order does
    left = set(range(n)) - {path[0]}
    while left:
        nxt = min(left, key=lambda j: (dist[path[-1], j], j))
        path.append(nxt)
        left.remove(nxt)
    return tuple(path)


def _default_columns(n: int) -> int:
    """A full rectangle when one is not too long (a card's outline is then its
    four corners, which the photo measurement finds), else ``ceil(sqrt(n))``."""
    for cols in range(math.ceil(math.sqrt(n)), n + 1):
        if n % cols == 0 and cols <= 3 * (n // cols):
            return cols
    return math.ceil(math.sqrt(n))


def card_layout(
    settings: Settings,
    *,
    mixes: Sequence[Mix] | None = None,
    square_mm: float = 10.0,
    gap_mm: float = 1.0,
    columns: int | None = None,
) -> CardLayout:
    """The layout of a swatch card (cheap: no toolpath).

    Parameters
    ----------
    settings
        Supplies the palette (inlets for the predictions) and the line width.
    mixes
        The mixes on the card (default: the palette's).
    square_mm, gap_mm
        Square side and gap, rounded to whole cells (half a line width).
    columns
        Squares per row (default: a full rectangle at most three times as
        wide as tall, e.g. 3 x 2 for six mixes, 5 x 3 for fifteen; else
        ``ceil(sqrt(n))``).

    Raises
    ------
    ConfigError
        No mixes, a square smaller than four lines, a negative gap.
    PlacementError
        The card is larger than the bed.
    """
    mixes = tuple(settings.palette.mixes if mixes is None else mixes)
    if not mixes:
        raise ConfigError("palette.mixes", "a swatch card needs at least one mix")
    pitch = settings.print.line_width_mm / 2.0
    sq = _cells(square_mm, pitch, "square_mm", 8)
    if gap_mm < 0:
        raise ConfigError("gap_mm", "must not be negative")
    gap = int(round(gap_mm / pitch))
    n = len(mixes)
    cols = columns if columns is not None else _default_columns(n)
    if not 1 <= cols <= n:
        raise ConfigError("columns", f"must be within 1..{n}, got {cols}")
    rows = math.ceil(n / cols)
    width = (cols * sq + (cols - 1) * gap) * pitch
    height = (rows * sq + (rows - 1) * gap) * pitch
    bed = settings.machine
    if width > bed.bed_width_mm + 1e-6 or height > bed.bed_depth_mm + 1e-6:
        # Before the predictions and the colour order: thousands of squares cost both.
        raise PlacementError(
            f"a {width:.0f}×{height:.0f} mm card of {n} squares does not fit the "
            f"{bed.bed_width_mm:g}×{bed.bed_depth_mm:g} mm bed; use smaller squares or gaps"
            + (" or other columns" if columns is not None else "")
        )

    planned = plan_mixes(settings.palette, mixes)
    order = _order(np.array([m.lab for m in planned]))
    squares = []
    for i, m in enumerate(order):
        r, c = divmod(i, cols)
        x0 = c * (sq + gap) * pitch
        y1 = height - r * (sq + gap) * pitch
        mix = mixes[m]
        squares.append(
            SwatchSquare(
                index=i,
                name=mix.name,
                ratios=tuple(float(v) for v in mix.normalised()),
                row=r,
                col=c,
                box_mm=(
                    round(x0, 6),
                    round(y1 - sq * pitch, 6),
                    round(x0 + sq * pitch, 6),
                    round(y1, 6),
                ),  # fmt: skip
                predicted_lab=_rounded(predict_lab(settings.palette, mix.ratios)),
                plan_lab=_rounded(planned[m].lab),
                measured_color=mix.measured_color,
            )
        )
    return CardLayout(
        width_mm=round(width, 6),
        height_mm=round(height, 6),
        square_mm=sq * pitch,
        gap_mm=gap * pitch,
        columns=cols,
        rows=rows,
        cell_pitch_mm=pitch,
        squares=tuple(squares),
    )


def swatch_card(
    settings: Settings,
    *,
    mixes: Sequence[Mix] | None = None,
    square_mm: float = 10.0,
    gap_mm: float = 1.0,
    columns: int | None = None,
    layers: int = CALIBRATION_LAYERS,
    kind: str = "swatches",
) -> CalibrationJob:
    """The swatch card: one square per mix, concentric rings, in colour order.

    Parameters
    ----------
    settings
        The user's settings (palette, print, machine, switch-ahead …).
    mixes, square_mm, gap_mm, columns
        As for :func:`card_layout`.
    layers
        Layers printed (the paper: 3).
    kind
        Name of the job in its key (``"swatches"`` or ``"gamut"``).

    Returns
    -------
    CalibrationJob
        ``key``: one entry per square (``index``, ``name``, ``ratios``,
        ``row``, ``col``, ``box_mm`` on the card, ``bed_mm`` on the bed,
        ``predicted_lab`` / ``predicted_hex``, ``measured_color``);
        ``summary["layout"]``: :meth:`CardLayout.to_dict`.  G-code comments
        ``;SWATCH:<i> <name> at X<x0>..<x1> Y<y0>..<y1>`` (bed mm).

    Raises
    ------
    ConfigError, PlacementError
    """
    eff = _calibration_settings(settings, layers)
    layout = card_layout(eff, mixes=mixes, square_mm=square_mm, gap_mm=gap_mm, columns=columns)
    pitch = layout.cell_pitch_mm
    rows = int(round(layout.height_mm / pitch))
    cols = int(round(layout.width_mm / pitch))
    cells = np.full((rows, cols), NO_PAINT, np.int16)
    # By name and ratios: a grid mix may share a name with a palette mix of other ratios.
    by_key = {
        (m.name, tuple(round(float(r), 6) for r in m.normalised())): m
        for m in (settings.palette.mixes if mixes is None else mixes)
    }
    card_mixes = []
    for sq in layout.squares:
        x0, y0, x1, y1 = sq.box_mm
        c0, c1 = int(round(x0 / pitch)), int(round(x1 / pitch))
        r0, r1 = (
            int(round((layout.height_mm - y1) / pitch)),
            int(round((layout.height_mm - y0) / pitch)),
        )
        cells[r0:r1, c0:c1] = sq.index
        card_mixes.append(by_key[(sq.name, tuple(round(r, 6) for r in sq.ratios))])
    planned = plan_mixes(settings.palette, card_mixes)
    dialect = settings.machine.dialect
    eff = _within_the_tools(eff, len(planned))
    get_dialect(planned, eff)  # too many mixes for the firmware: refuse before planning
    plan = ColorPlan(
        cells=cells,
        excluded=np.zeros_like(cells, bool),
        mixes=planned,
        order=tuple(range(len(planned))),
        cell_pitch_mm=pitch,
        width_mm=layout.width_mm,
        height_mm=layout.height_mm,
        stats={"calibration": kind},
    )
    toolpath = plan_toolpath(plan, eff)
    transform = bed_transform(toolpath, eff)
    key = []
    comments = [
        f"CALIBRATION: {kind} card, {len(layout.squares)} squares of {layout.square_mm:g} mm, "
        f"gap {layout.gap_mm:g} mm, {layers} layers, {layout.columns} per row from the back left",
    ]
    comments.extend(_dialect_note(eff, dialect, len(planned)))
    for sq in layout.squares:
        entry = sq.to_dict()
        entry["bed_mm"] = bed_box(transform, *sq.box_mm)
        key.append(entry)
        bx0, by0, bx1, by1 = entry["bed_mm"]
        comments.append(
            f"SWATCH:{sq.index} {sq.name} at X{bx0:.2f}..{bx1:.2f} Y{by0:.2f}..{by1:.2f}"
        )
    summary = {
        "squares": len(layout.squares),
        "card_mm": [layout.width_mm, layout.height_mm],
        "layers": layers,
        "layout": layout.to_dict(),
        "dialect": eff.machine.dialect,
    }
    return CalibrationJob(kind, toolpath, eff, tuple(key), tuple(comments), summary)


def _dialect_note(settings: Settings, chosen: str, mixes: int) -> list[str]:
    """The card's comment when it is written in another dialect than the ``chosen`` one."""
    if settings.machine.dialect == chosen:
        return []
    first = settings.machine.first_vtool
    return [
        f"CALIBRATION: written {settings.machine.dialect}: its {mixes} squares would need "
        f"T{first}..T{first + mixes - 1}, beyond the last virtual tool of Marlin "
        f"(T{MARLIN_MIXING_VIRTUAL_TOOLS - 1})"
    ]


def _within_the_tools(settings: Settings, mixes: int) -> Settings:
    """The settings a card of ``mixes`` squares is written with.

    Marlin holds 16 virtual tools by default, and a full-gamut card of four inlets has 35
    squares.  Every Marlin mixing firmware also takes each mix set into one tool before its
    square (the marlin-inplace dialect: ``machine.first_vtool``, T0 by default), so such a
    card is written that way rather than refused; the paintings keep the dialect the user
    chose.
    """
    m = settings.machine
    if m.dialect != MARLIN_VTOOLS or m.first_vtool + mixes <= MARLIN_MIXING_VIRTUAL_TOOLS:
        return settings
    return dataclasses.replace(settings, machine=dataclasses.replace(m, dialect=MARLIN_INPLACE))


def check_gamut_fits(settings: Settings, step: float, square_mm: float, gap_mm: float) -> None:
    """Refuse a gamut card with more squares than fit the bed, before any mix is made.

    A fine ratio step on five inlets is millions of mixes: counted, not built.

    Raises
    ------
    PlacementError
        More squares of ``square_mm`` (``gap_mm`` apart) than fit the bed.
    """
    n = gamut_size(len(settings.palette.inlets), step)
    pitch = settings.print.line_width_mm / 2.0
    # In whole cells, as card_layout lays the card out (n squares take n gaps less one).
    square, gap = round(square_mm / pitch), round(max(gap_mm, 0.0) / pitch)
    bed = settings.machine
    if square + gap <= 0:
        return  # card_layout refuses the square itself

    def fit(length_mm: float) -> int:
        return max(int((length_mm / pitch + gap) / (square + gap) + 1e-6), 1)

    room = fit(bed.bed_width_mm) * fit(bed.bed_depth_mm)
    if n > room:
        raise PlacementError(
            f"a ratio step of {step:g} gives {n:,} squares, and at most {room} of "
            f"{square_mm:g} mm fit the {bed.bed_width_mm:g}×{bed.bed_depth_mm:g} mm bed; "
            "use a larger step or smaller squares"
        )


def gamut_card(
    settings: Settings,
    *,
    step: float = 0.25,
    square_mm: float = 6.0,
    gap_mm: float = 1.0,
    columns: int | None = None,
    layers: int = CALIBRATION_LAYERS,
) -> CalibrationJob:
    """The full-gamut card: one square per ratio on a grid of ``step``.

    ``step`` 0.25 gives 15 squares for three inlets, 35 for four (with
    marlin-vtools, a card of more squares than Marlin's 16 virtual tools is
    written in place).  A grid ratio equal to a palette mix *is* that mix (its
    name and measurement are kept).

    Raises
    ------
    ConfigError
        A step outside (0, 1]; more mixes than the dialect can hold.
    PlacementError
        More squares than fit the bed.
    """
    if not 0 < step <= 1:
        raise ConfigError("step", f"must be within (0, 1], got {step}")
    check_gamut_fits(settings, step, square_mm, gap_mm)
    mixes = gamut_mixes(settings.palette, step)
    return swatch_card(
        settings,
        mixes=mixes,
        square_mm=square_mm,
        gap_mm=gap_mm,
        columns=columns,
        layers=layers,
        kind="gamut",
    )
