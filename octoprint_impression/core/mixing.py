"""What a mix of filaments looks like: the mixing model, in one place.

Every colour decision of the plugin (the palette's swatches, the mixes "auto"
picks, the mapping, the colour order, the predicted print, the refit after a
swatch card) asks this module what a mix of inlets at some ratios prints.

Model in use (:data:`DEFAULT_MODEL`)
------------------------------------
**Two-constant Kubelka–Munk on reflectance spectra, with a Saunderson surface
term, a share of plain averaging and a layer shadow**, all from the filament
colours the user typed:

1. Each filament's sRGB colour becomes a plausible reflectance spectrum
   (colour-science's :func:`colour.recovery.XYZ_to_sd_Otsu2018`, a basis
   fitted to measured reflectances, 380–730 nm in 10 nm steps, a few
   milliseconds a colour and cached per colour).
2. The Saunderson correction removes the surface: a plastic reflects a few
   percent of the light at its surface whatever is inside (``k1``, 4 % for a
   refractive index of about 1.5) and reflects part of the light coming out
   back in (``k2``), so the body's own reflectance ``R∞`` is darker and more
   saturated than what a colorimeter sees (floored at ``floor``).
3. Kubelka–Munk mixes the bodies: ``K/S = (1 − R∞)² / (2 R∞)`` per
   wavelength, and the mix's ``K/S`` is the average of the filaments' weighted
   by their share and their scattering.  Scattering is not measured per
   filament (a user's filament is in no data set), so it is taken from the
   filament's lightness: ``S ∝ Y ** scatter_power`` (white pigment scatters,
   black absorbs: without it a quarter of black turns white into near black,
   which the measurements contradict).  A share below 40 % (``small_share``)
   tints with a soft onset, ``r · x^2.5 (1 + 2.5 (1 − x))`` for
   ``x = r / 0.4``, which meets the plain share at 40 % with the same slope:
   the data hold no share below 25 %, and with plain shares the first 5 % of
   a strong colourant moves the colour by up to 29 ΔE00 in one step.
4. A share of the result is the ratio-weighted average of the filaments'
   reflectances instead: a passive mixing chamber leaves stripes, and the data
   it was fitted to are layer-interleaved prints, both of which average light
   rather than pigment.
5. Boundaries between unlike filaments shade the print: the reflectance is
   scaled by ``1 − s (1 − Σ rᵢ²)``, darker the more often two neighbouring
   bits of the print differ, never for a pure filament.
6. The spectrum becomes CIE XYZ (CIE 1931 2°, D65) and CIELAB.  A correction
   linear in the ratios makes every pure inlet print exactly its own colour
   (the recovered spectrum and the floor can move it a little), without a
   jump anywhere on a ratio ramp.

Its three fitted constants (:data:`FITTED_CONSTANTS`: scattering power,
averaged share, shadow) come from the measured filament mixes in
``tests/data/filament-mixes`` (there are no per-filament constants), and its
structure was chosen among the other families :class:`MixingModel` can
express (linear-RGB averaging, Yule–Nielsen in linear RGB and in spectra,
Kubelka–Munk variants) by nested cross-validation that leaves whole
filaments out (``benchmarks/bench_mixing.py``, docs/mixing-model.md).  A
measured colour always wins over any prediction
(:func:`..palette.mix_lab`), and the swatch-card calibration
(:mod:`.calibration`) corrects this same model.

Predicting many mixes is one matrix product per step: the per-inlet spectra
and ``K/S`` are computed once per set of inlet colours (:func:`prepare`), and
:func:`predict_lab_sets` does the same for many sets of inlets at once.
"""

from __future__ import annotations

import dataclasses
import functools
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import color

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import colour

__all__ = [
    "DEFAULT_MODEL",
    "FAMILIES",
    "FITTED_CONSTANTS",
    "MixingModel",
    "PreparedInlets",
    "predict_lab",
    "predict_lab_linear",
    "predict_lab_sets",
    "prepare",
]

#: Mixing rules a :class:`MixingModel` can name.
FAMILIES = ("linear", "yule-nielsen", "kubelka-munk")
#: How a filament's colour becomes the vector that is mixed.
REPRESENTATIONS = ("linear-rgb", "otsu2018", "mallett2019", "smits1999", "meng2015")

