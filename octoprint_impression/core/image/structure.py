"""Local lightness contrast kept through the perceptual intent's tone compression.

The perceptual intent maps the picture's lightness into the gamut's
(:func:`~.mapping.fit_perceptual`); where the picture's range is wider than
the gamut's, every tone of the compressed span loses contrast, and with it
every stroke in those tones.  On scikit-image's retina (a black surround at
L* 0, the fundus at L* 35-60, the gamut of cyan, magenta and yellow from
L* 42) the vessels, 8 L* darker than the fundus beside them, were aimed
2 L* darker, and with mixes 3-4 L* apart nearly every vessel superpixel took
its ground's mix.  A print needs its global tones compressed, but the eye
reads a stroke by its contrast to what is right around it, as local tone
mapping of HDR photographs keeps it.

So :func:`keep_local_contrast` gives back to each superpixel the lightness
contrast it had to its neighbours in the picture: its target lightness is
set to its neighbours' mean target lightness (border-weighted) plus its
source contrast to them, wherever the map left it less than that and the
source contrast stands out from the texture around it: more than
:data:`MIN_CONTRAST_L` plus :data:`~.smooth.TEXTURE_FACTOR` times the
texture level (the least, over its neighbours, of each one's median border
contrast: a vessel has smooth fundus beside it, a blotch of sand has blotches
all round).  A
stroke, a star or a letter gets its contrast back; grain and texture stay
as the map made them.  Only lightness changes; the result
stays within the gamut's lightness range, and a picture the map did not
compress is unchanged.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from .smooth import TEXTURE_FACTOR, border_matrix

__all__ = ["MIN_CONTRAST_L", "keep_local_contrast", "local_lightness_contrast"]

#: Source lightness contrast (L*) to the neighbours below which a superpixel is
#: left as the map made it: grain.
MIN_CONTRAST_L = 2.0


def local_lightness_contrast(
    labels: np.ndarray, lightness: np.ndarray, borders: sparse.csr_matrix | None = None
) -> np.ndarray:
    """Each superpixel's L* less its neighbours' border-weighted mean L*, ``(n,)`` (0: no neighbour).

    ``borders``: :func:`~.smooth.border_matrix` of ``labels`` if the caller has it.
    """
    n = len(lightness)
    w = border_matrix(labels, n) if borders is None else borders
    degree = np.asarray(w.sum(axis=1)).ravel()
    around = (w @ lightness) / np.maximum(degree, 1e-12)
    return np.where(degree > 0, lightness - around, 0.0)


def keep_local_contrast(
    labels: np.ndarray,
    source_lab: np.ndarray,
    targets_lab: np.ndarray,
    lightness_range: tuple[float, float],
    borders: sparse.csr_matrix | None = None,
) -> np.ndarray:
    """Targets whose superpixels keep the lightness contrast to their neighbours they had.

    Parameters
    ----------
    labels
        int ``(rows, cols)``: superpixel per cell (0..n-1), -1 off the paint.
    source_lab
        ``(n, 3)`` the superpixels' mean CIELAB in the picture.
    targets_lab
        ``(n, 3)`` their targets after the intent's map.
    lightness_range
        The gamut's lightness ``(lo, hi)``: changed targets stay within it.
    borders
        :func:`~.smooth.border_matrix` of ``labels``, if the caller has it.

    Returns
    -------
    numpy.ndarray
        ``(n, 3)`` targets; only L* changes, and only where the map reduced a
        contrast of more than :data:`MIN_CONTRAST_L`.

    Examples
    --------
    A dark strip on a smooth ground keeps its 10 L* after a map that halved
    it (its neighbours, half of whose border it is, stand out by 5 and keep
    that; the ground beyond is left as it was):

    >>> import numpy as np
    >>> labels = np.repeat(np.arange(7), 4)[None, :].repeat(4, axis=0)
    >>> src = np.array([[60.0, 0, 0]] * 3 + [[50.0, 0, 0]] + [[60.0, 0, 0]] * 3)
    >>> tgt = np.array([[60.0, 0, 0]] * 3 + [[55.0, 0, 0]] + [[60.0, 0, 0]] * 3)
    >>> keep_local_contrast(labels, src, tgt, (40.0, 90.0))[:, 0].tolist()
    [60.0, 60.0, 62.5, 50.0, 62.5, 60.0, 60.0]
    """
    src = np.asarray(source_lab, float)
    out = np.asarray(targets_lab, float).copy()
    if len(out) < 2:
        return out
    if borders is None:
        borders = border_matrix(labels, len(out))
    src_contrast = local_lightness_contrast(labels, src[:, 0], borders)
    w = borders.tocoo()
    picture = np.abs(src[w.row, 0] - src[w.col, 0])
    # The texture around: the least, over the neighbours, of each one's median
    # border contrast.  A vessel has a neighbour of smooth fundus, whose
    # borders are mostly fundus, on either side; a blotch of sand has blotches
    # all round.
    median = _weighted_row_median(w.row, picture, w.data, len(out))
    level = np.full(len(out), np.inf)
    np.minimum.at(level, w.row, median[w.col])
    level[~np.isfinite(level)] = 0.0
    tgt_contrast = local_lightness_contrast(labels, out[:, 0], borders)
    tgt_around = out[:, 0] - tgt_contrast
    # More contrast than the map left, never less; the sign is the source's.
    more = (np.abs(src_contrast) > MIN_CONTRAST_L) & (np.abs(src_contrast) > np.abs(tgt_contrast))
    more &= np.abs(src_contrast) > MIN_CONTRAST_L + TEXTURE_FACTOR * level
    lo, hi = lightness_range
    out[more, 0] = np.clip(tgt_around[more] + src_contrast[more], lo, hi)
    return out


def _weighted_row_median(
    rows: np.ndarray, values: np.ndarray, weights: np.ndarray, n: int
) -> np.ndarray:
    """Per row 0..n-1, the weighted median of ``values`` (0 for a row with none)."""
    order = np.lexsort((values, rows))
    r, v, cw = rows[order], values[order], np.cumsum(weights[order])
    total = np.bincount(r, weights[order], minlength=n)
    before = np.concatenate([[0.0], np.cumsum(total)[:-1]])
    # The first entry of each row whose cumulative weight reaches half the row's.
    at = np.searchsorted(cw, before + 0.5 * total - 1e-9)
    out = np.zeros(n)
    has = total > 0
    out[has] = v[np.minimum(at[has], len(v) - 1)]
    return out
