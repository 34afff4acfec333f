"""Palette modes and rendering intents: what a plan chooses from and aims at.

Each mode and each intent is one entry of a table, in the style of
colour-science's method registries (``colour.difference.DELTA_E_METHODS``
with ``delta_E(..., method=)``): the planner looks the entry up once and
reads its fields, so adding a mode is adding an entry, not another ``if``
in every stage.

Palette modes (``image.palette_mode``):

``auto``
    ``k`` mixes chosen from the whole mixing gamut and the palette's own
    mixes (:func:`~..image.mapping.choose_mixes`); each superpixel then takes
    the chosen mix nearest to its target.
``nearest``
    k-means on the superpixels' targets, each cluster centre mapped onto its
    nearest palette mix; each superpixel then takes the chosen mix nearest to
    its target.
``distinct``
    k-means, one *different* palette mix per cluster
    (:func:`~..image.mapping.map_distinct`).  The mixes are deliberately not
    the nearest ones, so every later stage that judges by colour error
    (dithering, the smoothing's targets, the look-alike merge) keeps to the
    clusters instead.

Rendering intents (``image.intent``): ``colorimetric`` aims at the
superpixels' means (least ΔE00); ``perceptual`` first maps them into the
gamut (:func:`~..image.mapping.fit_perceptual`) and weighs lightness and the
picture's contrast more.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import GAMUT_PALETTE_MODES, ImageParams, Settings
from ..errors import ConfigError
from ..image.mapping import (
    AUTO_BUDGET,
    PerceptualMap,
    choose_mixes,
    fit_perceptual,
    map_distinct,
    map_nearest,
)
from ..image.quantize import Clusters, weighted_kmeans
from ..image.segment import Superpixels
from ..image.smooth import STRUCTURE_WEIGHT
from ..image.structure import keep_local_contrast
from ..palette import gamut_mixes, palette_colors, plan_mixes
from ..progress import Progress
from .model import PlanMix

__all__ = [
    "INTENT_METHODS",
    "PALETTE_MODE_METHODS",
    "PERCEPTUAL_LIGHTNESS_WEIGHT",
    "PaletteMode",
    "RenderingIntent",
    "assign_superpixels",
    "auto_candidates",
    "intent_targets",
    "palette_mode",
    "plan_candidates",
    "rendering_intent",
]

#: Extra weight of ΔL* in the perceptual intent's choice and assignment of mixes
#: (:func:`~..image.mapping.distance`); chosen from ``benchmarks/bench_plan.py``.
PERCEPTUAL_LIGHTNESS_WEIGHT = 2.5


@dataclass(frozen=True)
class RenderingIntent:
    """What a rendering intent changes in a plan."""

    #: Extra weight of ΔL* when mixes are chosen and assigned (0: plain ΔE00).
    lightness_weight: float
    #: How much the smoothing and the look-alike merge weigh the contrast a change
    #: takes from the picture (0: nothing beyond the colour error).
    structure_weight: float
    #: Whether the superpixels' means are first mapped into the printable gamut.
    fits_gamut: bool


#: The rendering intents by name.  The perceptual intent keeps the picture's
#: structure (strokes, stars, vessels that stand out from their surround); the
#: colorimetric intent aims at the least colour error, so there the contrast
#: counts for nothing extra.
INTENT_METHODS: dict[str, RenderingIntent] = {
    "perceptual": RenderingIntent(PERCEPTUAL_LIGHTNESS_WEIGHT, STRUCTURE_WEIGHT, fits_gamut=True),
    "colorimetric": RenderingIntent(0.0, 0.0, fits_gamut=False),
}

#: A mode's choice: (superpixels, targets, candidates' CIELAB, image settings,
#: progress, search budget, lightness weight) -> (candidate index per superpixel,
#: figures for the plan's stats, with at least ``clusters``).
Choice = Callable[
    [Superpixels, np.ndarray, np.ndarray, ImageParams, Progress, int, float],
    tuple[np.ndarray, dict[str, Any]],
]


def _no_figures(candidates: Sequence[PlanMix], sp_mix: np.ndarray) -> dict[str, Any]:
    return {}


@dataclass(frozen=True)
class PaletteMode:
    """What a palette mode changes in a plan."""

    #: The mixes a plan may use.
    candidates: Callable[[Settings], tuple[PlanMix, ...]]
    #: How superpixels get their mixes (see :data:`Choice`).
    choose: Choice
    #: One mix per cluster, deliberately not the nearest: no dithering, the
    #: smoothing judges by the clusters' centres and no look-alike merge.
    one_mix_per_cluster: bool = False
    #: Figures of the choice for the plan's stats (candidates, superpixels' mixes).
    figures: Callable[[Sequence[PlanMix], np.ndarray], dict[str, Any]] = _no_figures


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


def _palette_candidates(settings: Settings) -> tuple[PlanMix, ...]:
    return palette_colors(settings.palette)


def _nearest_chosen(
    chosen: np.ndarray,
    targets: np.ndarray,
    candidates_lab: np.ndarray,
    progress: Progress,
    lightness_weight: float,
) -> np.ndarray:
    """Each superpixel's nearest mix among the chosen ones (candidate indices).

    The chosen mixes play the role of cluster centres: a cluster whose mean
    lies between two mixes no longer drags all its superpixels onto one of them.
    """
    progress.check()
    sp_mix = chosen[map_nearest(targets, candidates_lab[chosen], lightness_weight)]
    progress.report(1.0)
    return sp_mix


def _choose_auto(
    sp: Superpixels,
    targets: np.ndarray,
    candidates_lab: np.ndarray,
    opts: ImageParams,
    progress: Progress,
    budget: int,
    lightness_weight: float,
) -> tuple[np.ndarray, dict[str, Any]]:
    chosen, cost = choose_mixes(
        targets,
        sp.sizes,
        candidates_lab,
        opts.k,
        progress.sub(0, 0.9),
        budget=budget,
        lightness_weight=lightness_weight,
    )
    extra = {
        "clusters": int(chosen.size),
        # The search's own objective: weighted mean ΔE00 of the binned superpixel targets.
        "auto_search_delta_e00": round(cost, 4),
    }
    return _nearest_chosen(chosen, targets, candidates_lab, progress, lightness_weight), extra


def _clusters(
    sp: Superpixels, targets: np.ndarray, opts: ImageParams, progress: Progress
) -> Clusters:
    # k-means on the superpixels' targets, weighted by their sizes: the first 80 % of
    # the choice's progress in the palette modes (nearest, distinct).
    return weighted_kmeans(targets, sp.sizes, opts.k, seed=opts.seed, progress=progress.sub(0, 0.8))


def _choose_nearest(
    sp: Superpixels,
    targets: np.ndarray,
    candidates_lab: np.ndarray,
    opts: ImageParams,
    progress: Progress,
    budget: int,
    lightness_weight: float,
) -> tuple[np.ndarray, dict[str, Any]]:
    clusters = _clusters(sp, targets, opts, progress)
    chosen = np.unique(map_nearest(clusters.centers, candidates_lab, lightness_weight))
    sp_mix = _nearest_chosen(chosen, targets, candidates_lab, progress, lightness_weight)
    return sp_mix, {"clusters": int(clusters.centers.shape[0])}


def _choose_distinct(
    sp: Superpixels,
    targets: np.ndarray,
    candidates_lab: np.ndarray,
    opts: ImageParams,
    progress: Progress,
    budget: int,
    lightness_weight: float,
) -> tuple[np.ndarray, dict[str, Any]]:
    clusters = _clusters(sp, targets, opts, progress)
    # One different mix per cluster is this mode's promise; reassigning
    # superpixels to their nearest chosen mix would undo it.
    progress.report(1.0)
    sp_mix = map_distinct(clusters.centers, candidates_lab)[clusters.labels]
    return sp_mix, {"clusters": int(clusters.centers.shape[0])}


def _auto_figures(candidates: Sequence[PlanMix], sp_mix: np.ndarray) -> dict[str, Any]:
    return {
        "auto_candidates": len(candidates),
        # The chosen set; cleanup may still drop one that only covered specks.
        "auto_chosen": [candidates[int(i)].name for i in np.unique(sp_mix)],
    }


#: The palette modes by name (``image.palette_mode``).
PALETTE_MODE_METHODS: dict[str, PaletteMode] = {
    "auto": PaletteMode(auto_candidates, _choose_auto, figures=_auto_figures),
    "nearest": PaletteMode(_palette_candidates, _choose_nearest),
    "distinct": PaletteMode(_palette_candidates, _choose_distinct, one_mix_per_cluster=True),
}
assert GAMUT_PALETTE_MODES == {
    name for name, mode in PALETTE_MODE_METHODS.items() if mode.candidates is auto_candidates
}, "config.GAMUT_PALETTE_MODES names the modes that choose from the gamut"


def _method(table: dict[str, Any], name: str, key: str) -> Any:
    try:
        return table[name]
    except KeyError:
        raise ConfigError(key, f"must be one of {', '.join(table)}; got {name!r}") from None


def palette_mode(name: str) -> PaletteMode:
    """The palette mode called ``name``.

    Raises
    ------
    ConfigError
        For a name that is not in :data:`PALETTE_MODE_METHODS`.
    """
    return _method(PALETTE_MODE_METHODS, name, "image.palette_mode")


def rendering_intent(name: str) -> RenderingIntent:
    """The rendering intent called ``name``.

    Raises
    ------
    ConfigError
        For a name that is not in :data:`INTENT_METHODS`.
    """
    return _method(INTENT_METHODS, name, "image.intent")


def plan_candidates(settings: Settings) -> tuple[PlanMix, ...]:
    """The mixes a plan may use: the gamut for ``auto``, else the palette's mixes."""
    return palette_mode(settings.image.palette_mode).candidates(settings)


