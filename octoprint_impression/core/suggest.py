"""Which filaments should I load?  Rank sets of spools for a picture.

For a picture and a hotend with ``n`` inlets (2 to 5), every set of ``n``
spools from the user's list is a candidate palette; its figure is the mean
ΔE00 the picture would get when planned with it (palette mode ``auto``: the
best ``image.k`` mixes of the set's whole mixing gamut, every superpixel its
nearest chosen mix, the settings' rendering intent).  Planning thousands of
palettes in full would take minutes, so the search narrows in three stages,
each on a more exact figure for fewer sets:

1. **screen** every set (40 spools, 3 inlets: 9,880 sets) on a small sample of
   the picture (its superpixel means binned to about :data:`SCREEN_SAMPLES`
   colours): the weighted mean CIELAB distance (ΔE76, one matrix product) of
   each sample to the nearest mix of a coarse gamut (ratio step 1/3 for up to
   three inlets, 1/2 above).  Mixes shared by sets (a pair's mixes are in every
   set holding both spools) are predicted once, all in one call of the mixing
   model.  Above :data:`EXHAUSTIVE_LIMIT` sets (4 or 5 inlets from a long
   list) a beam search grows the sets one spool at a time instead;
2. **refine** the best :data:`REFINE_SETS`: the best ``k`` mixes of a finer
   gamut (about :data:`REFINE_MIXES` mixes, the ``auto_step`` grid for three
   inlets) chosen for more samples (:data:`REFINE_SAMPLES`), scored in ΔE00;
3. **plan** the best ``top``: the colour plan's own assignment on the
   picture's superpixels (one SLIC pass serves every set), scored as the mean
   ΔE00 of every painted cell against the mix its superpixel takes (the plan
   before small-region cleanup, which moves a plan's ΔE00 by a few percent),
   with a thumbnail of that plan.

The result is ordered by the stage-3 figure.  Until the user has listed
enough spools, the plugin ranks the starter list of common PLA colours
(:mod:`.starter_spools`); ``stats["starter"]`` says so.  A spool's measured colour wins
over its nominal colour, as a mix's does in the palette.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import color
from .colorplan.model import NO_PAINT
from .colorplan.modes import rendering_intent
from .colorplan.planner import (
    PreparedPicture,
    _mean_delta_e,
    assign_superpixels,
    intent_targets,
    prepare_picture,
)
from .config import (
    ImageParams,
    Inlet,
    PaletteParams,
    Settings,
    Spool,
    papers_six,
    parse_color,
)
from .errors import ConfigError
from .image.io import LoadedImage
from .image.mapping import bin_samples, choose_mixes, fit_perceptual
from .palette import _predict_lab_many, carry_calibration, gamut_mixes, plan_mixes, short_names
from .progress import Progress
from .starter_spools import is_starter_list

__all__ = [
    "EXHAUSTIVE_LIMIT",
    "SpoolSet",
    "Suggestion",
    "palette_for_spools",
    "spool_hex",
    "suggest_spools",
    "suggestion_to_dict",
]

#: Samples of the picture for stage 1 (binned superpixel means).
SCREEN_SAMPLES = 256
#: Samples of the picture for stage 2.
REFINE_SAMPLES = 600
#: Sets kept from stage 1 for stage 2.
REFINE_SETS = 40
#: About this many gamut mixes per set in stage 2.
REFINE_MIXES = 70
#: Up to this many sets, stage 1 scores every one; above, a beam search.
EXHAUSTIVE_LIMIT = 20_000
#: Sets kept per step of the beam search.
BEAM_WIDTH = 150
#: Samples × candidates of the stage-3 mix choice (the plan's own is 1.5 M).
PLAN_BUDGET = 200_000
#: Longest side of a thumbnail in pixels.
THUMBNAIL_PX = 160
#: Rows of mixes predicted per call of the mixing model (bounds its memory).
_PREDICT_CHUNK = 4096


@dataclass(frozen=True)
class SpoolSet:
    """One suggested set of spools and the plan it gives.

    ``spools`` are indices into the list given; ``mean_delta_e00`` is the
    stage-3 figure (see the module docstring); ``mixes`` are the mixes the plan
    chose (name, sRGB hex); ``thumbnail`` is the plan as uint8 RGBA.
    """

    spools: tuple[int, ...]
    names: tuple[str, ...]
    mean_delta_e00: float
    screen_delta_e76: float
    refine_delta_e00: float
    mixes: tuple[tuple[str, str], ...]
    palette: PaletteParams
    thumbnail: np.ndarray = field(repr=False, compare=False)


@dataclass(frozen=True)
class Suggestion:
    """The best sets, best first, and figures of the search."""

    sets: tuple[SpoolSet, ...]
    stats: dict[str, Any]


def spool_hex(spool: Spool) -> str:
    """The colour the mixing model is given for a spool: measured if known, as sRGB hex."""
    text = spool.measured_color or spool.color
    kind, value = parse_color(text)
    if kind == "hex":
        return color.rgb_to_hex(np.asarray(value))
    return color.lab_to_hex(np.asarray(value))


def palette_for_spools(spools: Sequence[Spool]) -> PaletteParams:
    """The palette of a set of spools: one inlet each, and the paper's kind of mixes.

    The mixes are every filament and every 50/50 pair (the paper's six for
    three inlets): measured mixes of other filaments would not apply.
    """
    inlets = tuple(Inlet(s.name.strip(), spool_hex(s)) for s in spools)
    names = tuple(short_names([s.name for s in spools]))
    return PaletteParams(inlets=inlets, mixes=papers_six(len(inlets), names))


# --------------------------------------------------------------------------- gamuts


def _compositions(n: int, parts: int) -> np.ndarray:
    """Every composition of ``parts`` into ``n`` non-negative integers, ``(m, n)``."""
    out = []
    for bars in itertools.combinations(range(parts + n - 1), n - 1):
        edges = (-1, *bars, parts + n - 1)
        out.append([edges[i + 1] - edges[i] - 1 for i in range(n)])
    return np.array(out, np.int64)


def _parts_for(n: int, max_mixes: int, max_parts: int) -> int:
    parts = 1
    while parts < max_parts and math.comb(parts + 1 + n - 1, n - 1) <= max_mixes:
        parts += 1
    return parts


#: Shares of a mix are kept in 2520ths (divisible by every part count up to 10): exact keys.
_SHARES = 2520


class _MixBank:
    """Mixes of spools predicted once each, keyed by their (spool, share) support."""

    def __init__(self, spool_hexes: Sequence[str]) -> None:
        # One palette holding every spool: a mix of some of them has zero
        # ratios for the rest, so one call predicts mixes of any sets.
        self.palette = PaletteParams(
            inlets=tuple(Inlet(f"s{i}", h) for i, h in enumerate(spool_hexes)), mixes=()
        )
        self.n = len(spool_hexes)
        self.index: dict[bytes, int] = {}
        self.rows: list[np.ndarray] = []
        self.lab = np.zeros((0, 3))

    def columns(self, sets: np.ndarray, comps: np.ndarray) -> np.ndarray:
        """Column of every (set, composition) mix, ``(sets, comps)``; new mixes are added."""
        n = sets.shape[1]
        parts = int(comps[0].sum())
        share = comps * (_SHARES // parts)
        # A mix is its sorted (spool, share) codes, -1 for an unused inlet: the same
        # mix reached from different sets gets the same row.
        codes = np.where(
            comps[None, :, :] > 0, sets[:, None, :] * (_SHARES + 1) + share[None, :, :], -1
        )
        codes = np.sort(codes, axis=2).reshape(-1, n)
        uniq, inverse = np.unique(codes, axis=0, return_inverse=True)
        col_of_uniq = np.empty(len(uniq), np.int64)
        new = []
        for i, row in enumerate(uniq):
            key = row.tobytes()
            col = self.index.get(key)
            if col is None:
                col = self.index[key] = len(self.rows) + len(new)
                new.append(row)
            col_of_uniq[i] = col
        if new:
            self._predict(np.array(new))
            self.rows.extend(new)
        return col_of_uniq[inverse.ravel()].reshape(len(sets), len(comps))

    def _predict(self, rows: np.ndarray) -> None:
        ratios = np.zeros((len(rows), self.n))
        used = rows >= 0
        r_idx = np.nonzero(used)[0]
        codes = rows[used]
        ratios[r_idx, codes // (_SHARES + 1)] = codes % (_SHARES + 1)
        labs = [
            _predict_lab_many(self.palette, ratios[i : i + _PREDICT_CHUNK])
            for i in range(0, len(ratios), _PREDICT_CHUNK)
        ]
        self.lab = np.concatenate([self.lab, *labs], axis=0)


def _screen(
    sample_lab: np.ndarray, weights: np.ndarray, bank: _MixBank, sets: np.ndarray, parts: int
) -> np.ndarray:
    """Stage 1: weighted mean ΔE76 of each sample to the nearest coarse-gamut mix of each set."""
    comps = _compositions(sets.shape[1], parts)
    cols = bank.columns(sets, comps)
    mix = bank.lab.astype(np.float32)
    s = sample_lab.astype(np.float32)
    d2 = (s * s).sum(1)[:, None] - 2 * s @ mix.T + (mix * mix).sum(1)[None, :]
    d2 = np.maximum(d2, 0)
    w = (weights / weights.sum()).astype(np.float32)
    out = np.empty(len(sets))
    chunk = max(1, 2_000_000 // (len(s) * comps.shape[0]))
    for i in range(0, len(sets), chunk):
        best = d2[:, cols[i : i + chunk]].min(axis=2)  # (samples, sets in chunk)
        out[i : i + chunk] = w @ np.sqrt(best)
    return out


def _all_sets(n_spools: int, n: int) -> np.ndarray:
    return np.array(list(itertools.combinations(range(n_spools), n)), np.int64).reshape(-1, n)


def _stage1(
    sample_lab: np.ndarray, weights: np.ndarray, bank: _MixBank, n: int, progress: Progress
) -> tuple[np.ndarray, np.ndarray, int]:
    """Screened sets (best first), their figures and how many sets were screened."""
    parts = 3 if n <= 3 else 2
    total = math.comb(bank.n, n)
    if total <= EXHAUSTIVE_LIMIT:
        sets = _all_sets(bank.n, n)
        scores = _screen(sample_lab, weights, bank, sets, parts)
        order = np.argsort(scores, kind="stable")
        return sets[order], scores[order], len(sets)
    # Beam search: the best sets of size m grow by one spool each step.
    m = 2
    sets = _all_sets(bank.n, m)
    screened = len(sets)
    scores = _screen(sample_lab, weights, bank, sets, parts)
    while True:
        order = np.argsort(scores, kind="stable")[:BEAM_WIDTH]
        sets, scores = sets[order], scores[order]
        if m == n:
            return sets, scores, screened
        progress.check()
        grown = {
            tuple(sorted((*row, extra)))
            for row in sets.tolist()
            for extra in range(bank.n)
            if extra not in row
        }
        sets = np.array(sorted(grown), np.int64)
        screened += len(sets)
        m += 1
        scores = _screen(sample_lab, weights, bank, sets, parts)


def _validate(spools: Sequence[Spool], n: int, top: int) -> None:
    if not 2 <= n <= 5:
        raise ConfigError("inlets", f"a hotend has 2 to 5 inlets, got {n}")
    if len(spools) < n:
        raise ConfigError(
            "spools", f"{n} inlets need at least {n} spools in the list, got {len(spools)}"
        )
    if top < 1:
        raise ConfigError("top", f"must be at least 1, got {top}")


def _thumbnail(cells: np.ndarray, mix_rgb: np.ndarray) -> np.ndarray:
    rows, cols = cells.shape
    step = max(1, math.ceil(max(rows, cols) / THUMBNAIL_PX))
    small = cells[step // 2 :: step, step // 2 :: step]
    out = np.zeros((*small.shape, 4), np.uint8)
    painted = small >= 0
    out[painted, :3] = mix_rgb[small[painted]]
    out[painted, 3] = 255
    return out


def _refine(
    sample_lab: np.ndarray,
    weights: np.ndarray,
    bank: _MixBank,
    sets: np.ndarray,
    settings: Settings,
    progress: Progress,
) -> np.ndarray:
    """Stage 2: each set's weighted mean ΔE00 with the best ``k`` mixes of a finer gamut."""
    n = sets.shape[1]
    parts = _parts_for(n, REFINE_MIXES, max(1, round(1.0 / settings.image.auto_step)))
    comps = _compositions(n, parts)
    cols = bank.columns(sets, comps)
    k = settings.image.k
    fits_gamut = rendering_intent(settings.image.intent).fits_gamut
    refine = np.empty(len(sets))
    for i in range(len(sets)):
        progress.check()
        cand = bank.lab[cols[i]]
        targets = sample_lab
        if fits_gamut:
            targets = fit_perceptual(sample_lab, weights, cand)(sample_lab)
        chosen, _cost = choose_mixes(targets, weights, cand, k, budget=10**9)
        near = chosen[np.argmin(color.delta_e00(targets[:, None], cand[chosen][None]), axis=1)]
        de = color.delta_e00(sample_lab, cand[near])
        refine[i] = float((de * weights).sum() / weights.sum())
    return refine


