"""Print order of the paths of one mix: a tour through the items.

The strategies hand over *items*: a group of paths that belong together (all
rings of a mix, see :mod:`.contour`, or one run of the walker with its back
steps).  An item offers several entry points (any cell of a closed outer
ring, either end of a walk), says where it would leave when entered at each,
and builds its paths for the entry chosen.  :func:`order_items` finds a tour
through the items: greedy nearest entry (a KD-tree over every entry point),
then 2-opt, Or-opt and a new entry for each item between its neighbours, on
those estimates; then it builds the items.  :func:`or_opt_constrained` moves
single paths under a precedence order (outer rings before inner ones).

Passes are bounded by count, not by time, so a plan always gives the same
toolpath.

Everything here is in grid units (cells); :mod:`.planner` converts to mm.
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
]


@dataclass
class GridPath:
    """A path in grid coordinates before conversion to mm.

    ``verts`` (m, 2) are ``(row, col)`` vertices after simplification,
    ``index`` their point indices, ``cells`` (k, 2) the grid cells the path
    prints (used to find cells left uncovered).  ``flow`` (m - 1,), when
    given, is each segment's flow relative to one line width: a centre line
    (:mod:`.centreline`) is as wide as the stroke it paints.
    """

    verts: np.ndarray
    index: np.ndarray
    closed: bool
    cells: np.ndarray
    flow: np.ndarray | None = None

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
    paths that start at ``entries[i]``.  ``exits`` (k, 2), where known, is
    where those paths end (a walk entered at one end leaves at the other);
    ``None`` says they end near where they start (a region's rings, printed
    outside in from a cell of the outer ring, finish on the inner ring beside
    it).  ``reversible``: the built paths may also be printed last to first,
    each backwards (a walk); a group of rings may not (an inner ring would
    come before its enclosing one), but any group built as one path may.
    """

    entries: np.ndarray
    build: Callable[[int], list[GridPath]]
    exits: np.ndarray | None = None
    reversible: bool = False


def order_items(
    items: Sequence[Item],
    start: np.ndarray | None = None,
    *,
    improve_passes: int = 1,
) -> list[GridPath]:
    """Order items to keep travel short and return their paths in print order.

    A tour through sets: each item is one stop, entered at any of its entries.
    First on estimates (where each item would start and end, without building
    it): greedy nearest entry, then rounds of 2-opt (a run of items printed in
    the opposite order, each backwards), Or-opt (runs of one to three items
    moved) and a new entry for every item between its neighbours (the entry
    that minimises the jump in plus the jump out, not only the jump in).  Then
    the items are built, and each is entered again where that shortens its
    two jumps.  Measured on photographs' walks, one round takes nearly all
    of the gain (motorcycle, 80 mm: travel 28.7 → 23.3 % of the extruded
    length; three rounds 23.1 %).

    Parameters
    ----------
    items
        The groups to print.
    start
        Where the head is before the first item (grid units); ``None`` starts
        at the item nearest the grid origin.
    improve_passes
        Rounds of 2-opt, Or-opt and new entries (bounded effort, and
        deterministic: the same plan gives the same order).

    Returns
    -------
    list of GridPath
    """
    if not items:
        return []
    pos = np.zeros(2) if start is None else np.asarray(start, float)
    entries = [np.asarray(it.entries, float) for it in items]
    exits = [
        entries[k] if it.exits is None else np.asarray(it.exits, float)
        for k, it in enumerate(items)
    ]
    order, choice = _greedy(entries, exits, pos)
    rev = np.zeros(len(items), bool)
    for _ in range(max(improve_passes, 0)):
        starts, ends = _estimate(order, choice, rev, entries, exits)
        order, rev, starts, ends = _two_opt(order, rev, starts, ends, pos)
        perm = _or_opt(starts, ends, pos, 1)
        order, rev = order[perm], rev[perm]
        _choose_entries(order, choice, rev, entries, exits, pos)

    # A build is a pure function of the entry, and the costly part of a tour
    # (a contour item builds all rings of a mix): each (item, entry) once.
    built: dict[tuple[int, int], list[GridPath]] = {}

    def build(k: int, entry: int) -> list[GridPath]:
        if (k, entry) not in built:
            built[k, entry] = items[k].build(entry)
        return built[k, entry]

    groups: list[list[GridPath]] = []
    ids: list[int] = []
    for k, r in zip(order.tolist(), rev.tolist()):
        g = build(k, int(choice[k]))
        if not g:
            continue
        if r and (items[k].reversible or len(g) == 1):
            g = _reversed_group(g)
        groups.append(g)
        ids.append(k)
    if not groups:
        return []
    _reenter(items, ids, groups, pos, build)
    return [p for g in groups for p in g]


