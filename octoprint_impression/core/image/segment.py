"""SLIC superpixels in CIELAB, and their sizes and mean colours.

Which SLIC: scikit-image's ``slic``.  OpenCV's ``ximgproc`` SLIC / SLICO tie
with it on time, boundary recall and the plan's colour error
(``benchmarks/bench_plan.py --only-slic``, whose docstring keeps the measured
table), but scikit-image segments only the painted cells (OpenCV segments
transparent ones too) and its compactness is on the documented CIELAB scale of
the ``image.compactness`` setting.  :func:`superpixels_from_labels` turns any
labelling into :class:`Superpixels`, so the benchmark's OpenCV variants share
everything after the segmentation.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import sparse
from skimage.measure import label as connected
from skimage.segmentation import slic

from ..memory import return_free_memory
from .edges import split_across_edges
from .smooth import border_matrix

__all__ = ["Superpixels", "superpixels", "superpixels_from_labels"]


@dataclass(frozen=True)
class Superpixels:
    """``labels`` int32 (rows, cols): 0..n-1, or -1 outside the paint mask."""

    labels: np.ndarray
    sizes: np.ndarray  # int64 (n,)
    mean_lab: np.ndarray  # float64 (n, 3)

    @property
    def count(self) -> int:
        return int(self.sizes.shape[0])

    @cached_property
    def borders(self) -> sparse.csr_matrix:
        """Shared border of every pair of superpixels (:func:`~.smooth.border_matrix`).

        Built once per segmentation: the intent's local contrast, the
        smoothing and the merge's error all read it.
        """
        return border_matrix(self.labels, self.count)


def _compact_labels(raw: np.ndarray, paint: np.ndarray) -> np.ndarray:
    """Renumber labels to 0..n-1 in raster order of first appearance; -1 off paint."""
    flat = np.where(paint, raw, -1).ravel()
    painted = flat >= 0
    values = flat[painted]
    out = np.full(flat.shape, -1, np.int32)
    if values.size == 0:
        return out.reshape(raw.shape)
    # Each label's first cell, by a minimum per label (SLIC's and connected
    # parts' numbers stay below the cell count; sparser values are made dense
    # first); the numbering then does not depend on the library's own values.
    if int(values.max()) >= 4 * values.size:
        values = np.unique(values, return_inverse=True)[1].ravel()
    top = int(values.max()) + 1
    first = np.full(top, values.size, np.int64)
    np.minimum.at(first, values, np.arange(values.size))
    present = np.flatnonzero(first < values.size)
    rank = np.full(top, -1, np.int64)
    rank[present[np.argsort(first[present])]] = np.arange(present.size)
    out[painted] = rank[values]
    return out.reshape(raw.shape)


#: Rows of grid per band that SLIC segments on its own.  scikit-image's SLIC
#: lets go of the GIL, so the bands run side by side, one thread each, up to
#: the machine's cores: the default painting's 600-row grid is two bands, a
#: 200 mm square's 1,000 rows three.  (Bands of 150 rows, four on the default
#: grid, left the motorcycle photograph's walk at 12.2 % travel against 11.7 %,
#: and every photograph measured had more.)  The bands are set by the grid, never by
#: the machine, so a picture gets the same superpixels on one core as on four.
#: A grid under twice this many rows is one band, as before, unless it is wide
#: enough for two bands of columns (:func:`_bands_across`).  A band's edge is
#: a superpixel border (a straight one; the smoothing and the merge join what
#: it cuts wherever one mix renders both sides).
SLIC_BAND_ROWS = 300


def _bands_across(shape: tuple[int, int]) -> bool:
    """Whether the grid is cut into bands of columns rather than of rows.

    A grid too short for two bands of rows but wide enough for two of columns
    (a 16:9 photograph fitted to the default bed is 900 x 506 cells) would
    otherwise get one SLIC call on one core.  Rows first, so that every grid
    that had bands of rows keeps them.
    """
    rows, cols = shape
    return rows // SLIC_BAND_ROWS < 2 <= cols // SLIC_BAND_ROWS


def _slic_in_bands(
    lab32: np.ndarray,
    n_segments: int,
    compactness: float,
    span: float,
    bands: bool = True,
    finish: Callable[[np.ndarray, slice], np.ndarray] | None = None,
) -> np.ndarray:
    """SLIC labels of ``lab32``, band by band of :data:`SLIC_BAND_ROWS` rows or more.

    Each band gets its share of ``n_segments`` by rows, and its compactness on
    the CIELAB scale of its own value range (SLIC rescales each input to 0..1;
    ``span`` is the whole grid's, which a single band uses).  ``finish(labels,
    rows)`` then works on the band's labels in its thread (labels -1 for none,
    others from 0); whatever it does to one superpixel at a time comes out the
    same as over the whole grid.  Labels are numbered on from the band above;
    a band's edge is a superpixel border.
    """
    rows = lab32.shape[0]
    n_bands = max(1, rows // SLIC_BAND_ROWS) if bands else 1
    edges = np.linspace(0, rows, n_bands + 1).round().astype(int)

    def band(k: int) -> np.ndarray:
        part = lab32[edges[k] : edges[k + 1]]
        part_span = span if n_bands == 1 else float(part.max() - part.min()) or 1.0
        share = (edges[k + 1] - edges[k]) / rows
        labels = slic(
            part,
            n_segments=max(1, round(n_segments * share)),
            compactness=compactness / part_span,
            convert2lab=False,
            enforce_connectivity=True,
            channel_axis=-1,
            start_label=0,
        )
        if finish is not None:
            labels = finish(labels, slice(edges[k], edges[k + 1]))
        if n_bands > 1:
            # This band's temporaries, given back as soon as it is done: a thread
            # that takes another band starts from a trimmed heap (peak memory).
            return_free_memory()
        return labels

    if n_bands == 1:
        return band(0)
    out = np.empty(lab32.shape[:2], np.int32)
    with ThreadPoolExecutor(min(n_bands, os.cpu_count() or 1)) as pool:
        offset = 0
        for k, part in enumerate(pool.map(band, range(n_bands))):
            out[edges[k] : edges[k + 1]] = np.where(part >= 0, part + offset, -1)
            offset += int(part.max()) + 1
    return_free_memory()  # what the threads' own heaps kept (peak memory)
    return out


def superpixels(
    lab: np.ndarray,
    paint: np.ndarray,
    *,
    size_px: float,
    compactness: float,
    edge_contrast: float = 0.0,
    bands: bool = True,
) -> Superpixels:
    """Group the grid's cells into SLIC superpixels of about ``size_px`` cells.

    Parameters
    ----------
    lab
        float ``(rows, cols, 3)`` CIELAB.
    paint
        bool ``(rows, cols)``; only painted cells are segmented.
    size_px
        Mean superpixel size in cells: ``n_segments = painted / size_px``.
        scikit-image seeds on an integer grid (a step of 5 cells for 23) and
        enforcing connectivity merges fragments, so an opaque image gets about
        15 % fewer superpixels than that (the paper's 250×187 grid: about
        1,700 instead of 2,033).
    compactness
        SLIC's balance of colour against space (scikit-image's CIELAB scale).
        SLIC's seeds lie on a regular grid, so the result is deterministic.
    edge_contrast
        Superpixels holding two colours at least this far apart are cut along
        their edge at cell resolution (:func:`~.edges.split_across_edges`), so
        a thin stroke is not averaged into its ground; 0: SLIC's as they are.
    bands
        Segment a grid of many rows (or, short of that, of many columns) in
        bands side by side (:data:`SLIC_BAND_ROWS`); False: one SLIC call over
        the whole grid on one core, the reference pass the benchmarks time the
        plan against.

    Returns
    -------
    Superpixels
    """
    painted = int(paint.sum())
    n_segments = max(1, round(painted / size_px))
    across = bands and _bands_across(paint.shape)
    if across:  # bands of columns: segmented as rows of the transposed grid
        lab_seen, paint_seen = lab, paint
        lab, paint = lab.transpose(1, 0, 2), paint.T
    lab32 = np.ascontiguousarray(lab, np.float32)
    # slic() rescales its input to 0..1 by the global min/max; dividing
    # the compactness by that range keeps it on the CIELAB scale that
    # scikit-image documents for its own RGB -> Lab conversion.
    masked = not paint.all()
    values = lab32[paint] if masked else lab32  # a copy only when some cells are not painted
    span = float(values.max() - values.min()) or 1.0
    del values  # not kept through SLIC (peak memory)
    if masked:
        # slic(mask=…) seeds by clustering the mask's coordinates, which took
        # 20 s and 700 MB for a 500×390 grid with a transparent border.  Instead
        # the unpainted cells take their nearest painted colour, SLIC runs on the
        # whole grid (painted cells: n_segments as before), and each superpixel is
        # cut to its connected painted parts below.
        from scipy import ndimage

        nearest = ndimage.distance_transform_edt(
            ~paint, return_distances=False, return_indices=True
        )
        lab32 = lab32[nearest[0], nearest[1]]
        n_segments = max(1, round(n_segments * paint.size / painted))

    def finish(raw: np.ndarray, rows: slice) -> np.ndarray:
        # In the band's thread: the split is numpy's work, which lets go of
        # the GIL, so it runs side by side too (astronaut's grid 0.16 -> 0.10 s).
        if masked:
            raw = np.where(paint[rows], raw, -1)
            raw = connected(raw, background=-1, connectivity=1) - 1
        if edge_contrast > 0:
            band_paint = paint[rows]
            raw, _ = split_across_edges(
                np.where(band_paint, raw, -1), lab[rows], min_contrast=edge_contrast
            )
        return raw

    raw = _slic_in_bands(lab32, n_segments, compactness, span, bands, finish)
    del lab32
    if across:
        raw, lab, paint = np.ascontiguousarray(raw.T), lab_seen, paint_seen
    return superpixels_from_labels(raw, lab, paint)


def superpixels_from_labels(raw: np.ndarray, lab: np.ndarray, paint: np.ndarray) -> Superpixels:
    """:class:`Superpixels` of a labelling of the grid (any label values, -1 or
    anything off ``paint``): sizes and mean CIELAB per superpixel."""
    raw = raw.astype(np.int64)
    missing = paint & (raw < 0)
    if missing.any():
        # Masked SLIC can leave a small flat painted area without any seed (all -1);
        # each such area becomes a superpixel of its own rather than vanishing.
        from scipy import ndimage

        parts, _ = ndimage.label(missing)
        raw = np.where(missing, raw.max(initial=-1) + parts, raw)
    labels = _compact_labels(raw, paint)
    flat = labels.ravel()
    inside = flat >= 0
    idx = flat[inside]
    n = int(idx.max()) + 1 if idx.size else 0
    sizes = np.bincount(idx, minlength=n).astype(np.int64)
    flat_lab = lab.reshape(-1, 3)
    everywhere = bool(inside.all())  # an opaque picture: no copy through the mask
    sums = np.stack(
        [
            np.bincount(
                idx, weights=flat_lab[:, c] if everywhere else flat_lab[:, c][inside], minlength=n
            )
            for c in range(3)
        ],
        1,
    )
    mean = sums / np.maximum(sizes, 1)[:, None]
    return Superpixels(labels, sizes, mean)
