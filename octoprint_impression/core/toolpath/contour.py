"""The "contour" strategy: concentric rings by peeling borders (the paper's FIG. 2).

The paper detects the border pixels of a colour mask and stores them, removes
them, detects the next border and does *not* store it, and so on, alternately.
The grid pitch is half a line width, so stored borders must lie two cells (one
line width) apart *perpendicular to the border*, in every direction.

Here a cell's depth is its Euclidean distance to the nearest cell outside
(:func:`ring_depth`), and stored ring ``m`` (0, 1, 2, …; every other border)
is the border of the cells at depth ≥ ``1 + 2 m − RING_SLACK_CELLS``.  On an
axis-aligned border that is peeling exactly two cells per ring.  Whole cells
cannot be two cells apart across a slanted border, though: at 45° the cell
rows are 0.71 cells apart, so rings one row too far out or in leave bare
stripes or overlap.  Each ring cell is therefore moved along the depth
gradient onto the ring's exact depth ``1 + 2 m`` (one Newton step; nothing
moves on an axis-aligned border), and the moved points, not the cell
centres, are simplified into the path.  Rings are then one line width apart
across straight, slanted and round borders alike, and every cell between two
rings is under one of them; cells that are not are reported as excluded.

Each stored border is traced into ordered chains with OpenCV's
``findContours`` (``CHAIN_APPROX_NONE``).  A ring is a closed loop while the
region is wide and pinches or splits where it thins: a strand one cell wide
is traced there and back, and a neck cell twice.  Cells already traced are
not traced again; the chain jumps over them with a short extruding link (at
most :data:`LINK_MAX_CELLS`) or, over a longer strand, ends.  A chain whose
every cell lies within half a line (one cell, a 4-neighbour: a diagonal
neighbour is √2 away, outside the line) of a chain already stored (the inner
side of a ring that is locally two cells thick) is dropped: its cells are
covered.

Rings form a tree: each lies inside the ring one stored level out.  Printing is
greedy nearest-next over the rings whose enclosing ring is already printed,
so each region goes outside in, and a ring starts at its cell nearest the
previous ring's end, joined by an extruding link when that is at most
:data:`RING_LINK_MAX_CELLS` away and stays on the mix, so most rings of a region
form one path.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage

from ..image.distance import exact_edt
from .entry_grid import EntryGrid
from .path_order import GridPath, Item, or_opt_constrained, reverse_where_shorter, reversed_path
from .simplify import simplify_chain

__all__ = ["LINK_MAX_CELLS", "SEAM_SHIFT_CELLS", "contour_items", "ring_depth", "seam_shifted"]

#: Longest extruding link between chained cells of a ring, in cells (1.5 line widths).
LINK_MAX_CELLS = 3.0

#: Longest extruding link from one ring to the next, in cells (8 mm), when it
#: stays on the mix's own cells.  A region's rings then form one path where
#: they can: each jump between them would be a travel and a retraction (and a
#: seam); the material a link adds over the lines it crosses is taken back by
#: the path's flow (one layer per area it stands for, see ``planner``).  Links
#: reach from a finished lobe of a region to the next one: measured on the
#: busy photographs with the default plan, 3 mm left travel at 12.7-13.8 % of
#: the extruded length, 8 mm 11.0-12.2 %, for link material of 2.7 and 4.9 %
#: of the extrusion (in the mix's own colour, over its own lines).
RING_LINK_MAX_CELLS = 40.0

#: How far along its ring a path starts on odd layers, in cells (0.6 mm, 1.5
#: lines): far enough that a layer's starts, links and retraction points do not
#: sit on those below (the links of a region follow its first ring's start),
#: short enough to add little travel (a head arriving from a few millimetres
#: away travels about the same to a point 3 cells along).
SEAM_SHIFT_CELLS = 3

#: Depth step between stored rings, in cells: one line width.
RING_PITCH_CELLS = 2.0

#: Stored ring ``m`` is the border of the cells at depth ≥ 1 + 2 m − this.
#: On an axis-aligned border depths are whole cells and any slack below 1
#: picks the same row; across a 45° border the rows are 0.71 cells apart and
#: 0.7 picks the row nearest the ideal depth instead of always the next one
#: in (which put rings 0.57 mm apart there).
RING_SLACK_CELLS = 0.7

#: Longest move of a ring cell onto its ring's exact depth, in cells.
MAX_SHIFT_CELLS = 0.75

#: Douglas–Peucker tolerance of the moved ring points, in cells (0.08 mm).
#: The points lie on a smooth offset curve, without the staircase of cell
#: centres, so this keeps fewer vertices than half a cell on the cells did,
#: and neighbouring rings stay within a few hundredths of a millimetre of
#: one line width apart.
SIMPLIFY_TOLERANCE_CELLS = 0.4

#: Chains this short whose cells are all within √2 cells of a stored ring are
#: dropped: they are scraps that add a travel each and cover almost nothing.
_SCRAP_CELLS = 2

#: Cells within one cell (half a line) of a cell: under the line through it.
_NEAR = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]
#: Cells within √2 cells: the chessboard neighbourhood.
_AROUND = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)]


@dataclass
class _Piece:
    """One traced chain of a stored ring.

    ``steps[i]`` is the point index of ``cells[i]`` (1 per cell step, more
    across a link); a closed piece returns to ``cells[0]`` after
    ``close_steps`` more points.
    """

    cells: np.ndarray  # (n, 2) int32 (row, col), unique
    steps: np.ndarray  # (n,) int64, steps[0] == 0
    closed: bool
    close_steps: int
    level: int
    kept: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    shift: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    children: list[int] = field(default_factory=list)
    parent: int = -1


def ring_depth(mask: np.ndarray) -> np.ndarray:
    """Euclidean depth of every cell: distance from its centre to the nearest
    centre of a cell outside ``mask`` (the painting's edge counts as
    outside), in cells; 0 outside.

    Computed on the mask's bounding box with one cell of outside around it
    (the same distances: an outside cell beyond the box is never nearer than
    the one on the box's edge in between), so a mix covering a corner of the
    grid costs the corner's transform, not the grid's."""
    depth = np.zeros(mask.shape)
    box = ndimage.find_objects(mask.astype(np.int8))
    if not box or box[0] is None:
        return depth
    rows, cols = box[0]
    pad = np.pad(mask[rows, cols], 1)
    depth[rows, cols] = exact_edt(pad)[1:-1, 1:-1]
    return depth


def _chains(rc: np.ndarray, keep: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """Split a closed contour's kept cells into chains.

    Returns ``(positions, steps, close_steps)`` per chain; ``close_steps`` is
    > 0 only for a chain that closes on itself.
    """
    n = len(rc)
    pos = np.flatnonzero(keep)
    m = len(pos)
    if m == 1:
        return [(pos, np.zeros(1, np.int64), 0)]
    if m == n and n >= 3:
        # The common case: a whole loop, first traced, one step per cell.
        return [(pos, np.arange(n, dtype=np.int64), 1)]
    nxt = np.concatenate((pos[1:], pos[:1]))
    gap = (nxt - pos) % n  # contour positions to the next kept cell (cyclic)
    d = rc[nxt].astype(float) - rc[pos]
    dist = np.hypot(d[:, 0], d[:, 1])
    inc = np.where(gap == 1, 1, np.maximum(1, np.rint(dist))).astype(np.int64)
    brk = (gap > 1) & (dist > LINK_MAX_CELLS)
    if m == 2 and not brk.any():
        # Two cells: a there-and-back loop would print the pair twice.
        return [(pos, np.array([0, int(inc[0])], np.int64), 0)]
    if not brk.any():
        steps = np.concatenate(([0], np.cumsum(inc[:-1])))
        return [(pos, steps, int(inc[-1]))]
    # Start after a break, so no chain wraps round the contour's start.
    first = (int(np.flatnonzero(brk)[0]) + 1) % m
    if first:
        pos = np.concatenate((pos[first:], pos[:first]))
        inc = np.concatenate((inc[first:], inc[:first]))
        brk = np.concatenate((brk[first:], brk[:first]))
    cum = np.concatenate(([0], np.cumsum(inc)))
    ends = np.flatnonzero(brk) + 1
    starts = np.concatenate(([0], ends[:-1]))
    return [(pos[a:b], cum[a:b] - cum[a], 0) for a, b in zip(starts.tolist(), ends.tolist())]


def _contours_offset(depth: np.ndarray) -> list[tuple[int, bool, np.ndarray]]:
    """``(level, is_hole, xy)`` of the border of every stored level's inside."""
    traced = []
    start = 1.0 - RING_SLACK_CELLS
    top = int((depth.max() - start) // RING_PITCH_CELLS)
    for lev in range(top + 1):
        inside = depth >= start + lev * RING_PITCH_CELLS
        if not inside.any():
            continue
        rows = np.flatnonzero(inside.any(axis=1))
        cols = np.flatnonzero(inside.any(axis=0))
        r0, c0 = max(int(rows[0]) - 1, 0), max(int(cols[0]) - 1, 0)
        sub = inside[r0 : int(rows[-1]) + 2, c0 : int(cols[-1]) + 2].astype(np.uint8)
        contours, hierarchy = cv2.findContours(
            sub, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE, offset=(c0, r0)
        )
        if contours:
            for c, h in zip(contours, hierarchy[0]):
                traced.append((lev, bool(h[3] >= 0), c.reshape(-1, 2)))
    return traced


def _trace_pieces(mask: np.ndarray, depth: np.ndarray | None = None) -> list[_Piece]:
    """Ordered chains of every stored ring of ``mask``, outer levels first."""
    rows, cols = mask.shape
    traced = _contours_offset(ring_depth(mask) if depth is None else depth)
    if not traced:
        return []
    # Outer contours before hole contours of the same level: the outer one
    # follows the ring's outside, where the line belongs.
    traced.sort(key=lambda t: (t[0], t[1]))

    # Flat arrays with a one-cell margin, so neighbour offsets never wrap.
    w = cols + 2
    taken = np.zeros((rows + 2) * w, bool)
    near = np.zeros_like(taken)  # within one cell of a taken cell
    around = np.zeros_like(taken)  # within √2 cells
    near_off = np.array([dr * w + dc for dr, dc in _NEAR])
    around_off = np.array([dr * w + dc for dr, dc in _AROUND])
    pieces: list[_Piece] = []
    for lev, _hole, xy in traced:
        ids = (xy[:, 1].astype(np.int64) + 1) * w + xy[:, 0] + 1
        n = len(ids)
        keep = ~taken[ids]
        if n > 1:
            first = np.zeros(n, bool)
            first[np.unique(ids, return_index=True)[1]] = True
            keep &= first
        if not keep.any():
            continue
        rc = np.stack([xy[:, 1], xy[:, 0]], axis=1).astype(np.int32)
        new_ids = []
        for pos, steps, close in _chains(rc, keep):
            cid = ids[pos]
            if near[cid].all():
                continue  # every cell is already under a stored line
            if len(cid) <= _SCRAP_CELLS and around[cid].all():
                continue
            closed = close > 0 and len(pos) >= 3
            pieces.append(_Piece(rc[pos], steps, closed, close if closed else 0, lev))
            new_ids.append(cid)
        for cid in new_ids:
            taken[cid] = True
            near[(cid[:, None] + near_off[None, :]).ravel()] = True
            around[(cid[:, None] + around_off[None, :]).ravel()] = True
    return pieces


def _link_tree(pieces: list[_Piece], shape: tuple[int, int]) -> list[int]:
    """Attach each ring to the stored ring one level out; return the roots."""
    owner = np.full(shape, -1, np.int32)
    for i, p in enumerate(pieces):
        owner[p.cells[:, 0], p.cells[:, 1]] = i
    roots = []
    for i, p in enumerate(pieces):
        parent = -1
        if p.level >= 1:
            # One stored level out is about two cells away (three where
            # the cell rows of a slanted border fall unevenly).
            r, c = int(p.cells[0, 0]), int(p.cells[0, 1])
            r0, c0 = max(r - 3, 0), max(c - 3, 0)
            win = owner[r0 : r + 4, c0 : c + 4]
            best = 99
            for rr, cc in zip(*np.nonzero(win >= 0)):
                j = int(win[rr, cc])
                if pieces[j].level == p.level - 1:
                    dd = max(abs(rr + r0 - r), abs(cc + c0 - c))
                    if dd < best:
                        best, parent = dd, j
        if parent >= 0:
            pieces[parent].children.append(i)
            p.parent = parent
        else:
            roots.append(i)
    return roots


def _oriented(p: _Piece, at: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and point indices of a piece started at its cell ``at``.

    A loop is rotated to start (and end) there; the start cell becomes a
    vertex, which splits one simplified segment and so keeps the tolerance.
    A strand is entered at either end (``at`` is 0 or n - 1).
    """
    n = len(p.cells)
    if p.closed:
        total = int(p.steps[-1]) + p.close_steps
        kept = np.unique(np.concatenate(([at], p.kept)))
        rel = (kept - at) % n
        order = np.argsort(rel)
        kept = kept[order]
        idx = (p.steps[kept] - p.steps[at]) % total
        kept = np.concatenate((kept, [at]))
        return _at(p, kept), np.concatenate((idx, [total]))
    kept = p.kept if at == 0 else p.kept[::-1]
    steps = p.steps[kept] if at == 0 else p.steps[-1] - p.steps[kept]
    return _at(p, kept), steps


def _at(p: _Piece, kept: np.ndarray) -> np.ndarray:
    """Where the line passes by the piece's cells ``kept``."""
    if len(p.shift) == 0:  # not moved (cell centres)
        return p.cells[kept].astype(float)
    return p.cells[kept] + p.shift[kept]


class _RingBuilder:
    """Builds the paths of a ring forest for a chosen entry cell.

    Works on arrays cut to ``box``; the grid coordinates of the paths stay
    global.
    """

    def __init__(
        self,
        pieces: list[_Piece],
        n_members: int,
        roots: list[int],
        mask: np.ndarray,
        box: tuple[slice, slice],
        lines: Sequence[GridPath] = (),
    ) -> None:
        self.pieces = pieces
        self.n_members = n_members
        self.roots = roots
        self.mask = mask[box]
        self.origin = np.array([box[0].start, box[1].start])
        self.lines = list(lines)
        shape = np.array(self.mask.shape) - 1
        # Where a centre line may start: the cell of either end.
        self.line_ends = [
            np.clip(np.rint(np.stack([g.start, g.end]) - self.origin), 0, shape).astype(np.intp)
            for g in self.lines
        ]
        self.entries = np.concatenate(
            [_entry_cells(pieces[r]) for r in roots] + [e + self.origin for e in self.line_ends]
        ).astype(float)

    def __call__(self, entry: int, seam_shift: int = 0) -> list[GridPath]:
        pieces, o = self.pieces, self.origin
        shape = self.mask.shape
        # Entry cells of the rings that may be printed now (their enclosing
        # ring is done), and each cell's position in its piece.
        avail = EntryGrid(shape)
        where = np.zeros(shape, np.int32)
        for r in self.roots:
            self._enable(r, avail, where)
        n_pieces = len(pieces)
        for k, ends in enumerate(self.line_ends):
            avail.set(ends[:, 0], ends[:, 1], n_pieces + k)
            where[ends[:, 0], ends[:, 1]] = (0, 1)
        lines_left = set(range(len(self.lines)))

        out: list[GridPath] = []
        held: list[list[int]] = []  # the pieces of each path in out
        cur_v: list[np.ndarray] = []
        cur_i: list[np.ndarray] = []
        cur_c: list[np.ndarray] = []
        cur_p: list[int] = []
        cur_closed = False
        last = 0

        def flush() -> None:
            if cur_v:
                verts = np.concatenate(cur_v)
                if len(verts) >= 2:
                    out.append(
                        GridPath(
                            verts.astype(float),
                            np.concatenate(cur_i),
                            cur_closed,
                            np.concatenate(cur_c),
                        )
                    )
                    held.append(list(cur_p))
            for part in (cur_v, cur_i, cur_c, cur_p):
                part.clear()

        pos = self.entries[entry] - o
        for _ in range(self.n_members + len(self.lines)):
            hit = avail.nearest(pos)
            if hit is None:  # every piece is a root or a child; lines may share an end cell
                break
            (r, c), dist = hit
            i = int(avail.labels[r, c])
            if i >= n_pieces:
                # A centre line (a thin region): a path of its own, from this end.
                k = i - n_pieces
                ends = self.line_ends[k]
                avail.set(ends[:, 0], ends[:, 1], -1)
                flush()
                line = self.lines[k] if where[r, c] == 0 else reversed_path(self.lines[k])
                out.append(line)
                held.append([])
                lines_left.discard(k)
                pos = line.end - o
                continue
            p = pieces[i]
            e = _entry_cells(p) - o
            avail.set(e[:, 0], e[:, 1], -1)  # taken
            at = int(where[r, c])
            verts, idx = _oriented(p, at)
            local = verts - o
            linked = (
                bool(cur_v) and dist <= RING_LINK_MAX_CELLS and _inside(self.mask, pos, local[0])
            )
            if not linked and seam_shift and p.closed:
                # A new path starts a little further along its ring.
                verts, idx = _oriented(p, (at + seam_shift) % len(p.cells))
                local = verts - o
            if linked:
                # Extruding link from the previous ring: its steps count as points.
                offset = last + max(1, round(dist))
                cur_closed = False
            else:
                flush()
                offset = 0
                cur_closed = p.closed
            cur_v.append(verts)
            cur_i.append(idx + offset)
            cur_c.append(p.cells)
            cur_p.append(i)
            last = int(idx[-1] + offset)
            pos = local[-1].astype(float)
            for k in p.children:
                self._enable(k, avail, where)
        flush()
        for k in sorted(lines_left):  # an end cell another line's end covered
            out.append(self.lines[k])
            held.append([])
        return self._reordered(out, held, seam_shift)

    def _enable(self, i: int, avail: EntryGrid, where: np.ndarray) -> None:
        """Ring ``i`` may be printed now: its entry cells and each cell's place in it."""
        p = self.pieces[i]
        e = _entry_cells(p) - self.origin
        avail.set(e[:, 0], e[:, 1], i)
        c = p.cells - self.origin
        where[c[:, 0], c[:, 1]] = np.arange(len(c))

    def _reordered(
        self, out: list[GridPath], held: list[list[int]], seam_shift: int
    ) -> list[GridPath]:
        """The greedy paths ``out`` (of the pieces ``held``) moved to better places."""
        pieces = self.pieces
        # Greedy leaves long jumps back to rings it passed by; move single
        # paths to better places, keeping each ring after its enclosing one.
        path_of = {pid: k for k, ps in enumerate(held) for pid in ps}
        before = [
            sorted(
                {path_of[pieces[pid].parent] for pid in ps if pieces[pid].parent in path_of} - {k}
            )
            for k, ps in enumerate(held)
        ]
        if seam_shift:
            # Odd layers run every path backwards (its rings inside out, as
            # slicers print perimeters), so where the layer below pushed the
            # filament back this one wipes, and the other way round.
            out = [reversed_path(p) if not p.closed else p for p in out]
            return [out[k] for k in or_opt_constrained(out, before)]
        seq = [out[k] for k in or_opt_constrained(out, before)]
        # A path may also run backwards: it then ends at its outer ring,
        # nearer the next region.  Reversing keeps every path's place, so the
        # precedence between paths holds.
        return reverse_where_shorter(seq)


def seam_shifted(items: list[Item], shift: int = SEAM_SHIFT_CELLS) -> list[Item]:
    """The items of :func:`contour_items` as odd layers print them.

    The same rings, entered at the same cells, but each path that does not
    continue the previous one begins ``shift`` cells further along its ring
    (the rings linked to it follow), and every path runs backwards.
    """
    return [Item(it.entries, functools.partial(it.build, seam_shift=shift)) for it in items]


def _entry_cells(p: _Piece) -> np.ndarray:
    """Where a piece may start: any cell of a loop, either end of a strand."""
    return p.cells if p.closed else p.cells[[0, -1]]


def contour_items(mask: np.ndarray, lines: Sequence[GridPath] = ()) -> tuple[list[Item], int]:
    """The concentric-ring item printing ``mask``.

    Parameters
    ----------
    mask
        ``bool`` array (rows, cols): the cells of one mix.
    lines
        Centre lines of the mix's thin regions (:mod:`.centreline`), printed
        among the rings: the nearest next path may be one of them.

    Returns
    -------
    items, rings
        One :class:`~.path_order.Item` for the whole mix, entered at any cell of
        an outer ring; and the number of ring chains.  Its paths go greedily
        to the nearest ring whose enclosing ring is printed, across regions:
        each region is printed outside in, and a jump to a nearby region
        while a far lobe of the current one waits is allowed (measured on
        photographs, it travels about 10 % less than finishing each region
        first).  Coordinates are grid ``(row, col)``.
    """
    depth = ring_depth(mask)
    pieces = _trace_pieces(mask, depth)
    if not pieces and not lines:
        return [], 0
    _place_on_level_sets(pieces, depth)
    for p in pieces:
        # A loop is simplified as the open chain from its first cell to its
        # last; the closing step back to the first cell is straight.
        p.kept = simplify_chain(p.cells, SIMPLIFY_TOLERANCE_CELLS, points=p.cells + p.shift)
    roots = _link_tree(pieces, mask.shape)
    everything = (slice(0, mask.shape[0]), slice(0, mask.shape[1]))
    b = _RingBuilder(pieces, len(pieces), roots, mask, everything, lines)
    return [Item(b.entries, b)], len(pieces)


def _place_on_level_sets(pieces: list[_Piece], depth: np.ndarray) -> None:
    """Move each ring's cells across the ring onto its exact depth.

    Ring cells are whole cells, so on a slanted border a ring's depth jumps by
    the spacing of the cell rows across that border (0.71 cells at 45°), and
    two rings can end up 2.1 cells apart: a bare stripe between 0.4 mm lines.
    One Newton step along the gradient of the depth puts ring ``m`` at
    ``0.5 + 2 m`` cells from the border (half a line, then one line per
    ring), so rings are one line width apart perpendicular to the border in
    every direction.  On an axis-aligned border nothing moves; at a convex
    corner the gradient is the bisector, shorter than 1, and the step lands
    on the corner of the offset border.  Sets ``shift`` of every piece.
    """
    if not pieces:
        return
    # Padded like the painting's edge (outside).  A border cell's outside
    # 4-neighbours are at depth 0 and one cell from it, as a signed distance
    # would have them, so central differences hold at the border too.
    signed = np.pad(depth, 1)
    g_r, g_c = np.gradient(signed)
    # Every piece's cells at once (a cell's shift depends on that cell alone):
    # a mix has hundreds of rings, and numpy's cost per call was the cost.
    sizes = [len(p.cells) for p in pieces]
    cells = np.concatenate([p.cells for p in pieces])
    level = np.repeat(np.array([p.level for p in pieces], np.int64), sizes)
    r = cells[:, 0] + 1
    c = cells[:, 1] + 1
    gr, gc = g_r[r, c], g_c[r, c]
    g2 = gr * gr + gc * gc
    gn = np.sqrt(g2)
    # The cells outside lie half a cell beyond the border across an axis
    # but only 0.35 beyond it at 45° (half the spacing of the rows there),
    # so subtract that from the depth; on a ridge (|g| well below 1) the
    # gradient is the bisector, not the border's normal: no correction.
    m_inf = np.where(gn > 0.9, np.maximum(np.abs(gr), np.abs(gc)) / np.maximum(gn, 1e-9), 1.0)
    # The outer ring: a border cell's centre, from the border.
    depth = np.where(level == 0, 0.5 * m_inf, signed[r, c] - 0.5 * m_inf)
    delta = 0.5 + RING_PITCH_CELLS * level - depth
    ok = g2 > 0.25  # not on a ridge where the gradient cancels out
    k = np.where(ok, delta / np.maximum(g2, 1e-9), 0.0)
    shift = np.stack([k * gr, k * gc], axis=1)
    n = np.hypot(shift[:, 0], shift[:, 1])
    shift *= (np.minimum(n, MAX_SHIFT_CELLS) / np.maximum(n, 1e-9))[:, None]
    for p, part in zip(pieces, np.split(shift, np.cumsum(sizes)[:-1])):
        p.shift = part


#: Sample offsets of :func:`_inside`: a tenth of a cell each way, plus the
#: half cell that turns ``floor`` into rounding to the nearest cell.
_MARGIN = np.array([[-0.1, -0.1], [-0.1, 0.1], [0.1, -0.1], [0.1, 0.1]]) + 0.5


def _inside(mask: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """True when the straight link ``a``→``b`` stays on cells of ``mask``.

    A link must not smear this mix over a neighbouring region of another
    one: sampled every quarter cell, with a tenth of a cell's margin.
    """
    b = np.asarray(b, float)
    n = max(int(np.ceil(4 * float(np.hypot(*(b - a))))), 1) + 1
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    # Cells of every sample shifted by ±0.1 in both axes (4 corners at once).
    q = np.floor(pts[:, None, :] + _MARGIN[None, :, :]).astype(np.intp).reshape(-1, 2)
    rows, cols = mask.shape
    # The margin may step off the painting's edge: the edge cell stands in.
    r = np.minimum(np.maximum(q[:, 0], 0), rows - 1)
    c = np.minimum(np.maximum(q[:, 1], 0), cols - 1)
    return bool(mask[r, c].all())