def _plan_set(
    prepared: PreparedPicture,
    spools: Sequence[Spool],
    members: tuple[int, ...],
    settings: Settings,
    plan_settings: Settings,
    figures: tuple[float, float],
) -> SpoolSet:
    """Stage 3 for one set: the plan's own assignment on the superpixels.

    ``figures`` are the set's screen (ΔE76) and refine (ΔE00) figures.
    """
    sp = prepared.sp
    # The loaded filaments keep their card's calibration (any order).
    palette = carry_calibration(palette_for_spools([spools[m] for m in members]), settings.palette)
    candidates = plan_mixes(palette, gamut_mixes(palette, settings.image.auto_step))
    cand_lab = np.array([m.lab for m in candidates])
    targets, _pmap = intent_targets(sp, cand_lab, settings.image.intent)
    sp_mix, _extra = assign_superpixels(sp, targets, cand_lab, plan_settings, budget=PLAN_BUDGET)
    cells = np.where(sp.labels >= 0, sp_mix[np.maximum(sp.labels, 0)], NO_PAINT)
    mean_de = _mean_delta_e(prepared.image8, cells, cand_lab)
    used = np.unique(sp_mix)
    mix_rgb = np.array(
        [[int(m.rgb_hex[q : q + 2], 16) for q in (1, 3, 5)] for m in candidates], np.uint8
    )
    return SpoolSet(
        spools=members,
        names=tuple(spools[m].name for m in members),
        mean_delta_e00=round(float(mean_de), 4),
        screen_delta_e76=round(figures[0], 4),
        refine_delta_e00=round(figures[1], 4),
        mixes=tuple((candidates[u].name, candidates[u].rgb_hex) for u in used),
        palette=palette,
        thumbnail=_thumbnail(cells, mix_rgb),
    )