# Lowest body reflectance: K/S of a channel at 0 would be infinite.
_R_FLOOR = 1e-4


@dataclass(frozen=True)
class MixingModel:
    """One mixing model: a rule, the space it mixes in, and its global constants.

    Attributes
    ----------
    family
        ``"linear"`` (average reflectances), ``"yule-nielsen"`` (average
        ``R**(1/yn_n)``) or ``"kubelka-munk"`` (add ``K/S``).
    representation
        ``"linear-rgb"`` (three channels of linear-light sRGB) or a spectral
        recovery from colour-science: ``"otsu2018"``, ``"mallett2019"``,
        ``"smits1999"``, ``"meng2015"`` (slow: about 2 s a colour).
    yn_n
        Yule–Nielsen exponent (1 is linear averaging).
    surface_k1, surface_k2
        Saunderson's external and internal surface reflectances
        (Kubelka–Munk only; 0 and 0 switch the surface term off).
    additive_share
        Share of the reflectance that is a plain ratio-weighted average
        (stripes, layers) rather than pigment mixing.
    scatter_power
        Two-constant Kubelka–Munk: a filament's scattering is taken as its
        luminance ``Y ** scatter_power`` (0 gives the single-constant model in
        which every filament scatters alike).
    floor
        Lowest body reflectance (a black channel's ``K/S`` stays finite).
    ratio_power
        Kubelka–Munk mixes ``ratio ** ratio_power`` (renormalised) instead
        of the ratios: above 1 a small share of a strong colourant tints
        less, so a ramp starts smoothly instead of with the steep first step
        of plain Kubelka–Munk.
    small_share
        Kubelka–Munk shares below this one tint with a soft onset (0: off):
        share ``r`` becomes ``r · x**k (1 + k (1 − x))``, ``x = r /
        small_share``, ``k = small_share_power`` (renormalised), which is 0
        at 0 and meets ``r`` with the same slope at ``small_share``, so a
        ratio ramp spreads the strong first steps of Kubelka–Munk over the
        shares below it while larger shares mix as they are.
    small_share_power
        The onset's steepness ``k`` (larger: flatter start, later rise).
    match_inlets
        Add the correction, linear in the ratios, that makes pure inlets
        print exactly their own colour.
    shadow
        Layer shadow: the mix's reflectance is scaled by ``1 − shadow · (1 −
        Σ rᵢ²)``, darkening it in proportion to the chance that two
        neighbouring bits of the print are different filaments (``1 − Σ
        rᵢ²``: 0 for a pure filament, 0.5 for an even pair, 2/3 for an even
        three; ``rᵢ`` the shares after the soft onset), the shading at boundaries of unlike filaments that
        prusa-fdm-mixer's README reports (5–10 % darker).  Continuous over
        the whole ratio simplex, unlike a weight that counts the filaments.
    strength_chroma, strength_lightness
        Kubelka–Munk tinting strength of a filament from its own colour:
        its share counts ``exp(strength_chroma · C*/100 +
        strength_lightness · (L* − 50)/100)`` times (``C*``, ``L*`` of the
        colour the user typed), on top of the scattering: with a positive
        ``strength_chroma`` a saturated filament (more colourant) dominates
        a mix more than its share does (0 and 0: every filament tints by its
        share and scattering alone).
    yn_blend
        Share of the CIELAB prediction taken from Yule–Nielsen in
        linear-light sRGB with exponent ``blend_n`` instead (an ensemble of
        two mixing rules whose errors differ; 0: off).
    blend_n
        The Yule–Nielsen exponent of that share.
    """

    family: str = "kubelka-munk"
    representation: str = "otsu2018"
    yn_n: float = 1.0
    surface_k1: float = 0.04
    surface_k2: float = 0.6
    additive_share: float = 0.0
    scatter_power: float = 0.0
    floor: float = _R_FLOOR
    ratio_power: float = 1.0
    small_share: float = 0.0
    small_share_power: float = 2.0
    match_inlets: bool = True
    shadow: float = 0.0
    strength_chroma: float = 0.0
    strength_lightness: float = 0.0
    yn_blend: float = 0.0
    blend_n: float = 3.0

    def __post_init__(self) -> None:
        if self.family not in FAMILIES:
            raise ValueError(f"unknown mixing family {self.family!r}")
        if self.representation not in REPRESENTATIONS:
            raise ValueError(f"unknown representation {self.representation!r}")


