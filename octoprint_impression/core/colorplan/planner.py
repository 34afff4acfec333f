"""Image to ColorPlan: the first half of the paper's method.

Stages (each timed in ``stats["times_s"]``; cancel is checked between them):

1. **load**: :func:`core.image.io.load_image` (skipped for a LoadedImage).
2. **resample**: the grid of :func:`core.image.grid.grid_spec` (cell pitch =
   half the line width), area interpolation.
3. **superpixels**: SLIC in CIELAB, ``painted cells / image.superpixel_size_px``
   segments (the paper: 46,750 px → 2,028 superpixels).
4. **cluster**: the rendering intent sets what the superpixels aim at (their
   means, or with ``perceptual`` the means mapped into the gamut,
   :func:`~.image.mapping.fit_perceptual`); then k-means on those targets
   weighted by superpixel size (modes ``nearest`` and ``distinct``), or in
   mode ``auto`` (the default) ``k`` mixes chosen from the whole gamut
   (:func:`~.image.mapping.choose_mixes`).
5. **map**: every superpixel to its nearest chosen mix (in ``distinct``, each
   cluster's own mix); see :func:`assign_superpixels`.  Then speckle is
   smoothed away: colour error against border length (``image.border_cost``,
   :mod:`core.image.smooth`; in ``distinct`` superpixels move between clusters
   and each cluster keeps its mix).
6. **cleanup**: small regions merged, thin strands removed
   (:mod:`core.image.cleanup`).
7. **order**: the mix order with least summed ΔE00 (:mod:`core.image.color_order`).
8. **stats**: ``mean_delta_e00`` is the mean CIEDE2000 of every painted cell's
   resampled colour against its mix's colour.  The resampled image is rounded
   to 8-bit sRGB (what a PNG of it would hold); CIELAB and ΔE00 are computed
   once per distinct colour and per distinct (colour, mix) pair, which is
   exact for that image and several times cheaper than per cell.

Only mixes that some cell uses appear in ``plan.mixes``.  The same input and
settings give a byte-identical plan: SLIC seeds on a grid, k-means and the
smoothing's sweeps are seeded with ``image.seed`` and every tie is broken by
index.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import color
from ..config import Settings
from ..errors import NothingToPrint
from ..image.cleanup import (
    MIN_STROKE_LENGTH_MM,
    RenderError,
    fold_small_mixes,
    merge_small_regions,
    mixes_present,
    remove_strands,
)
from ..image.color_order import color_order
from ..image.dither import dither_assignment
from ..image.grid import GridSpec, grid_spec, resample
from ..image.io import LoadedImage, load_image
from ..image.mapping import distance
from ..image.segment import Superpixels, superpixels
from ..image.smooth import border_contrast, smooth_assignment, texture_level
from ..progress import Progress
from .model import NO_PAINT, ColorPlan, PlanMix
from .modes import (
    PERCEPTUAL_LIGHTNESS_WEIGHT,
    assign_superpixels,
    auto_candidates,
    intent_targets,
    palette_mode,
    plan_candidates,
    rendering_intent,
)

__all__ = [
    "PreparedPicture",
    "assign_superpixels",
    "auto_candidates",
    "intent_targets",
    "load_for_settings",
    "make_color_plan",
    "plan_candidates",
    "prepare_picture",
]

# Progress slices of the stages (fractions of the whole job).
_SLICES = {
    "load": (0.0, 0.1),
    "resample": (0.1, 0.15),
    "superpixels": (0.15, 0.5),
    "cluster": (0.5, 0.65),
    "map": (0.65, 0.7),
    "cleanup": (0.7, 0.9),
    "order": (0.9, 0.92),
    "stats": (0.92, 1.0),
}


class _Stages:
    """Times and progress slices of the pipeline's stages."""

    def __init__(self, progress: Progress) -> None:
        self.progress = progress
        self.times: dict[str, float] = {}
        self._name = ""
        self._t0 = 0.0

    def start(self, name: str) -> Progress:
        self.progress.check()
        self._name, self._t0 = name, time.perf_counter()
        return self.progress.sub(*_SLICES[name])

    def stop(self) -> None:
        self.times[self._name] = round(time.perf_counter() - self._t0, 4)
        self.progress.sub(*_SLICES[self._name]).report(1.0)