def suggest_spools(
    image: str | LoadedImage | PreparedPicture,
    spools: Sequence[Spool],
    settings: Settings,
    inlets: int = 3,
    top: int = 5,
    progress: Progress = Progress(),
) -> Suggestion:
    """Rank the sets of ``inlets`` spools for a picture by the ΔE00 its plan would get.

    Parameters
    ----------
    image
        A file name, a LoadedImage, or a PreparedPicture of these settings.
    spools
        The user's spools (``settings.spools`` in the plugin).
    settings
        Grid, superpixel, ``k``, ``auto_step`` and ``intent`` settings; the
        palette's own inlets and mixes are not used.
    inlets
        The hotend's inlet count, 2 to 5.
    top
        How many sets to return (fewer if there are fewer sets).

    Raises
    ------
    ConfigError
        For fewer spools than inlets, an inlet count outside 2..5, or ``top < 1``.
    ImageError, PlacementError, NothingToPrint, Cancelled
        As :func:`~.colorplan.make_color_plan`.
    """
    import time

    _validate(spools, inlets, top)
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    if isinstance(image, PreparedPicture):
        prepared = image
    else:
        prepared = prepare_picture(image, settings, progress.sub(0.0, 0.5), times)
    sp = prepared.sp
    if sp.count == 0:
        raise ConfigError("image", "the picture has nothing to paint at this size")
    t1 = time.perf_counter()
    bank = _MixBank([spool_hex(s) for s in spools])
    s1_lab, s1_w, _ = bin_samples(sp.mean_lab, sp.sizes, 1, SCREEN_SAMPLES)
    sets, screen, screened = _stage1(s1_lab, s1_w, bank, inlets, progress)
    progress.sub(0.5, 1.0).report(0.3)
    t2 = time.perf_counter()

    # Stage 2: the best k of a finer gamut, in ΔE00, on more samples.
    keep = min(REFINE_SETS, len(sets))
    sets, screen = sets[:keep], screen[:keep]
    s2_lab, s2_w, _ = bin_samples(sp.mean_lab, sp.sizes, 1, REFINE_SAMPLES)
    refine = _refine(s2_lab, s2_w, bank, sets, settings, progress)
    order = np.argsort(refine, kind="stable")
    progress.sub(0.5, 1.0).report(0.6)
    t3 = time.perf_counter()

    # Stage 3: the plan's own assignment on the superpixels, for the best few.
    plan_settings = _auto_settings(settings)
    results = []
    for j, i in enumerate(order[: min(top, keep)]):
        progress.check()
        members = tuple(int(v) for v in sets[i])
        figures = (float(screen[i]), float(refine[i]))
        results.append(_plan_set(prepared, spools, members, settings, plan_settings, figures))
        progress.sub(0.5, 1.0).report(0.6 + 0.4 * (j + 1) / min(top, keep))
    results.sort(key=lambda r: (r.mean_delta_e00, r.spools))
    t4 = time.perf_counter()
    progress.report(1.0)
    stats = {
        "spools": len(spools),
        # Ranked from the starter list (typical colours), not the user's own.
        "starter": is_starter_list(tuple(spools)),
        "inlets": inlets,
        "sets_total": math.comb(len(spools), inlets),
        "sets_screened": int(screened),
        "sets_refined": int(keep),
        "sets_planned": len(results),
        "mixes_predicted": len(bank.rows),
        "grid": [prepared.spec.rows, prepared.spec.cols],
        "superpixels": sp.count,
        "samples": [len(s1_lab), len(s2_lab)],
        "times_s": {
            **times,
            "prepare": round(t1 - t0, 4),
            "screen": round(t2 - t1, 4),
            "refine": round(t3 - t2, 4),
            "plan": round(t4 - t3, 4),
        },
    }
    return Suggestion(tuple(results), stats)


