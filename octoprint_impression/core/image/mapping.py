"""Mapping colour clusters to printable mixes (palette modes nearest, distinct, auto).

* ``nearest``: each k-means cluster centre gets the mix with the smallest ΔE00.
* ``distinct``: one mix per cluster, all different, total ΔE00 minimised
  (:func:`scipy.optimize.linear_sum_assignment`); needs k ≤ the number of mixes.
* ``auto``: choose ``k`` mixes out of a candidate list (the whole gamut on a
  ratio grid, plus the palette's own mixes) minimising the image's mean ΔE00,
  a k-medoids problem in ΔE00 solved by greedy forward selection followed by
  swap passes (PAM's "swap" step) until no single swap helps.  The chosen mixes
  play the role of the cluster centres: every superpixel then takes its
  nearest chosen mix.

ΔE00 over every cell would be slow (a million cells × 66 candidates); ``auto``
works on the superpixel means, binned on a CIELAB grid (cube side
``bin_size``, weights summed) so that samples × candidates stays near
:data:`AUTO_BUDGET`.  Binning moves a sample by at most ``bin_size·√3/2``
CIELAB units, far less than the gaps between candidate mixes, so the choice is
practically that of the exact problem.

Rendering intent (:func:`fit_perceptual`), as in colour management:
"colorimetric" takes the picture's colours as they are (least ΔE00);
"perceptual" first maps the picture into the printable gamut, so that darks
and lights beyond what the filaments can mix keep their order instead of
collapsing onto the darkest or lightest mix: the picture's tones beyond the
gamut's lightness range are compressed into the outer :data:`LIGHTNESS_KNEE`
of it at each end (the middle is kept), then each colour's chroma is scaled
toward the gamut's hull at its lightness and hue where the picture reaches
beyond it (colours well inside the hull are kept), and hue is kept.  A
picture that lies inside the gamut is left as it is.  The plan then chooses
and assigns mixes with lightness weighted up (:func:`distance`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import ConvexHull, QhullError

from ..color import delta_e00
from ..delta_e import ciede2000_pair
from ..errors import ConfigError
from ..progress import Progress
from .tone import histogram_segment

__all__ = [
    "AUTO_BUDGET",
    "PerceptualMap",
    "bin_samples",
    "choose_mixes",
    "fit_perceptual",
    "map_distinct",
    "map_nearest",
]

#: Target samples × candidates for the ΔE00 matrix of mode "auto".
AUTO_BUDGET = 1_500_000


def distance(a: np.ndarray, b: np.ndarray, lightness_weight: float = 0.0) -> np.ndarray:
    """ΔE00, or with ``lightness_weight`` w > 0 ``sqrt(ΔE00² + (w ΔL*)²)`` (broadcasting).

    The perceptual intent weights lightness up so that the mixes it chooses
    and assigns keep the picture's light and dark structure.
    """
    d = delta_e00(a, b)
    if lightness_weight > 0:
        dl = np.asarray(a)[..., 0] - np.asarray(b)[..., 0]
        d = np.sqrt(d * d + (lightness_weight * dl) ** 2)
    return d


def distances_from(
    a: Sequence[float], others: Sequence[Sequence[float]], lightness_weight: float = 0.0
) -> list[float]:
    """:func:`distance` from one colour to each of a few others, in Python floats.

    Pair by pair (:func:`~..delta_e.ciede2000_pair`) whatever their number: the
    values ``distance(a[None], others, w)`` gives for up to
    :data:`~..delta_e.FEW_PAIRS` pairs (beyond, its array path agrees to about
    1e-13), without numpy's cost per call: the look-alike merge asks this for a
    region and its two or three neighbours thousands of times a plan.

    Parameters
    ----------
    a
        One CIELAB colour ``(L, a, b)``.
    others
        CIELAB colours to measure ``a`` against.
    lightness_weight
        As :func:`distance`.

    Returns
    -------
    list of float
        One distance per colour of ``others``.
    """
    l1, a1, b1 = a[0], a[1], a[2]
    out = []
    for l2, a2, b2 in others:
        d = ciede2000_pair(l1, a1, b1, l2, a2, b2)
        if lightness_weight > 0:
            dl = lightness_weight * (l1 - l2)  # squared as numpy squares: x * x
            d = math.sqrt(d * d + dl * dl)
        out.append(d)
    return out


def map_nearest(
    centers_lab: np.ndarray, mix_lab: np.ndarray, lightness_weight: float = 0.0
) -> np.ndarray:
    """Index of the nearest mix (ΔE00, see :func:`distance`) for each centre; ties go low."""
    d = distance(
        np.asarray(centers_lab)[:, None, :], np.asarray(mix_lab)[None, :, :], lightness_weight
    )
    return np.argmin(d, axis=1)


def map_distinct(centers_lab: np.ndarray, mix_lab: np.ndarray) -> np.ndarray:
    """A different mix for each centre, minimising the summed ΔE00.

    Raises
    ------
    ConfigError
        When there are more centres than mixes.
    """
    k, m = len(centers_lab), len(mix_lab)
    if k > m:
        raise ConfigError(
            "image.palette_mode",
            f"'distinct' needs at most as many clusters (image.k = {k}) as mixes ({m})",
        )
    d = delta_e00(np.asarray(centers_lab)[:, None, :], np.asarray(mix_lab)[None, :, :])
    rows, cols = linear_sum_assignment(d)
    out = np.empty(k, np.int64)
    out[rows] = cols
    return out


def bin_samples(
    lab: np.ndarray, weights: np.ndarray, n_candidates: int, budget: int = AUTO_BUDGET
) -> tuple[np.ndarray, np.ndarray, float]:
    """Merge CIELAB samples into grid bins until samples × candidates ≤ budget.

    Returns
    -------
    lab, weights, bin_size
        Weighted-mean colour and summed weight of each occupied bin.
    """
    lab = np.asarray(lab, np.float64)
    weights = np.asarray(weights, np.float64)
    size = 0.5
    while True:
        cube = np.floor(lab / size).astype(np.int64)
        # One integer per cube (CIELAB stays within ±2**19 cubes of side 0.5 per axis):
        # np.unique on a 1-D key is many times faster than on rows.
        cube -= cube.min(axis=0) if len(cube) else 0
        keys = (cube[:, 0] << 40) | (cube[:, 1] << 20) | cube[:, 2]
        _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
        inverse = inverse.ravel()
        if counts.size * n_candidates <= budget or size >= 16:
            break
        size *= 2
    n = counts.size
    wsum = np.bincount(inverse, weights=weights, minlength=n)
    mean = (
        np.stack(
            [np.bincount(inverse, weights=weights * lab[:, c], minlength=n) for c in range(3)], 1
        )
        / wsum[:, None]
    )
    return mean, wsum, size


def choose_mixes(
    sample_lab: np.ndarray,
    sample_weights: np.ndarray,
    candidate_lab: np.ndarray,
    k: int,
    progress: Progress | None = None,
    max_passes: int = 8,
    budget: int = AUTO_BUDGET,
    lightness_weight: float = 0.0,
) -> tuple[np.ndarray, float]:
    """Choose ``k`` candidates minimising the weighted mean ΔE00 of the samples.

    Each sample counts with the ΔE00 to its nearest chosen candidate; samples
    are binned until samples × candidates ≤ ``budget`` (:func:`bin_samples`).

    Returns
    -------
    chosen, mean_delta_e
        Candidate indices (ascending) and the weighted mean ΔE00 they reach.
    """
    progress = progress or Progress()
    samples, weights, _size = bin_samples(sample_lab, sample_weights, len(candidate_lab), budget)
    w = weights / weights.sum()
    d = distance(samples[:, None, :], np.asarray(candidate_lab)[None, :, :], lightness_weight)
    n_cand = d.shape[1]
    k = min(k, n_cand)
    progress.report(0.3)
    # Greedy forward selection.
    chosen: list[int] = []
    best_now = np.full(d.shape[0], np.inf)
    for _ in range(k):
        costs = w @ np.minimum(best_now[:, None], d)
        costs[chosen] = np.inf
        c = int(np.argmin(costs))
        chosen.append(c)
        best_now = np.minimum(best_now, d[:, c])
        progress.check()
    cost = float(w @ best_now)
    progress.report(0.5)
    # Swap passes: replace one chosen mix by the best other candidate while it helps.
    for p in range(max_passes):
        improved = False
        for i in range(k):
            others = [c for j, c in enumerate(chosen) if j != i]
            rest = d[:, others].min(axis=1) if others else np.full(d.shape[0], np.inf)
            costs = w @ np.minimum(rest[:, None], d)
            costs[others] = np.inf
            c = int(np.argmin(costs))
            if costs[c] < cost - 1e-9 and c != chosen[i]:
                chosen[i] = c
                cost = float(costs[c])
                improved = True
            progress.check()
        progress.report(0.5 + 0.5 * (p + 1) / max_passes)
        if not improved:
            break
    return np.array(sorted(chosen), np.int64), cost


#: Share of the hull's chroma below which a colour's chroma is never changed.
CHROMA_KNEE = 0.7
#: Share of the gamut's lightness range at each end into which the picture's darker
#: (lighter) tones are compressed; lightness between the two stays as it is.
LIGHTNESS_KNEE = 0.35
#: Below this volume (CIELAB units³) a gamut is taken as flat: chroma is kept.
MIN_HULL_VOLUME = 100.0
#: The picture's lightness range is taken between these weighted percentiles
#: (a few specular highlights or black pixels should not set it); so is its
#: chroma's reach beyond the hull, per hue sector.
LIGHTNESS_PERCENTILES = (1.0, 99.0)
CHROMA_PERCENTILE = 99.0
#: Hue sectors in which the picture's chroma reach is measured (interpolated between).
HUE_SECTORS = 12


def _weighted_percentile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    order = np.argsort(values, kind="stable")
    cum = np.cumsum(weights[order])
    idx = int(np.searchsorted(cum, q / 100.0 * cum[-1]))
    return float(values[order][min(idx, values.size - 1)])


#: Rows per block of :func:`_hull_chroma` (4096 × 500 facets: 16 MB per temporary).
_HULL_ROWS = 4096


def _hull_chroma(hull: np.ndarray, lightness: np.ndarray, hue_rad: np.ndarray) -> np.ndarray:
    """Chroma where the ray from the grey axis at this lightness and hue leaves the hull.

    0 where the grey axis itself lies outside the hull.  In blocks of rows:
    a million cells against a few hundred facets would be several hundred
    MB of temporaries at once (the peak of a large painting's plan).
    """
    if len(lightness) > _HULL_ROWS:
        return np.concatenate(
            [
                _hull_chroma(hull, lightness[i : i + _HULL_ROWS], hue_rad[i : i + _HULL_ROWS])
                for i in range(0, len(lightness), _HULL_ROWS)
            ]
        )
    normal, offset = hull[:, :3], hull[:, 3]
    # Start p0 = (L, 0, 0), direction d = (0, cos h, sin h); facet n·x + o <= 0 inside.
    start = lightness[:, None] * normal[None, :, 0] + offset[None, :]
    slope = np.cos(hue_rad)[:, None] * normal[None, :, 1]
    slope += np.sin(hue_rad)[:, None] * normal[None, :, 2]
    inside = (start <= 1e-9).all(axis=1)
    # -start / slope where the ray goes out through the facet, in place: three
    # passes over rows x facets fewer than through np.where, the same quotients.
    np.negative(start, out=start)
    t = np.full(slope.shape, np.inf)
    np.divide(start, slope, out=t, where=slope > 1e-12)
    return np.where(inside, np.maximum(t.min(axis=1), 0.0), 0.0)


def _sector_weights(hue_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two hue sectors around each hue and the linear weight of the first."""
    pos = (hue_rad % (2 * np.pi)) / (2 * np.pi) * HUE_SECTORS - 0.5
    lo = np.floor(pos).astype(np.int64)
    frac = pos - lo
    return lo % HUE_SECTORS, (lo + 1) % HUE_SECTORS, 1.0 - frac


@dataclass(frozen=True)
class PerceptualMap:
    """The perceptual intent's map of one picture into one gamut (see the module docstring).

    ``lightness_in`` is the picture's lightness range, ``lightness_out`` where
    it goes; ``hull`` holds the gamut hull's facet equations (``None`` when the
    gamut is flat, e.g. two inlets: then chroma is kept); ``reach`` is, per hue
    sector, how far beyond the hull the picture's chroma goes (1 = not beyond).
    """

    lightness_in: tuple[float, float]
    lightness_out: tuple[float, float]
    hull: Optional[np.ndarray]  # Optional, not `| None`: dataclass hints on Python 3.9
    reach: Optional[np.ndarray] = None
    #: Piecewise-linear lightness map (input knots, output knots), or None: linear.
    knots: Optional[tuple[tuple[float, ...], tuple[float, ...]]] = None

    def _lightness(self, lightness: np.ndarray) -> np.ndarray:
        (i_lo, i_hi), (o_lo, o_hi) = self.lightness_in, self.lightness_out
        if (o_lo, o_hi) == (i_lo, i_hi):
            return lightness
        if self.knots is not None:
            return np.interp(lightness, self.knots[0], self.knots[1])
        scale = (o_hi - o_lo) / (i_hi - i_lo) if i_hi > i_lo else 1.0
        # The 1 % beyond the percentiles is clipped onto the ends.
        return np.clip(o_lo + (lightness - i_lo) * scale, o_lo, o_hi)

    def __call__(self, lab: np.ndarray) -> np.ndarray:
        """The mapped colours, same shape as ``lab`` (CIELAB, last axis 3)."""
        lab = np.asarray(lab, np.float64)
        flat = lab.reshape(-1, 3)
        lightness = self._lightness(flat[:, 0])
        chroma = np.hypot(flat[:, 1], flat[:, 2])
        hue = np.arctan2(flat[:, 2], flat[:, 1])
        if self.hull is not None and self.reach is not None and (self.reach > 1).any():
            a, b, wa = _sector_weights(hue)
            reach = wa * self.reach[a] + (1 - wa) * self.reach[b]
            # The hull's limit changes only colours whose hue reaches beyond it:
            # the ray through every facet for those alone (row by row the same).
            need = np.flatnonzero(reach > 1)
            limit = np.zeros_like(chroma)
            limit[need] = _hull_chroma(self.hull, lightness[need], hue[need])
            with np.errstate(divide="ignore", invalid="ignore"):
                x = np.where(limit > 1e-6, chroma / np.where(limit > 1e-6, limit, 1.0), 0.0)
            # Linear from the knee: the picture's reach in this hue goes onto the hull.
            squeezed = CHROMA_KNEE + (1 - CHROMA_KNEE) * (np.minimum(x, reach) - CHROMA_KNEE) / (
                np.maximum(reach - CHROMA_KNEE, 1e-9)
            )
            change = (reach > 1) & (x > CHROMA_KNEE) & (limit > 1e-6)
            chroma = np.where(change, squeezed * limit, chroma)
        out = np.stack([lightness, chroma * np.cos(hue), chroma * np.sin(hue)], axis=1)
        return out.reshape(lab.shape)


def fit_perceptual(
    sample_lab: np.ndarray, sample_weights: np.ndarray, gamut_lab: np.ndarray
) -> PerceptualMap:
    """The perceptual map of a picture (its weighted samples) into a gamut of mix colours.

    Parameters
    ----------
    sample_lab, sample_weights
        The picture: CIELAB samples ``(n, 3)`` (superpixel means) and weights ``(n,)``.
    gamut_lab
        Every printable colour ``(m, 3)`` (the candidates of the palette mode).

    Returns
    -------
    PerceptualMap
        Lightness: the picture's range (weighted 1st–99th percentile) goes onto
        itself clipped to the gamut's lightness range (widened to at least half of
        the gamut's range when the picture lies mostly outside it), piecewise
        linearly: only the tones beyond the gamut move, into the outer
        :data:`LIGHTNESS_KNEE` of its range; a range inside the gamut is kept.  Chroma: in each hue sector where the picture
        reaches beyond the gamut's convex hull (its 99th percentile of chroma over
        the hull's chroma at the same lightness and hue), chroma above
        :data:`CHROMA_KNEE` of the hull is scaled linearly so that the reach lands
        on the hull; a sector inside the hull is kept.
    """
    sample_lab = np.asarray(sample_lab, np.float64).reshape(-1, 3)
    weights = np.asarray(sample_weights, np.float64).ravel()
    gamut = np.asarray(gamut_lab, np.float64).reshape(-1, 3)
    g_lo, g_hi = float(gamut[:, 0].min()), float(gamut[:, 0].max())
    i_lo = _weighted_percentile(sample_lab[:, 0], weights, LIGHTNESS_PERCENTILES[0])
    i_hi = _weighted_percentile(sample_lab[:, 0], weights, LIGHTNESS_PERCENTILES[1])
    o_lo, o_hi = min(max(i_lo, g_lo), g_hi), max(min(i_hi, g_hi), g_lo)
    want = min(i_hi - i_lo, 0.5 * (g_hi - g_lo))
    if o_hi - o_lo < want:
        # The picture lies (mostly) beyond one end of the gamut: keep some of its range.
        mid = min(max(0.5 * (o_lo + o_hi), g_lo + want / 2), g_hi - want / 2)
        o_lo, o_hi = mid - want / 2, mid + want / 2
    # By the picture's histogram: a span of tones it hardly uses (a black
    # surround) costs the tones it is full of no contrast.
    knots = _lightness_knots(
        i_lo, i_hi, float(o_lo), float(o_hi), g_hi - g_lo, (sample_lab[:, 0], weights)
    )
    lmap = PerceptualMap((i_lo, i_hi), (float(o_lo), float(o_hi)), None, knots=knots)
    hull = None
    if gamut.shape[0] >= 5:
        try:
            shape = ConvexHull(gamut, qhull_options="QJ")
        except (QhullError, ValueError):
            shape = None
        # A gamut with no thickness (two inlets: a curve) has no inside to compress into.
        if shape is not None and shape.volume > MIN_HULL_VOLUME:
            hull = shape.equations
    if hull is None:
        return lmap
    lightness = lmap._lightness(sample_lab[:, 0])
    chroma = np.hypot(sample_lab[:, 1], sample_lab[:, 2])
    hue = np.arctan2(sample_lab[:, 2], sample_lab[:, 1])
    limit = _hull_chroma(hull, lightness, hue)
    ok = limit > 1e-6
    ratio = chroma[ok] / limit[ok]
    a, b, wa = (v[ok] for v in _sector_weights(hue))
    reach = np.ones(HUE_SECTORS)
    for sector in range(HUE_SECTORS):
        w = np.where(a == sector, wa, 0.0) + np.where(b == sector, 1 - wa, 0.0)
        w = w * weights[ok]
        if w.sum() > 0:
            reach[sector] = max(1.0, _weighted_percentile(ratio, w, CHROMA_PERCENTILE))
    return PerceptualMap(lmap.lightness_in, lmap.lightness_out, hull, reach, knots)


def _lightness_knots(
    i_lo: float,
    i_hi: float,
    o_lo: float,
    o_hi: float,
    gamut_range: float,
    samples: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """Knots that compress only the ends: lightness within the gamut, away from its
    ends by :data:`LIGHTNESS_KNEE` of its range, is kept; None when that cannot be.

    With ``samples`` (the picture's lightness values and weights) each end is
    compressed by the picture's histogram (:func:`~.tone.histogram_segment`),
    so the tones it uses keep their contrast; without, linearly.
    """
    knee = LIGHTNESS_KNEE * gamut_range
    if knee <= 0:
        return None
    k_lo = o_lo + knee if i_lo < o_lo else i_lo
    k_hi = o_hi - knee if i_hi > o_hi else i_hi
    if not (i_lo <= k_lo < k_hi <= i_hi and o_lo <= k_lo and k_hi <= o_hi):
        return None
    xs, ys = [i_lo], [o_lo]
    for x in (k_lo, k_hi, i_hi):
        if x > xs[-1] + 1e-9:
            y = x if x in (k_lo, k_hi) else o_hi
            compressed = (x == k_lo and i_lo < o_lo) or (x == i_hi and i_hi > o_hi)
            if samples is not None and compressed:
                sx, sy = histogram_segment(*samples, xs[-1], x, ys[-1], y)
                xs.extend(float(v) for v in sx[1:])
                ys.extend(float(v) for v in sy[1:])
            else:
                xs.append(x)
                ys.append(y)
    return tuple(xs), tuple(ys)
