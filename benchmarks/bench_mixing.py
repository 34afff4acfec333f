"""Benchmark of the mixing model: its error on filaments it never saw, and its speed.

Usage::

    .venv/bin/python benchmarks/bench_mixing.py [--data FITTING-SET.jsonl] [--quick] [--repeat N]
        [--no-nested] [--per-filament]

Prints markdown tables (docs/mixing-model.md explains them and quotes the figures):

1. **Nested leave-filaments-out**, the error the model reports: for each
   filament left out (every mix containing it; a filament printed in several
   series counts as one), the structure is chosen among :func:`structures`
   by an inner leave-one-filament-out on the other filaments alone (mean
   ΔE00), its constants are fitted to them, and only then are the left-out
   filament's mixes predicted.  Beside it prusa-fdm-mixer's v7 formula
   (:mod:`prusa_v7`, implemented from its README) on the same predictions;
   its constants were fitted to this very data set, so its figures here are
   in sample and flatter it.
2. **Every structure**, leave-one-filament-out on all filaments: what the
   choice of :data:`mixing.DEFAULT_MODEL` sees (the structure with the lowest
   mean wins, its constants fitted to all mixes), with the largest ΔE00
   steps along 5 % ramps and how far 2 % magenta moves a yellow.
3. **Leave-one-series-out**: the structure in use fitted to three of the
   data's four print series and judged on the fourth (whole batches of
   unseen filaments at once, one of them another brand): a harder shift than
   one filament, beside v7 (in sample).  A diagnostic, not part of any choice.
4. **Prediction time** of the 66-mix gamut of 3 inlets and the 1001-mix
   gamut of 5 inlets, cold and warm, against one SLIC pass.

With ``--per-filament`` it prints only the in-sample median ΔE00 per
filament of the model in use, plain Yule–Nielsen and v7 (seconds): the
fitting set holds two behaviours, Fiberlogy's mixes closer to averaged
light and Prusament's closer to Kubelka–Munk.

The data: ``tests/data/filament-mixes/fitting-set.jsonl`` (from
prusa3d/prusa-fdm-mixer, MIT; see the README and LICENSE beside it), or
``--data``.  The inputs are the filaments' hex colours as a user would type
them (the data's own ``hex``), the targets the measured CIELAB.  Targets:
median ΔE00 ≤ 7.0 and p95 ≤ 16 on unseen filaments (nested), below v7.
The nested run fits each structure about 170 times: ten minutes or so.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
import warnings
from collections import Counter

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))

import mixing_cv as cv  # noqa: E402
import prusa_v7  # noqa: E402
from common import markdown_table, median, test_image  # noqa: E402
from mixing_cv import Data, Family  # noqa: E402

from octoprint_impression.core import color, mixing  # noqa: E402
from octoprint_impression.core.mixing import DEFAULT_MODEL, MixingModel  # noqa: E402

DEFAULT_DATA = os.path.join(
    os.path.dirname(HERE), "tests", "data", "filament-mixes", "fitting-set.jsonl"
)

#: Soft onsets of small shares (a design choice for smooth ramps; the data
#: hold no share below 25 %, so an onset below 25 % changes no prediction of
#: them, while one below 40 % reaches into the measured 25 % and 33 %).
ONSET_40 = {"small_share": 0.4, "small_share_power": 2.5}
ONSET_25 = {"small_share": 0.25, "small_share_power": 2.5}
#: Bounds of the fitted constants.
BOUNDS = {
    "scatter_power": (-3.0, 3.0),
    "additive_share": (0.0, 1.0),
    "shadow": (-0.5, 0.5),
    "yn_n": (1.0, 10.0),
    "strength_chroma": (-5.0, 5.0),
    "strength_lightness": (-5.0, 5.0),
    "yn_blend": (0.0, 1.0),
}


def _family(label: str, model: MixingModel, *fit: str) -> Family:
    return Family(label, model, fit, tuple(BOUNDS[p] for p in fit))


def structures() -> list[Family]:
    """The structures the nested cross-validation chooses among.

    Kubelka–Munk on Otsu 2018 spectra with Saunderson's textbook surface
    (``k1`` 0.04, ``k2`` 0.6 for an index of about 1.5, not fitted) in
    several variants, Yule–Nielsen in spectra and in linear RGB with the
    layer shadow, and two references without fitted constants.
    """
    km = MixingModel("kubelka-munk", surface_k1=0.04, surface_k2=0.6, floor=0.01)
    km2 = dataclasses.replace(km, scatter_power=0.43, additive_share=0.17)
    return [
        _family("linear-RGB average (no constants)", MixingModel("linear", "linear-rgb")),
        _family(
            "KM per linear-RGB channel, floor 1e-4 (the first model; no constants)",
            MixingModel(
                "kubelka-munk", "linear-rgb", surface_k1=0.0, surface_k2=0.0, match_inlets=False
            ),
        ),
        _family(
            "Yule–Nielsen, linear RGB, layer shadow (n, s)",
            MixingModel("yule-nielsen", "linear-rgb", yn_n=3.0, shadow=0.05),
            "yn_n",
            "shadow",
        ),
        _family(
            "Yule–Nielsen, Otsu 2018 spectra, layer shadow (n, s)",
            MixingModel("yule-nielsen", "otsu2018", yn_n=3.0, shadow=0.05),
            "yn_n",
            "shadow",
        ),
        _family(
            "one-constant KM + averaged share, onset 40 % (a)",
            dataclasses.replace(km, additive_share=0.2, **ONSET_40),
            "additive_share",
        ),
        _family(
            "two-constant KM (S ∝ Y^p) + averaged share, onset 40 % (p, a)",
            dataclasses.replace(km2, **ONSET_40),
            "scatter_power",
            "additive_share",
        ),
        _family(
            "two-constant KM, onset 40 %, layer shadow (p, a, s)",
            dataclasses.replace(km2, shadow=0.05, **ONSET_40),
            "scatter_power",
            "additive_share",
            "shadow",
        ),
        _family(
            "two-constant KM, onset 25 % (p, a)",
            dataclasses.replace(km2, **ONSET_25),
            "scatter_power",
            "additive_share",
        ),
        _family(
            "two-constant KM, onset 25 %, layer shadow (p, a, s)",
            dataclasses.replace(km2, shadow=0.05, **ONSET_25),
            "scatter_power",
            "additive_share",
            "shadow",
        ),
        _family(
            "two-constant KM, onset 40 %, Saunderson k2 0.4 (p, a)",
            dataclasses.replace(km2, surface_k2=0.4, **ONSET_40),
            "scatter_power",
            "additive_share",
        ),
        _family(
            "two-constant KM, onset 40 %, body floor 1e-3 (p, a)",
            dataclasses.replace(km2, floor=1e-3, **ONSET_40),
            "scatter_power",
            "additive_share",
        ),
        # A filament's tinting strength from its own chroma and lightness
        # (the user gives a hex, nothing else); starts off zero because
        # Nelder–Mead's first steps scale with the start.
        _family(
            "two-constant KM, onset 40 %, tinting strength from C* and L* (p, a, qC, qL)",
            dataclasses.replace(km2, strength_chroma=0.3, strength_lightness=0.3, **ONSET_40),
            "scatter_power",
            "additive_share",
            "strength_chroma",
            "strength_lightness",
        ),
        # An ensemble averaged in CIELAB: Kubelka–Munk (Prusament's mixes
        # follow it) and Yule–Nielsen n = 3 in linear RGB (Fiberlogy's follow
        # that better), the share fitted.
        _family(
            "two-constant KM, onset 40 %, + Yule–Nielsen (n 3) share in CIELAB (p, a, b)",
            dataclasses.replace(km2, yn_blend=0.1, blend_n=3.0, **ONSET_40),
            "scatter_power",
            "additive_share",
            "yn_blend",
        ),
    ]


def describe(model: MixingModel) -> str:
    parts = [model.family, model.representation]
    if model.family == "yule-nielsen":
        parts.append(f"n={model.yn_n:.3g}")
    if model.family == "kubelka-munk":
        parts.append(f"k1={model.surface_k1:g} k2={model.surface_k2:g}")
        if model.scatter_power:
            parts.append(f"p={model.scatter_power:.3g}")
        parts.append(f"floor={model.floor:g}")
        if model.small_share:
            parts.append(f"onset below {model.small_share:g} (power {model.small_share_power:g})")
    if model.additive_share:
        parts.append(f"a={model.additive_share:.3g}")
    if model.shadow:
        parts.append(f"s={model.shadow:.3g}")
    if model.strength_chroma or model.strength_lightness:
        parts.append(f"qC={model.strength_chroma:.3g} qL={model.strength_lightness:.3g}")
    if model.yn_blend:
        parts.append(f"YN share {model.yn_blend:.3g} (n={model.blend_n:g})")
    return " ".join(parts)


def in_use(fams: list[Family], cache: cv.FitCache) -> tuple[Family, MixingModel]:
    """The structure with the lowest leave-one-filament-out mean, fitted to all mixes."""
    scores = [cv.mean_score(cv.cross_validate(cache.data, fam, cache)[0]) for fam in fams]
    best = fams[int(np.argmin(scores))]
    return best, cache.get(best, ())


def _stats(e: np.ndarray) -> str:
    if not len(e):
        return "-"
    return f"{np.median(e):.1f} / {np.percentile(e, 95):.1f} / {e.max():.1f}"


def _v7_errors(data: Data, rows: np.ndarray, peak: float) -> np.ndarray:
    return color.delta_e00(
        prusa_v7.predict_lab(data.hexes, data.weights[rows], peak), data.target[rows]
    )


def _fold_rows(data: Data) -> np.ndarray:
    """Every held-out prediction's mix, in the order of :func:`mixing_cv.folds`."""
    return np.concatenate([test for _, test in cv.folds(data)])