def _auto_settings(settings: Settings) -> Settings:
    import dataclasses

    image: ImageParams = dataclasses.replace(settings.image, palette_mode="auto")
    return dataclasses.replace(settings, image=image)


def suggestion_to_dict(suggestion: Suggestion) -> dict[str, Any]:
    """The suggestion as JSON: each set's figures, mixes, palette and a PNG thumbnail.

    ``palette`` is the settings tree's ``palette`` group that loads the set
    (inlets and their mixes); ``thumbnail_png`` is a ``data:`` URL.
    """
    import base64
    import io

    from PIL import Image

    sets = []
    for rank, s in enumerate(suggestion.sets, 1):
        buf = io.BytesIO()
        Image.fromarray(s.thumbnail, "RGBA").save(buf, format="PNG")
        sets.append(
            {
                "rank": rank,
                "spools": list(s.names),
                "spool_indices": list(s.spools),
                "mean_delta_e00": s.mean_delta_e00,
                "screen_delta_e76": s.screen_delta_e76,
                "refine_delta_e00": s.refine_delta_e00,
                "mixes": [{"name": n, "rgb": h} for n, h in s.mixes],
                "palette": {
                    "inlets": [{"name": i.name, "color": i.color} for i in s.palette.inlets],
                    "mixes": [{"name": m.name, "ratios": list(m.ratios)} for m in s.palette.mixes],
                },
                "thumbnail_png": "data:image/png;base64,"
                + base64.b64encode(buf.getvalue()).decode("ascii"),
            }
        )
    return {"sets": sets, "stats": suggestion.stats}
