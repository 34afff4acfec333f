"""The mixing model refitted to measured colours.

:mod:`..palette` predicts a mix's colour with :mod:`..mixing` (Kubelka–Munk on
spectra recovered from its inlets' filament colours).  A printed filament is
rarely the colour typed into the palette (translucency, the bed below, the
hotend's temperature), so after a swatch card is measured the model is
refitted: the inlets' colours *as the model should see them* are the ones that
make its predictions closest to the measured mixes (least squares in CIELAB,
with a weak pull towards the typed colours so that an inlet no measurement
involves, or a direction the measurements do not pin down, stays put).

Measured mixes keep their measured colour (it always wins); every other mix,
and the gamut searched by palette mode "auto", is then predicted from the
refitted inlet colours, stored in ``palette.inlets[i].color``, so the rest of
the pipeline needs nothing new.  The model's global constants are not
refitted: a card holds a handful of mixes, too few to move constants fitted to
a hundred, and a palette has no place to keep them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from .. import color
from ..config import Inlet, Mix, PaletteParams
from ..errors import ConfigError
from ..mixing import DEFAULT_MODEL, predict_lab_linear
from ..palette import predict_lab
from .typed import as_lab, uncalibrated

__all__ = ["MAX_INLET_MOVE_DE00", "RefitResult", "model_lab", "refit_palette"]


def model_lab(inlet_linear: np.ndarray, ratios: np.ndarray) -> np.ndarray:
    """CIELAB of mixes from inlet colours, the model of :mod:`..palette`.

    Parameters
    ----------
    inlet_linear
        ``(inlets, 3)`` linear-light sRGB of each inlet's filament.
    ratios
        ``(mixes, inlets)``, any scale.

    Returns
    -------
    numpy.ndarray
        ``(mixes, 3)`` CIELAB.
    """
    return predict_lab_linear(inlet_linear, ratios, DEFAULT_MODEL)


@dataclass(frozen=True)
class RefitResult:
    """The refitted palette and how much closer it gets to the measurements.

    Attributes
    ----------
    palette
        The palette with refitted inlet colours (mixes unchanged: store the
        measurements with :func:`~.typed.apply_measurements`).
    inlets
        Per inlet: ``name``, ``before_hex``, ``after_hex``.
    mixes
        Per measured mix: ``name``, ``measured_lab``, ``before_lab``,
        ``after_lab``, ``before_delta_e00``, ``after_delta_e00``.
    mean_before, mean_after
        Mean ΔE00 of the prediction against the measurements, typed inlet
        colours against refitted ones (as stored, rounded to hex).
    """

    palette: PaletteParams
    inlets: tuple[dict[str, Any], ...]
    mixes: tuple[dict[str, Any], ...]
    mean_before: float
    mean_after: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "inlets": [dict(i) for i in self.inlets],
            "mixes": [dict(m) for m in self.mixes],
            "mean_before": self.mean_before,
            "mean_after": self.mean_after,
        }


# The fit moves each inlet's linear RGB within (_LO, 1): a filament reflects
# at least a little in every channel, and a logistic keeps the bounds.
_LO = 1e-3
#: ΔE00 below which a refitted inlet colour counts as unchanged.
_UNMOVED_DE00 = 0.5
#: ΔE00 beyond which a refit that moves an inlet from its current colour is refused.  A
#: filament prints far from a naively typed colour (pure ``#00ff00`` for a grass green
#: ``#347644`` is 40, for a forest green ``#1e5a2a`` 51), but this far it is another colour
#: altogether: measurements read from the wrong squares, as from a photo whose card corner
#: was missed (one such read made a navy inlet ``#03ff7c``, 85 away).
MAX_INLET_MOVE_DE00 = 60.0


def _to_params(linear: np.ndarray) -> np.ndarray:
    # Not at the very ends: a saturated logistic has no slope to climb out of.
    u = np.clip((linear - _LO) / (1.0 - _LO), 1e-3, 1 - 1e-3)
    return np.log(u / (1.0 - u))


def _from_params(theta: np.ndarray) -> np.ndarray:
    return _LO + (1.0 - _LO) / (1.0 + np.exp(-theta))


def _measured_targets(
    palette: PaletteParams,
    measured: Mapping[str, str | Sequence[float]] | None,
    by_name: Mapping[str, Mix],
) -> tuple[list[str], np.ndarray]:
    """The measured mixes' names and CIELAB (default: the palette's stored measurements)."""
    if measured is None:
        measured = {m.name: m.measured_color for m in palette.mixes if m.measured_color}
    if not measured:
        raise ConfigError("palette.mixes", "no measured colour to refit the mixing model to")
    names = list(measured)
    for name in names:
        if name not in by_name:
            raise ConfigError("palette.mixes", f"no mix named {name!r} in the palette")
    return names, np.array([as_lab(measured[n], n) for n in names])


def _mix_rows(
    names: Sequence[str],
    target: np.ndarray,
    mixes: Sequence[Mix],
    before: PaletteParams,
    after: PaletteParams,
) -> tuple[list[dict[str, Any]], list[float], list[float]]:
    """Each measured mix's colour as predicted before and after the refit, and the ΔE00s."""
    rows: list[dict[str, Any]] = []
    before_all, after_all = [], []
    for name, lab, mix in zip(names, target, mixes):
        lab_b = np.array(predict_lab(before, mix.ratios))
        lab_a = np.array(predict_lab(after, mix.ratios))
        de_b = float(color.delta_e00(lab_b, lab))
        de_a = float(color.delta_e00(lab_a, lab))
        before_all.append(de_b)
        after_all.append(de_a)
        rows.append(
            {
                "name": name,
                "measured_lab": [round(float(v), 2) for v in lab],
                "before_lab": [round(float(v), 2) for v in lab_b],
                "after_lab": [round(float(v), 2) for v in lab_a],
                "before_delta_e00": round(de_b, 2),
                "after_delta_e00": round(de_a, 2),
            }
        )
    return rows, before_all, after_all


