"""The "walk" strategy: the neighbourhood walker of the paper's FIG. 3.

The walker steps on a subgrid of every other cell (cells ``(2R, 2C)``), so
neighbouring lines are one line width apart (the print grid's pitch is half a
line).  One step, and so one *point*, is one line width long (a diagonal step
√2 of it).

Directions are numbered 1–8 clockwise, 1 pointing up (towards row 0)::

    8 1 2
    7 · 3
    6 5 4

The preferred direction ``v`` lies along an axis (1, 3, 5 or 7).  At each step
the walker tries ``v−1``, ``v``, ``v+1`` in that priority; when all three are
unavailable (visited, outside the region, or a diagonal that would cross a
line already printed), it turns ``v`` 90° clockwise, ``v := (v+1 mod 8)+1``,
and goes on.  Trying the counter-clockwise neighbour first keeps what is done
on the walker's left, so a region is printed as a clockwise spiral, outside
in.  At a dead end the head steps back along the path, without extruding, up
to ``max_back_steps`` steps, and chooses again from there; the path ends and
the next one starts at that cell (the back steps are a travel).  With no way
out, the walk *breaks* and restarts at the next unvisited cell in raster
order.

The optional look-ahead reads the 5×5 neighbourhood (the neighbours of the
candidate cells): among the three candidates it prefers one that does not
leave a neighbouring cell with no way out (a one-cell strand); a cell that
would keep only the chosen cell as a way out and also touches the current
one is picked up on the way (current → it → chosen); and a cell already cut
off is visited at once rather than left behind.  Measured on photographs' plans
it leaves 20–30 % fewer cells unprinted and needs about 15 % fewer back
steps; breaks stay about as many (they come from the spiral closing off a lobe of
the region, which no 5×5 window sees).

Flow: where the walk runs diagonally next to an earlier diagonal run, the
two lines are 1/√2 line widths apart (the subgrid allows no other spacing
for diagonals), so a full line there would put about 40 % too much material
down (20–25 % over a photograph).  Every step, axial or diagonal, paints one
subgrid cell (one line width square), so the planner gives a diagonal
segment the flow of one point per step (``ExtrusionPath.flow`` = 1/√2): the volume
per painted area is one layer, whichever way the walk goes.  The paper's
priority (the diagonal ``v−1`` first) is kept as it is.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import ndimage

from .path_order import GridPath, Item
from .simplify import simplify_chain

__all__ = ["DIRECTIONS", "walk_items", "walk_region"]

#: ``(d_row, d_col)`` of directions 1–8 (index 0 unused), clockwise from up.
DIRECTIONS = ((0, 0), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))
#: The neighbours' order: v-1, v, v+1 for v = 1..8 (wrapping 0 → 8, 9 → 1).
_TRIES = {v: (((v - 2) % 8) + 1, v, (v % 8) + 1) for v in range(1, 9)}


def _turn(v: int) -> int:
    """The paper's 90° clockwise turn, ``v := (v + 1 mod 8) + 1``."""
    return ((v + 1) % 8) + 1


def _padded(region: np.ndarray) -> tuple[int, bytearray, bytearray, list[int]]:
    """The region with a border of taken cells, as flat byte arrays the walk indexes.

    Returns the padded width, ``free[c]`` (1: still to walk), ``deg[c]`` (free
    8-neighbours of ``c``, kept up to date as cells are visited) and the free
    cells in raster order.
    """
    rows, cols = region.shape
    w = cols + 2
    pad = np.zeros((rows + 2, w), bool)
    pad[1:-1, 1:-1] = region
    free = bytearray(pad.ravel().astype(np.uint8).tobytes())
    ring = np.ones((3, 3), np.uint8)
    ring[1, 1] = 0
    cnt = ndimage.convolve(pad.astype(np.uint8), ring, mode="constant")
    deg = bytearray(cnt.ravel().tobytes())
    order = np.flatnonzero(pad.ravel()).tolist()  # raster order
    return w, free, deg, order


def _chooser(
    free: bytearray,
    deg: bytearray,
    off: list[int],
    diagonal_edges: set[int],
    lookahead: bool,
) -> Callable[[int, int], tuple[int, int, int]]:
    """The walker's choice of the next cell, over the walk's own (shared, mutable) state.

    A closure rather than methods: the walk calls it once per cell, and its
    state stays in local cells (the walk's hottest loop).
    """
    size = len(free)
    nb8 = off[1:]
    tries = _TRIES
    near = set(nb8)

    def crosses(c: int, d: int) -> bool:
        # A diagonal step crosses the other diagonal of the same 2×2 block.
        a = c + off[(d - 2) % 8 + 1]
        b = c + off[d % 8 + 1]
        return (a * size + b if a < b else b * size + a) in diagonal_edges

    def choose(c: int, v: int) -> tuple[int, int, int]:
        """Next cell and the (possibly turned) preferred direction, or -1."""
        if not lookahead:
            for _ in range(4):
                for d in tries[v]:
                    n = c + off[d]
                    if free[n] and not (d % 2 == 0 and crosses(c, d)):
                        return n, d, v
                v = _turn(v)
            return -1, 0, v
        # A neighbour already cut off (no free neighbour left) is taken now.
        for d in (v, *range(1, 9)):
            n = c + off[d]
            if free[n] and deg[n] == 0 and not (d % 2 == 0 and crosses(c, d)):
                return n, d, v
        for _ in range(4):
            best = -1
            best_pen = 99
            best_d = 0
            for d in tries[v]:
                n = c + off[d]
                if not free[n]:
                    continue
                if d % 2 == 0 and crosses(c, d):
                    continue
                # Cells next to n whose only free neighbour is n would be
                # cut off: a one-cell strand, printed as a spur or left out.
                pen = 0
                for o in nb8:
                    f = n + o
                    if free[f] and deg[f] == 1:
                        pen += 1
                if pen < best_pen:
                    best, best_pen, best_d = n, pen, d
                    if pen == 0:
                        break
            if best >= 0:
                if best_pen:
                    # A neighbour of both c and the next cell, with no other
                    # way out, is picked up on the way: c → f → next, one
                    # path instead of a strand left behind or a break.
                    for d in range(1, 9):
                        f = c + off[d]
                        if (
                            free[f]
                            and deg[f] == 1
                            and (f - best) in near
                            and not (d % 2 == 0 and crosses(c, d))
                        ):
                            return f, d, v
                return best, best_d, v
            v = _turn(v)
        return -1, 0, v

    return choose


