"""Rasterise deposited pieces of one layer into a piece-index image.

Each piece is a capsule: the segment swept by a disc of the line's width (a
bead with round ends), so corners close and lines at their own pitch cover
an area without gaps.  A pixel is covered when its *centre* lies inside a
capsule, computed exactly, scanline by scanline, in numpy: OpenCV's fills
add up to a pixel around every shape, which overstates coverage by a fifth
at 8 px/mm, and coverage is one of the figures we report.

Pieces are drawn in their order, so where they overlap the latest wins (or,
with ``first_wins``, the earliest); since ranks grow with print order, that
is a per-pixel maximum (minimum) of ranks, with no drawing loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PlacementError

__all__ = ["Grid", "rasterise"]

#: Refuse renders beyond this many pixels per side.
_MAX_PIXELS_PER_SIDE = 60_000
#: Expand at most this many (piece, row) spans or pixels at once (memory).
_CHUNK = 1 << 22


@dataclass(frozen=True)
class Grid:
    """A raster over the bed: pixel ``(row, col)`` centre at
    ``x = x0_mm + (col + 0.5) / px_per_mm``, ``y = y1_mm - (row + 0.5) / px_per_mm``
    (row 0 is the far edge, as the painting is seen from above).
    """

    x0_mm: float
    y1_mm: float
    width_px: int
    height_px: int
    px_per_mm: float

    @classmethod
    def around(cls, x0: float, y0: float, x1: float, y1: float, px_per_mm: float) -> Grid:
        """The grid covering the box ``[x0, x1] × [y0, y1]`` (mm)."""
        w = max(1, int(np.ceil((x1 - x0) * px_per_mm - 1e-9)))
        h = max(1, int(np.ceil((y1 - y0) * px_per_mm - 1e-9)))
        if max(w, h) > _MAX_PIXELS_PER_SIDE:
            # Most often a move far off the painting (an edited or foreign G-code file).
            raise PlacementError(
                f"the printed moves span X {x0:.0f}..{x1:.0f}, Y {y0:.0f}..{y1:.0f} mm: "
                f"a {w}×{h} px render at {px_per_mm:g} px/mm is too large; "
                "look for a move off the bed, or lower the resolution"
            )
        return cls(float(x0), float(y1), w, h, float(px_per_mm))

    @property
    def shape(self) -> tuple[int, int]:
        return self.height_px, self.width_px

    def to_px(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bed mm to fractional pixel coordinates (OpenCV's: integers at centres)."""
        return (x - self.x0_mm) * self.px_per_mm - 0.5, (self.y1_mm - y) * self.px_per_mm - 0.5


def _interval(alpha: np.ndarray, beta: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """x-range where ``lo <= alpha * x + beta <= hi`` (empty as lo > hi)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        x1 = (lo - beta) / alpha
        x2 = (hi - beta) / alpha
    flat = np.abs(alpha) < 1e-12
    inside = (beta >= lo) & (beta <= hi)
    left = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(x1, x2))
    right = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(x1, x2))
    return left, right


def _spans(ax, ay, bx, by, r, rows):
    """For capsules (pixel coordinates) and one row each: the x-interval of
    pixel centres inside the capsule on that row."""
    # The two round ends.
    big = np.inf
    left = np.full(rows.shape, big)
    right = np.full(rows.shape, -big)
    for cx, cy in ((ax, ay), (bx, by)):
        dy = rows - cy
        h2 = r * r - dy * dy
        ok = h2 >= 0
        half = np.sqrt(np.where(ok, h2, 0.0))
        left = np.where(ok, np.minimum(left, cx - half), left)
        right = np.where(ok, np.maximum(right, cx + half), right)
    # The body: 0 <= (p - a)·u <= L and |(p - a)·n| <= r, along y = row.
    dx, dy = bx - ax, by - ay
    length = np.hypot(dx, dy)
    safe = np.where(length > 0, length, 1.0)
    ux, uy = dx / safe, dy / safe
    nx, ny = -uy, ux
    l1, r1 = _interval(ux, (rows - ay) * uy - ax * ux, np.zeros_like(length), length)
    l2, r2 = _interval(nx, (rows - ay) * ny - ax * nx, -r, r)
    lb, rb = np.maximum(l1, l2), np.minimum(r1, r2)
    body = (length > 0) & (lb <= rb)
    left = np.where(body, np.minimum(left, lb), left)
    right = np.where(body, np.maximum(right, rb), right)
    return left, right


def rasterise(
    grid: Grid,
    a: np.ndarray,
    b: np.ndarray,
    width_mm: np.ndarray,
    ids: np.ndarray,
    *,
    first_wins: bool = False,
) -> np.ndarray:
    """Draw capsules from ``a[i]`` to ``b[i]`` of ``width_mm[i]`` with value ``ids[i]``.

    Parameters
    ----------
    grid
        The raster.
    a, b
        ``float`` (p, 2): piece ends in bed mm.
    width_mm
        ``float`` (p,): line width.
    ids
        ``int`` (p,): value written (e.g. a piece number, ≥ 0).
    first_wins
        Where pieces overlap, keep the earliest (a first layer seen from the
        bed side); otherwise the latest (the top of a layer).

    Returns
    -------
    numpy.ndarray
        ``int32`` (h, w): the id of the winning piece at each pixel, −1 where
        no capsule covers the pixel's centre.
    """
    h, w = grid.shape
    n = len(ids)
    best = np.full(h * w, n if first_wins else -1, dtype=np.int64)
    if n == 0:
        return np.full(grid.shape, -1, dtype=np.int32)
    ax, ay = grid.to_px(a[:, 0], a[:, 1])
    bx, by = grid.to_px(b[:, 0], b[:, 1])
    r = 0.5 * np.asarray(width_mm, dtype=float) * grid.px_per_mm
    row0 = np.clip(np.ceil(np.minimum(ay, by) - r), 0, h).astype(np.int64)
    row1 = np.clip(np.floor(np.maximum(ay, by) + r), -1, h - 1).astype(np.int64)
    counts = np.maximum(row1 - row0 + 1, 0)
    ufunc = np.minimum if first_wins else np.maximum
    # Process the pieces in chunks of about _CHUNK rows.
    bounds = np.searchsorted(np.cumsum(counts), np.arange(_CHUNK, counts.sum() + _CHUNK, _CHUNK))
    start = 0
    for stop in [*np.unique(np.minimum(bounds + 1, n)).tolist(), n]:
        if stop <= start:
            continue
        sel = slice(start, stop)
        c = counts[sel]
        piece = np.repeat(np.arange(start, stop), c)
        offs = np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c)
        rows = (row0[sel].repeat(c) + offs).astype(float)
        left, right = _spans(ax[piece], ay[piece], bx[piece], by[piece], r[piece], rows)
        c0 = np.clip(np.ceil(left), 0, w).astype(np.int64)
        c1 = np.clip(np.floor(right), -1, w - 1).astype(np.int64)
        span = np.maximum(c1 - c0 + 1, 0)
        base = rows.astype(np.int64) * w + c0
        pix = np.repeat(base, span) + (
            np.arange(span.sum()) - np.repeat(np.cumsum(span) - span, span)
        )
        ufunc.at(best, pix, np.repeat(piece, span))
        start = stop
    covered = best >= 0 if not first_wins else best < n
    out = np.full(h * w, -1, dtype=np.int32)
    out[covered] = np.asarray(ids, dtype=np.int32)[best[covered]]
    return out.reshape(h, w)
