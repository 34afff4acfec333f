"""Tone compression by the picture's own tones: the lightness a picture uses keeps its contrast.

The perceptual intent compresses the tones a picture has beyond the gamut's
lightness range into the gamut's ends (:func:`~.mapping.fit_perceptual`).
Linearly, every tone of the compressed span loses contrast alike, and a span
the picture hardly uses costs as much output range as one it is full of: the
retina's black surround (L* 0) below a fundus at L* 35-60 squeezed the whole
fundus, vessels and all, into 17 L*, a vessel 8 L* darker than its ground
printing 2 L* darker.

:func:`histogram_segment` gives the span's output range to its input tones in
proportion to how much of the picture lies at each (a histogram adjustment in
the manner of Ward Larson et al., 1997), with two limits: no tone gets more
contrast than the picture has (slope at most 1), and :data:`UNIFORM_SHARE` of
the range is spread evenly, so no tone collapses onto its neighbours and a
tone the picture barely uses still keeps its order.
"""

from __future__ import annotations

import numpy as np

__all__ = ["UNIFORM_SHARE", "histogram_segment"]

#: Share of the output range spread evenly over the input span (the rest goes
#: by the picture's histogram).
UNIFORM_SHARE = 0.4
#: Most bins over the compressed span (input lightness); fewer for few
#: samples (about 16 samples a bin), so a sparse histogram is no staircase.
_BINS = 32
_SAMPLES_PER_BIN = 16


def histogram_segment(
    values: np.ndarray, weights: np.ndarray, x0: float, x1: float, y0: float, y1: float
) -> tuple[np.ndarray, np.ndarray]:
    """Knots of a monotone map of lightness ``[x0, x1]`` onto ``[y0, y1]`` (``y1 - y0 <= x1 - x0``).

    Parameters
    ----------
    values, weights
        The picture's lightness samples and their weights (e.g. superpixel
        means and sizes); only those in ``[x0, x1]`` count.
    x0, x1, y0, y1
        The input span and where it goes.

    Returns
    -------
    xs, ys
        Increasing input knots from ``x0`` to ``x1`` and non-decreasing outputs
        from ``y0`` to ``y1``: each bin's slope in proportion to the picture's
        weight in it plus an even share, at most 1.

    Examples
    --------
    A picture whose tones all lie in the upper half of the span gives that half
    nearly all of the output:

    >>> import numpy as np
    >>> tones = np.linspace(40.0, 50.0, 101)
    >>> xs, ys = histogram_segment(tones, np.ones(101), 0, 50, 40, 50)
    >>> [round(float(np.interp(x, xs, ys)), 1) for x in (0.0, 20.0, 40.0, 50.0)]
    [40.0, 41.6, 44.0, 50.0]
    """
    inside = (values >= x0) & (values <= x1)
    bins = int(np.clip(inside.sum() // _SAMPLES_PER_BIN, 1, _BINS))
    edges = np.linspace(x0, x1, bins + 1)
    width = np.diff(edges)
    out_range = y1 - y0
    if x1 - x0 <= 1e-9 or out_range <= 0:
        return edges, np.linspace(y0, y1, bins + 1)
    hist = np.histogram(values[inside], bins=edges, weights=weights[inside])[0]
    total = hist.sum()
    share = width / width.sum()
    if total > 0:
        share = (1 - UNIFORM_SHARE) * hist / total + UNIFORM_SHARE * share
    # The bins' slopes: share × c / width, capped at 1; the scale c that fills
    # the output range is found by bisection (the filled range grows with c).
    density = share / width
    lo, hi = 0.0, 1.0 / density.min()
    for _ in range(60):
        c = 0.5 * (lo + hi)
        if (np.minimum(density * c, 1.0) * width).sum() < out_range:
            lo = c
        else:
            hi = c
    steps = np.minimum(density * hi, 1.0) * width
    ys = y0 + np.concatenate([[0.0], np.cumsum(steps)])
    ys[-1] = y1
    return edges, np.minimum(ys, y1)
