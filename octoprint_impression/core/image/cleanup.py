"""Making the cell grid printable: small regions merged, thin strands removed.

Regions are 4-connected sets of cells of one mix (a nozzle cannot follow a
diagonal-only link).  Two steps, the paper's "removal of small areas of pixels":

1. :func:`merge_small_regions`: smallest first, a region below the minimum
   area takes the mix of the neighbour it shares the longest border with
   (ties: the larger neighbour, then the lower id).  When that links it to
   further regions of the new mix they become one region, so areas stay true.
   A small region with no painted neighbour (an island in transparency) stays.
   Larger regions, up to ``image.merge_area_mm2``, are judged by the picture
   (:class:`RenderError`): one whose colours the neighbour's mix renders
   almost as well as its own (quantisation noise at a boundary between two
   mixes) merges; one the neighbour's mix would render badly (a star on a
   dark sky) stays.  Each is a tour stop, a retraction and a wipe fewer.
   With the picture's colours (``RenderError.target_lab``) a merge also pays
   for the contrast it takes from the picture: along each border of the
   region, the change in the contrast the print loses there
   (:func:`~.smooth.lost_contrast`), so a stroke that stands out from its
   surround stays however thin, while a speck of noise, whose contrast to
   its neighbours is under the floor, gains nothing from it.  A stroke has
   to be long enough to be worth its travel (``min_stroke_cells``): one
   two lines wide or thinner and shorter than that (a glint, a fleck on a
   cluttered wall) costs the printer a travel, a retraction and a wipe for
   a bead a few millimetres long, so its colour does not keep it: only
   contrast well above its surround's texture does (a star on a smooth
   sky); a stroke up to four lines wide and shorter than that is judged by
   its colour alone.
2. :func:`remove_strands`: a cell that lies in no 2×2 block of its own mix is
   part of a strand narrower than one line (two cells); it takes the mix most
   common among its painted 4-neighbours that are not thin themselves.  Up to
   three passes; what is still thin then (e.g. a one-cell line in
   transparency) is *excluded*: no paint, flagged in ``ColorPlan.excluded``.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from skimage.measure import label as cc_label

from ..colorplan.model import NO_PAINT
from ..delta_e import FEW_PAIRS
from ..progress import Progress

__all__ = [
    "DOT_CELLS",
    "MIN_STROKE_LENGTH_MM",
    "RenderError",
    "fold_small_mixes",
    "merge_small_regions",
    "mixes_present",
    "remove_strands",
    "thin_cells",
]


def _adjacency(lab: np.ndarray, n: int) -> list[dict[int, int]]:
    """Shared border length (cell edges) between 4-adjacent regions 1..n."""
    pairs = []
    for a, b in ((lab[:, :-1], lab[:, 1:]), (lab[:-1, :], lab[1:, :])):
        m = (a != b) & (a > 0) & (b > 0)
        lo = np.minimum(a[m], b[m]).astype(np.int64)
        hi = np.maximum(a[m], b[m]).astype(np.int64)
        pairs.append(lo * (n + 1) + hi)
    keys, counts = np.unique(np.concatenate(pairs), return_counts=True)
    nbr: list[dict[int, int]] = [{} for _ in range(n + 1)]
    lo_ids = (keys // (n + 1)).tolist()
    hi_ids = (keys % (n + 1)).tolist()
    for a, b, c in zip(lo_ids, hi_ids, counts.tolist()):
        nbr[a][b] = c
        nbr[b][a] = c
    return nbr


@dataclass(frozen=True)
class RenderError:
    """What rendering each cell in each mix costs the picture: the price of a merge.

    ``index`` gives each cell's colour (a row of ``error``; -1 off paint) and
    ``error[i, j]`` is the error of rendering colour ``i`` in mix ``j`` (mix ids
    as in the cell grid).  Summed over a region, it says how well its own mix
    and each neighbour's mix render what the region stands for.
    """

    index: np.ndarray  # int (rows, cols)
    error: np.ndarray  # float (n_colours, n_mixes)
    #: CIELAB of each colour (the rows of ``error``) and of each mix; with them
    #: a merge also weighs the contrast it loses (``structure_weight`` per unit
    #: of contrast and cell edge, in the unit of ``error``).
    target_lab: np.ndarray | None = None  # float (n_colours, 3)
    #: Typical contrast around each colour (:func:`~.smooth.texture_level`).
    texture: np.ndarray | None = None  # float (n_colours,)
    mix_lab: np.ndarray | None = None  # float (n_mixes, 3)
    lightness_weight: float = 0.0
    structure_weight: float = 0.0

    def region_means(self, lab: np.ndarray, n: int) -> np.ndarray:
        """float ``(n + 1, 4)``: summed target CIELAB and texture level of every
        region (row 0 unused)."""
        assert self.target_lab is not None
        flat = lab.ravel()
        idx = self.index.ravel()
        ok = (flat > 0) & (idx >= 0)
        tex = np.zeros(len(self.target_lab)) if self.texture is None else self.texture
        at, regions = idx[ok], flat[ok]
        # Channel by channel: a gather of one column, not of a (cells, 4) table.
        cols = [np.ascontiguousarray(self.target_lab[:, c]) for c in range(3)] + [tex]
        return np.stack(
            [np.bincount(regions, weights=col[at], minlength=n + 1) for col in cols], axis=1
        )

    def region_sums(self, lab: np.ndarray, n: int, which: np.ndarray) -> np.ndarray:
        """float ``(n + 1, n_mixes)``: summed error in each mix of the regions ``which``.

        ``lab`` labels regions 1..n (0: none); ``which`` is a bool ``(n + 1,)``
        selection, the other rows stay 0 (the cleanup only asks about small
        regions, which hold a small share of the cells).
        """
        flat = lab.ravel()
        sel = which[flat] & (flat > 0)
        idx = self.index.ravel()[sel]
        flat = flat[sel]
        ok = idx >= 0
        err = self.error[idx[ok]]
        flat = flat[ok]
        return np.stack(
            [np.bincount(flat, weights=err[:, j], minlength=n + 1) for j in range(err.shape[1])],
            axis=1,
        )


def merge_small_regions(
    cells: np.ndarray,
    min_cells: int,
    progress: Progress | None = None,
    *,
    render_error: RenderError | None = None,
    merge_cells: int = 0,
    max_mean_error: float = 0.0,
    min_stroke_cells: int = 0,
) -> tuple[np.ndarray, int]:
    """Merge regions smaller than ``min_cells``, and cheap ones below ``merge_cells``.

    Smallest first.  A region below ``min_cells`` joins the neighbour it shares
    the longest border with.  With ``render_error``, a region from
    ``min_cells`` up to below ``merge_cells`` joins the neighbour whose mix
    renders it best, if that adds at most ``max_mean_error`` per cell to its
    error in its own mix; otherwise it stays.  So quantisation noise (cells
    that fell just across the decision boundary between two mixes) goes, and
    a bright star on a dark sky, far from the sky's mix, stays.

    Parameters
    ----------
    cells
        int ``(rows, cols)`` mix index per cell, :data:`NO_PAINT` for none.
    min_cells
        Regions with fewer cells are merged.
    progress
        Progress and cancel check.
    render_error
        Each cell's error in each mix (:class:`RenderError`); ``None``: only
        ``min_cells`` applies.
    merge_cells, max_mean_error
        The area bound (cells) and the limit (error per cell) of the merge
        that weighs the picture.
    min_stroke_cells
        The shortest stroke worth printing, in cells along it: a region at
        most :data:`THIN_WIDTH_CELLS` wide on average and shorter than this
        merges into the neighbour whose mix renders it best unless it stands
        out by more than :data:`SHORT_TEXTURE_SCALE` times the texture floor
        (without ``render_error``: into its longest-border neighbour); the
        contrast of a wider stroke shorter than this is not weighed.  0: off.

    Returns
    -------
    cells, merged
        The new grid and the number of regions that changed mix.
    """
    # A thin region shorter than min_stroke_cells holds fewer cells than this.
    short_thin_cells = THIN_WIDTH_CELLS * min_stroke_cells
    bound = max(min_cells, merge_cells if render_error is not None else 0, short_thin_cells)
    if bound <= 1:
        return cells.copy(), 0
    lab = cc_label(cells.astype(np.int64) + 1, background=0, connectivity=1)
    n = int(lab.max())
    flat = lab.ravel()
    area = np.bincount(flat, minlength=n + 1).astype(np.int64)
    area[0] = 0
    mix = np.full(n + 1, NO_PAINT, np.int64)
    mix[flat] = cells.ravel()
    small = np.nonzero((area < bound) & (np.arange(n + 1) > 0))[0]
    if small.size == 0:
        return cells.copy(), 0
    nbr = _adjacency(lab, n)
    # Only regions below the bound are ever judged, and a region below it is
    # made of regions that were below it from the start: sum only those.
    sums = None if render_error is None else render_error.region_sums(lab, n, area < bound)
    structure = None
    if render_error is not None and render_error.structure_weight > 0:
        structure = _Structure(render_error, render_error.region_means(lab, n), min_stroke_cells)
    m = _Merger(nbr, np.arange(n + 1), area.tolist(), mix.tolist(), sums, structure)
    merged = m.run(small.tolist(), bound, min_cells, min_stroke_cells, max_mean_error, progress)
    # Resolve each region to its root's mix (roots never change mix).
    final = np.asarray(m.parent)
    while True:
        nxt = final[final]
        if np.array_equal(nxt, final):
            break
        final = nxt
    out_mix = np.asarray(m.mix)[final]
    out = out_mix[lab].astype(cells.dtype)
    out[lab == 0] = NO_PAINT
    return out, merged


class _Merger:
    """The regions of :func:`merge_small_regions` as they merge, smallest first.

    ``nbr[r]`` maps each neighbour of region ``r`` to their border's length,
    ``parent`` points a merged region at the one it joined, ``area`` and ``mix``
    are per region; ``sums`` and ``structure`` weigh the picture (``None``: not).
    """

    def __init__(
        self,
        nbr: list[dict[int, int]],
        parent: np.ndarray,
        area: list[int],
        mix: list[int],
        sums: np.ndarray | None,
        structure: _Structure | None,
    ) -> None:
        self.nbr, self.parent, self.area, self.mix = nbr, parent, area, mix
        self.sums, self.structure = sums, structure

    def absorb(self, src: int, dst: int) -> None:
        """Move region ``src`` into ``dst`` (cells take ``dst``'s mix)."""
        nbr, area = self.nbr, self.area
        area[dst] += area[src]
        area[src] = 0
        self.parent[src] = dst
        if self.sums is not None:
            self.sums[dst] += self.sums[src]
        if self.structure is not None:
            self.structure.colour_sums[dst] += self.structure.colour_sums[src]
        into = nbr[dst]
        into.pop(src, None)
        for s, b in nbr[src].items():
            if s == dst:
                continue
            into[s] = into.get(s, 0) + b
            ns = nbr[s]
            del ns[src]
            ns[dst] = ns.get(dst, 0) + b
        nbr[src] = {}

    def is_star(self, r: int, max_mean_error: float) -> bool:
        """Whether region ``r``, below the minimum area, stands out as a short thin
        region must (:meth:`cheapest`): a star smaller than ``image.min_area_mm2``
        on a smooth sky, which a merge by border length alone would put out."""
        if self.sums is None or self.structure is None:
            return False
        return self.cheapest(r, max_mean_error, short=True) < 0

    def cheapest(self, r: int, max_mean_error: float, short: bool = False) -> int:
        """The neighbour whose mix renders ``r`` best, or -1 when that costs too much.

        A ``short`` thin region is not worth its travel for its colour: only
        the contrast it carries above :data:`SHORT_TEXTURE_SCALE` times its
        surround's texture keeps it (a star on a smooth sky does, a fleck on
        a cluttered wall does not).
        """
        assert self.sums is not None
        nbr, area, mix, structure = self.nbr, self.area, self.mix, self.structure
        row = self.sums[r]
        # Least error, then the longest border, the larger region, the lower id.
        t = min(nbr[r], key=lambda s: (row[mix[s]], -nbr[r][s], -area[s], s))
        if short:
            cost = 0.0
            if structure is not None:
                cost = structure.cost(
                    r, mix[t], nbr[r], mix, area, texture_scale=SHORT_TEXTURE_SCALE
                )
        else:
            cost = row[mix[t]] - row[mix[r]]
            if structure is not None and structure.is_stroke(area[r], nbr[r]):
                cost += structure.cost(r, mix[t], nbr[r], mix, area)
        if cost > max_mean_error * area[r]:
            return -1
        return t

    def run(
        self,
        small: list[int],
        bound: int,
        min_cells: int,
        min_stroke_cells: int,
        max_mean_error: float,
        progress: Progress | None,
    ) -> int:
        """Merge the regions ``small`` (below ``bound`` cells); how many changed mix."""
        nbr, parent, area, mix = self.nbr, self.parent, self.area, self.mix
        heap = [(area[r], r) for r in small]
        heapq.heapify(heap)
        merged = 0
        total = len(heap)
        done = 0
        while heap:
            a, r = heapq.heappop(heap)
            done += 1
            if progress is not None and done % 4096 == 0:
                progress.report(min(done / total, 1.0))
            if parent[r] != r or area[r] >= bound:
                continue
            if area[r] != a:
                heapq.heappush(heap, (area[r], r))
                continue
            if not nbr[r]:
                continue  # an island in transparency: nothing to merge into
            border = sum(nbr[r].values())
            # Mean width 2 area / border, length border / 2 (see _Structure.is_stroke).
            short_thin = 2 * area[r] <= THIN_WIDTH_CELLS * border and border < 2 * min_stroke_cells
            if area[r] < min_cells or (short_thin and self.sums is None):
                if area[r] >= DOT_CELLS and self.is_star(r, max_mean_error):
                    continue  # a dot of its own: a star on a smooth sky
                t = max(nbr[r].items(), key=lambda kv: (kv[1], area[kv[0]], -kv[0]))[0]
            elif self.sums is None:
                continue  # without the picture only the minimum area and length apply
            else:
                t = self.cheapest(r, max_mean_error, short=short_thin)
                if t < 0:
                    continue  # picture structure: it stays
            newly = [s for s in nbr[r] if s != t and mix[s] == mix[t]]
            self.absorb(r, t)
            merged += 1
            root = t
            # Regions of t's mix that r touched are now connected to t: one region.
            for s in newly:
                if parent[s] != s:
                    continue
                if area[s] > area[root] or (area[s] == area[root] and s < root):
                    self.absorb(root, s)
                    root = s
                else:
                    self.absorb(s, root)
            if area[root] < bound:
                heapq.heappush(heap, (area[root], root))
        return merged


#: The smallest region a star keeps (cells): a line square's area, 2 × 2 cells
#: (a thinner region of as many cells is a strand, which ``remove_strands`` takes).
#: Below ``image.min_area_mm2`` a region otherwise joins its longest-border
#: neighbour; a star smaller than that (most of a star field printed 100 mm
#: wide) would be put out.
DOT_CELLS = 4
#: The widest region (mean width, cells) whose merge weighs the contrast it
#: takes: 8 cells, four lines.  A stroke up to that is seen by its border; a
#: wider region by its colour, which the error term already weighs.
STROKE_WIDTH_CELLS = 8
#: How many times longer than wide a region must be to count as a stroke.
STROKE_ELONGATION = 5
#: The widest region (mean width, cells) printed as one centre line: two
#: lines (``core.toolpath.centreline``).  Shorter than ``min_stroke_cells``
#: it is not worth its travel.
THIN_WIDTH_CELLS = 4
#: The shortest stroke worth its travel, in mm along it (the planner's
#: ``min_stroke_cells``): a region costs a travel, a retraction and a wipe
#: whatever its length, and on a cluttered photograph the short thin regions
#: cost more travel than they extrude (chosen on ``benchmarks/bench_toolpath.py``).
MIN_STROKE_LENGTH_MM = 10.0
#: How many times the surround's texture a short thin region must stand out
#: by (over what a long stroke must): it costs a travel as a long one does
#: for a fraction of the picture.
SHORT_TEXTURE_SCALE = 4.0


class _Structure:
    """The picture's contrast across a region's borders, and what a merge loses of it."""

    def __init__(
        self, render_error: RenderError, colour_sums: np.ndarray, min_length: int = 0
    ) -> None:
        from .mapping import distance, distances_from
        from .smooth import STRUCTURE_FLOOR, TEXTURE_FACTOR

        self.floor, self.texture_factor = STRUCTURE_FLOOR, TEXTURE_FACTOR

        assert render_error.mix_lab is not None
        self.distance, self.distances_from = distance, distances_from
        self.colour_sums = colour_sums
        self.min_length = min_length
        self.lw = render_error.lightness_weight
        self.weight = render_error.structure_weight
        mixes = np.asarray(render_error.mix_lab, float)
        # Nested lists: :meth:`cost` reads a few values at a time, in floats.
        self.printed = distance(mixes[:, None, :], mixes[None, :, :], self.lw).tolist()

    def is_stroke(self, area: int, borders: dict[int, int]) -> bool:
        """Whether a region is a stroke, seen by its border rather than its cells.

        Thin: mean width (2 × area / border) at most :data:`STROKE_WIDTH_CELLS`;
        and long: length (border / 2) at least :data:`STROKE_ELONGATION` times
        that width (a square has 4, a disc π, a stroke 4 cells wide and 20
        long 7), and at least ``min_length`` long.  Other regions are judged by their colour alone, which the
        error term already weighs: a round speck of noise gains nothing here.
        """
        border = sum(borders.values())
        return (
            border >= 2 * self.min_length
            and 2 * area <= STROKE_WIDTH_CELLS * border
            and border * border >= 4 * STROKE_ELONGATION * area
        )

    def cost(
        self,
        r: int,
        new_mix: int,
        borders: dict[int, int],
        mix_l: list[int],
        area_l: list[int],
        texture_scale: float = 1.0,
    ) -> float:
        """Structure cost of painting region ``r`` in ``new_mix``: the change, summed
        over its borders (cell edges), of the contrast the print loses there
        (the surround's texture level scaled by ``texture_scale``)."""
        others = list(borders)
        if not others:
            return 0.0
        # A region has two or three neighbours: numpy's cost per operation
        # would be most of the merge's time, so this is floats
        # (:func:`~.smooth.lost_contrast`'s formula), the means included.
        if len(others) <= FEW_PAIRS:
            rows = self.colour_sums[[r, *others]].tolist()
            mine = [v / max(area_l[r], 1) for v in rows[0]]
            theirs = [[v / max(area_l[s], 1) for v in row] for s, row in zip(others, rows[1:])]
            picture = self.distances_from(mine, [t[:3] for t in theirs], self.lw)
            textures = [t[3] for t in theirs]
        else:  # as many pairs as that take numpy's path in ciede2000, here too
            sums = self.colour_sums
            theirs_a = sums[others] / np.maximum([area_l[s] for s in others], 1)[:, None]
            mine = (sums[r] / max(area_l[r], 1)).tolist()
            picture = self.distance(np.array(mine[:3])[None], theirs_a[:, :3], self.lw).tolist()
            textures = theirs_a[:, 3].tolist()
        own_texture = mine[3]
        was, now = self.printed[mix_l[r]], self.printed[new_mix]
        terms = []
        for s, seen, texture in zip(others, picture, textures):
            floor = self.floor + self.texture_factor * (texture_scale * min(own_texture, texture))
            before = max(seen - floor - was[mix_l[s]], 0.0)
            after = max(seen - floor - now[mix_l[s]], 0.0)
            terms.append(borders[s] * (after - before))
        # numpy adds eight terms or more pairwise, fewer one by one: the same sum either way.
        total = float(np.sum(terms)) if len(terms) >= 8 else sum(terms, 0.0)
        return self.weight * total


def mixes_present(cells: np.ndarray) -> np.ndarray:
    """The mixes painted in ``cells`` (:data:`NO_PAINT` and other negatives: none), ascending.

    What ``np.unique(cells[cells >= 0])`` gives, by counting: mix indices are
    small, and a count is twenty times faster than a unique over a grid.
    """
    flat = cells.ravel()
    return np.flatnonzero(np.bincount(flat[flat >= 0], minlength=1))


def thin_cells(cells: np.ndarray) -> np.ndarray:
    """Painted cells that lie in no 2×2 block of their own mix."""
    c = cells
    block = (c[:-1, :-1] == c[1:, :-1]) & (c[:-1, :-1] == c[:-1, 1:]) & (c[:-1, :-1] == c[1:, 1:])
    block &= c[:-1, :-1] >= 0
    kept = np.zeros(c.shape, bool)
    kept[:-1, :-1] |= block
    kept[1:, :-1] |= block
    kept[:-1, 1:] |= block
    kept[1:, 1:] |= block
    return (c >= 0) & ~kept


def remove_strands(cells: np.ndarray, passes: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Merge strands narrower than a line into their neighbours; exclude the rest.

    Returns
    -------
    cells, excluded
        The new grid (excluded cells are :data:`NO_PAINT`) and the bool mask
        of excluded cells.
    """
    out = cells.copy()
    for _ in range(passes):
        thin = thin_cells(out)
        if not thin.any():
            break
        solid = np.where(thin, NO_PAINT, out)
        present = mixes_present(solid)
        if present.size == 0:
            break
        # Only the thin cells change: count their solid 4-neighbours per mix
        # there (a grid-sized count per mix cost more than the rest of the step).
        rr, cc = np.nonzero(thin)
        pad = np.pad(solid, 1, constant_values=NO_PAINT)
        around = np.stack(
            [pad[rr, cc + 1], pad[rr + 2, cc + 1], pad[rr + 1, cc], pad[rr + 1, cc + 2]], axis=1
        )
        counts = (around[:, None, :] == present[None, :, None]).sum(axis=2)
        best = np.argmax(counts, axis=1)  # ties: the lowest mix index
        has = counts[np.arange(best.size), best] > 0
        if not has.any():
            break
        out[rr[has], cc[has]] = present[best[has]]
    excluded = thin_cells(out)
    out[excluded] = NO_PAINT
    return out, excluded


def fold_small_mixes(cells: np.ndarray, min_cells: int) -> tuple[np.ndarray, list[int]]:
    """Give the cells of every mix that paints fewer than ``min_cells`` in all to their nearest other mix.

    Every mix costs two switches per layer; one that paints almost nothing
    cannot even hold the switch-ahead into the next (its material would land
    in the next mix's area), so its few cells take the mix of the nearest
    cell of another mix (Euclidean, :func:`scipy.ndimage.distance_transform_edt`).

    Parameters
    ----------
    cells
        int ``(rows, cols)`` mix index per cell, :data:`NO_PAINT` for none.
    min_cells
        A mix with fewer cells than this is folded.

    Returns
    -------
    cells, folded
        The new grid and the mixes folded away.  With every mix below the
        bound (a tiny painting) the largest one stays.
    """
    painted = cells >= 0
    if not painted.any():
        return cells.copy(), []
    mixes, counts = np.unique(cells[painted], return_counts=True)
    small = mixes[counts < min_cells]
    if small.size == len(mixes):
        small = small[small != mixes[np.argmax(counts)]]
    if small.size == 0:
        return cells.copy(), []
    fold = np.isin(cells, small)
    ir, ic = ndimage.distance_transform_edt(
        fold | ~painted, return_distances=False, return_indices=True
    )
    out = cells.copy()
    out[fold] = cells[ir[fold], ic[fold]]
    return out, [int(m) for m in small]