@dataclass(frozen=True)
class _Palettised:
    """The resampled image as 8-bit sRGB: each painted cell's colour index."""

    index: np.ndarray  # int64 (rows, cols): index into ``lab``, -1 off paint
    lab: np.ndarray  # float64 (n_colours, 3)

    def image_lab(self) -> np.ndarray:
        """float ``(rows, cols, 3)``: each cell's CIELAB, 0 off paint."""
        if len(self.lab) == 0:
            return np.zeros((*self.index.shape, 3))
        # One gather over the grid, then the unpainted cells cleared (three times
        # faster than gathering through a mask of the painted ones).
        out = self.lab[np.maximum(self.index, 0)]
        out[self.index < 0] = 0.0
        return out


def _palettise(rgb: np.ndarray, paint: np.ndarray) -> _Palettised:
    """Round to 8-bit sRGB and convert each distinct colour to CIELAB once.

    A photograph on a million cells has a few hundred thousand distinct 8-bit
    colours, so this and the ΔE00 statistic cost a fraction of a per-cell
    computation while being exact for the 8-bit image (rounding moves a
    colour by at most half a code value, well under 0.5 ΔE00).
    """
    q = np.rint(np.clip(rgb, 0, 1) * 255).astype(np.int32)
    codes = (q[..., 0] << 16) | (q[..., 1] << 8) | q[..., 2]
    uniq, inverse = np.unique(codes[paint], return_inverse=True)
    index = np.full(paint.shape, -1, np.int64)
    index[paint] = inverse.ravel()
    codes_u = np.stack([(uniq >> 16) & 255, (uniq >> 8) & 255, uniq & 255], axis=1)
    return _Palettised(index, color.srgb8_to_lab(codes_u))