def _reenter(
    items: Sequence[Item],
    ids: list[int],
    groups: list[list[GridPath]],
    pos: np.ndarray,
    build: Callable[[int, int], list[GridPath]],
) -> None:
    """Enter each group again at its entry nearest the previous end.

    After Or-opt moved groups, their entries were chosen for other
    neighbours.  A rebuilt group is kept when the jumps into and out of it
    get shorter.  ``build(item, entry)`` builds (or returns the group already
    built for) an item's entry.
    """

    def hop(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.hypot(*(b - a)))

    for k, (item_id, group) in enumerate(zip(ids, groups)):
        prev = groups[k - 1][-1].end if k else pos
        entries = np.asarray(items[item_id].entries, float)
        j = int(np.argmin(((entries - prev) ** 2).sum(axis=1)))
        if hop(prev, entries[j]) >= hop(prev, group[0].start) - 1e-9:
            continue
        new = build(item_id, j)
        if not new:
            continue
        nxt = groups[k + 1][0].start if k + 1 < len(groups) else None
        old_cost = hop(prev, group[0].start) + (hop(group[-1].end, nxt) if nxt is not None else 0)
        new_cost = hop(prev, new[0].start) + (hop(new[-1].end, nxt) if nxt is not None else 0)
        if new_cost < old_cost - 1e-9:
            groups[k] = new


def _reversed_group(group: list[GridPath]) -> list[GridPath]:
    """The group printed last path first, each backwards."""
    return [reversed_path(p) for p in reversed(group)]


