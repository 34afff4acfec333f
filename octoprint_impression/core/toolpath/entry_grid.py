"""A grid of labelled cells that answers "which labelled cell is nearest to here?".

The contour strategy (:mod:`.contour`) prints greedily: after each ring, the
nearest cell of a ring that may be printed now.  Rings become available and
are used up as it goes, so a static KD-tree does not fit; growing windows
over the grid (what it did before) cost one scan of an ever larger window per
ring, most of the toolpath stage's time on a photograph.  Here the grid keeps,
per block of :data:`BLOCK_CELLS` × :data:`BLOCK_CELLS` cells, how many of them
are labelled; a query looks only at the occupied blocks that could hold a
cell nearer than the best found.  The answer is exactly that of a scan of the
whole grid: the least squared distance (computed as the scan computed it),
ties to the first cell in row-major order.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BLOCK_CELLS", "EntryGrid"]

#: Side of a block in cells (a few rings' widths; a block is one small scan).
BLOCK_CELLS = 16


class EntryGrid:
    """Labels on a grid (``-1``: none) with a nearest-labelled-cell query.

    Parameters
    ----------
    shape
        ``(rows, cols)`` of the grid.

    Attributes
    ----------
    labels
        ``int32`` (rows, cols), read freely; write only through :meth:`set`.
    """

    def __init__(self, shape: tuple[int, int]) -> None:
        self.labels = np.full(shape, -1, np.int32)
        self._flat = self.labels.reshape(-1)  # a view: writes go to ``labels``
        rows, cols = shape
        self._cols = cols
        self._blocks = (-(-rows // BLOCK_CELLS), -(-cols // BLOCK_CELLS))
        self._count = np.zeros(self._blocks, np.int64)
        # Each block row's first and last row, each block column's first and
        # last column: a block's least distance to a point is separable.
        self._r0 = np.arange(self._blocks[0]) * float(BLOCK_CELLS)
        self._c0 = np.arange(self._blocks[1]) * float(BLOCK_CELLS)
        self._r1 = np.minimum(self._r0 + BLOCK_CELLS - 1, rows - 1)
        self._c1 = np.minimum(self._c0 + BLOCK_CELLS - 1, cols - 1)

    def set(self, rows: np.ndarray, cols: np.ndarray, value: int) -> None:
        """Label the cells ``(rows, cols)`` with ``value`` (``-1`` removes their label)."""
        r = np.asarray(rows, np.intp)
        c = np.asarray(cols, np.intp)
        # One flat index instead of two: a ring's cells are a few dozen, and
        # this is called once per ring, so numpy's per-call cost is the cost.
        flat = r * self._cols + c
        labels = self._flat
        before = labels[flat] >= 0
        # A cell named twice counts once: of distinct markers written to the
        # same cell only the last stays (no sort, unlike np.unique).
        marker = -2 - np.arange(r.size, dtype=np.int32)
        labels[flat] = marker
        once = labels[flat] == marker
        labels[flat] = value
        change = (1 if value >= 0 else 0) - before[once].astype(np.int64)
        if change.any():
            block = (r[once] // BLOCK_CELLS) * self._blocks[1] + c[once] // BLOCK_CELLS
            np.add.at(self._count.reshape(-1), block, change)

    def _scan(self, b: int, p0: float, p1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Labelled cells of block ``b`` and their squared distances to ``(p0, p1)``."""
        br, bc = divmod(b, self._blocks[1])
        r0, c0 = br * BLOCK_CELLS, bc * BLOCK_CELLS
        rr, cc = np.nonzero(self.labels[r0 : r0 + BLOCK_CELLS, c0 : c0 + BLOCK_CELLS] >= 0)
        rr, cc = rr + r0, cc + c0
        return rr, cc, (rr - p0) ** 2 + (cc - p1) ** 2

    def nearest(self, pos: np.ndarray) -> tuple[tuple[int, int], float] | None:
        """The labelled cell nearest ``pos`` (Euclidean, cell centres) and its distance.

        ``None`` when no cell is labelled.
        """
        p0, p1 = float(pos[0]), float(pos[1])
        dr = np.maximum(np.maximum(self._r0 - p0, p0 - self._r1), 0.0)
        dc = np.maximum(np.maximum(self._c0 - p1, p1 - self._c1), 0.0)
        # No cell of a block is nearer than this; empty blocks never count.
        bound = np.add.outer(dr * dr, dc * dc).ravel()
        bound[self._count.ravel() == 0] = np.inf
        first = int(np.argmin(bound))
        if bound[first] == np.inf:
            occupied = np.flatnonzero(self._count.ravel() > 0)
            if occupied.size == 0:
                return None
            first = int(occupied[0])  # a position at infinity: every block is as far
        rr, cc, d2 = self._scan(first, p0, p1)
        best = float(d2.min())
        # Every other block that may hold a cell as near (ties included).
        others = np.flatnonzero(bound <= best).tolist()
        if others == [first]:
            # One block: its cells are in row-major order, so the first of
            # the nearest is the first in the grid's order too.
            k = int(np.argmin(d2))
            return (int(rr[k]), int(cc[k])), float(np.sqrt(d2[k]))
        found = [(rr, cc, d2)] + [self._scan(j, p0, p1) for j in others if j != first]
        rr = np.concatenate([f[0] for f in found])
        cc = np.concatenate([f[1] for f in found])
        d2 = np.concatenate([f[2] for f in found])
        tied = np.flatnonzero(d2 == d2.min())
        # Ties to the first in row-major order, as a scan of the grid has them.
        k = tied[np.lexsort((cc[tied], rr[tied]))[0]]
        return (int(rr[k]), int(cc[k])), float(np.sqrt(d2[k]))
