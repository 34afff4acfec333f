"""CIEDE2000 on large arrays: the formula of colour-science's ``delta_E_CIE2000``, lean.

The colour plan evaluates ΔE00 on matrices of a million pairs and more
(superpixel means × candidate mixes, cells × mixes) and hundreds of times on
small ones (the cleanup's merge costs).  colour-science's implementation costs
about 2.6 µs a pair and 4 ms a call on this project's benchmark machine: it
works in degrees, evaluates every branch of ``np.select`` on full arrays and
checks its domain on each call.  This is the same formula (Sharma, Wu and
Dalal 2005, as colour-science writes it, including its choices where a chroma
is 0) in radians, with ``np.where`` instead of ``np.select``, the four cosines
of *T* from one sine and cosine of the mean hue, and chunks small enough for
their temporaries to stay in the cache.  It agrees with colour-science to
about 1e-12 ΔE00 (``tests/core/test_delta_e.py`` checks it on Sharma's test
pairs and on random colours), about a tenth of the cost.

A call of a few pairs (the cleanup's merge costs: a region against its two or
three neighbours, a thousand times a plan) is dominated by numpy's cost per
operation, about 0.2 ms for the fifty operations; those are computed pair by
pair in floats (:func:`ciede2000_pair`), the same formula, a tenth of that.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

__all__ = ["FEW_PAIRS", "ciede2000", "ciede2000_pair"]

#: Pairs per chunk: the temporaries of one chunk (about 20 arrays) stay in L2.
_CHUNK = 1 << 14
_POW25_7 = 25.0**7
_TWO_PI = 2.0 * np.pi
_DEG = np.pi / 180.0
# T = 1 - 0.17 cos(h - 30°) + 0.24 cos 2h + 0.32 cos(3h + 6°) - 0.20 cos(4h - 63°)
_C30, _S30 = np.cos(30 * _DEG), np.sin(30 * _DEG)
_C6, _S6 = np.cos(6 * _DEG), np.sin(6 * _DEG)
_C63, _S63 = np.cos(63 * _DEG), np.sin(63 * _DEG)


def _hue(b: np.ndarray, a_p: np.ndarray) -> np.ndarray:
    """Hue angle in [0, 2π), 0 where a′ = b = 0 (as colour-science has it)."""
    h = np.arctan2(b, a_p)
    h[h < 0] += _TWO_PI
    # arctan2(-0.0, x<0) is -π, which the line above maps onto π; a hue of
    # exactly 2π cannot come out, so the range is [0, 2π) as in degrees % 360.
    h[h >= _TWO_PI] -= _TWO_PI
    return h


def _pow7(x: np.ndarray) -> np.ndarray:
    """x**7 by multiplication (``**`` calls pow, ten times slower here)."""
    x2 = x * x
    return x2 * x2 * x2 * x


def _with_chroma(lab: np.ndarray) -> np.ndarray:
    """``(..., 4)``: L*, a*, b* and C*ab, so an operand's chroma is computed once
    (not once per pair of a matrix)."""
    return np.concatenate([lab, np.sqrt(lab[..., 1:2] ** 2 + lab[..., 2:3] ** 2)], axis=-1)


def _chunk(lab1: np.ndarray, lab2: np.ndarray) -> np.ndarray:
    """ΔE00 of two ``(n, 4)`` float64 arrays (:func:`_with_chroma`), pair by pair."""
    l1, a1, b1 = lab1[:, 0], lab1[:, 1], lab1[:, 2]
    l2, a2, b2 = lab2[:, 0], lab2[:, 1], lab2[:, 2]
    c_bar = (lab1[:, 3] + lab2[:, 3]) * 0.5
    c7 = _pow7(c_bar)
    g1 = 1.5 - 0.5 * np.sqrt(c7 / (c7 + _POW25_7))  # 1 + G
    a1p, a2p = g1 * a1, g1 * a2
    # sqrt of the sum of squares, not hypot: no overflow is possible at
    # CIELAB's magnitudes, and hypot is several times slower.
    c1p, c2p = np.sqrt(a1p * a1p + b1 * b1), np.sqrt(a2p * a2p + b2 * b2)
    h1, h2 = _hue(b1, a1p), _hue(b2, a2p)
    c12 = c1p * c2p
    zero = c12 == 0
    dh = h2 - h1
    dh[dh > np.pi] -= _TWO_PI
    dh[dh < -np.pi] += _TWO_PI
    dh[zero] = 0.0
    d_big_h = 2.0 * np.sqrt(c12) * np.sin(dh * 0.5)
    # Mean hue: half the sum, or half the sum ± 360° across the 0/360° cut;
    # the sum itself where a chroma is 0.
    h_sum = h1 + h2
    far = np.abs(h1 - h2) > np.pi
    h_bar = h_sum.copy()
    h_bar[far & (h_sum < _TWO_PI)] += _TWO_PI
    h_bar[far & (h_sum >= _TWO_PI)] -= _TWO_PI
    h_bar *= 0.5
    h_bar[zero] = h_sum[zero]
    ch, sh = np.cos(h_bar), np.sin(h_bar)
    ch2, sh2 = ch * ch, sh * sh
    cos2 = ch2 - sh2
    sin2 = 2.0 * sh * ch
    cos3 = ch * (ch2 - 3.0 * sh2)
    sin3 = sh * (3.0 * ch2 - sh2)
    cos4 = cos2 * cos2 - sin2 * sin2
    sin4 = 2.0 * sin2 * cos2
    t = 1.0 - 0.17 * (ch * _C30 + sh * _S30) + 0.24 * cos2
    t += 0.32 * (cos3 * _C6 - sin3 * _S6) - 0.20 * (cos4 * _C63 + sin4 * _S63)
    x = (h_bar * (1.0 / _DEG) - 275.0) * (1.0 / 25.0)
    d_theta = (30.0 * _DEG) * np.exp(-(x * x))
    c_bar_p = (c1p + c2p) * 0.5
    c7p = _pow7(c_bar_p)
    r_t = -np.sin(2.0 * d_theta) * 2.0 * np.sqrt(c7p / (c7p + _POW25_7))
    l50 = ((l1 + l2) * 0.5 - 50.0) ** 2
    dl = (l2 - l1) / (1.0 + 0.015 * l50 / np.sqrt(20.0 + l50))
    dc = (c2p - c1p) / (1.0 + 0.045 * c_bar_p)
    d_big_h /= 1.0 + 0.015 * c_bar_p * t
    return np.sqrt(dl * dl + dc * dc + d_big_h * d_big_h + r_t * dc * d_big_h)


#: From this many pairs on, a call's blocks run on every core (measured: a
#: superpixels × candidates matrix of 1.5 million pairs 0.24 -> 0.15 s on two).
_THREADED_PAIRS = 8 * _CHUNK
#: Up to this many pairs a call is computed pair by pair in floats (:func:`ciede2000_pair`).
FEW_PAIRS = 16


def ciede2000_pair(l1: float, a1: float, b1: float, l2: float, a2: float, b2: float) -> float:
    """ΔE00 of one pair in Python floats: :func:`_chunk`'s formula.

    Parameters
    ----------
    l1, a1, b1, l2, a2, b2
        The two CIELAB colours.

    Returns
    -------
    float
        Their ΔE00.

    Notes
    -----
    Step for step but for *T*, taken from the cosines of the shifted hue
    angles where :func:`_chunk` uses multiple-angle identities: the two agree
    to about 1e-13.  Only where two hues are exactly opposite can a last bit
    of ``atan2`` (libm's here, numpy's there) take the other branch of the
    mean hue, as it can between any two implementations of the formula.
    """
    c_bar = (math.sqrt(a1 * a1 + b1 * b1) + math.sqrt(a2 * a2 + b2 * b2)) * 0.5
    c2 = c_bar * c_bar
    c7 = c2 * c2 * c2 * c_bar  # as _pow7 (``**`` would raise where numpy's is inf)
    g1 = 1.5 - 0.5 * math.sqrt(c7 / (c7 + _POW25_7))
    a1p, a2p = g1 * a1, g1 * a2
    c1p, c2p = math.sqrt(a1p * a1p + b1 * b1), math.sqrt(a2p * a2p + b2 * b2)
    h1, h2 = math.atan2(b1, a1p), math.atan2(b2, a2p)
    h1 = h1 + _TWO_PI if h1 < 0 else h1
    h2 = h2 + _TWO_PI if h2 < 0 else h2
    h1 = h1 - _TWO_PI if h1 >= _TWO_PI else h1
    h2 = h2 - _TWO_PI if h2 >= _TWO_PI else h2
    c12 = c1p * c2p
    dh = h2 - h1
    if dh > math.pi:
        dh -= _TWO_PI
    elif dh < -math.pi:
        dh += _TWO_PI
    h_sum = h1 + h2
    if c12 == 0:
        dh, h_bar = 0.0, h_sum
    else:
        h_bar = h_sum
        if abs(h1 - h2) > math.pi:
            h_bar += _TWO_PI if h_sum < _TWO_PI else -_TWO_PI
        h_bar *= 0.5
    d_big_h = 2.0 * math.sqrt(c12) * math.sin(dh * 0.5)
    t = (
        1.0
        - 0.17 * math.cos(h_bar - 30 * _DEG)
        + 0.24 * math.cos(2 * h_bar)
        + 0.32 * math.cos(3 * h_bar + 6 * _DEG)
        - 0.20 * math.cos(4 * h_bar - 63 * _DEG)
    )
    x = (h_bar * (1.0 / _DEG) - 275.0) * (1.0 / 25.0)
    d_theta = (30.0 * _DEG) * math.exp(-(x * x))
    c_bar_p = (c1p + c2p) * 0.5
    cb2 = c_bar_p * c_bar_p
    c7p = cb2 * cb2 * cb2 * c_bar_p
    r_t = -math.sin(2.0 * d_theta) * 2.0 * math.sqrt(c7p / (c7p + _POW25_7))
    l50 = ((l1 + l2) * 0.5 - 50.0) * ((l1 + l2) * 0.5 - 50.0)
    dl = (l2 - l1) / (1.0 + 0.015 * l50 / math.sqrt(20.0 + l50))
    dc = (c2p - c1p) / (1.0 + 0.045 * c_bar_p)
    d_big_h /= 1.0 + 0.015 * c_bar_p * t
    return math.sqrt(dl * dl + dc * dc + d_big_h * d_big_h + r_t * dc * d_big_h)


def ciede2000(lab1: np.ndarray, lab2: np.ndarray) -> np.ndarray:
    """CIEDE2000 colour difference (k_L = k_C = k_H = 1) of CIELAB arrays.

    Parameters
    ----------
    lab1, lab2
        CIELAB arrays ``(..., 3)`` that broadcast against each other:
        ``ciede2000(pixels[:, None], mixes[None])`` is a pixels × mixes matrix.

    Returns
    -------
    numpy.ndarray
        ΔE00, float64, the broadcast shape without the last axis.
    """
    lab1 = np.asarray(lab1, dtype=np.float64)
    lab2 = np.asarray(lab2, dtype=np.float64)
    shape = np.broadcast_shapes(lab1.shape, lab2.shape)
    # Not for values that are not finite: math raises where numpy gives NaN.
    few_pairs = math.prod(shape[:-1]) <= FEW_PAIRS
    if few_pairs and np.isfinite(lab1).all() and np.isfinite(lab2).all():
        p1 = np.broadcast_to(lab1, shape).reshape(-1, 3).tolist()
        p2 = np.broadcast_to(lab2, shape).reshape(-1, 3).tolist()
        few = [ciede2000_pair(*u, *v) for u, v in zip(p1, p2)]
        # ``[()]``: one pair is a numpy scalar, as the array path gives it.
        return np.array(few, dtype=np.float64).reshape(shape[:-1])[()]
    a, b = _with_chroma(lab1), _with_chroma(lab2)
    shape = np.broadcast_shapes(a.shape, b.shape)
    a, b = np.broadcast_to(a, shape), np.broadcast_to(b, shape)
    if len(shape) == 1:
        return _chunk(a[None], b[None])[0]
    out = np.empty(shape[:-1], dtype=np.float64)
    # Blocks along the first axis, so a broadcast operand (pixels × mixes)
    # is copied out one block at a time, never as the whole matrix.
    per_row = int(np.prod(shape[1:-1]))
    rows = max(1, _CHUNK // max(per_row, 1))

    def block(r0: int) -> None:
        block_a = a[r0 : r0 + rows].reshape(-1, 4)
        block_b = b[r0 : r0 + rows].reshape(-1, 4)
        flat = out[r0 : r0 + rows].reshape(-1)
        for start in range(0, flat.shape[0], _CHUNK):
            stop = start + _CHUNK
            flat[start:stop] = _chunk(block_a[start:stop], block_b[start:stop])
        out[r0 : r0 + rows] = flat.reshape(out[r0 : r0 + rows].shape)

    starts = range(0, shape[0], rows)
    workers = min(os.cpu_count() or 1, len(starts))
    if out.size < _THREADED_PAIRS or workers < 2:
        for r0 in starts:
            block(r0)
    else:
        with ThreadPoolExecutor(workers) as pool:
            for _ in pool.map(block, starts):
                pass  # raises what a block raised
    return out
