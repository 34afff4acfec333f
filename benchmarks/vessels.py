"""Thin dark structure (vessels, hair, spokes, lettering) in a plan: how much of it is kept.

Used by ``bench_picture.py``.  The *vessel mask* is found in the source on the
print grid, not drawn by hand: scikit-image's Sato ridge filter
(``black_ridges``) on the grid's L* at the scales of 0.6-1.6 mm wide strokes,
thresholded at :data:`RIDGE_THRESHOLD` (of L*, so a faint ridge in grain does
not count) and cleaned of specks shorter than 2 mm.  Its skeleton is the
vessels' *length*.

* **kept**: the share of that length whose planned (or printed) lightness is
  darker than the local surround by at least half of the source's contrast
  there.  The surround is the mean L* of the cells 1-3 mm away that are not
  ridge; the source contrast is that surround's L* less the vessel's (in the
  source, both); a skeleton cell of source contrast under 2 L* is not counted.
* **own mix**: the share of the vessel cells whose mix differs from the mix
  of the nearest cell outside the vessel (the mask grown by one cell).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from skimage.filters import sato
from skimage.morphology import remove_small_objects, skeletonize

#: Least Sato response (L* units) of a vessel cell.
RIDGE_THRESHOLD = 1.5
#: Widths of the strokes looked for, mm.
STROKE_WIDTHS_MM = (0.6, 1.6)
#: Lightness (L*, blurred 1 mm) below which no ridge is looked for.
DARK_L = 10.0
#: Least source contrast (L*) of a skeleton cell that is scored.
MIN_CONTRAST_L = 2.0


@dataclass(frozen=True)
class VesselScore:
    """Share of the vessels' length kept dark, share of vessel cells of their own mix."""

    kept: float
    own_mix: float
    length_mm: float


def vessel_mask(lightness: np.ndarray, paint: np.ndarray, cell_mm: float) -> np.ndarray:
    """bool ``(rows, cols)``: the dark ridges (strokes 0.6-1.6 mm wide) of ``lightness``."""
    # A ridge of width w is best seen at sigma ≈ w / (2 √3) … w / 2.
    lo, hi = (w / cell_mm / 2.5 for w in STROKE_WIDTHS_MM)
    sigmas = np.linspace(max(lo, 1.0), hi, 4)
    filled = np.where(paint, lightness, np.median(lightness[paint]))
    ridge = sato(filled, sigmas=sigmas, black_ridges=True, mode="reflect")
    # Off the paint, in near-black and at their edge (a fundus photograph's
    # dark rim) the dark surround is no ridge.
    lit = paint & (ndimage.gaussian_filter(filled, 1.0 / cell_mm) > DARK_L)
    inner = ndimage.binary_erosion(lit, iterations=int(round(3 / cell_mm)))
    mask = (ridge > RIDGE_THRESHOLD) & inner
    return remove_small_objects(mask, max_size=max(int(round(2 / cell_mm)) ** 2 // 4, 4) - 1)


def _surround_mean(values: np.ndarray, ok: np.ndarray, r_in: int, r_out: int) -> np.ndarray:
    """Mean of ``values`` over cells of ``ok`` in a ring r_in..r_out cells (box approximation)."""
    big = 2 * r_out + 1
    small = 2 * r_in + 1
    v = np.where(ok, values, 0.0)
    s_big = ndimage.uniform_filter(v, big) * big * big
    n_big = ndimage.uniform_filter(ok.astype(float), big) * big * big
    s_small = ndimage.uniform_filter(v, small) * small * small
    n_small = ndimage.uniform_filter(ok.astype(float), small) * small * small
    return (s_big - s_small) / np.maximum(n_big - n_small, 1e-9)


def score_vessels(
    source_l: np.ndarray,
    printed_l: np.ndarray,
    mask: np.ndarray,
    paint: np.ndarray,
    cell_mm: float,
    mix: np.ndarray | None = None,
) -> VesselScore:
    """Score ``printed_l`` (planned or printed L*, same grid) against ``source_l`` on ``mask``.

    ``mix`` (int, same grid) is each cell's mix, for the *own mix* share.
    """
    grown = ndimage.binary_dilation(mask, iterations=1)
    ground = paint & ~grown
    r_in, r_out = max(int(round(1.0 / cell_mm)), 1), max(int(round(3.0 / cell_mm)), 2)
    src_sur = _surround_mean(source_l, ground, r_in, r_out)
    prt_sur = _surround_mean(printed_l, ground, r_in, r_out)
    skel = skeletonize(mask) & paint
    contrast = src_sur - source_l
    scored = skel & (contrast >= MIN_CONTRAST_L)
    kept = (prt_sur - printed_l) >= 0.5 * contrast
    kept_share = float(kept[scored].mean()) if scored.any() else float("nan")
    own = float("nan")
    if mix is not None and mask.any():
        _, (ir, ic) = ndimage.distance_transform_edt(~ground, return_indices=True)
        own = float((mix[mask] != mix[ir[mask], ic[mask]]).mean())
    return VesselScore(kept_share, own, float(scored.sum()) * cell_mm)
