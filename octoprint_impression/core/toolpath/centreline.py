"""Centre-line paths for strokes one or two lines wide.

Rings and the walker fill an area line by line.  A stroke only one or two
lines wide has no room for that: its outer ring runs along both borders, a
quarter line inside them, so a stroke two lines wide (four cells) got two
lines with a bare stripe between them (72-76 % of it covered), and one a
single line wide got two overlapping passes at 0.6 of the flow; the walker,
stepping on every other cell, zig-zags along it or misses it.  A thin region
is printed here as one line along its centre instead, as wide as the stroke:

* a connected region of the mix is *thin* when the depth of its skeleton
  (scikit-image's ``skeletonize``), in cells from the nearest cell outside,
  is at most :data:`THIN_DEPTH_CELLS` over nearly all of its length (a
  junction of branches may be a little deeper);
* the skeleton is ordered into polylines (from an end, straight on where it
  branches; a branch begins at the junction it leaves, so it joins the
  line it grows from);
* every cell of the region goes to its nearest skeleton pixel; the line
  passes through the centroid of each pixel's cells (on a stroke an even
  number of cells wide the skeleton runs half a cell off the middle), and
  its relative flow is the width those cells make, over the line width;
* each end is carried on to half the line's width short of the stroke's
  end, so the round end of the bead reaches it.

The planner scales each path's flow so that it lays one layer over the
cells it stands for (volume per painted area 1.00), within
:data:`FLOW_MIN`–:data:`FLOW_MAX`: a 0.4 mm nozzle lays a bead from
about half to twice its width.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage
from skimage.morphology import skeletonize

from .path_order import GridPath, Item, reversed_path
from .simplify import simplify_chain

__all__ = [
    "FLOW_MAX",
    "FLOW_MIN",
    "THIN_DEPTH_CELLS",
    "alternate_lines",
    "centre_lines",
    "line_items",
    "line_starts",
    "thin_regions",
]

#: Largest skeleton depth of a thin region, in cells from the nearest cell
#: outside.  A stroke ``w`` cells wide across its direction has its centre
#: about ``(w + 1) / 2`` deep: two lines (four cells) are 2.5 deep, five
#: cells 3 (there two rings fit: 0.5 and 2.5 cells in).
THIN_DEPTH_CELLS = 2.75

#: Share of the skeleton that must be thin; junctions and the blunt ends of
#: a stroke reach a little deeper.
THIN_SHARE = 0.9

#: Deepest cell of a region that may still be thin (a junction, a blunt end).
MAX_DEPTH_CELLS = 4.5

#: Bounds of a centre line's flow relative to one line width.
FLOW_MIN, FLOW_MAX = 0.5, 2.2

#: Branches this short (in skeleton pixels) that end free are spurs of the
#: skeleton at a blunt end or a corner, not strokes: left to the line beside.
SPUR_PIXELS = 3

#: Standard deviation of the smoothing along a centre line, in skeleton pixels.
SMOOTH_PIXELS = 2.0

#: Douglas–Peucker tolerance of the centre line, in cells (0.06 mm).
SIMPLIFY_TOLERANCE_CELLS = 0.3

#: The eight neighbours of a pixel, 4-neighbours first (a straighter line).
_NB8 = ((0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


def thin_regions(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The thin connected regions of ``mask``.

    Parameters
    ----------
    mask
        ``bool`` array (rows, cols): the cells of one mix.

    Returns
    -------
    labels, thin, skeleton
        ``labels`` numbers the 8-connected regions (0 outside); ``thin`` is
        a ``bool`` array over the labels (``thin[0]`` False); ``skeleton``
        is the skeleton of the thin regions (False elsewhere).
    """
    labels, n = ndimage.label(mask, np.ones((3, 3), bool))
    thin = np.zeros(n + 1, bool)
    skel = np.zeros(mask.shape, bool)
    if n == 0:
        return labels, thin, skel
    # OpenCV's exact Euclidean transform: a tenth of scipy's time on a
    # photograph's grid (the depth of every cell of every mix).
    pad = np.pad(mask, 1).astype(np.uint8)
    depth = cv2.distanceTransform(pad, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    # Only regions whose deepest cell is shallow enough may be thin: the
    # skeleton (the costly part) is taken of those alone, box by box.
    too_deep = np.bincount(labels[depth > MAX_DEPTH_CELLS], minlength=n + 1) > 0
    for k, box in enumerate(ndimage.find_objects(labels), start=1):
        if box is None or too_deep[k]:
            continue
        region = labels[box] == k
        sk = skeletonize(region)
        d = depth[box][sk]
        # A region the skeleton thinned away is a speck: thin.
        thin[k] = d.size == 0 or float(np.quantile(d, THIN_SHARE)) <= THIN_DEPTH_CELLS
        if thin[k]:
            skel[box] |= sk
    return labels, thin, skel


def centre_lines(mask: np.ndarray, point_cells: float) -> tuple[list[GridPath], np.ndarray]:
    """Centre lines of the thin regions of ``mask``, and the rest.

    Parameters
    ----------
    mask
        ``bool`` array (rows, cols) on the print grid (pitch half a line).
    point_cells
        Length of one point (the unit of early retraction and switch-ahead)
        in cells: 1 for the contour strategy, 2 for the walker.

    Returns
    -------
    lines, wide
        One path per polyline of every thin region (grid coordinates;
        ``GridPath.flow`` relative to one line width; ``cells`` every cell
        of the region nearest to it), and the mask of the regions left to
        the strategy.  :func:`line_items` makes them items of a tour.
    """
    labels, thin, skel = thin_regions(mask)
    lines: list[GridPath] = []
    if not thin.any():
        return lines, mask
    boxes = ndimage.find_objects(labels)
    for k, box in enumerate(boxes, start=1):
        if box is None or not thin[k]:
            continue
        # One cell of margin: the EDT below sees the region's own outside.
        r0, c0 = max(box[0].start - 1, 0), max(box[1].start - 1, 0)
        sub = (slice(r0, box[0].stop + 1), slice(c0, box[1].stop + 1))
        region = labels[sub] == k
        for gp in _region_paths(region, skel[sub] & region, point_cells):
            gp.verts += (r0, c0)
            gp.cells += np.array([r0, c0], np.int32)
            lines.append(gp)
    wide = mask & ~thin[labels]
    return lines, wide


def _region_paths(region: np.ndarray, skel: np.ndarray, point_cells: float) -> list[GridPath]:
    """Centre-line paths of one thin region (coordinates local to ``region``)."""
    if not skel.any():
        # Thinned away to nothing: the deepest cell stands for the skeleton.
        depth = ndimage.distance_transform_edt(region)
        skel = np.zeros_like(region)
        skel[np.unravel_index(int(np.argmax(depth)), region.shape)] = True
    lines = _prune_spurs(_polylines(skel))
    kept = np.zeros_like(region)
    for ln in lines:
        kept[ln[:, 0], ln[:, 1]] = True
    # Every cell of the region goes to its nearest kept skeleton pixel.
    ir, ic = ndimage.distance_transform_edt(~kept, return_distances=False, return_indices=True)
    rr, cc = np.nonzero(region)
    owner_r, owner_c = ir[rr, cc], ic[rr, cc]
    key = owner_r * region.shape[1] + owner_c
    flat = region.shape[0] * region.shape[1]
    count = np.bincount(key, minlength=flat).astype(float)
    sum_r = np.bincount(key, weights=rr, minlength=flat)
    sum_c = np.bincount(key, weights=cc, minlength=flat)
    cells = np.stack([rr, cc], axis=1).astype(np.int32)
    out = []
    for ln in lines:
        kk = ln[:, 0] * region.shape[1] + ln[:, 1]
        mine = np.isin(key, kk)
        n = np.maximum(count[kk], 1.0)
        centre = np.stack([sum_r[kk] / n, sum_c[kk] / n], axis=1)
        centre = np.where(count[kk][:, None] > 0, centre, ln.astype(float))
        gp = _path(ln, centre, count[kk], cells[mine], point_cells)
        if gp is not None:
            out.append(gp)
    return out


def _path(
    ln: np.ndarray, centre: np.ndarray, count: np.ndarray, cells: np.ndarray, point_cells: float
) -> GridPath | None:
    """One centre line: vertices, point indices, its cells and relative flow."""
    pts = centre
    if len(ln) >= 2:
        step = np.hypot(*np.diff(ln, axis=0).T)
        # Cells per pixel over the pixel's share of the line: the local width.
        share = np.concatenate(([step[0]], (step[:-1] + step[1:]) / 2, [step[-1]]))
        width = count / share
        # An end pixel also owns the stroke's cap; the extension covers that.
        width[0], width[-1] = width[min(1, len(ln) - 1)], width[max(len(ln) - 2, 0)]
        # Nearest-pixel cells of a staircase skeleton alternate between more
        # and fewer on each side: their centroids zig-zag by about a cell
        # (a path 1.6 times the stroke's length).  Averaged along the line
        # they follow its middle.
        width = ndimage.gaussian_filter1d(width, SMOOTH_PIXELS, mode="nearest")
        pts = ndimage.gaussian_filter1d(pts, SMOOTH_PIXELS, axis=0, mode="nearest")
        pts, width = _extend_ends(pts, cells, width)
    if len(ln) < 2 or np.hypot(*np.diff(pts, axis=0).T).sum() < point_cells:
        # A single skeleton pixel, or a speck whose smoothed line is shorter than
        # a point: a short line along the region's long axis.
        pts, width = _dash(cells, point_cells), np.full(2, max(float(count.max()), 1.0) / 2)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    keep = np.concatenate(([True], seg > 1e-6))
    pts, width = pts[keep], width[keep]
    if len(pts) < 2:
        return None
    seg = np.hypot(*np.diff(pts, axis=0).T)
    kept = simplify_chain(pts, SIMPLIFY_TOLERANCE_CELLS, points=pts)
    # Each segment of the simplified line (it cuts the corners of the
    # smoothed one) spans the whole points its length holds: the writer
    # places a switch-ahead or a wipe by interpolating the index along a
    # segment, so counted back from either end, points never ask for more
    # line than there is.  A vertex less than a point past the one kept
    # before it is dropped (the line's end is always kept), which merges
    # two segments, so until nothing is dropped.
    while True:
        d_kept = np.hypot(*np.diff(pts[kept], axis=0).T)
        steps = np.floor(d_kept / point_cells + 1e-9)
        index = np.concatenate(([0], np.cumsum(steps))).astype(np.int64)
        sel = [0]
        for j in range(1, len(kept)):
            if index[j] > index[sel[-1]]:
                sel.append(j)
            elif j == len(kept) - 1 and len(sel) > 1:
                sel[-1] = j
        if len(sel) == len(kept) or len(sel) < 2:
            break
        kept = kept[sel]
    if len(sel) < 2 or len(kept) < 2 or index[-1] <= 0:
        return None
    # Each kept segment's flow: the mean width under it, length-weighted.
    mid = (width[:-1] + width[1:]) / 2
    seg_w = np.add.reduceat(mid * seg, kept[:-1]) / np.maximum(
        np.add.reduceat(seg, kept[:-1]), 1e-9
    )
    flow = np.clip(seg_w / 2.0, FLOW_MIN, FLOW_MAX)  # a line is two cells wide
    return GridPath(pts[kept].astype(float), index, False, cells.copy(), flow)


def _extend_ends(
    pts: np.ndarray, cells: np.ndarray, width: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Carry both ends on to half the line's width short of the stroke's end."""
    out, wout = [pts], [width]
    for end, prev, w in ((0, 1, float(width[0])), (-1, -2, float(width[-1]))):
        t = pts[end] - pts[prev]
        norm = float(np.hypot(*t))
        if norm < 1e-9:
            continue
        t = t / norm
        rel = cells - pts[end]
        along = rel @ t
        near = np.abs(rel @ np.array([-t[1], t[0]])) <= w / 2 + 0.5
        if not near.any():
            continue
        # The stroke ends half a cell beyond its last cell centre.
        reach = float(along[near].max()) + 0.5 - max(w, 1.0) / 2
        if reach > 0.25:
            tip = pts[end] + t * reach
            out = [tip[None], *out] if end == 0 else [*out, tip[None]]
            wout = [np.array([w]), *wout] if end == 0 else [*wout, np.array([w])]
    return np.concatenate(out), np.concatenate(wout)


def _dash(cells: np.ndarray, point_cells: float) -> np.ndarray:
    """A speck's line: through its centroid, along its long axis, at least a line long
    (a single cell, never kept by the cleanup, gets none).

    A speck one line square (a star smaller than the cleanup's minimum area)
    has no length of its own.  A dash a line width long (two cells), and at
    least one point, lays its dot (the planner scales the flow to its cells'
    area): a line of no length printed nothing, and one shorter than a line
    is dropped as too short for its retraction (``planner._too_short``).
    """
    c = cells.mean(axis=0)
    if len(cells) < 2:
        return np.stack([c, c])
    u, s, vt = np.linalg.svd(cells - c, full_matrices=False)
    half = float(np.abs((cells - c) @ vt[0]).max()) + 0.5 - 1.0
    half = max(half, max(point_cells, 2.0) / 2)
    return np.stack([c - vt[0] * half, c + vt[0] * half])


def _polylines(skel: np.ndarray) -> list[np.ndarray]:
    """Order a skeleton's pixels into polylines, each pixel on one of them.

    A polyline starts at a free end (or, for a loop, anywhere), goes on to
    the neighbour that turns least, and ends where no new pixel is next; a
    branch left at a junction then starts from the junction's pixel.
    """
    rows, cols = skel.shape
    todo = {(int(r), int(c)) for r, c in zip(*np.nonzero(skel))}
    on = set(todo)

    def nbrs(p: tuple[int, int], pool: set[tuple[int, int]]) -> list[tuple[int, int]]:
        return [(p[0] + dr, p[1] + dc) for dr, dc in _NB8 if (p[0] + dr, p[1] + dc) in pool]

    lines: list[np.ndarray] = []
    while todo:
        # The remaining pixel with fewest remaining neighbours: a free end.
        start = min(todo, key=lambda p: (len(nbrs(p, todo)), p))
        line = []
        done = [q for q in nbrs(start, on) if q not in todo]
        if done:
            line.append(done[0])  # the branch grows from a junction
        cur = start
        todo.discard(cur)
        line.append(cur)
        while True:
            cand = nbrs(cur, todo)
            if not cand:
                break
            if len(line) >= 2:
                d0 = (cur[0] - line[-2][0], cur[1] - line[-2][1])
                cand.sort(key=lambda q: -((q[0] - cur[0]) * d0[0] + (q[1] - cur[1]) * d0[1]))
            cur = cand[0]
            todo.discard(cur)
            line.append(cur)
        # Ended next to a line already traced (a junction): join it.
        seen = set(line)
        tail = [q for q in nbrs(cur, on) if q not in todo and q not in seen]
        if tail and len(line) >= 2:
            line.append(tail[0])
        lines.append(np.array(line, np.int64))
    return lines


def _prune_spurs(lines: list[np.ndarray]) -> list[np.ndarray]:
    """Drop short branches hanging off a longer line (skeleton spurs)."""
    if len(lines) <= 1:
        return lines
    longest = max(len(ln) for ln in lines)
    return [ln for ln in lines if len(ln) > SPUR_PIXELS or len(ln) == longest]


def line_items(lines: list[GridPath]) -> list[Item]:
    """One item per centre line, printed from either end."""
    return [_line_item(gp) for gp in lines]


def alternate_lines(
    paths: list[GridPath], below: set[tuple[float, float]], max_extra_cells: float
) -> list[GridPath]:
    """Run centre lines the other way than the layer below where that costs little travel.

    A line has only two ends: a layer that ran it the same way as the one
    below would push back and begin its wipe where that layer did (seams
    stacked through the layers).  ``below`` holds the starts of the lines
    of the layer below; a line starting there is reversed when that adds at
    most ``max_extra_cells`` to the jumps into and out of it.
    """
    out = list(paths)
    for k, p in enumerate(out):
        if p.flow is None or (float(p.start[0]), float(p.start[1])) not in below:
            continue
        prev = out[k - 1].end if k else None
        nxt = out[k + 1].start if k + 1 < len(out) else None
        if _jumps(prev, p.end, p.start, nxt) - _jumps(prev, p.start, p.end, nxt) <= max_extra_cells:
            out[k] = reversed_path(p)
    return out


def _jumps(prev: np.ndarray | None, a: np.ndarray, b: np.ndarray, nxt: np.ndarray | None) -> float:
    """The jumps into a path from ``a`` to ``b`` and out of it."""
    d = 0.0 if prev is None else float(np.hypot(*(a - prev)))
    return d + (0.0 if nxt is None else float(np.hypot(*(nxt - b))))


def line_starts(paths: list[GridPath]) -> set[tuple[float, float]]:
    """Where the centre lines among ``paths`` start (for :func:`alternate_lines`)."""
    return {(float(p.start[0]), float(p.start[1])) for p in paths if p.flow is not None}


def _line_item(gp: GridPath) -> Item:
    entries = np.array([gp.start, gp.end], float)

    def build(entry: int) -> list[GridPath]:
        return [gp] if entry == 0 else [reversed_path(gp)]

    return Item(entries, build, exits=entries[::-1].copy(), reversible=True)
