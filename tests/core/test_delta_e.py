"""The project's CIEDE2000 against colour-science's and against Sharma's published pairs."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from octoprint_impression.core.color import delta_e00

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import colour

#: Pairs of Sharma, Wu and Dalal (2005), Table 1, with their ΔE00.
SHARMA = [
    ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
    ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
    ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
    ((60.2574, -34.0099, 36.2677), (60.4626, -34.1751, 39.4387), 1.2644),
]


@pytest.mark.parametrize(("lab1", "lab2", "expected"), SHARMA)
def test_sharma_pairs(lab1, lab2, expected) -> None:
    assert delta_e00(np.array(lab1), np.array(lab2)) == pytest.approx(expected, abs=5e-5)


def _awkward_colours(n: int, seed: int) -> np.ndarray:
    """Random CIELAB with the formula's special cases: greys, -0.0, the hue cut at 0/360°."""
    rng = np.random.default_rng(seed)
    lab = rng.uniform([0, -100, -100], [100, 100, 100], (n, 3))
    lab[: n // 8, 1:] = 0.0  # greys: a chroma of 0
    lab[n // 8 : n // 6, 2] = -0.0
    lab[n // 6 : n // 4, 2] = rng.uniform(-1e-3, 1e-3, n // 4 - n // 6)  # hues near 0/360°
    lab[n // 4 : n // 3, 1] = 0.0
    return lab


def test_agrees_with_colour_science_pairwise() -> None:
    a, b = _awkward_colours(20_000, 1), _awkward_colours(20_000, 2)[::-1]
    expected = colour.difference.delta_E_CIE2000(a, b)
    np.testing.assert_allclose(delta_e00(a, b), expected, rtol=0, atol=1e-9)
    # The same colour twice is no difference, a colour against itself in either order alike.
    np.testing.assert_allclose(delta_e00(a, a), 0.0, atol=1e-9)
    np.testing.assert_allclose(delta_e00(b, a), delta_e00(a, b), atol=1e-9)


def test_matrix_broadcast_matches_pairs() -> None:
    """A samples × mixes matrix (broadcast operands) holds each pair's ΔE00."""
    samples, mixes = _awkward_colours(3_001, 3), _awkward_colours(67, 4)
    matrix = delta_e00(samples[:, None, :], mixes[None, :, :])
    assert matrix.shape == (3_001, 67)
    rows, cols = np.meshgrid(np.arange(3_001), np.arange(67), indexing="ij")
    expected = colour.difference.delta_E_CIE2000(samples[rows.ravel()], mixes[cols.ravel()])
    np.testing.assert_allclose(matrix.ravel(), expected, rtol=0, atol=1e-9)
    assert delta_e00(mixes[0], mixes[1]).shape == ()


def test_a_few_pairs_at_a_time_agree_with_colour_science() -> None:
    """The merge's small calls (a region against two or three neighbours) take
    another path through the formula: the same values, special cases included."""
    a, b = _awkward_colours(3_000, 5), _awkward_colours(3_000, 6)[::-1]
    expected = colour.difference.delta_E_CIE2000(a, b)
    few = np.concatenate([delta_e00(a[i : i + 3], b[i : i + 3]) for i in range(0, 3_000, 3)])
    np.testing.assert_allclose(few, expected, rtol=0, atol=1e-9)
    # One colour against its neighbours, broadcast, as the merge asks.
    row = delta_e00(a[0][None, :], b[:5])
    assert row.shape == (5,)
    np.testing.assert_allclose(
        row, colour.difference.delta_E_CIE2000(np.repeat(a[:1], 5, 0), b[:5]), rtol=0, atol=1e-9
    )


def test_a_few_pairs_that_are_not_finite_give_nan_as_many_do() -> None:
    """A bad colour is NaN, never an exception, however few the pairs."""
    bad = np.array([[50.0, np.nan, 0.0], [50.0, np.inf, 0.0], [50.0, 1e60, 0.0]])
    good = np.array([50.0, 2.0, 3.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        few = delta_e00(bad, good)
        many = delta_e00(np.repeat(bad, 10, axis=0), good)[::10]
    assert few.shape == (3,)
    np.testing.assert_array_equal(np.isnan(few), np.isnan(many))
    assert np.isnan(few[:2]).all()
