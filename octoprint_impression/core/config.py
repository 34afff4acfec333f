"""Every tunable of the pipeline, as frozen dataclasses with one home for defaults.

The same tree backs the plugin settings (``settings.plugins.impression``), the
slicing profiles, the CLI's ``--settings FILE`` / ``--set key=value`` and the
tests.  :func:`settings_from_dict` validates a nested ``dict`` (types, ranges,
choices, palette ratios) and raises :class:`ConfigError` naming the field;
:func:`settings_to_dict` is its inverse, so a round trip is lossless.

Units are in the names (``line_width_mm``, ``travel_speed_mm_s``).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Any, Optional, get_args, get_origin, get_type_hints

from .errors import ConfigError
from .overrides import apply_overrides
from .ratios import parse_ratios, ratios_problem

# The dataclass fields say Optional[X], not `X | None`: _from_dict resolves them with
# typing.get_type_hints, which evaluates the annotation strings and fails on Python 3.9.

__all__ = [
    "DIALECTS",
    "GAMUT_PALETTE_MODES",
    "HEX_COLOR_RE",
    "MARLIN_INPLACE",
    "MARLIN_VTOOLS",
    "ImageParams",
    "Inlet",
    "MachineParams",
    "Mix",
    "PaletteParams",
    "PlacementParams",
    "INTENTS",
    "PALETTE_MODES",
    "PrintParams",
    "RetractionParams",
    "Settings",
    "Spool",
    "SwitchAheadParams",
    "ToolpathParams",
    "apply_overrides",
    "field_schema",
    "papers_six",
    "parse_color",
    "settings_from_dict",
    "settings_to_dict",
]

#: The default dialect: T0 stays selected and each mix redefines it (M163/M164).
MARLIN_INPLACE = "marlin-inplace"
#: One Marlin virtual tool per mix (M163/M164, then T<n>).
MARLIN_VTOOLS = "marlin-vtools"
#: Firmware dialects the G-code writer knows (see ``core.gcode.dialects``).
DIALECTS = (MARLIN_INPLACE, MARLIN_VTOOLS, "marlin-direct", "reprapfirmware", "kalico")

#: An sRGB hex colour: group 1 the ``#`` (optional), group 2 the six digits.
HEX_COLOR_RE = re.compile(r"^(#?)([0-9a-fA-F]{6})$")
_LAB_RE = re.compile(
    r"^\s*(?:lab\s*\(\s*)?(-?\d+(?:\.\d+)?)\s*[, ]\s*(-?\d+(?:\.\d+)?)\s*[, ]\s*"
    r"(-?\d+(?:\.\d+)?)\s*\)?\s*$",
    re.IGNORECASE,
)


def parse_color(text: str) -> tuple[str, tuple[float, float, float]]:
    """Parse a colour given as sRGB hex or CIELAB.

    Parameters
    ----------
    text
        ``"#00a0e0"`` / ``"00a0e0"`` (sRGB) or ``"lab(55, -30, -40)"`` /
        ``"55,-30,-40"`` (CIELAB, D65).

    Returns
    -------
    kind, value
        ``("hex", (r, g, b))`` with components in 0..1, or
        ``("lab", (L, a, b))``.

    Raises
    ------
    ValueError
        If the text is neither form, or L is outside 0..100.
    """
    m = HEX_COLOR_RE.match(text.strip())
    if m:
        h = m.group(2)
        return "hex", tuple(int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4))  # type: ignore[return-value]
    m = _LAB_RE.match(text)
    if m:
        lab = tuple(float(g) for g in m.groups())
        if not 0.0 <= lab[0] <= 100.0:
            raise ValueError(f"CIELAB lightness must be within 0..100, got {lab[0]}")
        return "lab", lab  # type: ignore[return-value]
    raise ValueError(f"{text!r} is neither an sRGB hex colour (#rrggbb) nor CIELAB (L,a,b)")


def _rng(lo: float | None = None, hi: float | None = None, **kw: Any) -> dict[str, Any]:
    return {"min": lo, "max": hi, **kw}


# --------------------------------------------------------------------------- palette


@dataclass(frozen=True)
class Inlet:
    """One filament input of the mixing hotend."""

    name: str
    color: str = field(metadata={"color": True})  # sRGB hex of the filament


@dataclass(frozen=True)
class Mix:
    """A printable filament mix: one ratio per inlet (any scale, sum > 0).

    ``measured_color`` (sRGB hex or CIELAB text) wins over the colour the
    mixing model predicts; ``measured_date`` records when it was measured.
    """

    name: str
    ratios: tuple[float, ...]
    measured_color: Optional[str] = field(default=None, metadata={"color": True})
    measured_date: Optional[str] = None

    def normalised(self) -> tuple[float, ...]:
        """The ratios scaled to sum 1."""
        total = float(sum(self.ratios))
        return tuple(r / total for r in self.ratios)


def _default_inlets() -> tuple[Inlet, ...]:
    return (
        Inlet("Cyan", "#00a0e0"),
        Inlet("Magenta", "#e0007a"),
        Inlet("Yellow", "#ffe000"),
    )


def _default_mixes() -> tuple[Mix, ...]:
    # The paper's six: the three filaments and the three 50/50 pairs.
    return (
        Mix("C", (1.0, 0.0, 0.0)),
        Mix("M", (0.0, 1.0, 0.0)),
        Mix("Y", (0.0, 0.0, 1.0)),
        Mix("C+M", (0.5, 0.5, 0.0)),
        Mix("M+Y", (0.0, 0.5, 0.5)),
        Mix("C+Y", (0.5, 0.0, 0.5)),
    )


@dataclass(frozen=True)
class PaletteParams:
    """The printer's inlets (2 to 5) and the list of mixes it may print.

    ``measurements`` holds measured mixes that are not in ``mixes`` (the grid
    squares of a gamut card), each with its ``measured_color``: with the
    measured mixes of ``mixes`` they calibrate the mixing model
    (:mod:`.calibration.correction`).
    """

    inlets: tuple[Inlet, ...] = field(default_factory=_default_inlets)
    mixes: tuple[Mix, ...] = field(default_factory=_default_mixes)
    measurements: tuple[Mix, ...] = ()


def papers_six(n_inlets: int, names: tuple[str, ...] | None = None) -> tuple[Mix, ...]:
    """The paper's fixed mixes for ``n_inlets``: every filament and every 50/50 pair.

    For three inlets these are the paper's six (C, M, Y, C+M, M+Y, C+Y) with
    the default names; ``names`` gives the short inlet names to build others from.
    """
    short = names or (
        ("C", "M", "Y") if n_inlets == 3 else tuple(f"I{i + 1}" for i in range(n_inlets))
    )
    if n_inlets == 3 and names is None:
        return _default_mixes()
    singles = [
        Mix(short[i], tuple(1.0 if j == i else 0.0 for j in range(n_inlets)))
        for i in range(n_inlets)
    ]
    pairs = [
        Mix(f"{short[i]}+{short[j]}", tuple(0.5 if k in (i, j) else 0.0 for k in range(n_inlets)))
        for i in range(n_inlets)
        for j in range(i + 1, n_inlets)
    ]
    return (*singles, *pairs)


@dataclass(frozen=True)
class Spool:
    """A filament the user owns (not necessarily loaded): for "which filaments should I load?".

    ``measured_color`` (sRGB hex or CIELAB text), when given, is what a
    colorimeter read off a printed sample and wins over ``color``, the
    filament's nominal colour, in every prediction.
    """

    name: str
    color: str = field(metadata={"color": True})
    measured_color: Optional[str] = field(default=None, metadata={"color": True})


# --------------------------------------------------------------------------- image

PALETTE_MODES = ("auto", "nearest", "distinct")
#: The palette modes that choose from the whole mixing gamut, so a job may use ``image.k``
#: mixes however few the palette lists (``core.colorplan.modes`` checks this against its
#: table; here so that the plugin shell can ask without loading the pipeline).
GAMUT_PALETTE_MODES = frozenset({"auto"})
INTENTS = ("perceptual", "colorimetric")


@dataclass(frozen=True)
class ImageParams:
    """Colour-plan settings: superpixels, clustering, gamut mapping, cleanup."""

    k: int = field(default=6, metadata=_rng(2, 16))
    #: Mean superpixel size in print cells (the paper: 46,750 px / 2,028 ≈ 23).
    superpixel_size_px: float = field(default=23.0, metadata=_rng(4, 10000))
    #: SLIC compactness (balance of colour against space, scikit-image's scale).
    compactness: float = field(default=10.0, metadata=_rng(0.01, 1000))
    #: Superpixels that hold two colours at least this far apart (CIELAB,
    #: lightness weighted 2×) are cut along the edge at cell resolution, so a
    #: thin stroke gets superpixels of its own instead of being averaged into
    #: its ground (``core.image.edges``).  0: off.
    edge_contrast: float = field(default=15.0, metadata=_rng(0, 1000))
    #: Regions smaller than this are merged into their longest-border neighbour.
    #: With the perceptual intent and the look-alike merge on (the defaults), a
    #: star stays: a region of at least a line square's area (4 cells) whose
    #: contrast stands out from its surround's texture as a short stroke's must,
    #: printed as a dot.
    min_area_mm2: float = field(default=1.0, metadata=_rng(0, 10000))
    #: Regions from ``min_area_mm2`` up to this are merged too when a neighbour's
    #: mix renders them almost as well as their own (``merge_max_error``): fewer
    #: regions (less travel), the picture's structure kept.  At most
    #: ``min_area_mm2``: off.  In palette mode "distinct", whose mixes are not the
    #: nearest on purpose, a region is judged by its cluster's mean colour
    #: instead of its mix's.
    merge_area_mm2: float = field(default=30.0, metadata=_rng(0, 10000))
    #: The most such a merge may add to the region's mean colour error (ΔE00 with
    #: lightness weighted 2.5×, against what the superpixels aimed at).
    merge_max_error: float = field(default=6.0, metadata=_rng(0, 100))
    #: Smoothing of the superpixels' mixes (a Potts model, ``core.image.smooth``):
    #: what one cell edge of border between two mixes costs against the colour
    #: error (ΔE00 × cells, lightness weighted 2.5× in either intent).  A superpixel
    #: joins its neighbours' mix when that renders it almost as well: less
    #: speckle, fewer regions, less travel.  0: off.  In palette mode "distinct"
    #: superpixels move between clusters (judged by the clusters' centres) and
    #: each cluster keeps its own mix.
    border_cost: float = field(default=25.0, metadata=_rng(0, 1000))
    #: Beyond the paper: neighbouring superpixels alternate between their two
    #: nearest mixes so that the local average lands between them (error
    #: diffusion over the superpixel graph, ``core.image.dither``).  Replaces
    #: the smoothing and the look-alike merge, which would undo it.  Not in
    #: palette mode "distinct".  Off: measured, it gains at most 0.2 ΔE00 at
    #: 1-2 mm viewing blur for 1.5-2.4× the travel and 2-10× the retractions
    #: (``benchmarks/bench_picture.py --set image.dither=true``).
    dither: bool = False
    #: "auto": choose ``k`` mixes from the whole mixing gamut (and the palette's own
    #: mixes); "nearest"/"distinct": k-means clusters mapped onto the palette's mixes.
    palette_mode: str = field(default="auto", metadata={"choices": PALETTE_MODES})
    #: "colorimetric": match colours (least ΔE00); "perceptual": first compress the
    #: picture's lightness range and chroma into the printable gamut, keeping hue.
    intent: str = field(default="perceptual", metadata={"choices": INTENTS})
    #: Ratio step of the full mixing gamut searched by palette mode "auto".
    auto_step: float = field(default=0.1, metadata=_rng(0.05, 0.5))
    #: Refuse images with more pixels than this before decoding them.
    max_pixels: int = field(default=50_000_000, metadata=_rng(1, 500_000_000))
    seed: int = field(default=0, metadata=_rng(0, 2**31 - 1))


# --------------------------------------------------------------------------- placement


@dataclass(frozen=True)
class PlacementParams:
    """Size and position of the painting on the bed.

    Give ``width_mm`` or ``height_mm`` (the aspect ratio is kept); with neither, it
    fills the bed inside ``fit_margin_mm`` (at front and back at least 6 mm with a prime
    line).  ``center_x_mm`` / ``center_y_mm`` of ``None`` centre it on the bed.
    """

    width_mm: Optional[float] = field(default=None, metadata=_rng(1, 2000))
    height_mm: Optional[float] = field(default=None, metadata=_rng(1, 2000))
    fit_margin_mm: float = field(default=10.0, metadata=_rng(0, 500))
    center_x_mm: Optional[float] = field(default=None, metadata=_rng(-2000, 2000))
    center_y_mm: Optional[float] = field(default=None, metadata=_rng(-2000, 2000))
    #: Mirror left-right, for paintings shown from the build-plate side.
    mirror: bool = False


# --------------------------------------------------------------------------- print


@dataclass(frozen=True)
class PrintParams:
    """Extrusion geometry, temperatures and speeds."""

    #: One extruded line; the print grid's cell pitch is half of it.
    line_width_mm: float = field(default=0.4, metadata=_rng(0.1, 2.0))
    layer_height_mm: float = field(default=0.2, metadata=_rng(0.04, 1.0))
    first_layer_height_mm: float = field(default=0.3, metadata=_rng(0.04, 1.0))
    layers: int = field(default=3, metadata=_rng(1, 50))
    nozzle_temp_c: float = field(default=220.0, metadata=_rng(0, 400))
    bed_temp_c: float = field(default=60.0, metadata=_rng(0, 150))
    print_speed_mm_s: float = field(default=40.0, metadata=_rng(1, 500))
    first_layer_speed_mm_s: float = field(default=20.0, metadata=_rng(1, 500))
    travel_speed_mm_s: float = field(default=150.0, metadata=_rng(1, 1000))
    filament_diameter_mm: float = field(default=1.75, metadata=_rng(0.5, 5.0))
    flow: float = field(default=1.0, metadata=_rng(0.1, 3.0))
    prime_line: bool = True


@dataclass(frozen=True)
class RetractionParams:
    """Early retraction (the paper: 15 points before every path end)."""

    points: int = field(default=15, metadata=_rng(0, 500))
    length_mm: float = field(default=4.0, metadata=_rng(0, 20))
    speed_mm_s: float = field(default=35.0, metadata=_rng(1, 200))
    z_hop_mm: float = field(default=0.0, metadata=_rng(0, 10))


@dataclass(frozen=True)
class SwitchAheadParams:
    """When to command the next mix ahead of the current mix's end.

    ``points_single`` applies when the next mix is one filament,
    ``points_mixed`` when it blends two or more (the paper: 15 and 35).  A
    ``transition_volume_mm3`` other than ``None`` replaces both: the number of
    points is the volume divided by the volume extruded per point.
    """

    points_single: int = field(default=15, metadata=_rng(0, 1000))
    points_mixed: int = field(default=35, metadata=_rng(0, 1000))
    transition_volume_mm3: Optional[float] = field(default=None, metadata=_rng(0, 1000))


@dataclass(frozen=True)
class ToolpathParams:
    """Which path strategy and its knobs."""

    strategy: str = field(default="contour", metadata={"choices": ("contour", "walk")})
    #: Walker: use the 5×5 look-ahead of the paper's FIG. 3B–E.
    walk_lookahead: bool = True
    #: Walker: back steps (without extruding) tried at a dead end before breaking.
    walk_max_back_steps: int = field(default=6, metadata=_rng(0, 100))


_DEFAULT_START = "G28 ; home all axes\nG90 ; absolute positioning\n"
_DEFAULT_END = "M107 ; fan off\nM84 ; motors off\n"


@dataclass(frozen=True)
class MachineParams:
    """The printer: bed, firmware dialect and the admin's G-code templates.

    Start and end templates may use ``{nozzle_temp_c}``, ``{bed_temp_c}``,
    ``{bed_width_mm}``, ``{bed_depth_mm}``, ``{layers}`` and ``{name}``.
    """

    dialect: str = field(default=MARLIN_INPLACE, metadata={"choices": DIALECTS})
    bed_width_mm: float = field(default=200.0, metadata=_rng(10, 2000))
    bed_depth_mm: float = field(default=200.0, metadata=_rng(10, 2000))
    max_height_mm: float = field(default=200.0, metadata=_rng(1, 2000))
    #: Temperatures above this are refused (safety).
    max_temp_c: float = field(default=260.0, metadata=_rng(0, 450))
    #: The tool "marlin-inplace" redefines; the first virtual tool of "marlin-vtools".
    first_vtool: int = field(default=0, metadata=_rng(0, 63))
    start_gcode: str = _DEFAULT_START
    end_gcode: str = _DEFAULT_END
    #: The mix T0 gets after a print or a cancel ("1:0:0", one ratio per inlet); empty:
    #: the firmware's defaults (``core.gcode.restore``).
    after_print_mix: str = ""


@dataclass(frozen=True)
class Settings:
    """The whole tree; ``Settings()`` is the documented default printer."""

    palette: PaletteParams = field(default_factory=PaletteParams)
    image: ImageParams = field(default_factory=ImageParams)
    placement: PlacementParams = field(default_factory=PlacementParams)
    print: PrintParams = field(default_factory=PrintParams)
    retraction: RetractionParams = field(default_factory=RetractionParams)
    switch_ahead: SwitchAheadParams = field(default_factory=SwitchAheadParams)
    toolpath: ToolpathParams = field(default_factory=ToolpathParams)
    machine: MachineParams = field(default_factory=MachineParams)
    #: The user's filaments, for the suggestion of which ones to load.
    spools: tuple[Spool, ...] = ()


# --------------------------------------------------------------------------- (de)serialisation

_MAX_TEXT = 20_000  # G-code templates and names; guards settings against junk


def _coerce(value: Any, hint: Any, meta: dict[str, Any], where: str) -> Any:
    """Validate one value against its type hint and metadata."""
    origin = get_origin(hint)
    args = get_args(hint)
    if origin is not None and type(None) in args:  # Optional[...]
        if value is None:
            return None
        inner = [a for a in args if a is not type(None)][0]
        return _coerce(value, inner, meta, where)
    if dataclasses.is_dataclass(hint):
        return _from_dict(hint, value, where)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(where, "must be a list")
        item_hint = args[0]
        return tuple(_coerce(v, item_hint, {}, f"{where}[{i}]") for i, v in enumerate(value))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(where, f"must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(where, f"must be a whole number, got {value!r}")
        if isinstance(value, float) and not value.is_integer():
            raise ConfigError(where, f"must be a whole number, got {value!r}")
        value = int(value)
    elif hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(where, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(where, "must be a finite number")
    elif hint is str:
        if not isinstance(value, str):
            raise ConfigError(where, f"must be text, got {value!r}")
        if len(value) > _MAX_TEXT:
            raise ConfigError(where, f"is longer than {_MAX_TEXT} characters")
        if meta.get("color"):
            try:
                parse_color(value)
            except ValueError as exc:
                raise ConfigError(where, str(exc)) from None
    lo, hi = meta.get("min"), meta.get("max")
    if lo is not None and value < lo:
        raise ConfigError(where, f"must be at least {lo}, got {value}")
    if hi is not None and value > hi:
        raise ConfigError(where, f"must be at most {hi}, got {value}")
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(where, f"must be one of {', '.join(choices)}; got {value!r}")
    return value


def _from_dict(cls: Any, data: Any, where: str) -> Any:
    if isinstance(data, cls):
        return data
    if not isinstance(data, dict):
        raise ConfigError(where or "settings", "must be a mapping")
    hints = get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}" if where else str(unknown[0]), "unknown setting")
    kwargs = {}
    for name, f in known.items():
        path = f"{where}.{name}" if where else name
        if name in data:
            kwargs[name] = _coerce(data[name], hints[name], dict(f.metadata), path)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(path, "is required")  # e.g. an inlet without a name
    return cls(**kwargs)


def _check_palette(palette: PaletteParams) -> None:
    n = len(palette.inlets)
    if not 2 <= n <= 5:
        raise ConfigError("palette.inlets", f"a hotend has 2 to 5 inlets, got {n}")
    if not palette.mixes:
        raise ConfigError("palette.mixes", "at least one mix is needed")
    for i, mix in enumerate(palette.mixes):
        problem = ratios_problem(mix.ratios, n)
        if problem:
            raise ConfigError(f"palette.mixes[{i}].ratios", problem)
        if not mix.name.strip():
            raise ConfigError(f"palette.mixes[{i}].name", "must not be empty")
    for i, mix in enumerate(palette.measurements):
        where = f"palette.measurements[{i}]"
        if ratios_problem(mix.ratios, n):
            raise ConfigError(f"{where}.ratios", f"needs {n} non-negative ratios, not all zero")
        if not mix.measured_color:
            raise ConfigError(f"{where}.measured_color", "a measurement needs its colour")


#: Most spools a list may hold (the suggestion ranks every set of them).
MAX_SPOOLS = 60


def _check_spools(spools: tuple[Spool, ...]) -> None:
    if len(spools) > MAX_SPOOLS:
        raise ConfigError("spools", f"at most {MAX_SPOOLS} spools, got {len(spools)}")
    for i, spool in enumerate(spools):
        if not spool.name.strip():
            raise ConfigError(f"spools[{i}].name", "must not be empty")


def settings_from_dict(data: dict[str, Any] | None) -> Settings:
    """Build validated :class:`Settings` from a nested mapping.

    Missing keys take their defaults; unknown keys are refused.

    Raises
    ------
    ConfigError
        Naming the first offending field, e.g. ``image.k: must be at most 16``.
    """
    settings = _from_dict(Settings, data or {}, "")
    _check_palette(settings.palette)
    _check_spools(settings.spools)
    try:
        parse_ratios(settings.machine.after_print_mix, len(settings.palette.inlets))
    except ValueError as exc:
        raise ConfigError("machine.after_print_mix", str(exc)) from None
    p, m = settings.print, settings.machine
    for name in ("nozzle_temp_c", "bed_temp_c"):
        if getattr(p, name) > m.max_temp_c:
            raise ConfigError(f"print.{name}", f"exceeds machine.max_temp_c ({m.max_temp_c} °C)")
    if settings.placement.width_mm is not None and settings.placement.height_mm is not None:
        raise ConfigError("placement", "give width_mm or height_mm, not both")
    return settings


def settings_to_dict(settings: Settings) -> dict[str, Any]:
    """The inverse of :func:`settings_from_dict` (tuples become lists)."""

    def conv(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: conv(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, tuple):
            return [conv(x) for x in v]
        return v

    return conv(settings)


def field_schema() -> dict[str, dict[str, Any]]:
    """Type, range and choices of every scalar setting, keyed by its dotted name.

    The settings tab builds its inputs from this, so a type or range lives only
    here, in the dataclass fields.  The palette and the spools (lists of
    records) are not scalars and are left out.

    Returns
    -------
    dict
        ``{"image.k": {"type": "int", "optional": False, "min": 2, "max": 16}, ...}``;
        ``type`` is ``int``, ``float``, ``bool``, ``choice`` (with ``choices``) or
        ``text``; ``optional`` is True where ``None`` (empty) is allowed.

    Examples
    --------
    >>> field_schema()["image.k"]
    {'type': 'int', 'optional': False, 'min': 2, 'max': 16}
    >>> field_schema()["toolpath.strategy"]["choices"]
    ['contour', 'walk']
    """
    schema: dict[str, dict[str, Any]] = {}
    for group in dataclasses.fields(Settings):
        cls = get_type_hints(Settings)[group.name]
        if not dataclasses.is_dataclass(cls) or group.name == "palette":
            continue
        hints = get_type_hints(cls)
        for f in dataclasses.fields(cls):
            hint, optional = hints[f.name], False
            if get_origin(hint) is not None and type(None) in get_args(hint):
                optional = True
                hint = [a for a in get_args(hint) if a is not type(None)][0]
            if hint not in (bool, int, float, str):
                continue  # lists of records (edited by their own views)
            meta = dict(f.metadata)
            entry: dict[str, Any] = {"type": hint.__name__, "optional": optional}
            if hint is str:
                entry["type"] = "choice" if "choices" in meta else "text"
            if "choices" in meta:
                entry["choices"] = list(meta["choices"])
            for bound in ("min", "max"):
                if meta.get(bound) is not None:
                    entry[bound] = meta[bound]
            schema[f"{group.name}.{f.name}"] = entry
    return schema
