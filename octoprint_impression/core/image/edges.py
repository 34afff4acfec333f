"""Superpixels split across strong edges, so a thin stroke gets superpixels of its own.

SLIC's superpixels are about five cells across on the default grid (23
cells); a stroke 0.6-1.5 mm wide is three to seven cells wide, so most of its
superpixels straddle it and average the stroke into its ground.  Once that
mean exists no later step (mix choice, smoothing, merge) can bring the stroke
back.  So, at cell resolution, every superpixel is split in two colours by
a two-means clustering of its own cells (seeded with its mean and the cell
farthest from it); where the two halves differ by at least
``min_contrast`` and each holds at least ``min_cells``, the superpixel is
cut along that line and each connected part becomes a superpixel.  A
superpixel of one colour with grain does not split (the halves of noise differ
by a few ΔE), nor does a speck of a few cells.

Colours are compared by Euclidean CIELAB distance with lightness weighted
(:data:`LIGHTNESS_WEIGHT`), the lightness a stroke stands out by being what
the eye reads first.  Everything is one pass of ``bincount`` per iteration
over all cells: no loop over superpixels.
"""

from __future__ import annotations

import numpy as np
from skimage.measure import label as connected

__all__ = ["LIGHTNESS_WEIGHT", "split_across_edges"]

#: Weight of ΔL* against Δa*, Δb* in the split's colour distance.
LIGHTNESS_WEIGHT = 2.0
#: Two-means iterations (measured: the halves settle within 3 on photographs).
_ITERATIONS = 4


def _group_means(values: np.ndarray, group: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-group mean of ``values`` (3, m), channel-major, and group sizes, for groups 0..n-1.

    The means are ``(3, n)``: each channel contiguous, as :func:`_sq_dist` gathers them.
    """
    counts = np.bincount(group, minlength=n).astype(np.float64)
    sums = np.stack([np.bincount(group, values[c], minlength=n) for c in range(3)])
    return sums / np.maximum(counts, 1.0)[None, :], counts


def _sq_dist(values: np.ndarray, means: np.ndarray, group: np.ndarray) -> np.ndarray:
    """Squared distance of each cell of ``values`` (3, m) to its group's mean (``means`` (3, n)).

    Channel by channel, summed in the same order as ``.sum(axis=1)`` (the
    same bits): a million cells' (m, 3) temporaries were the peak memory of
    a large painting's plan.  Channel-major, so each gather reads one
    contiguous row of means (three times faster than columns of an (n, 3) array).
    """
    out = values[0] - means[0].take(group)
    out *= out
    d = np.empty_like(out)
    for c in (1, 2):
        # Into the buffer and subtracted in place: three arrays of the cells'
        # size at a time, not four (numpy's take gathers into a temporary of
        # its own first).  mode="clip" would spare that one too, yet with it
        # the 200 mm painting's peak RSS, later in the run, was 35 MB higher
        # (measured twice; why, not known): not kept.
        means[c].take(group, out=d)
        np.subtract(values[c], d, out=d)
        d *= d
        out += d
    return out


def _farthest(d: np.ndarray, group: np.ndarray, n: int) -> np.ndarray:
    """Per group 0..n-1, the first cell (lowest index) at its group's largest ``d``.

    What ``np.lexsort((-d, group))`` gives as each group's first element, without
    the sort: a group's maximum, then its first cell that reaches it (the
    sort took 40 % of the split).
    """
    top = np.full(n, -np.inf)
    np.maximum.at(top, group, d)
    at_top = np.flatnonzero(d == top[group])
    first = np.full(n, group.size, np.int64)
    np.minimum.at(first, group[at_top], at_top)
    return first[first < group.size]


def split_across_edges(
    labels: np.ndarray,
    lab: np.ndarray,
    *,
    min_contrast: float,
    min_cells: int = 4,
) -> tuple[np.ndarray, int]:
    """Split every superpixel that holds two clearly different colours along their edge.

    Parameters
    ----------
    labels
        int ``(rows, cols)`` superpixel per cell (0..n-1), -1 off the paint.
    lab
        float ``(rows, cols, 3)`` CIELAB of the cells.
    min_contrast
        Least distance of the two halves' mean colours (CIELAB, lightness
        weighted by :data:`LIGHTNESS_WEIGHT`) for a split; 0 or less: none.
    min_cells
        Least cells in either half (4: a 2 × 2 block, one line wide).

    Returns
    -------
    labels, split
        The new labelling (4-connected parts, numbered 0..m-1 in no
        particular order, -1 off the paint) and how many superpixels were split.

    Examples
    --------
    A superpixel straddling a dark stroke two cells wide is cut along the
    stroke into three: ground, stroke, ground.

    >>> import numpy as np
    >>> lab = np.full((4, 6, 3), [70.0, 20.0, 40.0])
    >>> lab[:, 2:4] = [30.0, 40.0, 20.0]
    >>> labels = np.zeros((4, 6), np.int32)
    >>> out, n = split_across_edges(labels, lab, min_contrast=20.0)
    >>> n, len(np.unique(out))
    (1, 3)
    """
    painted = labels >= 0
    if min_contrast <= 0 or not painted.any():
        return labels.copy(), 0
    idx = labels[painted].astype(np.int64)
    n = int(idx.max()) + 1
    w = np.array([LIGHTNESS_WEIGHT, 1.0, 1.0])
    # Channel-major (3, cells): every pass below reads one channel at a time.
    pix = np.ascontiguousarray((lab[painted].astype(np.float64) * w).T)
    mean_a, _ = _group_means(pix, idx, n)
    # Seed the second half with each superpixel's cell farthest from its mean.
    first = _farthest(_sq_dist(pix, mean_a, idx), idx, n)
    mean_b = np.zeros_like(mean_a)
    mean_b[:, idx[first]] = pix[:, first]
    side = np.zeros(idx.size, bool)
    for _ in range(_ITERATIONS):
        da = _sq_dist(pix, mean_a, idx)
        db = _sq_dist(pix, mean_b, idx)
        side = db < da
        del da, db  # before the next pass makes its own (peak memory: bands run side by side)
        both = idx * 2 + side
        means, counts = _group_means(pix, both, 2 * n)
        mean_a = np.where(counts[None, 0::2] > 0, means[:, 0::2], mean_a)
        mean_b = np.where(counts[None, 1::2] > 0, means[:, 1::2], mean_b)
    del pix
    counts = np.bincount(idx * 2 + side, minlength=2 * n)
    contrast = np.sqrt(((mean_a - mean_b) ** 2).sum(axis=0))
    accept = (contrast >= min_contrast) & (counts[0::2] >= min_cells) & (counts[1::2] >= min_cells)
    side &= accept[idx]
    raw = np.full(labels.shape, -1, np.int64)
    raw[painted] = idx * 2 + side
    parts = connected(raw, background=-1, connectivity=1)
    # A part too small to print on its own (a few noisy cells cut off the
    # edge) goes back to the other half of its superpixel.
    sizes = np.bincount(parts.ravel())
    tiny = painted & (sizes[parts] < min_cells) & (raw % 2 == 1)
    if tiny.any():
        raw[tiny] -= 1
        parts = connected(raw, background=-1, connectivity=1)
    parts -= 1
    return parts.astype(np.int32), int(accept.sum())
