"""Smoothing the superpixels' mixes: colour error against border length (a Potts model).

Each superpixel first takes its nearest chosen mix.  Along a gentle gradient
neighbouring superpixels then fall on either side of the boundary between
two mixes almost at random, which paints a speckle of small regions: each
one a tour stop, a retraction and a wipe for the printer, and, at the scale
of a line, no detail for the eye.  So the assignment is chosen to minimise

    sum over superpixels of  size × d(target, mix)  +  border_cost × border

where ``d`` is the planner's colour distance (ΔE00, lightness weighted by the
perceptual intent) and ``border`` counts the cell edges between superpixels
of different mixes.  A superpixel whose own mix renders it much better than
its neighbours' (a star on a dark sky: d differs by 50 or more) keeps it; one
that its neighbours' mix renders nearly as well (a difference of a few ΔE00)
joins them.

That alone is biased against thin strokes: a stroke two lines wide has
a long border for its area, so its neighbours' mix wins as soon as it
renders the stroke's own cells only moderately worse, and a vessel or a hair
is painted over by its surround.  So every cell edge between superpixels
``i`` and ``j`` also costs the contrast the print loses there
(:func:`lost_contrast`):

    structure_weight × max(0, d(target_i, target_j) − floor_ij − d(mix_i, mix_j))

What counts is contrast that *stands out from its surround*: ``floor_ij``
is :data:`STRUCTURE_FLOOR` plus :data:`TEXTURE_FACTOR` times the typical
contrast around the two superpixels (:func:`texture_level`: the mean
contrast over each superpixel's borders, averaged over its neighbours).  A
vessel on a smooth fundus (contrast 5-8 where the fundus varies by 1) stands
out and keeps its own mix; the blotches of sand or foliage, each as
different from its neighbours as the next, do not, and are smoothed as
before.  This weighs a feature's width and length the way the eye does: the
longer the stroke, the more contrast its border carries, whatever its area.

The minimum is searched by iterated conditional modes (Besag 1986): every
superpixel in turn takes the mix that is cheapest given its neighbours'.
Half of the superpixels, drawn with the plan's seed, move per sweep, so two
neighbours do not swap mixes back and forth; sweeps stop when nothing
changes or after :data:`MAX_SWEEPS`.  Each sweep is one sparse product.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import sparse

from .mapping import distance

__all__ = [
    "MAX_SWEEPS",
    "STRUCTURE_FLOOR",
    "STRUCTURE_WEIGHT",
    "TEXTURE_FACTOR",
    "border_contrast",
    "border_matrix",
    "lost_contrast",
    "texture_level",
    "smooth_assignment",
]

#: Upper bound on the sweeps (measured: photographs settle within 6-8).
MAX_SWEEPS = 12
#: Weight of the contrast lost across a border (per cell edge, in the unit of
#: the colour term) against ``border_cost``; chosen on ``benchmarks/bench_picture.py``.
STRUCTURE_WEIGHT = 5.0
#: Picture contrast (the colour distance between two superpixels' targets)
#: that is grain, never structure.
STRUCTURE_FLOOR = 2.0
#: How many times the surround's typical contrast a border must exceed to be
#: structure rather than texture.
TEXTURE_FACTOR = 1.25


def texture_level(w: sparse.spmatrix, picture: np.ndarray) -> np.ndarray:
    """Typical picture contrast around each superpixel, (n,).

    ``w`` is :func:`border_matrix` as COO and ``picture`` the contrast of each
    of its entries.  Each superpixel's border-weighted mean contrast, then the
    mean of that over its neighbours (so a stroke's own high contrast is
    diluted by its smooth surround's, and a texture's is not).
    """
    n = w.shape[0]
    degree = np.maximum(np.bincount(w.row, w.data, minlength=n), 1e-12)
    own = np.bincount(w.row, w.data * picture, minlength=n) / degree
    return np.bincount(w.row, w.data * own[w.col], minlength=n) / degree


def lost_contrast(picture: np.ndarray, printed: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Contrast across a border that the print loses (broadcasting).

    The picture's contrast above its floor (:data:`STRUCTURE_FLOOR` plus
    :data:`TEXTURE_FACTOR` × ``level``, the surround's typical contrast) less
    the printed contrast, at least 0.
    """
    floor = STRUCTURE_FLOOR + TEXTURE_FACTOR * np.asarray(level)
    return np.maximum(np.asarray(picture) - floor - np.asarray(printed), 0.0)


