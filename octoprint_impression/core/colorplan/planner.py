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

import io
import math
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from PIL import Image

from .. import color
from ..config import Settings
from ..errors import NothingToPrint
from ..image.cleanup import (
    MIN_STROKE_LENGTH_MM,
    RenderError,
    fold_small_mixes,
    merge_small_regions,
    remove_strands,
)
from ..image.color_order import color_order
from ..image.dither import dither_assignment
from ..image.grid import GridSpec, grid_spec, resample
from ..image.io import LoadedImage, load_image
from ..image.mapping import (
    AUTO_BUDGET,
    PerceptualMap,
    choose_mixes,
    distance,
    fit_perceptual,
    map_distinct,
    map_nearest,
)
from ..image.quantize import weighted_kmeans
from ..image.segment import Superpixels, superpixels
from ..image.smooth import STRUCTURE_WEIGHT, border_matrix, smooth_assignment, texture_level
from ..image.structure import keep_local_contrast
from ..palette import gamut_mixes, palette_colors, plan_mixes
from ..progress import Progress
from .model import NO_PAINT, ColorPlan, PlanMix

__all__ = [
    "PreparedPicture",
    "assign_superpixels",
    "auto_candidates",
    "intent_targets",
    "load_for_settings",
    "make_color_plan",
    "plan_candidates",
    "plan_preview_rgba",
    "plan_to_png",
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


def auto_candidates(settings: Settings) -> tuple[PlanMix, ...]:
    """The mixes palette mode ``auto`` chooses from.

    The whole gamut on a grid of ``image.auto_step`` (:func:`palette.gamut_mixes`,
    which reuses the palette's mixes of the same ratios) plus the palette's
    other mixes (e.g. off-grid ratios or measured colours).
    """
    palette = settings.palette
    grid = list(gamut_mixes(palette, settings.image.auto_step))
    keys = {tuple(round(r, 6) for r in m.normalised()) for m in grid}
    extra = [m for m in palette.mixes if tuple(round(r, 6) for r in m.normalised()) not in keys]
    return plan_mixes(palette, (*grid, *extra))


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
        out = np.zeros((*self.index.shape, 3))
        painted = self.index >= 0
        out[painted] = self.lab[self.index[painted]]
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
    rgb_u = np.stack([(uniq >> 16) & 255, (uniq >> 8) & 255, uniq & 255], axis=1) / 255.0
    return _Palettised(index, color.srgb_to_lab(rgb_u))


def _mean_delta_e(image: _Palettised, cells: np.ndarray, mix_lab: np.ndarray) -> float:
    """Mean ΔE00 over painted cells, one ΔE00 per distinct (colour, mix) pair."""
    painted = cells >= 0
    if not painted.any():
        return 0.0
    n_mix = max(len(mix_lab), 1)
    pairs = image.index[painted] * n_mix + cells[painted]
    uniq, counts = np.unique(pairs, return_counts=True)
    d = color.delta_e00(image.lab[uniq // n_mix], mix_lab[uniq % n_mix])
    return float((d * counts).sum() / counts.sum())


def _merge_error(
    sp: Superpixels, targets: np.ndarray, mix_lab: np.ndarray, structure_weight: float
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
    w = border_matrix(sp.labels, sp.count).tocoo()
    picture = distance(targets[w.row], targets[w.col], PERCEPTUAL_LIGHTNESS_WEIGHT)
    # The contrast a merge takes from the picture is weighed as the smoothing
    # weighs it, so a stroke the smoothing kept is not merged away after it.
    return RenderError(
        sp.labels,
        err,
        target_lab=targets,
        texture=texture_level(w, picture),
        mix_lab=mix_lab,
        lightness_weight=PERCEPTUAL_LIGHTNESS_WEIGHT,
        structure_weight=structure_weight,
    )


def _structure_weight(intent: str) -> float:
    """How much the smoothing and the look-alike merge weigh the contrast a change takes.

    The perceptual intent keeps the picture's structure (strokes, stars, vessels
    that stand out from their surround); the colorimetric intent aims at the
    least colour error, so there the contrast counts for nothing extra.
    """
    return STRUCTURE_WEIGHT if intent == "perceptual" else 0.0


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


def plan_candidates(settings: Settings) -> tuple[PlanMix, ...]:
    """The mixes a plan may use: the gamut for ``auto``, else the palette's mixes."""
    if settings.image.palette_mode == "auto":
        return auto_candidates(settings)
    return palette_colors(settings.palette)


#: Extra weight of ΔL* in the perceptual intent's choice and assignment of mixes
#: (:func:`~.image.mapping.distance`); chosen from ``benchmarks/bench_plan.py``.
PERCEPTUAL_LIGHTNESS_WEIGHT = 2.5


def intent_targets(
    sp: Superpixels, candidates_lab: np.ndarray, intent: str
) -> tuple[np.ndarray, PerceptualMap | None]:
    """The colours the superpixels aim at under a rendering intent.

    ``colorimetric``: their means as they are; ``perceptual``: mapped into the
    gamut of ``candidates_lab`` (:func:`~.image.mapping.fit_perceptual`), each
    superpixel's lightness contrast to its neighbours kept where the map
    compressed it (:func:`~.image.structure.keep_local_contrast`).
    """
    if intent != "perceptual" or sp.count == 0:
        return sp.mean_lab, None
    pmap = fit_perceptual(sp.mean_lab, sp.sizes, candidates_lab)
    # The tones are compressed globally; a stroke keeps its contrast to its surround.
    gamut_l = (float(candidates_lab[:, 0].min()), float(candidates_lab[:, 0].max()))
    return keep_local_contrast(sp.labels, sp.mean_lab, pmap(sp.mean_lab), gamut_l), pmap


def assign_superpixels(
    sp: Superpixels,
    targets: np.ndarray,
    candidates_lab: np.ndarray,
    settings: Settings,
    progress: Progress = Progress(),
    budget: int = AUTO_BUDGET,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Choose the mixes, then give every superpixel its nearest chosen mix.

    ``auto`` chooses ``k`` candidates (:func:`~.image.mapping.choose_mixes`);
    ``nearest`` runs k-means on the targets and maps each cluster centre onto
    its nearest mix.  Either way the chosen mixes play the role of cluster
    centres: each superpixel then takes the chosen mix nearest to its own
    target (ΔE00), so a cluster whose mean lies between two mixes no longer
    drags all its superpixels onto one of them.  ``distinct`` keeps one mix
    per cluster (all different, :func:`~.image.mapping.map_distinct`): that
    is what the mode is for.

    Returns
    -------
    sp_mix, extra
        Candidate index per superpixel, and figures for the plan's stats.
    """
    opts = settings.image
    extra: dict[str, Any] = {}
    lw = PERCEPTUAL_LIGHTNESS_WEIGHT if opts.intent == "perceptual" else 0.0
    if opts.palette_mode == "auto":
        chosen, cost = choose_mixes(
            targets,
            sp.sizes,
            candidates_lab,
            opts.k,
            progress.sub(0, 0.9),
            budget=budget,
            lightness_weight=lw,
        )
        extra["clusters"] = int(chosen.size)
        # The search's own objective: weighted mean ΔE00 of the binned superpixel targets.
        extra["auto_search_delta_e00"] = round(cost, 4)
    else:
        clusters = weighted_kmeans(
            targets, sp.sizes, opts.k, seed=opts.seed, progress=progress.sub(0, 0.8)
        )
        extra["clusters"] = int(clusters.centers.shape[0])
        if opts.palette_mode == "distinct":
            # One different mix per cluster is this mode's promise; reassigning
            # superpixels to their nearest chosen mix would undo it.
            progress.report(1.0)
            return map_distinct(clusters.centers, candidates_lab)[clusters.labels], extra
        chosen = np.unique(map_nearest(clusters.centers, candidates_lab, lw))
    progress.check()
    sp_mix = chosen[map_nearest(targets, candidates_lab[chosen], lw)]
    progress.report(1.0)
    return sp_mix, extra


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
    opts = settings.image
    times: dict[str, float] = {}
    if isinstance(image, PreparedPicture):
        prepared = image
    else:
        prepared = prepare_picture(image, settings, progress, times)
    image8, spec, sp = prepared.image8, prepared.spec, prepared.sp
    stages = _Stages(progress)

    sub = stages.start("cluster")
    candidates = plan_candidates(settings)
    cand_lab = np.array([m.lab for m in candidates]).reshape(-1, 3)
    targets, pmap = intent_targets(sp, cand_lab, opts.intent)
    sp_mix, extra = assign_superpixels(sp, targets, cand_lab, settings, sub)
    dither = opts.dither and opts.palette_mode != "distinct"
    if dither:
        chosen = np.unique(sp_mix)
        lw = PERCEPTUAL_LIGHTNESS_WEIGHT
        sp_mix = chosen[
            dither_assignment(sp.labels, sp.sizes, targets, cand_lab[chosen], lightness_weight=lw)
        ]
    elif opts.border_cost > 0:
        # Speckle along gradients costs the printer a stop per speck and the
        # eye nothing: trade colour error for border length (core.image.smooth).
        chosen = np.unique(sp_mix)
        current = np.searchsorted(chosen, sp_mix)
        if opts.palette_mode == "distinct":
            # One mix per cluster, deliberately not the nearest: superpixels
            # move between clusters, judged by the clusters' own centres (the
            # weighted mean of their targets), and keep their cluster's mix.
            w = sp.sizes.astype(float)
            sums = np.zeros((len(chosen), 3))
            np.add.at(sums, current, targets * w[:, None])
            centres = sums / np.maximum(np.bincount(current, w, len(chosen)), 1e-9)[:, None]
        else:
            centres = cand_lab[chosen]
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
            structure_weight=_structure_weight(opts.intent),
            seed=opts.seed,
        )
        extra["superpixels_smoothed"] = int((smoothed != current).sum())
        sp_mix = chosen[smoothed]
    n_clusters = extra.pop("clusters")
    if opts.palette_mode == "auto":
        extra["auto_candidates"] = len(candidates)
        # The chosen set; cleanup may still drop one that only covered specks.
        extra["auto_chosen"] = [candidates[int(i)].name for i in np.unique(sp_mix)]
    if pmap is not None:
        extra["lightness_range"] = [round(v, 2) for v in pmap.lightness_in]
        extra["lightness_range_mapped"] = [round(v, 2) for v in pmap.lightness_out]
    stages.stop()
    stages.start("map")
    cells = np.where(sp.labels >= 0, sp_mix[np.maximum(sp.labels, 0)], NO_PAINT).astype(np.int64)
    stages.stop()

    sub = stages.start("cleanup")
    pitch2 = spec.cell_pitch_mm**2
    min_cells = math.ceil(opts.min_area_mm2 / pitch2 - 1e-9)
    merge_cells = math.ceil(opts.merge_area_mm2 / pitch2 - 1e-9)
    # With the cleanup off (image.min_area_mm2 0) every stroke stays too.
    min_stroke_cells = (
        math.ceil(MIN_STROKE_LENGTH_MM / spec.cell_pitch_mm - 1e-9) if min_cells > 1 else 0
    )
    # Cleanup numbers the mixes in use 0..m-1: the columns of the error table.
    in_use = np.unique(cells[cells >= 0])
    cells = np.where(cells >= 0, np.searchsorted(in_use, cells), NO_PAINT)
    rule: dict[str, Any] = {}
    # Not in "distinct": its mixes are not the nearest ones on purpose, so a
    # merge judged by colour error would undo the mode's one mix per cluster.
    # Nor when dithering: the merge would judge the alternation as noise.
    if (
        merge_cells > min_cells
        and in_use.size > 1
        and opts.palette_mode != "distinct"
        and not dither
    ):
        rule = {
            "render_error": _merge_error(
                sp, targets, cand_lab[in_use], _structure_weight(opts.intent)
            ),
            "merge_cells": merge_cells,
            "max_mean_error": opts.merge_max_error,
            # A thin stroke shorter than this costs more travel than it shows.
            "min_stroke_cells": min_stroke_cells,
        }
    cells, merged = merge_small_regions(cells, min_cells, sub.sub(0, 0.6), **rule)
    cells, excluded = remove_strands(cells)
    # Losing a thin tail can leave a region below the minimum: merge once more
    # (this creates no new strands: a merged region is made of 2×2 blocks).
    cells, merged_again = merge_small_regions(cells, min_cells, sub.sub(0.8, 1.0), **rule)
    merged += merged_again
    # A mix must at least hold the switch-ahead into the next one: the points
    # commanded ahead, as painted area (a contour point is one cell long and a
    # line, two cells, wide).
    sa = settings.switch_ahead
    # With the cleanup off (image.min_area_mm2 0) every speck stays, so do these.
    hold_cells = (sa.points_single + sa.points_mixed) * 2 if min_cells > 1 else 0
    cells, folded = fold_small_mixes(cells, hold_cells)
    if folded:
        extra["mixes_folded"] = [candidates[int(in_use[m])].name for m in folded]
    cells = np.where(cells >= 0, in_use[np.maximum(cells, 0)], NO_PAINT)
    stages.stop()

    stages.start("order")
    used = np.unique(cells[cells >= 0])
    remap = np.full(len(candidates), NO_PAINT, np.int64)
    remap[used] = np.arange(used.size)
    cells = np.where(cells >= 0, remap[np.maximum(cells, 0)], NO_PAINT).astype(np.int16)
    mixes = tuple(candidates[int(u)] for u in used)
    mixes_lab = np.array([m.lab for m in mixes]).reshape(-1, 3)
    order = color_order(mixes_lab)
    stages.stop()
    if not mixes:
        raise NothingToPrint("every painted area was narrower than one line: nothing to print")

    stages.start("stats")
    counts = np.bincount(cells[cells >= 0].astype(np.int64), minlength=len(mixes))
    # Against the picture itself, whatever the intent aimed at.
    mean_de = _mean_delta_e(image8, cells, mixes_lab)
    stages.stop()

    stats: dict[str, Any] = {
        "grid": [spec.rows, spec.cols],
        "width_mm": round(spec.width_mm, 4),
        "height_mm": round(spec.height_mm, 4),
        "cell_pitch_mm": spec.cell_pitch_mm,
        "source_size": list(prepared.source_size),
        "palette_mode": opts.palette_mode,
        "intent": opts.intent,
        "superpixels": sp.count,
        "clusters": n_clusters,
        "regions_merged": int(merged),
        "min_area_cells": int(min_cells),
        "cells_excluded": int(excluded.sum()),
        "mixes": [m.name for m in mixes],
        "order": [mixes[i].name for i in order],
        "area_mm2": {m.name: round(float(c) * pitch2, 4) for m, c in zip(mixes, counts)},
        "mean_delta_e00": round(mean_de, 4),
        **extra,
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


def plan_preview_rgba(plan: ColorPlan) -> np.ndarray:
    """uint8 ``(rows, cols, 4)``: mix colours; no paint transparent; excluded black."""
    rows, cols = plan.grid
    out = np.zeros((rows, cols, 4), np.uint8)
    palette = np.array(
        [[int(m.rgb_hex[i : i + 2], 16) for i in (1, 3, 5)] + [255] for m in plan.mixes],
        np.uint8,
    ).reshape(-1, 4)
    painted = plan.cells >= 0
    out[painted] = palette[plan.cells[painted]]
    out[plan.excluded] = (0, 0, 0, 255)
    return out


def plan_to_png(plan: ColorPlan) -> bytes:
    """The plan as an RGBA PNG, one pixel per cell.

    Painted cells have their mix's colour, no-paint cells are transparent and
    excluded cells (strands too thin to print) are opaque black, so that what
    was dropped shows.
    """
    buf = io.BytesIO()
    Image.fromarray(plan_preview_rgba(plan), "RGBA").save(buf, format="PNG")
    return buf.getvalue()
