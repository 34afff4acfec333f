"""The G-code formatter: owns the digits and writes only what changed.

The formatter is the one place that turns numbers into text.  It keeps the
last *written* (quantised) X, Y, Z and feed rate, so a move repeats no axis
that did not change and the writer can measure moves exactly as the printer
(and OctoPrint's analysis) will read them.  Extrusion is relative (``M83``):
each ``E`` is rounded to :data:`E_DIGITS` decimals and the rounding error is
carried to the next extruding move, so the filament written adds up to the
filament asked for, however many moves a painting has.

Single moves go through :meth:`GcodeFormatter.move`; a path's run of moves
through :meth:`GcodeFormatter.g1_xy` (with :meth:`~GcodeFormatter.quantise_xy`
and :meth:`~GcodeFormatter.carry_e`), the one fast path.  The formatter also
keeps every move it wrote (:meth:`~GcodeFormatter.written_moves`), which the
print-time model (:mod:`.estimate`) plans as the simulator plans the file.

Modelled on PrusaSlicer's ``GCodeFormatter`` and ``GCodeG1Formatter`` (3 digits
for XYZ, 5 for E; movements below the resolution produce no output).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import TextIO

import numpy as np

__all__ = [
    "E_DIGITS",
    "XYZ_DIGITS",
    "GcodeFormatter",
    "NullSink",
    "format_number",
]

#: Decimals of X, Y and Z (1 µm, far below any printer's resolution).
XYZ_DIGITS = 3
#: Decimals of E (10 nm of filament; relative E needs more than XYZ).
E_DIGITS = 5


def format_number(value: float, digits: int) -> str:
    """``value`` with at most ``digits`` decimals, trailing zeros dropped.

    >>> format_number(12.5, 3), format_number(-0.0001, 3), format_number(3.0, 5)
    ('12.5', '0', '3')
    """
    text = f"{value:.{digits}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    if text in ("-0", ""):
        return "0"
    return text


@lru_cache(maxsize=1 << 16)
def format_xyz(value: float) -> str:
    """:func:`format_number` with :data:`XYZ_DIGITS` (cached: a painting repeats its rows)."""
    return format_number(value, XYZ_DIGITS)


@lru_cache(maxsize=1 << 16)
def format_e(value: float) -> str:
    """:func:`format_number` with :data:`E_DIGITS` (cached)."""
    return format_number(value, E_DIGITS)


#: Moves from which :meth:`GcodeFormatter.g1_xy` builds the text on arrays
#: (:func:`g1_text`); shorter runs are written line by line, which is faster
#: for them (measured on a walk's many short paths).
_BULK_MOVES = 48

#: Integer digits the vectorised formatter writes (a larger value goes the slow way).
_INT_DIGITS = 7


def _scaled(values: np.ndarray, digits: int) -> np.ndarray:
    """``values`` times 10**digits rounded to integers, as ``f"{v:.{digits}f}"`` rounds.

    The product is rounded by ``rint``; where it lies within a millionth of
    a half (where the product's own rounding could tip it) the decimal text
    decides, so the result is always the formatted value's digits.
    """
    scaled = values * 10.0**digits
    k = np.rint(scaled).astype(np.int64)
    near_half = np.flatnonzero(np.abs(np.abs(scaled - np.floor(scaled)) - 0.5) < 1e-6)
    for j in near_half.tolist():
        k[j] = int(f"{values[j]:.{digits}f}".replace(".", ""))
    return k


#: Decimals of every word in :func:`g1_text` (X and Y have fewer; the zeros
#: they would add are trailing zeros, which are not written).
_DIGITS = max(XYZ_DIGITS, E_DIGITS)
_PLACES_INT = 10 ** np.arange(_INT_DIGITS - 1, -1, -1, dtype=np.int64)
_PLACES_FRAC = 10 ** np.arange(_DIGITS - 1, -1, -1, dtype=np.int64)


def g1_text(
    x: np.ndarray,
    y: np.ndarray,
    e: np.ndarray,
    feed: np.ndarray,
    words: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> str | None:
    """The lines ``G1 X… Y… E… F…`` of a run of moves, built on arrays at once.

    ``words`` says per move whether X, Y and F are written (E is written
    where it is not zero).  Every word is one row of a character matrix:
    space, letter, sign, :data:`_INT_DIGITS` integer digits, point and
    decimals, with a mask of the characters :func:`format_number` keeps (no
    leading zeros but one, no trailing zeros, no point without decimals, no
    ``-0``), so the numbers are exactly those of :func:`format_number`
    (``tests/core/test_gcode_format_bulk.py`` compares both).  ``None`` when
    a value is not finite or beyond :data:`_INT_DIGITS` integer digits (the
    caller then writes the lines one by one).
    """
    if not (np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(e).all()):
        return None
    n = x.size
    scale = 10**_DIGITS
    k = np.empty((n, 4), np.int64)
    k[:, 0] = _scaled(x, XYZ_DIGITS) * 10 ** (_DIGITS - XYZ_DIGITS)
    k[:, 1] = _scaled(y, XYZ_DIGITS) * 10 ** (_DIGITS - XYZ_DIGITS)
    k[:, 2] = _scaled(e, E_DIGITS) * 10 ** (_DIGITS - E_DIGITS)
    k[:, 3] = np.asarray(feed, np.int64) * scale
    mag = np.abs(k)
    whole, frac = mag // scale, mag % scale
    if whole.max() >= 10**_INT_DIGITS:
        return None
    x_new, y_new, f_new = words
    present = np.stack([x_new, y_new, e != 0.0, f_new], axis=1)
    width = 3 + _INT_DIGITS + 1 + _DIGITS
    chars = np.empty((n, 4, width), np.uint8)
    keep = np.empty((n, 4, width), bool)
    chars[:, :, 0] = ord(" ")
    chars[:, :, 1] = np.frombuffer(b"XYEF", np.uint8)
    chars[:, :, 2] = ord("-")
    keep[:, :, 0:2] = present[:, :, None]
    keep[:, :, 2] = k < 0
    ints = slice(3, 3 + _INT_DIGITS)
    chars[:, :, ints] = ord("0") + (whole[:, :, None] // _PLACES_INT) % 10
    keep[:, :, ints] = whole[:, :, None] >= _PLACES_INT
    keep[:, :, 2 + _INT_DIGITS] = True  # the units digit, even when 0
    point = 3 + _INT_DIGITS
    chars[:, :, point] = ord(".")
    keep[:, :, point] = frac > 0
    chars[:, :, point + 1 :] = ord("0") + (frac[:, :, None] // _PLACES_FRAC) % 10
    # A decimal is kept when it or one after it is not 0.
    keep[:, :, point + 1 :] = frac[:, :, None] % (_PLACES_FRAC * 10) != 0
    keep[:, :, 2:] &= present[:, :, None]
    line = np.empty((n, 3 + 4 * width), np.uint8)
    mask = np.empty(line.shape, bool)
    line[:, :2] = np.frombuffer(b"G1", np.uint8)
    line[:, 2:-1] = chars.reshape(n, -1)
    line[:, -1] = ord("\n")
    mask[:, :2] = mask[:, -1] = True
    mask[:, 2:-1] = keep.reshape(n, -1)
    return line[mask].tobytes().decode("ascii")


class NullSink:
    """A text stream that keeps nothing: for a run that wants only the figures.

    The formatter counts the lines and bytes itself, so writing a job into
    this measures it without holding its text.

    >>> NullSink().write("G1 X1\\n")
    6
    """

    def write(self, text: str) -> int:
        return len(text)


class GcodeFormatter:
    """Writes G-code lines to a text stream and counts them.

    Parameters
    ----------
    stream
        Any text stream (a file, ``io.StringIO``, :class:`NullSink`).

    Attributes
    ----------
    x, y, z
        Last written (quantised) position in mm, ``None`` until first written.
    lines, bytes
        Lines and UTF-8 bytes written so far (newline included).
    """

    def __init__(self, stream: TextIO) -> None:
        self._write = stream.write
        self.x: float | None = None
        self.y: float | None = None
        self.z: float | None = None
        self.feed_mm_min: int | None = None
        #: Extrusion asked for but not yet written (rounding, sub-resolution moves).
        self.e_residual = 0.0
        self.lines = 0
        self.bytes = 0
        #: Every move written, as rows (x, y, z, e, feed mm/s) after the move
        #: (NaN where unknown): blocks of rows, and single rows not yet blocked.
        self._blocks: list[np.ndarray] = []
        self._rows: list[tuple[float, float, float, float, float]] = []

    # ------------------------------------------------------------------ text

    def line(self, text: str) -> None:
        """Write one line (no newline in ``text``)."""
        data = text + "\n"
        self._write(data)
        self.lines += 1
        # G-code is ASCII except in comments; count UTF-8 bytes only when needed.
        self.bytes += len(data) if data.isascii() else len(data.encode("utf-8"))

    def lines_bulk(self, lines: list[str]) -> None:
        """Write many lines at once (the writer's fast path for a whole path)."""
        if not lines:
            return
        data = "\n".join(lines) + "\n"
        self._write(data)
        self.lines += len(lines)
        self.bytes += len(data) if data.isascii() else len(data.encode("utf-8"))

    def comment(self, text: str) -> None:
        """Write ``;text``; the caller is responsible for what ``text`` holds."""
        self.line(";" + text)

    # ------------------------------------------------------------------ moves

    def move(
        self,
        command: str,
        x: float | None = None,
        y: float | None = None,
        z: float | None = None,
        e: float | None = None,
        feed_mm_s: float | None = None,
        carry: bool = False,
    ) -> float | None:
        """Write a ``G0``/``G1`` with only the axes that change.

        Parameters
        ----------
        command
            ``"G0"`` (travel) or ``"G1"``.
        x, y, z
            Absolute target in mm; ``None`` keeps the axis.
        e
            Relative extrusion in mm of filament (negative retracts).
        feed_mm_s
            Feed rate in mm/s (written as ``F`` in mm/min when it changes).
        carry
            For extrusion along a path: add the rounding left over by earlier
            extrusions, and if the move is below the resolution, drop it and
            keep its filament for the next one rather than blob it in place.
            Retractions pass ``False`` so they are written exactly.

        Returns
        -------
        float or None
            The ``E`` value actually written (0.0 for none), or ``None`` when
            the move was dropped.
        """
        parts = [command]
        moved = False
        if x is not None:
            qx = round(x, XYZ_DIGITS)
            if qx != self.x:
                parts.append("X" + format_number(qx, XYZ_DIGITS))
                self.x = qx
                moved = True
        if y is not None:
            qy = round(y, XYZ_DIGITS)
            if qy != self.y:
                parts.append("Y" + format_number(qy, XYZ_DIGITS))
                self.y = qy
                moved = True
        if z is not None:
            qz = round(z, XYZ_DIGITS)
            if qz != self.z:
                parts.append("Z" + format_number(qz, XYZ_DIGITS))
                self.z = qz
                moved = True
        written_e: float | None = None
        if e is not None:
            if carry:
                total = e + self.e_residual
                if not moved:
                    self.e_residual = total
                    return None
                qe = round(total, E_DIGITS)
                self.e_residual = total - qe
            else:
                qe = round(e, E_DIGITS)
            if qe != 0.0:
                parts.append("E" + format_number(qe, E_DIGITS))
                written_e = qe
        if not moved and written_e is None:
            return None
        if feed_mm_s is not None:
            feed = int(round(feed_mm_s * 60.0))
            if feed != self.feed_mm_min:
                parts.append(f"F{feed}")
                self.feed_mm_min = feed
        self.line(" ".join(parts))
        self._rows.append((*self._position(), written_e or 0.0, (self.feed_mm_min or 0) / 60.0))
        return written_e if written_e is not None else 0.0

    def quantise_xy(self, values: np.ndarray) -> np.ndarray:
        """Coordinates as they will be written (rounded to :data:`XYZ_DIGITS`).

        The writer measures lengths and times on these, so they are the
        lengths the printer and OctoPrint's analysis read from the file.
        """
        return np.round(values, XYZ_DIGITS)

    def carry_e(self, amounts_mm: np.ndarray) -> tuple[np.ndarray, float]:
        """Relative ``E`` words for consecutive extruding moves, with the carry.

        Each written value is the difference of the rounded running total
        (plus the rounding left over by earlier moves), so rounding never
        accumulates; what is left is kept for the next extruding move.

        Parameters
        ----------
        amounts_mm
            Filament asked for, one value per move (mm).

        Returns
        -------
        words : numpy.ndarray
            The ``E`` of each move, rounded to :data:`E_DIGITS`.
        total : float
            The filament these words add up to (mm).

        Examples
        --------
        >>> import io
        >>> f = GcodeFormatter(io.StringIO())
        >>> words, total = f.carry_e(np.array([0.000004] * 3))
        >>> words.tolist(), total, round(f.e_residual, 9)
        ([0.0, 1e-05, 0.0], 1e-05, 2e-06)
        """
        if len(amounts_mm) == 0:
            return np.zeros(0), 0.0
        running = np.cumsum(amounts_mm) + self.e_residual
        written = np.round(running, E_DIGITS)
        total = float(written[-1])
        self.e_residual = float(running[-1]) - total
        return np.diff(written, prepend=0.0), total

    def g1_xy(
        self,
        xs: Sequence[float],
        ys: Sequence[float],
        es: Sequence[float],
        feeds_mm_min: Sequence[int],
    ) -> None:
        """Write a run of ``G1`` moves in the XY plane, only the words that change.

        The fast path for a whole path (PrusaSlicer's ``GCodeG1Formatter``
        plays the same part): one call per run of moves instead of one
        :meth:`move` per point, written at once.

        Parameters
        ----------
        xs, ys
            Quantised targets (from :meth:`quantise_xy`), one per move.
        es
            Relative ``E`` of each move (from :meth:`carry_e`, or a wipe's
            share of a retraction); ``0.0`` writes no ``E``.
        feeds_mm_min
            Feed rate of each move in mm/min (``F`` is written when it changes).

        Notes
        -----
        A move whose target equals the last written position is dropped; its
        ``E`` must be zero (a quantised zero-length move extrudes nothing).

        Examples
        --------
        >>> import io
        >>> out = io.StringIO()
        >>> f = GcodeFormatter(out)
        >>> f.x, f.y = 0.0, 0.0
        >>> f.g1_xy([1.0, 1.0, 1.0, 2.0], [0.0, 0.0, 0.5, 0.5],
        ...         [0.1, 0.0, 0.05, -1.0], [1200, 1200, 1200, 600])
        >>> print(out.getvalue(), end="")
        G1 X1 E0.1 F1200
        G1 Y0.5 E0.05
        G1 X2 E-1 F600
        """
        x = np.asarray(xs, dtype=float)
        y = np.asarray(ys, dtype=float)
        if x.size == 0:
            return
        e = np.asarray(es, dtype=float)
        fd = np.asarray(feeds_mm_min)
        nan = math.nan
        # Each move's start is the previous target (a dropped move equals it).
        x_new = x != np.concatenate([[nan if self.x is None else self.x], x[:-1]])
        y_new = y != np.concatenate([[nan if self.y is None else self.y], y[:-1]])
        moved = x_new | y_new
        keep = np.flatnonzero(moved)
        if keep.size == 0:
            return
        fk = fd[keep]
        f_new = fk != np.concatenate(
            [[-1 if self.feed_mm_min is None else self.feed_mm_min], fk[:-1]]
        )
        # A short run costs more as arrays than line by line (a walk's paths).
        text = None
        if keep.size >= _BULK_MOVES:
            text = g1_text(x[keep], y[keep], e[keep], fk, (x_new[keep], y_new[keep], f_new))
        if text is None:
            self._g1_lines(x[keep], y[keep], e[keep], fk, (x_new[keep], y_new[keep], f_new))
        else:
            self._write(text)
            self.lines += keep.size
            self.bytes += len(text)
        self.x, self.y, self.feed_mm_min = float(x[keep[-1]]), float(y[keep[-1]]), int(fk[-1])
        z = nan if self.z is None else self.z
        self._block(np.column_stack([x[keep], y[keep], np.full(keep.size, z), e[keep], fk / 60.0]))

    def _g1_lines(
        self,
        x: np.ndarray,
        y: np.ndarray,
        e: np.ndarray,
        feed: np.ndarray,
        words: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> None:
        """:meth:`g1_xy`'s lines one by one (numbers too large for :func:`g1_text`)."""
        lines: list[str] = []
        for xv, yv, ev, fv, xn, yn, fn in zip(
            x.tolist(), y.tolist(), e.tolist(), feed.tolist(), *(w.tolist() for w in words)
        ):
            line = "G1"
            if xn:
                line += " X" + format_xyz(xv)
            if yn:
                line += " Y" + format_xyz(yv)
            if ev != 0.0:
                line += " E" + format_e(ev)
            if fn:
                line += f" F{fv}"
            lines.append(line)
        self.lines_bulk(lines)

    # ------------------------------------------------------------------ what was written

    def _position(self) -> tuple[float, float, float]:
        nan = math.nan
        return (
            nan if self.x is None else self.x,
            nan if self.y is None else self.y,
            nan if self.z is None else self.z,
        )

    def _block(self, rows: np.ndarray) -> None:
        if self._rows:
            self._blocks.append(np.array(self._rows, dtype=float))
            self._rows = []
        self._blocks.append(rows)

    def written_moves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every move written so far, as the printer will execute them.

        Returns
        -------
        start, end : numpy.ndarray
            ``float`` (n, 3): X, Y, Z before and after each move (NaN where
            the position is unknown, after user G-code).
        e, feed_mm_s : numpy.ndarray
            ``float`` (n,): the ``E`` written and the feed rate in force.
        """
        self._block(np.zeros((0, 5)))
        table = np.concatenate(self._blocks) if self._blocks else np.zeros((0, 5))
        self._blocks = [table]
        end = table[:, :3]
        start = np.vstack([np.full((1, 3), math.nan), end[:-1]])
        return start, end, table[:, 3], table[:, 4]

    def forget_position(self) -> None:
        """After user G-code (homing, a park macro) the position is unknown."""
        self.x = self.y = self.z = None
        self.feed_mm_min = None
        # A row of NaN: the next move starts from an unknown position.
        nan = math.nan
        self._rows.append((nan, nan, nan, 0.0, 0.0))