def intent_targets(
    sp: Superpixels, candidates_lab: np.ndarray, intent: str
) -> tuple[np.ndarray, PerceptualMap | None]:
    """The colours the superpixels aim at under a rendering intent.

    ``colorimetric``: their means as they are; ``perceptual``: mapped into the
    gamut of ``candidates_lab`` (:func:`~..image.mapping.fit_perceptual`), each
    superpixel's lightness contrast to its neighbours kept where the map
    compressed it (:func:`~..image.structure.keep_local_contrast`).
    """
    if not rendering_intent(intent).fits_gamut or sp.count == 0:
        return sp.mean_lab, None
    pmap = fit_perceptual(sp.mean_lab, sp.sizes, candidates_lab)
    # The tones are compressed globally; a stroke keeps its contrast to its surround.
    gamut_l = (float(candidates_lab[:, 0].min()), float(candidates_lab[:, 0].max()))
    targets = keep_local_contrast(sp.labels, sp.mean_lab, pmap(sp.mean_lab), gamut_l, sp.borders)
    return targets, pmap


def assign_superpixels(
    sp: Superpixels,
    targets: np.ndarray,
    candidates_lab: np.ndarray,
    settings: Settings,
    progress: Progress = Progress(),
    budget: int = AUTO_BUDGET,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Choose the mixes, then give every superpixel its mix, as the palette mode says.

    Parameters
    ----------
    sp
        The superpixels.
    targets
        CIELAB ``(sp.count, 3)``: what each superpixel aims at (:func:`intent_targets`).
    candidates_lab
        CIELAB ``(n, 3)`` of the mixes the plan may use (:func:`plan_candidates`).
    settings
        ``image.palette_mode``, ``k``, ``seed`` and ``intent`` are read.
    progress
        Progress slice and cancel check.
    budget
        Search budget of mode ``auto`` (:func:`~..image.mapping.choose_mixes`).

    Returns
    -------
    sp_mix, extra
        Candidate index per superpixel, and figures for the plan's stats
        (``clusters`` among them).
    """
    opts = settings.image
    lw = rendering_intent(opts.intent).lightness_weight
    choose = palette_mode(opts.palette_mode).choose
    return choose(sp, targets, candidates_lab, opts, progress, budget, lw)