#: The model every part of the plugin uses: its structure was chosen by
#: nested cross-validation that leaves whole filaments out
#: (``benchmarks/bench_mixing.py``, docs/mixing-model.md): among thirteen
#: structures (Kubelka–Munk variants, with a tinting strength from the
#: filament's colour or a Yule–Nielsen share among them, Yule–Nielsen in
#: spectra and in linear RGB, plain averaging), each outer fold chose by an inner
#: leave-one-filament-out on the other filaments alone, and the mixes of the
#: filament left out were predicted only then: median ΔE00 4.7, p95 13.7
#: (prusa-fdm-mixer's v7, fitted to the same mixes, 7.0 / 16.4 in sample).
#: On all filaments the same choice falls on this structure, with the three
#: constants of :data:`FITTED_CONSTANTS` fitted to all mixes.  ``k1`` and
#: ``k2`` are the textbook Saunderson values for a surface of refractive index
#: about 1.5 (not fitted); ``floor`` 0.01 won over 1e-3 in the same choice.
#: The soft onset below 40 % shares (power 2.5) is a design choice for smooth
#: ramps, not a fit: the data hold no share below 25 %, and with plain shares
#: 2 % magenta moves a yellow by 18 ΔE00; the onset below 25 %, which leaves
#: every measured share alone, was a candidate and lost.
DEFAULT_MODEL = MixingModel(
    family="kubelka-munk",
    representation="otsu2018",
    surface_k1=0.04,
    surface_k2=0.6,
    scatter_power=0.432,
    additive_share=0.166,
    # The layer shadow (0.093 fitted, with scatter power 0.497 and averaged share 0.172)
    # wins the inner folds by 0.05 ΔE00 of mean error, but it darkens every three-filament
    # blend: the lightest mixes of a cyan/magenta/yellow palette fall to within 10 L* of a
    # night sky and a plan's stars lose their own mix.  Kept off until a measured
    # hotend shows it; the swatch-card calibration corrects what it would have.
    shadow=0.0,
    floor=0.01,
    small_share=0.4,
    small_share_power=2.5,
)
#: The constants of :data:`DEFAULT_MODEL` fitted to the measured mixes (the
#: rest of its structure was chosen, not fitted).
FITTED_CONSTANTS = ("scatter_power", "additive_share", "shadow")


# --------------------------------------------------------------------------- spectra


@functools.lru_cache(maxsize=8)
def _xyz_matrix(representation: str) -> np.ndarray:
    """``(W, 3)``: reflectance vector -> CIE XYZ with Y of a perfect white = 1."""
    if representation == "linear-rgb":
        return np.asarray(color._RGB_TO_XYZ).T.copy()
    shape = _shape(representation)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(shape)
    illuminant = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    m = cmfs.values * illuminant.values[:, None]
    return m / m[:, 1].sum()


def _shape(representation: str) -> colour.SpectralShape:
    from colour import recovery

    if representation == "otsu2018":
        return recovery.SPECTRAL_SHAPE_OTSU2018
    if representation == "mallett2019":
        return recovery.SPECTRAL_SHAPE_sRGB_MALLETT2019
    return colour.SpectralShape(380, 730, 10)


def _recover(linear: np.ndarray, representation: str) -> np.ndarray:
    """A reflectance vector whose colour is ``linear`` (linear-light sRGB)."""
    if representation == "linear-rgb":
        out = np.asarray(linear, dtype=np.float64)
    else:
        from colour import recovery

        xyz = linear @ np.asarray(color._RGB_TO_XYZ).T
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if representation == "otsu2018":
                sd = recovery.XYZ_to_sd_Otsu2018(xyz)
            elif representation == "mallett2019":
                sd = recovery.RGB_to_sd_Mallett2019(linear)
            elif representation == "smits1999":
                # Smits' primaries are defined on linear RGB.
                sd = recovery.RGB_to_sd_Smits1999(linear)
            else:
                sd = recovery.XYZ_to_sd_Meng2015(xyz)
            out = sd.copy().align(_shape(representation)).values
    return np.clip(np.asarray(out, dtype=np.float64), 0.0, 1.0)