def border_contrast(w: sparse.spmatrix, colours: np.ndarray, lightness_weight: float) -> np.ndarray:
    """The contrast (:func:`~.mapping.distance`) of ``colours`` across every border of ``w``.

    ``w`` is :func:`border_matrix` (any sparse format); the result follows its
    COO order, one value per directed border.
    """
    w = w.tocoo()
    # The distance is symmetric, and a border matrix holds both directions of
    # every border: each pair once (row < col), looked up for the other direction.
    upper = w.row < w.col
    n = max(int(w.shape[0]), 1)
    key = np.minimum(w.row, w.col).astype(np.int64) * n + np.maximum(w.row, w.col)
    upper_key = key[upper]
    by_key = np.argsort(upper_key, kind="stable")
    at = by_key[np.searchsorted(upper_key, key, sorter=by_key).clip(0, max(len(by_key) - 1, 0))]
    if len(by_key) == 0 or not np.array_equal(upper_key[at], key):  # not both directions
        return distance(colours[w.row], colours[w.col], lightness_weight)
    return distance(colours[w.row[upper]], colours[w.col[upper]], lightness_weight)[at]


def border_matrix(labels: np.ndarray, n: int) -> sparse.csr_matrix:
    """Shared border of every pair of superpixels, in cell edges (symmetric, n × n).

    ``labels`` is 0..n-1 per cell, or -1 off the paint (no border there).
    """
    rows, cols = [], []
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        m = (a != b) & (a >= 0) & (b >= 0)
        rows.append(a[m])
        cols.append(b[m])
    r = np.concatenate(rows).astype(np.int64)
    c = np.concatenate(cols).astype(np.int64)
    w = sparse.coo_matrix((np.ones(len(r)), (r, c)), shape=(n, n)).tocsr()
    return (w + w.T).tocsr()


def smooth_assignment(
    labels: np.ndarray,
    sizes: np.ndarray,
    targets_lab: np.ndarray,
    mixes_lab: np.ndarray,
    assigned: np.ndarray,
    border_cost: float,
    *,
    lightness_weight: float = 0.0,
    seed: int = 0,
    structure_weight: float = STRUCTURE_WEIGHT,
    borders: sparse.csr_matrix | None = None,
    contrast: np.ndarray | None = None,
) -> np.ndarray:
    """Reassign superpixels among the given mixes to trade colour error for shorter borders.

    Parameters
    ----------
    labels
        int (rows, cols): superpixel per cell, -1 off the paint.
    sizes
        (n,) cells per superpixel.
    targets_lab
        (n, 3) CIELAB colour each superpixel should get (the intent's target).
    mixes_lab
        (k, 3) CIELAB of the mixes to choose among (or of cluster centres,
        for palette mode "distinct", whose clusters keep their own mixes).
    assigned
        (n,) index into ``mixes_lab``: the starting assignment (nearest mix).
    border_cost
        What one cell edge of border between two mixes costs, in the unit of
        the colour term (distance × cells); 0 returns ``assigned``.
    lightness_weight, borders, contrast
        Passed to :func:`~.mapping.distance`; if the caller has them, :func:`border_matrix`
        of ``labels`` and :func:`border_contrast` of the targets over it.
    seed
        Draws which half of the superpixels move in each sweep.
    structure_weight
        Cost per cell edge of each unit of contrast the print loses against
        the picture across a border (:func:`lost_contrast`); 0: the plain
        Potts model.

    Returns
    -------
    numpy.ndarray
        (n,) int64 index into ``mixes_lab``.

    Examples
    --------
    A superpixel a little lighter than its two dark neighbours takes their
    mix once its border costs more than the colour error it saves; one that
    stands out from them (the picture's contrast across its border is large)
    keeps its own, where the plain Potts model (``structure_weight=0``) paints
    it over:

    >>> import numpy as np
    >>> labels = np.repeat(np.arange(3), 4)[None, :].repeat(4, axis=0)  # 3 strips
    >>> mixes = np.array([[20.0, 0, 0], [30.0, 0, 0], [50.0, 0, 0]])
    >>> start = np.array([0, 1, 0])
    >>> speck = np.array([[20.0, 0, 0], [26.0, 0, 0], [20.0, 0, 0]])
    >>> smooth_assignment(labels, np.full(3, 16), speck, mixes, start, 0.0).tolist()
    [0, 1, 0]
    >>> smooth_assignment(labels, np.full(3, 16), speck, mixes, start, 40.0).tolist()
    [0, 0, 0]
    >>> strips = np.repeat(np.arange(7), 4)[None, :].repeat(4, axis=0)  # 7 strips
    >>> ground_and_stroke = np.array([[20.0, 0, 0]] * 3 + [[45.0, 0, 0]] + [[20.0, 0, 0]] * 3)
    >>> start = np.array([0, 0, 0, 2, 0, 0, 0])
    >>> smooth_assignment(strips, np.full(7, 16), ground_and_stroke, mixes, start, 40.0).tolist()
    [0, 0, 0, 2, 0, 0, 0]
    >>> smooth_assignment(
    ...     strips, np.full(7, 16), ground_and_stroke, mixes, start, 40.0, structure_weight=0
    ... ).tolist()
    [0, 0, 0, 0, 0, 0, 0]
    """
    out = np.asarray(assigned, np.int64).copy()
    n, k = len(out), len(mixes_lab)
    if border_cost <= 0 or n < 2 or k < 2:
        return out
    targets = np.asarray(targets_lab, float)
    mixes = np.asarray(mixes_lab, float)
    unary = distance(targets[:, None, :], mixes[None, :, :], lightness_weight)
    unary *= np.asarray(sizes, float)[:, None]
    w = (border_matrix(labels, n) if borders is None else borders).tocoo()
    picture = border_contrast(w, targets, lightness_weight) if contrast is None else contrast
    level = texture_level(w, picture)
    costs = _BorderCosts(
        w,
        border_cost,
        structure_weight,
        picture,
        np.minimum(level[w.row], level[w.col])[:, None],
        distance(mixes[:, None, :], mixes[None, :, :], lightness_weight),
    )
    return _settle(out, unary, w.row, w.col, costs, seed)