def _mean_delta_e(image: _Palettised, cells: np.ndarray, mix_lab: np.ndarray) -> float:
    """Mean ΔE00 over painted cells, one ΔE00 per distinct (colour, mix) pair."""
    painted = cells >= 0
    if not painted.any():
        return 0.0
    n_mix = max(len(mix_lab), 1)
    pairs = image.index[painted] * n_mix + cells[painted]
    # Counted rather than sorted (np.unique): the same pairs and counts, in a
    # fifth of the time; the pairs span colours × mixes, a few million at most.
    counts = np.bincount(pairs, minlength=len(image.lab) * n_mix)
    uniq = np.flatnonzero(counts)
    counts = counts[uniq]
    d = color.delta_e00(image.lab[uniq // n_mix], mix_lab[uniq % n_mix])
    return float((d * counts).sum() / counts.sum())


def _merge_error(
    sp: Superpixels,
    targets: np.ndarray,
    mix_lab: np.ndarray,
    structure_weight: float,
    contrast: np.ndarray | None = None,
) -> RenderError:
    """Each superpixel's error in each mix in use: what the cleanup's merge weighs.

    The colours are the superpixels' targets (their means after the rendering
    intent: what the assignment aimed at), the error is
    :func:`~.image.mapping.distance` with lightness weighted as in the
    perceptual intent whatever the intent, because lightness is the
    structure a merge must not lose: measured with plain ΔE00 under the
    colorimetric intent, the merge took most of hubble_deep_field's stars
    (print lightness r 0.42 → 0.25; lightness-weighted: 0.46).  Superpixel
    targets rather than each cell's colour: before cleanup a region is made of
    whole superpixels and its lightness seen at 1 mm is their mean; and the
    perceptual map of every distinct cell colour would cost several SLIC
    passes (1.3 s against 0.2 s for SLIC on motorcycle_left at 100 mm).
    """
    err = distance(targets[:, None, :], mix_lab[None, :, :], PERCEPTUAL_LIGHTNESS_WEIGHT)
    w = sp.borders.tocoo()
    if contrast is None:  # the smoothing did not run
        contrast = border_contrast(w, targets, PERCEPTUAL_LIGHTNESS_WEIGHT)
    # The contrast a merge takes from the picture is weighed as the smoothing
    # weighs it, so a stroke the smoothing kept is not merged away after it.
    return RenderError(
        sp.labels,
        err,
        target_lab=targets,
        texture=texture_level(w, contrast),
        mix_lab=mix_lab,
        lightness_weight=PERCEPTUAL_LIGHTNESS_WEIGHT,
        structure_weight=structure_weight,
    )


def load_for_settings(
    image: str | os.PathLike[str] | LoadedImage, settings: Settings
) -> LoadedImage:
    """Load an image at the resolution a job with these settings needs.

    Large photos are decoded at no less than twice the print grid (see
    :func:`~.image.io.load_image`), so a 50 MP upload never exists in full
    in memory.  A :class:`LoadedImage` is returned unchanged.

    Raises
    ------
    ImageError
        For a file that is not a readable image or has too many pixels.
    """
    if isinstance(image, LoadedImage):
        return image

    def needed(size: tuple[int, int]) -> tuple[int, int]:
        spec = grid_spec(size, settings)
        return spec.cols, spec.rows

    return load_image(image, max_pixels=settings.image.max_pixels, min_size=needed)


@dataclass(frozen=True)
class PreparedPicture:
    """The picture on the print grid with its superpixels: what every plan of it shares.

    Nothing here depends on the palette, so one SLIC pass serves any number of
    palettes (the spool suggestion plans one picture for many sets of filaments).
    """

    image8: _Palettised
    spec: GridSpec
    sp: Superpixels
    source_size: tuple[int, int]

    def picture_lab(self) -> np.ndarray:
        """float ``(rows, cols, 3)``: the picture's CIELAB on the grid as the plans see
        it (its 8-bit colours), NaN where unpainted."""
        lab = self.image8.image_lab()
        lab[self.image8.index < 0] = np.nan
        return lab


def prepare_picture(
    image: str | os.PathLike[str] | LoadedImage,
    settings: Settings,
    progress: Progress = Progress(),
    times: dict[str, float] | None = None,
) -> PreparedPicture:
    """Load, resample and segment a picture (stages load, resample, superpixels).

    Raises
    ------
    ImageError, PlacementError, NothingToPrint, Cancelled
        As :func:`make_color_plan`.
    """
    stages = _Stages(progress)
    opts = settings.image
    stages.start("load")
    img = load_for_settings(image, settings)
    stages.stop()
    if not img.paint.any():
        raise NothingToPrint("the image is fully transparent: there is nothing to print")

    stages.start("resample")
    spec = grid_spec(img.source_size, settings)
    rgb, paint = resample(img, spec)
    if not paint.any():
        raise NothingToPrint(
            "no part of the image is at least half opaque at this size: nothing to print"
        )
    image8 = _palettise(rgb, paint)
    lab = image8.image_lab()
    del rgb
    stages.stop()

    stages.start("superpixels")
    sp = superpixels(
        lab,
        paint,
        size_px=opts.superpixel_size_px,
        compactness=opts.compactness,
        edge_contrast=opts.edge_contrast,
    )
    stages.stop()
    if times is not None:
        times.update(stages.times)
    return PreparedPicture(image8, spec, sp, tuple(img.source_size))  # type: ignore[arg-type]


@dataclass(frozen=True)
class _Assigned:
    """The cluster stage's result: every superpixel's mix among the candidates."""

    candidates: tuple[PlanMix, ...]
    candidates_lab: np.ndarray  # float64 (n_candidates, 3)
    targets: np.ndarray  # float64 (superpixels, 3): what each superpixel aimed at
    sp_mix: np.ndarray  # candidate index per superpixel
    dithered: bool
    clusters: int
    extra: dict[str, Any]  # figures for the plan's stats
    #: The targets' contrast across the superpixels' borders (lightness weighted),
    #: if the smoothing computed it: the merge weighs the same.
    contrast: np.ndarray | None = None


def _cluster_centres(
    sizes: np.ndarray, targets: np.ndarray, cluster: np.ndarray, n: int
) -> np.ndarray:
    """``(n, 3)``: each cluster's mean target, weighted by the superpixels' sizes.

    The colour the palette mode "distinct" judges a cluster by: its mix is
    deliberately not the nearest one, so the mix's own colour would not do.
    """
    w = sizes.astype(float)
    sums = np.zeros((n, 3))
    np.add.at(sums, cluster, targets * w[:, None])
    return sums / np.maximum(np.bincount(cluster, w, n), 1e-9)[:, None]


def _smooth(
    sp: Superpixels,
    targets: np.ndarray,
    candidates_lab: np.ndarray,
    sp_mix: np.ndarray,
    settings: Settings,
    contrast: np.ndarray,
) -> tuple[np.ndarray, int]:
    """Smooth the superpixels' mixes (:mod:`core.image.smooth`); also how many changed.

    Speckle along gradients costs the printer a stop per speck and the eye
    nothing: colour error is traded for border length.
    """
    opts = settings.image
    chosen = np.unique(sp_mix)
    current = np.searchsorted(chosen, sp_mix)
    if palette_mode(opts.palette_mode).one_mix_per_cluster:
        # One mix per cluster, deliberately not the nearest: superpixels
        # move between clusters, judged by the clusters' own centres (the
        # weighted mean of their targets), and keep their cluster's mix.
        centres = _cluster_centres(sp.sizes, targets, current, len(chosen))
    else:
        centres = candidates_lab[chosen]
    # Lightness weighted in either intent (as the look-alike merge is):
    # plain ΔE00 let the smoothing take the Hubble field's stars under the
    # colorimetric intent (print lightness r 0.47 -> 0.17; weighted 0.84).
    smoothed = smooth_assignment(
        sp.labels,
        sp.sizes,
        targets,
        centres,
        current,
        opts.border_cost,
        lightness_weight=PERCEPTUAL_LIGHTNESS_WEIGHT,
        structure_weight=rendering_intent(opts.intent).structure_weight,
        seed=opts.seed,
        borders=sp.borders,
        contrast=contrast,
    )
    return chosen[smoothed], int((smoothed != current).sum())


def _assign(sp: Superpixels, settings: Settings, progress: Progress) -> _Assigned:
    """Stage cluster: the palette mode's choice, then dithering or smoothing."""
    opts = settings.image
    mode = palette_mode(opts.palette_mode)
    candidates = mode.candidates(settings)
    cand_lab = np.array([m.lab for m in candidates]).reshape(-1, 3)
    targets, pmap = intent_targets(sp, cand_lab, opts.intent)
    sp_mix, extra = assign_superpixels(sp, targets, cand_lab, settings, progress)
    dither = opts.dither and not mode.one_mix_per_cluster
    if dither:
        chosen = np.unique(sp_mix)
        lw = PERCEPTUAL_LIGHTNESS_WEIGHT
        sp_mix = chosen[
            dither_assignment(sp.labels, sp.sizes, targets, cand_lab[chosen], lightness_weight=lw)
        ]
    contrast = None
    if not dither and opts.border_cost > 0:
        contrast = border_contrast(sp.borders, targets, PERCEPTUAL_LIGHTNESS_WEIGHT)
        sp_mix, extra["superpixels_smoothed"] = _smooth(
            sp, targets, cand_lab, sp_mix, settings, contrast
        )
    clusters = extra.pop("clusters")
    extra.update(mode.figures(candidates, sp_mix))
    if pmap is not None:
        extra["lightness_range"] = [round(v, 2) for v in pmap.lightness_in]
        extra["lightness_range_mapped"] = [round(v, 2) for v in pmap.lightness_out]
    return _Assigned(candidates, cand_lab, targets, sp_mix, dither, clusters, extra, contrast)


def _cleanup(
    cells: np.ndarray,
    sp: Superpixels,
    spec: GridSpec,
    assigned: _Assigned,
    settings: Settings,
    progress: Progress,
) -> tuple[np.ndarray, int, np.ndarray, int]:
    """Stage cleanup: small regions merged, thin strands removed, tiny mixes folded.

    Returns
    -------
    cells, merged, excluded, min_cells
        Candidate index per cell, regions merged, the strands' mask and the
        smallest region kept, in cells.  Folded mixes go into ``assigned.extra``.
    """
    opts = settings.image
    pitch2 = spec.cell_pitch_mm**2
    min_cells = math.ceil(opts.min_area_mm2 / pitch2 - 1e-9)
    merge_cells = math.ceil(opts.merge_area_mm2 / pitch2 - 1e-9)
    # With the cleanup off (image.min_area_mm2 0) every stroke stays too.
    min_stroke_cells = (
        math.ceil(MIN_STROKE_LENGTH_MM / spec.cell_pitch_mm - 1e-9) if min_cells > 1 else 0
    )
    # Cleanup numbers the mixes in use 0..m-1: the columns of the error table.
    in_use = mixes_present(cells)
    cells = np.where(cells >= 0, np.searchsorted(in_use, cells), NO_PAINT)
    rule: dict[str, Any] = {}
    # Not when dithering: the merge would judge the alternation as noise.
    if merge_cells > min_cells and in_use.size > 1 and not assigned.dithered:
        mix_lab = assigned.candidates_lab[in_use]
        if palette_mode(opts.palette_mode).one_mix_per_cluster:
            # "distinct" gives each cluster a different mix, deliberately not
            # the nearest: judged by the mixes' colours the merge would undo
            # that, so it judges by the clusters' centres, as the smoothing
            # does.  Without the merge the strokes that the perceptual intent
            # keeps left a speckle: motorcycle_left at the default size 3,929
            # paths and 15.3 % travel (contour), merged 1,795 and 11.1 %.
            in_cluster = np.searchsorted(in_use, assigned.sp_mix)
            # Every superpixel paints a cell, so every mix given is in use.
            assert np.array_equal(in_use[in_cluster], assigned.sp_mix)
            mix_lab = _cluster_centres(sp.sizes, assigned.targets, in_cluster, in_use.size)
        rule = {
            "render_error": _merge_error(
                sp,
                assigned.targets,
                mix_lab,
                rendering_intent(opts.intent).structure_weight,
                assigned.contrast,
            ),
            "merge_cells": merge_cells,
            "max_mean_error": opts.merge_max_error,
            # A thin stroke shorter than this costs more travel than it shows.
            "min_stroke_cells": min_stroke_cells,
        }
    cells, merged = merge_small_regions(cells, min_cells, progress.sub(0, 0.6), **rule)
    cells, excluded = remove_strands(cells)
    # Losing a thin tail can leave a region below the minimum: merge once more
    # (this creates no new strands: a merged region is made of 2×2 blocks).
    cells, merged_again = merge_small_regions(cells, min_cells, progress.sub(0.8, 1.0), **rule)
    merged += merged_again
    # A mix must at least hold the switch-ahead into the next one: the points
    # commanded ahead, as painted area (a contour point is one cell long and a
    # line, two cells, wide).
    sa = settings.switch_ahead
    # With the cleanup off (image.min_area_mm2 0) every speck stays, so do these.
    hold_cells = (sa.points_single + sa.points_mixed) * 2 if min_cells > 1 else 0
    cells, folded = fold_small_mixes(cells, hold_cells)
    if folded:
        assigned.extra["mixes_folded"] = [assigned.candidates[int(in_use[m])].name for m in folded]
    cells = np.where(cells >= 0, in_use[np.maximum(cells, 0)], NO_PAINT)
    return cells, merged, excluded, min_cells


def _in_print_order(
    cells: np.ndarray, candidates: tuple[PlanMix, ...]
) -> tuple[np.ndarray, tuple[PlanMix, ...], np.ndarray, np.ndarray]:
    """Stage order: only the mixes in use, numbered 0..m-1, and their print order.

    Returns
    -------
    cells, mixes, mixes_lab, order
        Mix index per cell (int16), the mixes in use, their CIELAB and order.
    """
    used = mixes_present(cells)
    remap = np.full(len(candidates), NO_PAINT, np.int64)
    remap[used] = np.arange(used.size)
    cells = np.where(cells >= 0, remap[np.maximum(cells, 0)], NO_PAINT).astype(np.int16)
    mixes = tuple(candidates[int(u)] for u in used)
    mixes_lab = np.array([m.lab for m in mixes]).reshape(-1, 3)
    return cells, mixes, mixes_lab, color_order(mixes_lab)


def _picture_figures(prepared: PreparedPicture, settings: Settings) -> dict[str, Any]:
    """The plan's first figures: its grid, size and superpixels, the mode and intent."""
    spec, opts = prepared.spec, settings.image
    return {
        "grid": [spec.rows, spec.cols],
        "width_mm": round(spec.width_mm, 4),
        "height_mm": round(spec.height_mm, 4),
        "cell_pitch_mm": spec.cell_pitch_mm,
        "source_size": list(prepared.source_size),
        "palette_mode": opts.palette_mode,
        "intent": opts.intent,
        "superpixels": prepared.sp.count,
    }


def make_color_plan(
    image: str | os.PathLike[str] | LoadedImage | PreparedPicture,
    settings: Settings,
    progress: Progress = Progress(),
) -> ColorPlan:
    """Turn an image into a ColorPlan (cells, mixes, print order, stats).

    Parameters
    ----------
    image
        A file name (loaded with ``settings.image.max_pixels``), a LoadedImage, or
        a :class:`PreparedPicture` made with the same grid and superpixel settings.
    settings
        Palette, image, placement, print (line width) and machine (bed) settings.
    progress
        Progress slice and cancel check.

    Returns
    -------
    ColorPlan

    Raises
    ------
    ImageError
        For an unreadable image.
    PlacementError
        For a painting that does not fit the bed or is too small or too large.
    ConfigError
        For ``distinct`` with more clusters than mixes.
    NothingToPrint
        When no cell is at least half opaque.
    Cancelled
        When ``progress.is_cancelled()`` turned true.
    """
    times: dict[str, float] = {}
    if isinstance(image, PreparedPicture):
        prepared = image
    else:
        prepared = prepare_picture(image, settings, progress, times)
    image8, spec, sp = prepared.image8, prepared.spec, prepared.sp
    stages = _Stages(progress)

    assigned = _assign(sp, settings, stages.start("cluster"))
    stages.stop()
    stages.start("map")
    sp_mix = assigned.sp_mix
    cells = np.where(sp.labels >= 0, sp_mix[np.maximum(sp.labels, 0)], NO_PAINT).astype(np.int64)
    stages.stop()

    sub = stages.start("cleanup")
    cells, merged, excluded, min_cells = _cleanup(cells, sp, spec, assigned, settings, sub)
    stages.stop()

    stages.start("order")
    cells, mixes, mixes_lab, order = _in_print_order(cells, assigned.candidates)
    stages.stop()
    if not mixes:
        raise NothingToPrint("every painted area was narrower than one line: nothing to print")

    stages.start("stats")
    counts = np.bincount(cells[cells >= 0].astype(np.int64), minlength=len(mixes))
    # Against the picture itself, whatever the intent aimed at.
    mean_de = _mean_delta_e(image8, cells, mixes_lab)
    stages.stop()

    pitch2 = spec.cell_pitch_mm**2
    stats: dict[str, Any] = {
        **_picture_figures(prepared, settings),
        "clusters": assigned.clusters,
        "regions_merged": int(merged),
        "min_area_cells": int(min_cells),
        "cells_excluded": int(excluded.sum()),
        "mixes": [m.name for m in mixes],
        "order": [mixes[i].name for i in order],
        "area_mm2": {m.name: round(float(c) * pitch2, 4) for m, c in zip(mixes, counts)},
        "mean_delta_e00": round(mean_de, 4),
        **assigned.extra,
        "times_s": {**times, **stages.times},
    }
    return ColorPlan(
        cells=cells,
        excluded=excluded,
        mixes=mixes,
        order=order,
        cell_pitch_mm=spec.cell_pitch_mm,
        width_mm=spec.width_mm,
        height_mm=spec.height_mm,
        stats=stats,
    )