@functools.lru_cache(maxsize=4096)
def _reflectance(hex_color: str, representation: str) -> np.ndarray:
    """A filament colour's reflectance vector (cached per colour: recovery is the slow part)."""
    linear = color.srgb_to_linear(np.asarray(color.hex_to_rgb(hex_color), dtype=np.float64))
    out = _recover(linear, representation)
    out.setflags(write=False)
    return out


# --------------------------------------------------------------------------- mixing


@dataclass(frozen=True)
class PreparedInlets:
    """Everything about a set of inlets that does not depend on the ratios.

    Attributes
    ----------
    model
        The model these were prepared for.
    reflectance
        ``(inlets, W)`` measured-side reflectance vectors.
    body
        ``(inlets, W)`` what is mixed: ``K/S`` (Kubelka–Munk),
        ``R ** (1/n)`` (Yule–Nielsen) or ``R`` (linear).
    scatter
        ``(inlets,)`` relative scattering (two-constant Kubelka–Munk), else ones.
    correction_xyz
        ``(inlets, 3)`` what each pure inlet's prediction lacks of its own
        colour, added in proportion to the ratios.
    own_linear
        ``(inlets, 3)`` the inlets' own colours, linear-light sRGB (what the
        Yule–Nielsen share of :attr:`MixingModel.yn_blend` mixes).
    """

    model: MixingModel
    reflectance: np.ndarray
    body: np.ndarray
    scatter: np.ndarray
    correction_xyz: np.ndarray
    own_linear: np.ndarray


def _remove_surface(r: np.ndarray, k1: float, k2: float) -> np.ndarray:
    """Saunderson inverted: measured reflectance -> body reflectance ``R∞``."""
    x = r - k1
    return x / ((1.0 - k1) * (1.0 - k2) + k2 * x)


def _add_surface(r_body: np.ndarray, k1: float, k2: float) -> np.ndarray:
    """Saunderson: body reflectance -> what a colorimeter sees."""
    return k1 + (1.0 - k1) * (1.0 - k2) * r_body / (1.0 - k2 * r_body)


def _soft_onset(x: np.ndarray, k: float) -> np.ndarray:
    """``x**k (1 + k (1 - x))`` below 1, 1 above: rises from 0 and meets 1 with slope 0."""
    x = np.clip(x, 0.0, 1.0)
    return x**k * (1.0 + k * (1.0 - x))


def _mix(prepared: PreparedInlets, weights: np.ndarray) -> np.ndarray:
    """Reflectance vectors ``(mixes, W)`` of normalised ``weights`` ``(mixes, inlets)``."""
    m = prepared.model
    average = weights @ prepared.reflectance
    # The shares that tint: what Kubelka–Munk mixes and what the shadow sees,
    # so a small share that hardly tints hardly shades either (else the
    # first steps of white into yellow would darken it).
    tint = weights
    if m.family == "linear":
        mixed = average
    elif m.family == "yule-nielsen":
        mixed = np.maximum(weights @ prepared.body, 0.0) ** m.yn_n
    else:
        ws = weights**m.ratio_power if m.ratio_power != 1.0 else weights
        if m.small_share:
            ws = ws * _soft_onset(weights / m.small_share, m.small_share_power)
        tint = ws / ws.sum(axis=-1, keepdims=True)
        ws = ws * prepared.scatter
        ws = ws / ws.sum(axis=-1, keepdims=True)
        ks = ws @ prepared.body
        body = 1.0 + ks - np.sqrt(ks * ks + 2.0 * ks)
        mixed = _add_surface(body, m.surface_k1, m.surface_k2)
    if m.additive_share and m.family != "linear":
        mixed = (1.0 - m.additive_share) * mixed + m.additive_share * average
    if m.shadow:
        # Boundaries between unlike filaments darken the print in
        # proportion to how often two neighbours differ (Gini–Simpson).
        unlike = 1.0 - (tint * tint).sum(axis=-1, keepdims=True)
        mixed = mixed * (1.0 - m.shadow * unlike)
    return mixed