def nested_table(data: Data, fams: list[Family], cache: cv.FitCache) -> tuple[str, cv.Nested]:
    result = cv.nested(data, fams, cache, progress=lambda s: sys.stderr.write(s + "\n"))
    rows_of = _fold_rows(data)
    table = []
    for label, e, parts in [
        ("**prior: structure chosen inside each fold (nested)**", result.errors, result.parts),
        *[
            (label, _v7_errors(data, rows_of, peak), data.parts[rows_of])
            for label, peak in [
                ("prusa-fdm-mixer v7 as its README lists it (in sample)", prusa_v7.README_PEAK),
                (
                    "prusa-fdm-mixer v7 with its methodology's peak 1.375 (in sample; "
                    "reproduces the README's example #519e5f within 1)",
                    prusa_v7.METHODOLOGY_PEAK,
                ),
            ]
        ],
    ]:
        table.append(
            [
                label,
                _stats(e[parts == 2]),
                _stats(e[parts == 3]),
                f"{np.median(e):.1f} / {np.percentile(e, 95):.1f}",
                f"{np.mean(e):.2f}",
            ]
        )
    text = markdown_table(
        [
            "model",
            "2 filaments: median / p95 / max",
            "3 filaments: median / p95 / max",
            "all: median / p95",
            "mean",
        ],
        table,
    )
    chosen = Counter(result.chosen)
    text += "\n\nStructures the outer folds chose: " + "; ".join(
        f"{label} ×{n}" for label, n in chosen.most_common()
    )
    return text, result


