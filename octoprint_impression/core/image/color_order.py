"""Print order of the mixes: the path through them with the least summed ΔE00.

Within a layer the nozzle goes from one mix to the next, so the order is a
shortest Hamiltonian *path* (open, any start) in the complete graph whose edge
weights are the CIEDE2000 differences between mixes.  Up to :data:`EXACT_MAX`
mixes it is solved exactly by Held–Karp dynamic programming (9 mixes: 2,304
states); above, by nearest-neighbour paths from every start improved with
2-opt reversals.  A path and its reverse cost the same; we start at the
lighter end, since a trace of a light mix in a dark one shows less than the
opposite.
"""

from __future__ import annotations

import numpy as np

from ..color import delta_e00

__all__ = ["EXACT_MAX", "color_order", "path_cost"]

EXACT_MAX = 9


def path_cost(dist: np.ndarray, order: tuple[int, ...] | list[int]) -> float:
    """Summed distance between consecutive entries of ``order``."""
    return float(sum(dist[a, b] for a, b in zip(order[:-1], order[1:])))


def _held_karp(dist: np.ndarray) -> list[int]:
    n = dist.shape[0]
    full = 1 << n
    cost = np.full((full, n), np.inf)
    parent = np.full((full, n), -1, np.int64)
    for i in range(n):
        cost[1 << i, i] = 0.0
    for mask in range(1, full):
        row = cost[mask]
        for last in range(n):
            c = row[last]
            if not np.isfinite(c):
                continue
            for nxt in range(n):
                bit = 1 << nxt
                if mask & bit:
                    continue
                new = c + dist[last, nxt]
                if new < cost[mask | bit, nxt] - 1e-12:
                    cost[mask | bit, nxt] = new
                    parent[mask | bit, nxt] = last
    last = int(np.argmin(cost[full - 1]))
    path, mask = [], full - 1
    while last >= 0:
        path.append(last)
        prev = int(parent[mask, last])
        mask ^= 1 << last
        last = prev
    return path[::-1]


def _two_opt(dist: np.ndarray, path: list[int]) -> list[int]:
    improved = True
    while improved:
        improved = False
        for i in range(len(path) - 1):
            for j in range(i + 1, len(path)):
                cand = path[:i] + path[i : j + 1][::-1] + path[j + 1 :]
                if path_cost(dist, cand) < path_cost(dist, path) - 1e-9:
                    path, improved = cand, True
    return path


def _heuristic(dist: np.ndarray) -> list[int]:
    n = dist.shape[0]
    best: list[int] | None = None
    for start in range(n):
        path, left = [start], set(range(n)) - {start}
        while left:
            nxt = min(left, key=lambda j: (dist[path[-1], j], j))
            path.append(nxt)
            left.remove(nxt)
        path = _two_opt(dist, path)
        if best is None or path_cost(dist, path) < path_cost(dist, best) - 1e-9:
            best = path
    assert best is not None
    return best


def color_order(lab: np.ndarray) -> tuple[int, ...]:
    """Order of the mixes (indices into ``lab``) minimising summed ΔE00.

    Parameters
    ----------
    lab
        ``(n, 3)`` CIELAB of the mixes.

    Returns
    -------
    tuple of int
        A permutation of ``range(n)``, lighter end first.
    """
    lab = np.asarray(lab, np.float64)
    n = lab.shape[0]
    if n <= 1:
        return tuple(range(n))
    dist = delta_e00(lab[:, None, :], lab[None, :, :])
    path = _held_karp(dist) if n <= EXACT_MAX else _heuristic(dist)
    if lab[path[-1], 0] > lab[path[0], 0]:
        path = path[::-1]
    return tuple(int(i) for i in path)