def walk_region(
    region: np.ndarray, *, lookahead: bool = True, max_back_steps: int = 6
) -> tuple[list[list[list[tuple[int, int]]]], dict[str, int]]:
    """Walk one region of the (sub)grid.

    Parameters
    ----------
    region
        ``bool`` array: the cells to walk (one step apart).
    lookahead, max_back_steps
        See the module docstring.

    Returns
    -------
    walks, stats
        ``walks[k]`` is the k-th walk (one start, up to the next break): a
        list of paths, each a list of ``(row, col)`` cells; consecutive paths
        of a walk are joined by back steps (a travel), a new walk follows a
        break.  ``stats`` counts ``breaks`` and ``back_steps``.
    """
    w, free, deg, order = _padded(region)
    off = [dr * w + dc for dr, dc in DIRECTIONS]
    nb8 = off[1:]
    diagonal_edges: set[int] = set()
    size = len(free)
    choose = _chooser(free, deg, off, diagonal_edges, lookahead)
    ptr = 0

    def visit(c: int) -> None:
        free[c] = 0
        for o in nb8:
            deg[c + o] -= 1

    walks: list[list[list[int]]] = []
    breaks = back_steps = 0
    remaining = len(order)
    while remaining:
        while not free[order[ptr]]:
            ptr += 1
        if walks:
            breaks += 1
        cur = order[ptr]
        visit(cur)
        remaining -= 1
        v = 3  # raster start: everything above and to the left is done
        path = [cur]
        trail = [cur]
        walk = [path]
        walks.append(walk)
        while True:
            n, d, v = choose(cur, v)
            if n < 0:
                # Dead end: step back without extruding and choose again.
                found = False
                for k in range(1, min(max_back_steps, len(trail) - 1) + 1):
                    b = trail[-1 - k]
                    n, d, v2 = choose(b, v)
                    if n >= 0:
                        back_steps += k
                        del trail[len(trail) - k :]
                        path = [b]
                        walk.append(path)
                        cur, v = b, v2
                        found = True
                        break
                if not found:
                    break
            if d % 2 == 0:
                diagonal_edges.add(cur * size + n if cur < n else n * size + cur)
            visit(n)
            remaining -= 1
            path.append(n)
            trail.append(n)
            cur = n
    out = [[[(c // w - 1, c % w - 1) for c in p] for p in walk if len(p) >= 2] for walk in walks]
    out = [wk for wk in out if wk]
    return out, {"breaks": breaks, "back_steps": back_steps}


def walk_items(
    mask: np.ndarray, *, lookahead: bool = True, max_back_steps: int = 6, offset: int = 0
) -> tuple[list[Item], dict[str, int]]:
    """Walker items printing ``mask`` (cells of one mix).

    Parameters
    ----------
    mask
        ``bool`` array (rows, cols) on the print grid (pitch half a line).
    lookahead, max_back_steps
        See :func:`walk_region`.
    offset
        0 or 1: the subgrid is cells ``(2R + offset, 2C + offset)``.  The
        planner alternates it between layers, so a layer's lines lie half a
        line (diagonally) beside those below and its starts, ends and
        retraction points do not pile up on theirs.

    Returns
    -------
    items, stats
        One reversible :class:`~.path_order.Item` per walk, in grid coordinates of
        the print grid (vertices on the subgrid, point index one per subgrid
        step); ``stats`` sums ``breaks`` and ``back_steps``.
    """
    sub = mask[offset::2, offset::2]
    labels, n = ndimage.label(sub, np.ones((3, 3), bool))
    boxes = ndimage.find_objects(labels)
    items: list[Item] = []
    stats = {"breaks": 0, "back_steps": 0}
    for lab, box in enumerate(boxes, start=1):
        walks, st = walk_region(
            labels[box] == lab, lookahead=lookahead, max_back_steps=max_back_steps
        )
        stats["breaks"] += st["breaks"]
        stats["back_steps"] += st["back_steps"]
        origin = np.array([box[0].start, box[1].start])
        for wk in walks:
            paths = []
            for p in wk:
                rc = np.asarray(p, np.int32) + origin
                kept = simplify_chain(rc, tolerance=0.25)  # half a cell of the print grid
                cells = rc * 2 + offset
                paths.append(GridPath(cells[kept].astype(float), kept, False, cells))
            items.append(_walk_item(paths))
    return items, stats


def _walk_item(paths: list[GridPath]) -> Item:
    entries = np.array([paths[0].start, paths[-1].end], float)

    def build(entry: int) -> list[GridPath]:
        if entry == 0:
            return paths
        out = []
        for p in reversed(paths):
            last = int(p.index[-1])
            out.append(GridPath(p.verts[::-1].copy(), last - p.index[::-1], False, p.cells))
        return out

    # Entered at one end, a walk leaves at the other, and either way is a print.
    return Item(entries, build, exits=entries[::-1].copy(), reversible=True)