# --------------------------------------------------------------------------- ramps


#: Typical C, M, Y filament colours (the plugin's defaults, Fiberlogy Easy PLA
#: as measured, process CMY).
CMY_SETS = (
    ("#00a0e0", "#e0007a", "#ffe000"),
    ("#009bc3", "#c9378c", "#f6b921"),
    ("#00aeef", "#ec008c", "#fff200"),
)


def _random_pairs(n: int = 60) -> list[tuple[str, str]]:
    """Seeded random filament pairs (L* ≥ 18: the darkest measured filament)."""
    rng = np.random.default_rng(0)
    out: list[tuple[str, str]] = []
    while len(out) < n:
        pair = tuple(f"#{v:06x}" for v in rng.integers(0, 0xFFFFFF, 2))
        lab = color.srgb_to_lab(np.array([color.hex_to_rgb(h) for h in pair], float))
        if (lab[:, 0] >= 18).all():
            out.append(pair)
    return out


def ramp_figures(model: MixingModel) -> tuple[float, float, float]:
    """Largest ΔE00 step of 5 % ramps between C, M, Y and between random pairs;
    ΔE00 of 2 % M in Y from Y."""
    t = np.linspace(0, 1, 21)[:, None]

    def worst(pairs) -> float:
        steps = [0.0]
        for a, b in pairs:
            labs = mixing.predict_lab((a, b), np.hstack([1 - t, t]), model)
            steps.append(float(color.delta_e00(labs[1:], labs[:-1]).max()))
        return max(steps)

    cmy = [(s[a], s[b]) for s in CMY_SETS for a, b in ((0, 1), (0, 2), (1, 2))]
    yellow = color.srgb_to_lab(np.array(color.hex_to_rgb("#ffe000")))
    m2 = mixing.predict_lab(("#e0007a", "#ffe000"), np.array([[2.0, 98.0]]), model)[0]
    return worst(cmy), worst(_random_pairs()), float(color.delta_e00(m2, yellow))