def _estimate(
    order: np.ndarray,
    choice: np.ndarray,
    rev: np.ndarray,
    entries: list[np.ndarray],
    exits: list[np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """Estimated start and end of every item, in tour order."""
    a = np.array([entries[k][choice[k]] for k in order.tolist()], float).reshape(-1, 2)
    b = np.array([exits[k][choice[k]] for k in order.tolist()], float).reshape(-1, 2)
    r = rev[:, None]
    return np.where(r, b, a), np.where(r, a, b)


def _choose_entries(
    order: np.ndarray,
    choice: np.ndarray,
    rev: np.ndarray,
    entries: list[np.ndarray],
    exits: list[np.ndarray],
    pos: np.ndarray,
) -> None:
    """Enter every item where its jump in plus its jump out is shortest (in place)."""
    n = len(order)
    starts, ends = _estimate(order, choice, rev, entries, exits)
    prev_end = pos
    for t in range(n):
        k = int(order[t])
        e, x = entries[k], exits[k]
        cost_f = np.hypot(*(e - prev_end).T)
        cost_r = np.hypot(*(x - prev_end).T)
        if t + 1 < n:
            nxt = starts[t + 1]
            cost_f = cost_f + np.hypot(*(x - nxt).T)
            cost_r = cost_r + np.hypot(*(e - nxt).T)
        jf, jr = int(np.argmin(cost_f)), int(np.argmin(cost_r))
        if cost_r[jr] < cost_f[jf] - 1e-9:
            choice[k], rev[t] = jr, True
            prev_end = e[jr]
        else:
            choice[k], rev[t] = jf, False
            prev_end = x[jf]


def _greedy(
    entries: list[np.ndarray], exits: list[np.ndarray], pos: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest unused entry next, on the estimated exits; returns tour order and entries."""
    n = len(entries)
    sizes = np.array([len(e) for e in entries])
    owner_all = np.repeat(np.arange(n), sizes)
    first_all = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    pts_all = np.concatenate(entries)
    used = np.zeros(n, bool)
    choice = np.zeros(n, np.int64)

    def rebuild() -> tuple[cKDTree, np.ndarray]:
        sel = np.flatnonzero(~used[owner_all])
        return cKDTree(pts_all[sel]), sel

    tree, sel = rebuild()
    live_at_build = live = len(sel)
    order: list[int] = []
    for _ in range(n):
        k = 8
        pick = -1
        while pick < 0:
            kk = min(k, len(sel))
            _, js = tree.query(pos, k=kk)
            for j in np.atleast_1d(js):
                if j < len(sel) and not used[owner_all[sel[j]]]:
                    pick = int(sel[j])
                    break
            if pick < 0:
                if kk >= len(sel):  # pragma: no cover - an unused item has entries
                    raise AssertionError("no unused item left")
                k *= 4
        item = int(owner_all[pick])
        used[item] = True
        live -= int(sizes[item])
        choice[item] = pick - int(first_all[item])
        order.append(item)
        pos = exits[item][choice[item]]
        # Used entries only slow the queries down: drop them now and then.
        if live and live < live_at_build // 2:
            tree, sel = rebuild()
            live_at_build = live = len(sel)
    return np.array(order, np.int64), choice


def _two_opt(
    order: np.ndarray,
    rev: np.ndarray,
    starts: np.ndarray,
    ends: np.ndarray,
    pos: np.ndarray,
    max_moves: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """2-opt on an open tour from ``pos``: print a run of items in the opposite order.

    Each item of the run is then printed backwards (it starts where it ended),
    so the jumps inside the run keep their lengths and only the two at its
    ends change.  Every sweep takes the best reversal from each position; at
    most ``max_moves`` (default 4 n) reversals are made, so the effort is
    bounded.
    """
    order, rev = order.copy(), rev.copy()
    n = len(order)
    if n < 2:
        return order, rev, starts.copy(), ends.copy()
    budget = 4 * n if max_moves is None else max_moves
    # x and y each in a row of their own: every sweep's hypot reads contiguous
    # memory (the same values as on the (n, 2) arrays' columns, in half the time).
    (sx, sy), (ex, ey) = np.array(starts.T, order="C"), np.array(ends.T, order="C")

    def jumps() -> np.ndarray:
        # The tour's jumps end[i] → start[i + 1], then 0 after the last item.
        return np.append(np.hypot(sx[1:] - ex[:-1], sy[1:] - ey[:-1]), 0.0)

    jump = jumps()  # changes only with a reversal: not made again per position
    improved = True
    while improved and budget > 0:
        improved = False
        for a in range(n - 1):
            # Reverse a..b for every b > a: new jumps end[a-1]→end[b] and
            # start[a]→start[b+1] replace end[a-1]→start[a] and end[b]→start[b+1].
            bx, by = (pos[0], pos[1]) if a == 0 else (ex[a - 1], ey[a - 1])
            d_new = np.hypot(ex[a + 1 :] - bx, ey[a + 1 :] - by)
            d_new[:-1] += np.hypot(sx[a + 2 :] - sx[a], sy[a + 2 :] - sy[a])
            d_old = np.hypot(sx[a] - bx, sy[a] - by) + jump[a + 1 :]
            gain = d_old - d_new
            j = int(np.argmax(gain))
            if gain[j] <= 1e-9:
                continue
            sl = slice(a, a + 2 + j)
            order[sl] = order[sl][::-1]
            rev[sl] = ~rev[sl][::-1]
            for s_row, e_row in ((sx, ex), (sy, ey)):
                s_new = e_row[sl][::-1].copy()
                e_row[sl] = s_row[sl][::-1]
                s_row[sl] = s_new
            jump = jumps()
            improved = True
            budget -= 1
            if budget <= 0:
                break
    return order, rev, np.stack([sx, sy], axis=1), np.stack([ex, ey], axis=1)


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

    # Python floats: this is called a few hundred thousand times on a
    # photograph, and a numpy row costs more to take than the hypot.
    sx, sy = starts[:, 0].tolist(), starts[:, 1].tolist()
    ex, ey = ends[:, 0].tolist(), ends[:, 1].tolist()
    hypot = np.hypot  # numpy's, not math's: the same bits as the vector code's

    def dist(a: int, b: int) -> float:
        if a < 0 or b < 0:
            return 0.0
        return float(hypot(sx[b] - ex[a], sy[b] - ey[a]))

    return (
        nxt,
        prv,
        np.atleast_2d(near_end).reshape(n, -1).tolist(),
        np.atleast_2d(near_start).reshape(n, -1).tolist(),
        dist,
    )


def _or_opt(starts: np.ndarray, ends: np.ndarray, pos: np.ndarray, passes: int) -> list[int]:
    """Move runs of one to three items to a better place while it pays.

    Items keep their direction here, so the cost is asymmetric; moving a run
    keeps its inner order, so a move is evaluated in O(1): take the run
    ``i … l`` out from between ``p`` and ``q`` and put it between ``j`` and
    ``k``, for ``j`` among the items whose end is nearest the run's start and
    ``k`` among those whose start is nearest the run's end.  The jump from
    ``pos`` to the first item is not counted (the first item stays first
    unless a move gains without it).
    """
    n = len(starts)
    if n < 3 or passes <= 0:
        return list(range(n))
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
    flow = None if p.flow is None else p.flow[::-1].copy()
    return GridPath(p.verts[::-1].copy(), last - p.index[::-1], p.closed, p.cells, flow)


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
