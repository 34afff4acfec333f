"""Colour order: least summed CIEDE2000 between consecutive mixes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from octoprint_impression.core.color import delta_e00
from octoprint_impression.core.image.color_order import (
    _held_karp,
    _heuristic,
    color_order,
    path_cost,
)


def _random_labs(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [rng.uniform(20, 90, n), rng.uniform(-60, 60, n), rng.uniform(-60, 60, n)]
    )


def test_order_is_exact_against_every_permutation():
    for seed in range(3):
        labs = _random_labs(7, seed)
        dist = delta_e00(labs[:, None], labs[None])
        best = min(path_cost(dist, p) for p in itertools.permutations(range(7)))
        order = color_order(labs)
        assert sorted(order) == list(range(7))
        assert path_cost(dist, order) == pytest.approx(best, rel=1e-9)


def test_order_starts_at_the_lighter_end():
    labs = np.array([[30.0, 0, 0], [80.0, 0, 0], [55.0, 0, 0]])
    assert color_order(labs) == (1, 2, 0)


def test_heuristic_above_nine_mixes_is_close_to_exact():
    labs = _random_labs(11, 42)
    dist = delta_e00(labs[:, None], labs[None])
    exact = path_cost(dist, _held_karp(dist))
    heur = path_cost(dist, _heuristic(dist))
    assert heur <= exact * 1.05
    order = color_order(_random_labs(14, 1))
    assert sorted(order) == list(range(14))


def test_trivial_orders():
    assert color_order(np.zeros((0, 3))) == ()
    assert color_order(np.array([[50.0, 0, 0]])) == (0,)