def structure_table(data: Data, fams: list[Family], cache: cv.FitCache) -> str:
    rows = []
    every = np.arange(len(data.target))
    for fam in fams:
        err, parts = cv.cross_validate(data, fam, cache)
        full = cache.get(fam, ())
        inside = cv.errors(data, full, every)
        constants = ", ".join(f"{p}={getattr(full, p):.3g}" for p in fam.fit) or "-"
        step, random_step, m2 = ramp_figures(full)
        rows.append(
            [
                fam.label,
                constants,
                _stats(err[parts == 2]),
                _stats(err[parts == 3]),
                f"{np.median(err):.1f} / {np.percentile(err, 95):.1f}",
                f"{np.mean(err):.2f}",
                f"{np.median(inside):.1f} / {np.percentile(inside, 95):.1f}",
                f"{step:.1f}",
                f"{random_step:.1f}",
                f"{m2:.1f}",
            ]
        )
    return markdown_table(
        [
            "structure",
            "constants (fitted to all)",
            "2 filaments: median / p95 / max",
            "3 filaments: median / p95 / max",
            "all: median / p95",
            "mean (the choice)",
            "in sample: median / p95",
            "largest 5 % ramp step (C, M, Y)",
            "largest 5 % ramp step (60 random pairs)",
            "2 % M in Y: ΔE00 from Y",
        ],
        rows,
    )


def series_table(path: str, data: Data, fam: Family) -> str:
    """Leave-one-series-out for ``fam`` beside v7 (the series is the note's number)."""
    with open(path, encoding="utf-8") as fh:
        rows = [json.loads(line) for line in fh if line.strip()]
    series_of = {
        r["hex"].lower(): r.get("note", "?").split(" - ", 1)[0]
        for r in rows
        if len(r["combinations"]) == 1
    }
    first = np.argmax(data.weights > 0, axis=1)
    mix_series = np.array([series_of[data.hexes[c]] for c in first])
    out = []
    for s in sorted(set(mix_series)):
        test = np.flatnonzero(mix_series == s)
        model = cv.fit(data, fam, np.flatnonzero(mix_series != s), fam.model)
        e = cv.errors(data, model, test)
        v7 = _v7_errors(data, test, prusa_v7.METHODOLOGY_PEAK)
        out.append([s, len(test), _stats(e), _stats(v7)])
    return markdown_table(
        ["series left out", "mixes", "prior: median / p95 / max", "v7 (in sample)"], out
    )


def filament_table(data: Data) -> str:
    """In-sample median ΔE00 per filament: the model in use, plain Yule–Nielsen, v7.

    A diagnostic of what no fold can fix: the mixes of one brand follow one
    rule and those of another brand another, whatever the constants.
    """
    every = np.arange(len(data.target))
    models = {
        "in use": cv.errors(data, DEFAULT_MODEL, every),
        "Yule–Nielsen n 3, linear RGB": cv.errors(
            data, MixingModel("yule-nielsen", "linear-rgb", yn_n=3.0), every
        ),
        "v7 (README steps)": _v7_errors(data, every, prusa_v7.README_PEAK),
    }
    rows = []
    for name in cv.filaments(data):
        test = cv.rows_with(data, name, every)
        rows.append([name, len(test), *(f"{np.median(e[test]):.1f}" for e in models.values())])
    return markdown_table(["filament", "mixes", *models], rows)


# --------------------------------------------------------------------------- speed


def _slic_seconds(repeat: int) -> float:
    from octoprint_impression.core.image import segment

    lab = color.srgb_to_lab(test_image("chelsea", (500, 500)))
    paint = np.ones((500, 500), bool)

    def once() -> float:
        t0 = time.perf_counter()
        segment.superpixels(lab, paint, size_px=23, compactness=10, bands=False)
        return time.perf_counter() - t0

    return median([once() for _ in range(repeat)])


def _palettes():
    from octoprint_impression.core.config import Inlet, Mix, PaletteParams

    cmykw = (("Cyan", "#00a0e0"), ("Magenta", "#e0007a"), ("Yellow", "#ffe000"))
    cmykw += (("Black", "#202020"), ("White", "#f4f4f4"))
    out = []
    for n in (3, 5):
        inlets = tuple(Inlet(name, hx) for name, hx in cmykw[:n])
        out.append(PaletteParams(inlets=inlets, mixes=(Mix("first", (1,) + (0,) * (n - 1)),)))
    return out


