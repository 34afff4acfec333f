"""Print order of the paths of one mix: nearest next start, then Or-opt.

The strategies hand over *items*: a group of paths that belong together (all
rings of a mix, see :mod:`.contour`, or one run of the walker with its back
steps).  An item offers several entry points (any cell of a closed outer
ring, either end of a walk) and builds its paths for the entry chosen, so it
starts where the previous one ended.  Ordering is greedy nearest entry (a
KD-tree over every entry point), then bounded Or-opt passes that move runs of
one to three items to a better place, then each item is entered again at its
entry nearest the previous end.  :func:`or_opt_constrained` does the same for
single paths under a precedence order (outer rings before inner ones).

Passes are bounded by count, not by time, so a plan always gives the same
toolpath.

Everything here is in grid units (cells); :mod:`.plan` converts to mm.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "GridPath",
    "Item",
    "or_opt_constrained",
    "order_items",
    "reverse_where_shorter",
    "reversed_path",
    "travel_length",
]


@dataclass
class GridPath:
    """A path in grid coordinates before conversion to mm.

    ``verts`` (m, 2) are ``(row, col)`` vertices after simplification,
    ``index`` their point indices, ``cells`` (k, 2) the grid cells the path
    prints (used to find cells left uncovered).
    """

    verts: np.ndarray
    index: np.ndarray
    closed: bool
    cells: np.ndarray

    @property
    def start(self) -> np.ndarray:
        return self.verts[0]

    @property
    def end(self) -> np.ndarray:
        return self.verts[-1]


@dataclass
class Item:
    """A group of paths printed together; ``build(entry)`` makes them.

    ``entries`` (k, 2) are candidate first vertices; ``build(i)`` returns the
    paths that start at ``entries[i]``.
    """

    entries: np.ndarray
    build: Callable[[int], list[GridPath]]


def travel_length(paths: Sequence[GridPath], start: np.ndarray | None = None) -> float:
    """Sum of the straight jumps between consecutive paths (grid units)."""
    total = 0.0
    prev = start
    for p in paths:
        if prev is not None:
            total += float(np.hypot(*(p.start - prev)))
        prev = p.end
    return total


def order_items(
    items: Sequence[Item],
    start: np.ndarray | None = None,
    *,
    improve_passes: int = 3,
) -> list[GridPath]:
    """Order items to keep travel short and return their paths in print order.

    Parameters
    ----------
    items
        The groups to print.
    start
        Where the head is before the first item (grid units); ``None`` starts
        at the item nearest the grid origin.
    improve_passes
        Passes of the Or-opt improvement over every item (bounded effort,
        and deterministic: the same plan gives the same order).

    Returns
    -------
    list of GridPath
    """
    if not items:
        return []
    pos = np.zeros(2) if start is None else np.asarray(start, float)
    ids, groups = _greedy(items, pos)
    perm = _or_opt(groups, improve_passes)
    ids = [ids[k] for k in perm]
    groups = [groups[k] for k in perm]
    _reenter(items, ids, groups, pos)
    return [p for g in groups for p in g]


def _reenter(
    items: Sequence[Item], ids: list[int], groups: list[list[GridPath]], pos: np.ndarray
) -> None:
    """Enter each group again at its entry nearest the previous end.

    After Or-opt moved groups, their entries were chosen for other
    neighbours.  A rebuilt group is kept when the jumps into and out of it
    get shorter.
    """

    def hop(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.hypot(*(b - a)))

    for k, (item_id, group) in enumerate(zip(ids, groups)):
        prev = groups[k - 1][-1].end if k else pos
        entries = np.asarray(items[item_id].entries, float)
        j = int(np.argmin(((entries - prev) ** 2).sum(axis=1)))
        if hop(prev, entries[j]) >= hop(prev, group[0].start) - 1e-9:
            continue
        new = items[item_id].build(j)
        if not new:
            continue
        nxt = groups[k + 1][0].start if k + 1 < len(groups) else None
        old_cost = hop(prev, group[0].start) + (hop(group[-1].end, nxt) if nxt is not None else 0)
        new_cost = hop(prev, new[0].start) + (hop(new[-1].end, nxt) if nxt is not None else 0)
        if new_cost < old_cost - 1e-9:
            groups[k] = new


def _greedy(items: Sequence[Item], pos: np.ndarray) -> tuple[list[int], list[list[GridPath]]]:
    """Nearest unused entry next; returns the item ids and their built paths."""
    sizes = np.array([len(it.entries) for it in items])
    owner_all = np.repeat(np.arange(len(items)), sizes)
    first_all = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    pts_all = np.concatenate([np.asarray(it.entries, float) for it in items])
    used = np.zeros(len(items), bool)

    def rebuild() -> tuple[cKDTree, np.ndarray]:
        sel = np.flatnonzero(~used[owner_all])
        return cKDTree(pts_all[sel]), sel

    tree, sel = rebuild()
    live_at_build = len(sel)
    live = len(sel)
    out: list[list[GridPath]] = []
    ids: list[int] = []
    for _ in range(len(items)):
        k = 8
        choice = -1
        while choice < 0:
            kk = min(k, len(sel))
            _, js = tree.query(pos, k=kk)
            js = np.atleast_1d(js)
            for j in js:
                if j < len(sel) and not used[owner_all[sel[j]]]:
                    choice = int(sel[j])
                    break
            if choice < 0:
                if kk >= len(sel):  # pragma: no cover - an unused item has entries
                    raise AssertionError("no unused item left")
                k *= 4
        item_id = int(owner_all[choice])
        used[item_id] = True
        live -= int(sizes[item_id])
        paths = items[item_id].build(choice - int(first_all[item_id]))
        if paths:
            out.append(paths)
            ids.append(item_id)
            pos = paths[-1].end
        # Used entries only slow the queries down: drop them now and then.
        if live and live < live_at_build // 2:
            tree, sel = rebuild()
            live_at_build = live = len(sel)
    return ids, out


def _or_opt_frame(
    starts: np.ndarray, ends: np.ndarray
) -> tuple[list[int], list[int], list[list[int]], list[list[int]], Callable[[int, int], float]]:
    """What both Or-opt passes start from, for items with these start and end points.

    A doubly linked list over the current sequence (``nxt``/``prv``, -1 at
    the ends), for each item the 8 items whose end is nearest its start
    (candidate predecessors) and whose start is nearest its end (candidate
    successors), and the travel from one item's end to another's start
    (0 where either is -1).
    """
    n = len(starts)
    nxt = list(range(1, n)) + [-1]
    prv = [-1] + list(range(n - 1))
    n_near = min(8, n)
    _, near_end = cKDTree(ends).query(starts, k=n_near)
    _, near_start = cKDTree(starts).query(ends, k=n_near)

    def dist(a: int, b: int) -> float:
        if a < 0 or b < 0:
            return 0.0
        d = starts[b] - ends[a]
        return float(np.hypot(d[0], d[1]))

    return (
        nxt,
        prv,
        np.atleast_2d(near_end).reshape(n, -1).tolist(),
        np.atleast_2d(near_start).reshape(n, -1).tolist(),
        dist,
    )


def _or_opt(groups: list[list[GridPath]], passes: int) -> list[int]:
    """Move runs of one to three groups to a better place while it pays.

    Groups keep their direction (rings are printed outside in), so the cost
    is asymmetric; moving a run keeps its inner order, so a move is evaluated
    in O(1): take the run ``i … l`` out from between ``p`` and ``q`` and put
    it between ``j`` and ``k``, for ``j`` among the groups whose end is
    nearest the run's start and ``k`` among those whose start is nearest the
    run's end.
    """
    n = len(groups)
    if n < 3 or passes <= 0:
        return list(range(n))
    starts = np.array([g[0].start for g in groups], float)
    ends = np.array([g[-1].end for g in groups], float)
    nxt, prv, near_end, near_start, dist = _or_opt_frame(starts, ends)

    improved = True
    while improved and passes > 0:
        improved = False
        passes -= 1
        for i in range(n):
            last = i
            for _length in range(3):
                if _length:
                    last = nxt[last]
                    if last < 0:
                        break
                p, q = prv[i], nxt[last]
                gain = dist(p, i) + dist(last, q) - dist(p, q)
                if gain <= 1e-9:
                    continue
                run = set()
                x = i
                while True:
                    run.add(x)
                    if x == last:
                        break
                    x = nxt[x]
                cands = set(near_end[i])
                cands.update(prv[k] for k in near_start[last])
                best, best_j = 1e-9, -2
                for j in cands:
                    if j < 0 or j in run or j == p:
                        continue
                    k = nxt[j]
                    delta = gain - (dist(j, i) + dist(last, k) - dist(j, k))
                    if delta > best:
                        best, best_j = delta, j
                if best_j == -2:
                    continue
                # Unlink the run, then insert it after best_j.
                if p >= 0:
                    nxt[p] = q
                if q >= 0:
                    prv[q] = p
                k = nxt[best_j]
                nxt[best_j] = i
                prv[i] = best_j
                nxt[last] = k
                if k >= 0:
                    prv[k] = last
                improved = True
                break
    head = prv.index(-1)
    seq = []
    while head >= 0:
        seq.append(head)
        head = nxt[head]
    return seq


def or_opt_constrained(
    paths: Sequence[GridPath], before: Sequence[Sequence[int]], passes: int = 3
) -> list[int]:
    """Or-opt over single paths that keeps a precedence order.

    Parameters
    ----------
    paths
        Paths in their current order (direction fixed).
    before
        ``before[i]``: indices of the paths that must stay ahead of path ``i``
        (the contour strategy: the paths holding the rings enclosing ``i``'s).
    passes
        Passes over every path (bounded effort, deterministic).

    Returns
    -------
    list of int
        The new order, as indices into ``paths``.
    """
    n = len(paths)
    if n < 3 or passes <= 0:
        return list(range(n))
    after: list[list[int]] = [[] for _ in range(n)]
    for i, bs in enumerate(before):
        for b in bs:
            after[b].append(i)
    starts = np.array([p.start for p in paths], float)
    ends = np.array([p.end for p in paths], float)
    nxt, prv, near_end, near_start, dist = _or_opt_frame(starts, ends)
    # Positions as floats: inserting between j and k takes their midpoint,
    # so precedence is checked in O(degree) without renumbering.
    rank = [float(i) for i in range(n)]

    improved = True
    while improved and passes > 0:
        improved = False
        passes -= 1
        for i in range(n):
            p, q = prv[i], nxt[i]
            gain = dist(p, i) + dist(i, q) - dist(p, q)
            if gain <= 1e-9:
                continue
            cands = set(near_end[i])
            cands.update(prv[k] for k in near_start[i])
            best, best_j, best_rank = 1e-9, -1, 0.0
            for j in cands:
                if j < 0 or j == i or j == p:
                    continue
                k = nxt[j]
                new_rank = (rank[j] + rank[k]) / 2 if k >= 0 else rank[j] + 1.0
                if any(rank[b] >= new_rank for b in before[i]):
                    continue
                if any(rank[a] <= new_rank for a in after[i]):
                    continue
                delta = gain - (dist(j, i) + dist(i, k) - dist(j, k))
                if delta > best:
                    best, best_j, best_rank = delta, j, new_rank
            if best_j < 0:
                continue
            if p >= 0:
                nxt[p] = q
            if q >= 0:
                prv[q] = p
            k = nxt[best_j]
            nxt[best_j] = i
            prv[i] = best_j
            nxt[i] = k
            if k >= 0:
                prv[k] = i
            rank[i] = best_rank
            improved = True
    head = prv.index(-1)
    seq = []
    while head >= 0:
        seq.append(head)
        head = nxt[head]
    return seq


def reversed_path(p: GridPath) -> GridPath:
    """The same path run from its end to its start."""
    last = int(p.index[-1])
    return GridPath(p.verts[::-1].copy(), last - p.index[::-1], p.closed, p.cells)


def reverse_where_shorter(paths: Sequence[GridPath], passes: int = 2) -> list[GridPath]:
    """Reverse single paths in place in the sequence where that shortens the jumps around them.

    A closed ring starts and ends at the same point and is never reversed.
    """
    seq = list(paths)
    n = len(seq)

    def hop(a: np.ndarray | None, b: np.ndarray | None) -> float:
        if a is None or b is None:
            return 0.0
        return float(np.hypot(*(b - a)))

    for _ in range(passes):
        changed = False
        for k, p in enumerate(seq):
            if p.closed:
                continue
            prev = seq[k - 1].end if k else None
            nxt = seq[k + 1].start if k + 1 < n else None
            now = hop(prev, p.start) + hop(p.end, nxt)
            flipped = hop(prev, p.end) + hop(p.start, nxt)
            if flipped < now - 1e-9:
                seq[k] = reversed_path(p)
                changed = True
        if not changed:
            break
    return seq