def prepare(hexes: Sequence[str], model: MixingModel = DEFAULT_MODEL) -> PreparedInlets:
    """Per-inlet spectra and ``K/S`` for ``hexes`` under ``model`` (cached).

    Parameters
    ----------
    hexes
        The inlets' filament colours, ``#rrggbb``.
    model
        The mixing model.
    """
    return _prepare(tuple(h.lower() for h in hexes), model)


@functools.lru_cache(maxsize=64)
def _prepare(hexes: tuple[str, ...], model: MixingModel) -> PreparedInlets:
    refl = np.array([_reflectance(h, model.representation) for h in hexes])
    own = color.srgb_to_linear(np.array([color.hex_to_rgb(h) for h in hexes], dtype=np.float64))
    prepared = _build(refl, own, model)
    for a in (
        prepared.reflectance,
        prepared.body,
        prepared.scatter,
        prepared.correction_xyz,
        prepared.own_linear,
    ):
        a.setflags(write=False)
    return prepared


def _build(refl: np.ndarray, own_linear: np.ndarray, model: MixingModel) -> PreparedInlets:
    """:class:`PreparedInlets` from reflectance vectors and the inlets' own colours."""
    if model.family == "linear":
        body = refl
    elif model.family == "yule-nielsen":
        body = refl ** (1.0 / model.yn_n)
    else:
        r = np.clip(_remove_surface(refl, model.surface_k1, model.surface_k2), model.floor, 1.0)
        body = (1.0 - r) ** 2 / (2.0 * r)
    m_xyz = _xyz_matrix(model.representation)
    own_linear = np.asarray(own_linear, dtype=np.float64).reshape(len(refl), 3)
    own_xyz = own_linear @ np.asarray(color._RGB_TO_XYZ).T
    if model.scatter_power:
        scatter = np.clip(refl @ m_xyz[:, 1], 1e-3, 1.0) ** model.scatter_power
    else:
        scatter = np.ones(len(refl))
    if model.strength_chroma or model.strength_lightness:
        own_lab = _xyz_to_lab(own_xyz)
        chroma = np.hypot(own_lab[:, 1], own_lab[:, 2])
        scatter = scatter * np.exp(
            model.strength_chroma * chroma / 100.0
            + model.strength_lightness * (own_lab[:, 0] - 50.0) / 100.0
        )
    prepared = PreparedInlets(model, refl, body, scatter, np.zeros((len(refl), 3)), own_linear)
    if model.match_inlets:
        pure_xyz = _mix(prepared, np.eye(len(refl))) @ m_xyz
        prepared = dataclasses.replace(prepared, correction_xyz=own_xyz - pure_xyz)
    return prepared