def _clear_caches() -> None:
    mixing._prepare.cache_clear()
    mixing._reflectance.cache_clear()


def speed_table(repeat: int) -> str:
    from octoprint_impression.core import palette as palette_module

    slic_s = _slic_seconds(repeat)
    row_model = [f"`mixing.predict_lab` ({describe(DEFAULT_MODEL)})"]
    row_plan = ["palette.plan_mixes (with names and hex), cold"]
    for pal in _palettes():
        mixes = palette_module.gamut_mixes(pal, 0.1)
        ratios = np.array([m.ratios for m in mixes], float)
        hexes = [i.color for i in pal.inlets]

        def predict(cold: bool, hexes=hexes, ratios=ratios) -> float:
            if cold:
                _clear_caches()
            t0 = time.perf_counter()
            mixing.predict_lab(hexes, ratios)
            return time.perf_counter() - t0

        def plan(pal=pal, mixes=mixes) -> float:
            _clear_caches()
            t0 = time.perf_counter()
            palette_module.plan_mixes(pal, mixes)
            return time.perf_counter() - t0

        c = median([predict(True) for _ in range(repeat)])
        w = median([predict(False) for _ in range(repeat)])
        p = median([plan() for _ in range(repeat)])
        row_model += [f"{1000 * c:.1f} / {1000 * w:.2f}", f"{c / slic_s:.3f} / {w / slic_s:.4f}"]
        row_plan += [f"{1000 * p:.1f}", f"{p / slic_s:.3f}"]
    head = (
        f"One SLIC pass on a 500×500 grid (chelsea, default method) in this run: "
        f"{1000 * slic_s:.0f} ms (median of {repeat}).\n\n"
    )
    return head + markdown_table(
        [
            "what",
            "66 mixes (3 inlets) ms cold / warm",
            "÷ SLIC",
            "1001 mixes (5 inlets) ms cold / warm",
            "÷ SLIC",
        ],
        [row_model, row_plan],
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=DEFAULT_DATA, help="the measured mixes (JSON lines)")
    parser.add_argument("--repeat", type=int, default=5, help="timing repeats (median)")
    parser.add_argument("--quick", action="store_true", help="fewer timing repeats")
    parser.add_argument(
        "--no-nested", action="store_true", help="skip the nested run (ten minutes or so)"
    )
    parser.add_argument(
        "--per-filament",
        action="store_true",
        help="print only the in-sample error per filament of the model in use, YN and v7",
    )
    # benchmarks/run.py still passes the flag of the nested floor run, which
    # the nested choice of the whole structure has replaced.
    parser.add_argument("--nested-floor", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    if not os.path.isfile(args.data):
        sys.stderr.write(f"error: no data file {args.data}\n")
        return 2
    data = cv.load(args.data)
    if args.per_filament:
        sys.stdout.write(filament_table(data) + "\n")
        return 0
    fams = structures()
    cache = cv.FitCache(data)
    best, fitted = in_use(fams, cache)
    same = describe(fitted) == describe(DEFAULT_MODEL)
    out = [
        f"Mixing model: {len(data.target)} measured mixes of {len(data.hexes)} base filaments "
        f"({len(set(data.filament))} distinct), `{os.path.basename(args.data)}`. Targets on "
        "unseen filaments: median ≤ 7.0, p95 ≤ 16 ΔE00, below prusa-fdm-mixer v7.",
        "",
        f"Structure chosen on all filaments: {best.label}; fitted to all mixes: "
        f"{describe(fitted)}. In use (`core/mixing.py`): {describe(DEFAULT_MODEL)}"
        + ("" if same else " (**differs: refit DEFAULT_MODEL**)")
        + ".",
        "",
    ]
    if not args.no_nested:
        text, _ = nested_table(data, fams, cache)
        out += ["Nested leave-filaments-out (ΔE00 of mixes of a filament left out):", "", text, ""]
    out += [
        "Every structure, leave-one-filament-out on all filaments:",
        "",
        structure_table(data, fams, cache),
        "",
        f"Leave-one-series-out ({best.label}):",
        "",
        series_table(args.data, data, best),
        "",
        "Prediction time (cold: spectra recovered for a new set of inlets; warm: cached), "
        "as a ratio to one SLIC pass:",
        "",
        speed_table(3 if args.quick else args.repeat),
        "",
    ]
    sys.stdout.write("\n".join(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