def _refuse_another_colour(palette: PaletteParams, hexes: list[str], shift: np.ndarray) -> None:
    """Refuse a refit that would turn an inlet into another colour altogether."""
    worst = int(np.argmax(shift))
    if shift[worst] <= MAX_INLET_MOVE_DE00:
        return
    inlet = palette.inlets[worst]
    raise ConfigError(
        "measured colours",
        f"they would make inlet {inlet.name} ({inlet.color}) print as {hexes[worst]}, "
        f"ΔE00 {shift[worst]:.0f} from its current colour: another colour, not the same "
        "filament. Check that the inlet's colour is the filament's (type it anew if an "
        "earlier refit moved it), that the photo was read from the card's corners (pick them "
        "by hand if not) and that each colour belongs to its square; nothing was stored",
    )


def refit_palette(
    palette: PaletteParams,
    measured: Mapping[str, str | Sequence[float]] | None = None,
    *,
    extra_mixes: Sequence[Mix] = (),
    prior_weight: float = 0.02,
) -> RefitResult:
    """Refit the inlet colours of the mixing model to measured mixes.

    Parameters
    ----------
    palette
        The palette (its inlets' typed colours start the fit).
    measured
        Mix name → measured colour (hex / CIELAB text or an ``(L, a, b)``
        triple); default: the palette's stored ``measured_color`` values.
    extra_mixes
        Mixes that are not in the palette but were measured, e.g. the grid
        mixes of a full-gamut card (:func:`~..palette.gamut_mixes`): more
        data for the fit, named in ``measured`` like palette mixes.
    prior_weight
        Weight of each inlet's CIELAB distance from its typed colour against
        the distances of the measured mixes: small, so measurements decide.

    Returns
    -------
    RefitResult

    Raises
    ------
    ConfigError
        No measured mix, an unknown name / unreadable colour, or measurements that would
        move an inlet more than :data:`MAX_INLET_MOVE_DE00` from its current colour.
    """
    by_name = {m.name: m for m in extra_mixes}
    by_name.update({m.name: m for m in palette.mixes})
    names, target = _measured_targets(palette, measured, by_name)
    ratios = np.array([by_name[n].ratios for n in names], float)

    typed = np.array(
        [color.srgb_to_linear(np.array(color.hex_to_rgb(i.color))) for i in palette.inlets]
    )
    theta0 = _to_params(typed).ravel()
    shape = typed.shape

    typed_lab = color.srgb_to_lab(color.linear_to_srgb(typed))
    pure = np.eye(len(palette.inlets))

    def residuals(theta: np.ndarray) -> np.ndarray:
        lin = _from_params(theta.reshape(shape))
        lab = model_lab(lin, ratios)
        # The prior is on each inlet's own colour, in CIELAB like the data.
        prior = model_lab(lin, pure) - typed_lab
        return np.concatenate([(lab - target).ravel(), prior_weight * prior.ravel()])

    fit = least_squares(residuals, theta0, method="trf", x_scale=1.0, max_nfev=400)
    fitted = _from_params(fit.x.reshape(shape))
    hexes = [color.rgb_to_hex(color.linear_to_srgb(lin)) for lin in fitted]
    # An inlet the measurements did not move (by less than a just-noticeable
    # difference) keeps the colour the user typed, not a rounding of it.
    fitted_lab = color.srgb_to_lab(np.array([color.hex_to_rgb(h) for h in hexes]))
    shift = color.delta_e00(fitted_lab, typed_lab)
    _refuse_another_colour(palette, hexes, shift)
    moved = shift >= _UNMOVED_DE00
    hexes = [h if m else i.color for h, m, i in zip(hexes, moved, palette.inlets)]
    new_palette = dataclasses.replace(
        palette,
        inlets=tuple(Inlet(i.name, h) for i, h in zip(palette.inlets, hexes)),
    )
    # The prior's own figures: a calibrated palette is exact at its measurements.
    mixes, before_all, after_all = _mix_rows(
        names, target, [by_name[n] for n in names], uncalibrated(palette), uncalibrated(new_palette)
    )
    inlets = tuple(
        {"name": i.name, "before_hex": i.color, "after_hex": h}
        for i, h in zip(palette.inlets, hexes)
    )
    return RefitResult(
        palette=new_palette,
        inlets=inlets,
        mixes=tuple(mixes),
        mean_before=round(float(np.mean(before_all)), 3),
        mean_after=round(float(np.mean(after_all)), 3),
    )