class _BorderCosts:
    """What each superpixel's choices cost along its borders, given its neighbours' mixes.

    ``w`` (COO) holds every directed border (i, j) with its length; ``picture``
    the picture's contrast across it, ``level`` the texture floor there,
    ``printed`` (k, k) the contrast between two mixes.
    """

    def __init__(
        self,
        w: sparse.coo_matrix,
        border_cost: float,
        structure_weight: float,
        picture: np.ndarray,
        level: np.ndarray,
        printed: np.ndarray,
    ) -> None:
        n, self.k = w.shape[0], printed.shape[0]
        # Each directed border (i, j) once per row: the pair costs of i's choices.
        self.to_row = sparse.csr_matrix(
            (np.ones(w.nnz), (w.row, np.arange(w.nnz))), shape=(n, w.nnz)
        )
        self.length, self.border_cost, self.structure_weight = w.data, border_cost, structure_weight
        self.picture, self.level, self.printed = picture, level, printed

    def __call__(self, nb: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """(rows, k): each choice's border cost against the other sides' mixes ``nb``
        (per border), for all superpixels or only ``rows``.

        A subset sums the same borders in the same order as the whole: the same bits.
        """
        product, edges = self.to_row, slice(None)
        if rows is not None:
            sub = self.to_row[rows]
            edges = sub.indices
            product = sparse.csr_matrix(
                (sub.data, np.arange(sub.nnz), sub.indptr), shape=(len(rows), sub.nnz)
            )
        nb = nb[edges]
        pair = self.border_cost * (np.arange(self.k)[None, :] != nb[:, None])
        if self.structure_weight > 0:
            pair = pair + self.structure_weight * lost_contrast(
                self.picture[edges][:, None], self.printed[:, nb].T, self.level[edges]
            )
        return product @ (self.length[edges][:, None] * pair)


def _settle(
    out: np.ndarray,
    unary: np.ndarray,
    side: np.ndarray,
    neighbour: np.ndarray,
    pair_costs: Callable[[np.ndarray, np.ndarray | None], np.ndarray],
    seed: int,
) -> np.ndarray:
    """Sweeps of half the superpixels each moving to its cheapest mix, until none moves.

    ``out`` (modified) is the assignment, ``unary`` (n, k) each choice's colour cost,
    ``side`` and ``neighbour`` each border's two sides, ``pair_costs(nb, rows)``
    each choice's border cost given the other sides' mixes ``nb`` (for ``rows``,
    or all superpixels).  After the first sweep only the superpixels beside one
    that moved are costed again: the rest cost what they cost.
    """
    rng = np.random.default_rng(seed)
    n = len(out)
    cost = unary + pair_costs(out[neighbour], None)
    for _ in range(MAX_SWEEPS):
        best = np.argmin(cost, axis=1)
        move = (rng.random(n) < 0.5) & (best != out)
        if not move.any():
            # Nothing moved in this half: settled if the other half agrees.
            if np.array_equal(best, out):
                break
            continue
        out[move] = best[move]
        near = np.unique(side[move[neighbour]])
        cost[near] = unary[near] + pair_costs(out[neighbour], near)
    return out
