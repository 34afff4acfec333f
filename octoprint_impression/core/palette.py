"""The printer's colours: what each mix prints, and the whole mixing gamut.

Mixing model
------------
A mix without a measured colour gets a colour *predicted* from its inlets'
filament colours by :mod:`.mixing` (Kubelka–Munk on reflectance spectra
recovered from the filament colours, with a surface term; its constants and
its measured error are there and in ``benchmarks/bench_mixing.py``).  The
prediction knows nothing about the user's hotend, so a **measured colour
(sRGB hex or CIELAB) always wins** over it, and every other mix is predicted
by :func:`colour_model`: the prior corrected by the palette's measured mixes
and stored card measurements over the whole ratio simplex
(:mod:`.calibration.correction`).  Every colour decision (swatches, auto's
gamut, mapping, colour order, predicted print, suggestion) reads its colours
from here, so they all see the same calibrated model.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from . import color, mixing
from .colorplan.model import PlanMix
from .config import Mix, PaletteParams, parse_color
from .ratios import ratios_problem

if TYPE_CHECKING:
    from .calibration.correction import ColourModel

__all__ = [
    "carry_calibration",
    "colour_model",
    "gamut_mixes",
    "measured_points",
    "mix_lab",
    "palette_colors",
    "plan_mixes",
    "predict_lab",
]


def _inlet_hexes(palette: PaletteParams) -> tuple[str, ...]:
    return tuple(inlet.color for inlet in palette.inlets)


def _measured_lab(text: str) -> tuple[float, float, float]:
    kind, value = parse_color(text)
    if kind == "hex":
        lab = color.srgb_to_lab(np.asarray(value))
        return float(lab[0]), float(lab[1]), float(lab[2])
    return float(value[0]), float(value[1]), float(value[2])


def measured_points(
    palette: PaletteParams,
) -> tuple[tuple[tuple[float, ...], ...], tuple[tuple[float, float, float], ...]]:
    """Every measured mix of the palette: normalised ratios and CIELAB.

    The measured mixes of ``palette.mixes`` and ``palette.measurements``; a
    mix measured more than once (a palette mix that is also on a gamut card)
    counts once, with the mean of its measurements.
    """
    sums: dict[tuple[float, ...], list[np.ndarray]] = {}
    for mix in (*palette.mixes, *palette.measurements):
        if mix.measured_color:
            key = tuple(round(r, 6) for r in mix.normalised())
            sums.setdefault(key, []).append(np.array(_measured_lab(mix.measured_color)))
    points = tuple(sums)
    labs = tuple(tuple(float(v) for v in np.mean(sums[p], axis=0)) for p in points)
    return points, labs  # type: ignore[return-value]


def colour_model(palette: PaletteParams) -> ColourModel:
    """The one colour model of this palette: the prior corrected by its measurements.

    Derived from the palette alone (inlet colours and stored measurements), so
    the same palette always gives the same model; cached per palette.
    """
    return _colour_model(palette)


@functools.lru_cache(maxsize=32)
def _colour_model(palette: PaletteParams) -> ColourModel:
    # Imported here: the calibration package imports this module.
    from .calibration.correction import ColourModel

    points, labs = measured_points(palette)
    return ColourModel(_inlet_hexes(palette), points, labs, mixing.DEFAULT_MODEL)


def carry_calibration(palette: PaletteParams, source: PaletteParams) -> PaletteParams:
    """``palette`` with ``source``'s measurements if both load the same filaments.

    The inlets may be in another order (a spool set is sorted differently
    from the loaded palette): each measurement's ratios follow its filament.
    Any other set of filaments gets ``palette`` unchanged: a card measured
    these filaments, not others.
    """
    own = [i.color.lower() for i in palette.inlets]
    loaded = [i.color.lower() for i in source.inlets]
    if len(set(own)) != len(own) or sorted(own) != sorted(loaded):
        return palette
    column = [loaded.index(h) for h in own]
    carried = tuple(
        Mix(m.name, tuple(m.ratios[c] for c in column), m.measured_color, m.measured_date)
        for m in (*source.mixes, *source.measurements)
        if m.measured_color
    )
    return dataclasses.replace(palette, measurements=(*palette.measurements, *carried))


def _predict_lab_many(palette: PaletteParams, ratios: np.ndarray) -> np.ndarray:
    """CIELAB ``(mixes, 3)`` for ``ratios`` ``(mixes, inlets)`` (any scale, rows > 0).

    The palette's :func:`colour_model`; the inlets' spectra are prepared once
    per set of inlet colours (cached in :mod:`.mixing`), so this is a few
    matrix products however many mixes.
    """
    weights = np.asarray(ratios, dtype=np.float64)
    if weights.ndim == 1:
        weights = weights[None]
    if len(weights) == 0:
        return np.zeros((0, 3))
    return colour_model(palette).predict_lab(weights)


def predict_lab(palette: PaletteParams, ratios: Sequence[float]) -> tuple[float, float, float]:
    """The CIELAB colour the palette's calibrated model predicts for ``ratios``.

    Parameters
    ----------
    palette
        Supplies the inlets' filament colours.
    ratios
        One non-negative ratio per inlet, any scale, sum above zero.

    Returns
    -------
    tuple of float
        ``(L, a, b)``, D65.
    """
    r = np.asarray(ratios, dtype=np.float64)
    if r.shape != (len(palette.inlets),) or ratios_problem(r.tolist(), len(palette.inlets)):
        raise ValueError(f"need {len(palette.inlets)} non-negative ratios, not all zero")
    lab = _predict_lab_many(palette, r[None])[0]
    return float(lab[0]), float(lab[1]), float(lab[2])


def mix_lab(palette: PaletteParams, mix: Mix) -> tuple[tuple[float, float, float], bool]:
    """The colour of one mix: its measured colour if it has one, else predicted.

    Returns
    -------
    lab, measured
    """
    if mix.measured_color:
        return _measured_lab(mix.measured_color), True
    return predict_lab(palette, mix.ratios), False


def plan_mixes(palette: PaletteParams, mixes: Sequence[Mix]) -> tuple[PlanMix, ...]:
    """PlanMixes for any list of mixes of this palette's inlets (vectorised).

    A measured colour wins; the others are predicted in one pass of
    :mod:`.mixing`.
    """
    labs = np.zeros((len(mixes), 3))
    measured = np.zeros(len(mixes), bool)
    predict = [i for i, m in enumerate(mixes) if not m.measured_color]
    for i, mix in enumerate(mixes):
        if mix.measured_color:
            labs[i], measured[i] = mix_lab(palette, mix)[0], True
    if predict:
        ratios = np.array([mixes[i].ratios for i in predict], dtype=np.float64)
        labs[predict] = _predict_lab_many(palette, ratios)
    rgb = color.lab_to_srgb(labs) if len(mixes) else np.zeros((0, 3))
    return tuple(
        PlanMix(
            mix=mix,
            lab=(float(labs[i, 0]), float(labs[i, 1]), float(labs[i, 2])),
            rgb_hex=color.rgb_to_hex(rgb[i]),
            measured=bool(measured[i]),
        )
        for i, mix in enumerate(mixes)
    )


def palette_colors(palette: PaletteParams) -> tuple[PlanMix, ...]:
    """Every mix of the palette with the colour the plan assumes it prints.

    A measured colour wins; otherwise the prediction of :mod:`.mixing`.
    """
    return plan_mixes(palette, palette.mixes)


def short_names(names: Sequence[str]) -> list[str]:
    """The inlets' names as mix names use them: the shortest prefixes that tell them apart.

    Initials when they differ (C, M, Y), else as many letters as it takes,
    the same number for every name, capitalised: Black, Beige and Red give
    Bl, Be and Re (``Bl10+Re90``), not the whole names.

    >>> short_names(["Cyan", "Magenta", "Yellow"])
    ['C', 'M', 'Y']
    >>> short_names(["Black PLA (starter)", "Beige PLA (starter)", "red"])
    ['Bl', 'Be', 'Re']
    """
    clean = [n.strip() or f"inlet{i + 1}" for i, n in enumerate(names)]
    for length in range(1, max((len(c) for c in clean), default=0) + 1):
        prefixes = [c[:length].rstrip() for c in clean]
        if len({p.casefold() for p in prefixes}) == len(prefixes):
            return [p[:1].upper() + p[1:] for p in prefixes]
    return clean  # the same name twice: nothing shorter tells them apart


def _grid_ratios(n_inlets: int, parts: int) -> list[tuple[int, ...]]:
    """Every composition of ``parts`` into ``n_inlets`` non-negative integers."""
    out = []
    # Stars and bars: choose the n-1 bar positions among parts + n - 1 slots.
    for bars in itertools.combinations(range(parts + n_inlets - 1), n_inlets - 1):
        edges = (-1, *bars, parts + n_inlets - 1)
        out.append(tuple(edges[i + 1] - edges[i] - 1 for i in range(n_inlets)))
    return out


def gamut_size(n_inlets: int, step: float) -> int:
    """How many mixes :func:`gamut_mixes` gives for ``n_inlets`` inlets, without making them."""
    parts = max(1, round(1.0 / step))
    return math.comb(parts + n_inlets - 1, n_inlets - 1)


def gamut_mixes(palette: PaletteParams, step: float) -> tuple[Mix, ...]:
    """Every mix whose ratios lie on a grid of ``step`` (they sum to 1).

    ``1/step`` is rounded to a whole number of parts, so 0.1 gives 10 parts:
    66 mixes for 3 inlets, 1001 for 5.  A grid mix with the same normalised
    ratios as one of the palette's mixes *is* that mix (its name and measured
    colour are kept).  The all-zero mix never occurs.

    Parameters
    ----------
    palette
        The inlets (and the mixes to reuse).
    step
        Ratio step, 0 < step ≤ 1.
    """
    if not 0 < step <= 1:
        raise ValueError(f"step must be within (0, 1], got {step}")
    parts = max(1, round(1.0 / step))
    names = short_names([inlet.name for inlet in palette.inlets])
    known = {tuple(round(r, 6) for r in mix.normalised()): mix for mix in palette.mixes}
    out = []
    for combo in _grid_ratios(len(palette.inlets), parts):
        ratios = tuple(c / parts for c in combo)
        key = tuple(round(r, 6) for r in ratios)
        if key in known:
            out.append(known[key])
            continue
        used = [(names[i], c) for i, c in enumerate(combo) if c]
        if len(used) == 1:
            name = used[0][0]
        else:
            name = "+".join(f"{n}{round(100 * c / parts)}" for n, c in used)
        out.append(Mix(name, ratios))
    return tuple(out)