def _lab(prepared: PreparedInlets, w: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """CIELAB of mixes ``w`` from the model's XYZ ``xyz``, with the Yule–Nielsen share."""
    lab = _xyz_to_lab(xyz)
    b = prepared.model.yn_blend
    if b:
        n = prepared.model.blend_n
        lin = np.maximum(w @ prepared.own_linear ** (1.0 / n), 0.0) ** n
        yn = _xyz_to_lab(lin @ np.asarray(color._RGB_TO_XYZ).T)
        lab = (1.0 - b) * lab + b * yn
    return lab


def _normalise(ratios: np.ndarray) -> np.ndarray:
    w = np.asarray(ratios, dtype=np.float64)
    if w.ndim == 1:
        w = w[None]
    return w / w.sum(axis=-1, keepdims=True)


def predict_xyz(prepared: PreparedInlets, ratios: np.ndarray) -> np.ndarray:
    """CIE XYZ (Y of white = 1) of mixes, ``ratios`` ``(mixes, inlets)`` any scale."""
    w = _normalise(ratios)
    xyz = _mix(prepared, w) @ _xyz_matrix(prepared.model.representation)
    return np.maximum(xyz + w @ prepared.correction_xyz, 0.0)


def predict_lab_linear(
    inlet_linear: np.ndarray, ratios: np.ndarray, model: MixingModel = DEFAULT_MODEL
) -> np.ndarray:
    """CIELAB of mixes from inlet colours given as linear-light sRGB floats.

    The same model as :func:`predict_lab` without rounding the inlets to hex
    colours and without the cache: what a fit of the inlet colours
    (:mod:`.calibration.refit`) needs.

    Parameters
    ----------
    inlet_linear
        ``(inlets, 3)`` linear-light sRGB, 0..1.
    ratios
        ``(mixes, inlets)``, any scale.
    model
        The mixing model.
    """
    lin = np.clip(np.asarray(inlet_linear, dtype=np.float64), 0.0, 1.0)
    refl = np.array([_recover_cached(tuple(row), model.representation) for row in lin])
    prepared = _build(refl, lin, model)
    return _lab(prepared, _normalise(ratios), predict_xyz(prepared, ratios))


@functools.lru_cache(maxsize=1024)
def _recover_cached(linear: tuple[float, ...], representation: str) -> np.ndarray:
    # A fit moves one inlet at a time: the others' spectra come from here.
    out = _recover(np.array(linear), representation)
    out.setflags(write=False)
    return out


def _xyz_to_lab(xyz: np.ndarray) -> np.ndarray:
    return colour.XYZ_to_Lab(xyz, illuminant=color.D65)


def predict_lab(
    hexes: Sequence[str], ratios: np.ndarray, model: MixingModel = DEFAULT_MODEL
) -> np.ndarray:
    """CIELAB (D65) the model predicts for mixes of filaments ``hexes``.

    Parameters
    ----------
    hexes
        The filaments' colours, ``#rrggbb``, one per inlet.
    ratios
        ``(mixes, inlets)`` or ``(inlets,)`` non-negative ratios, any scale,
        each row with a positive sum.
    model
        The mixing model (default: the one the plugin uses).

    Returns
    -------
    numpy.ndarray
        ``(mixes, 3)`` CIELAB.
    """
    prepared = prepare(hexes, model)
    return _lab(prepared, _normalise(ratios), predict_xyz(prepared, ratios))


def predict_lab_sets(
    inlet_sets: Sequence[Sequence[str]],
    ratios: np.ndarray,
    model: MixingModel = DEFAULT_MODEL,
    *,
    chunk_sets: int = 256,
) -> np.ndarray:
    """The same mixes for many sets of inlets at once (e.g. spools to load).

    Everything the model knows about an inlet depends on that inlet alone,
    so each distinct colour is prepared once and the sets are gathered from
    it; ``chunk_sets`` sets are computed per step to bound the memory.

    Parameters
    ----------
    inlet_sets
        ``S`` sets of ``n`` filament colours (``#rrggbb``), all the same ``n``.
    ratios
        ``(mixes, n)`` ratios, any scale, each row with a positive sum.
    model
        The mixing model.

    Returns
    -------
    numpy.ndarray
        ``(S, mixes, 3)`` CIELAB; ``[s]`` equals ``predict_lab(inlet_sets[s], ratios)``.
    """
    sets = [tuple(h.lower() for h in hexes) for hexes in inlet_sets]
    w = _normalise(ratios)
    if not sets:
        return np.zeros((0, len(w), 3))
    n = w.shape[1]
    if any(len(hexes) != n for hexes in sets):
        raise ValueError(f"every set needs {n} inlets, one per column of ratios")
    unique = tuple(sorted({h for hexes in sets for h in hexes}))
    every = _prepare(unique, model)
    column = {h: i for i, h in enumerate(unique)}
    index = np.array([[column[h] for h in hexes] for hexes in sets])
    m_xyz = _xyz_matrix(model.representation)
    out = np.empty((len(sets), len(w), 3))
    for start in range(0, len(sets), max(1, chunk_sets)):
        ii = index[start : start + chunk_sets]
        batch = PreparedInlets(
            model,
            every.reflectance[ii],
            every.body[ii],
            every.scatter[ii][:, None, :],
            every.correction_xyz[ii],
            every.own_linear[ii],
        )
        xyz = _mix(batch, w[None]) @ m_xyz + w[None] @ batch.correction_xyz
        out[start : start + len(ii)] = _lab(batch, w[None], np.maximum(xyz, 0.0))
    return out
