"""The contour strategy's nearest-entry query against a scan of the whole grid."""

from __future__ import annotations

import numpy as np

from octoprint_impression.core.toolpath.entry_grid import EntryGrid


def _scan(labels: np.ndarray, pos: np.ndarray) -> tuple[tuple[int, int], float] | None:
    rr, cc = np.nonzero(labels >= 0)
    if not len(rr):
        return None
    d2 = (rr - pos[0]) ** 2 + (cc - pos[1]) ** 2
    j = int(np.argmin(d2))  # the first in row-major order among the nearest
    return (int(rr[j]), int(cc[j])), float(np.sqrt(d2[j]))


def test_nearest_is_the_scans_answer_while_labels_come_and_go() -> None:
    rng = np.random.default_rng(7)
    grid = EntryGrid((83, 131))
    assert grid.nearest(np.array([3.0, 4.0])) is None
    for step in range(400):
        n = int(rng.integers(1, 60))
        rows, cols = rng.integers(0, 83, n), rng.integers(0, 131, n)
        # Some cells twice in one call; every third call removes labels.
        rows, cols = np.r_[rows, rows[: n // 3]], np.r_[cols, cols[: n // 3]]
        grid.set(rows, cols, -1 if step % 3 == 2 else step)
        # Integer and half-cell positions make ties between cells.
        pos = rng.integers(-5, 140, 2) / 2.0
        assert grid.nearest(pos) == _scan(grid.labels, pos)
    grid.set(*np.nonzero(grid.labels >= 0), -1)
    assert grid.nearest(np.array([40.0, 60.0])) is None


def test_nearest_near_and_far_on_a_large_sparse_grid_is_the_scans_answer() -> None:
    # A few labelled cells on a painting-sized grid: the next cell is sometimes
    # in the blocks around the position, sometimes many blocks away.
    rng = np.random.default_rng(11)
    shape = (600, 900)
    grid = EntryGrid(shape)
    for step in range(300):
        n = int(rng.integers(1, 6))
        grid.set(rng.integers(0, shape[0], n), rng.integers(0, shape[1], n), step)
        if step % 4 == 3:  # take some away again
            rr, cc = np.nonzero(grid.labels >= 0)
            k = rng.integers(0, len(rr), max(1, len(rr) // 3))
            grid.set(rr[k], cc[k], -1)
        for pos in (
            rng.uniform(-40, 940, 2),
            rng.integers(0, 1800, 2) / 2.0,  # on cells and half cells: ties
            np.array([-1e6, 3.5]),
        ):
            assert grid.nearest(pos) == _scan(grid.labels, pos)
    assert grid.nearest(np.array([np.inf, 5.0])) is not None
