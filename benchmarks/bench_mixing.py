"""Benchmark of the mixing model (issue 12): error out of sample, and speed.

Usage::

    .venv/bin/python benchmarks/bench_mixing.py [--data FITTING-SET.jsonl] [--meng] [--repeat N]

Prints markdown tables:

1. **Error per model family**, by cross-validation that leaves whole base
   filaments out: for each filament (a filament printed in several series,
   e.g. Prusa Orange under three hex colours, counts as one), the family's
   global constants are fitted (Nelder–Mead on the mean ΔE00) to the mixes
   that do not contain it, then the mixes that do are predicted.  Median,
   95th percentile and maximum ΔE00 of those predictions against the
   measurements, 2- and 3-filament mixes apart; beside it the error of the
   constants fitted to all mixes (in sample) and those constants.  The inputs
   are the filaments' hex colours as a user would type them (the data's own
   ``hex``), the targets the measured CIELAB.
2. **Prediction time**: the 66-mix gamut of 3 inlets (CMY, step 0.1) and the
   1001-mix gamut of 5 inlets (CMYKW), through ``palette.plan_mixes``, cold
   (spectra recovered: a new palette) and warm (cached), against one SLIC
   pass on a 500×500 grid in the same run.

The data: ``tests/data/filament-mixes/fitting-set.jsonl`` (from
prusa3d/prusa-fdm-mixer, MIT; see the README and LICENSE beside it), or
``--data``.  Targets (issue 12): median ΔE00 ≤ 5 and p95 ≤ 15 on mixes out of
sample; prediction well under one SLIC pass.

The model in use has two fitted constants; its body-reflectance floor (0.01)
was chosen among 1e-4, 1e-3, 3e-3, 1e-2 and 3e-2 by this same
cross-validation, so its out-of-sample figure could be slightly optimistic
(the row with floor 1e-4 shows by how much the choice helped);
``--nested-floor`` repeats the cross-validation with the floor chosen inside
each fold by an inner leave-one-filament-out on the training filaments only.  Its soft onset of
shares below 40 % (power 2.5) is not fitted (the data hold no share below
25 %, so an onset below 25 % leaves every prediction of the data unchanged):
among onsets at 25–40 % and powers 2–3 it gave the smallest ramp steps
(wider onsets, 50–60 %, were tried afterwards: C/M/Y steps 10.7–11.3 but a
median of 5.0–5.2, as they reach into the measured shares), and the rows with plain shares, with the onset at 25 % and with squared shares
(the model before) show what it costs and gains.  Three more columns: the
largest ΔE00 step along 5 % ramps between typical C, M and Y filaments, the
largest along 5 % ramps between 60 random filament pairs (L* ≥ 18, seeded), and
how far 2 % magenta moves a yellow.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))

from common import markdown_table, median, test_image  # noqa: E402

from octoprint_impression.core import color, mixing  # noqa: E402
from octoprint_impression.core.mixing import DEFAULT_MODEL, MixingModel  # noqa: E402

DEFAULT_DATA = os.path.join(
    os.path.dirname(HERE), "tests", "data", "filament-mixes", "fitting-set.jsonl"
)


@dataclass(frozen=True)
class Family:
    """A model family: a starting model and which of its constants are fitted."""

    label: str
    model: MixingModel
    fit: tuple[str, ...] = ()
    bounds: tuple[tuple[float, float], ...] = ()


#: The soft onset of small shares in use (a design choice for smooth ramps, not fitted).
ONSET = {"small_share": 0.4, "small_share_power": 2.5}


def families(meng: bool) -> list[Family]:
    km0 = MixingModel("kubelka-munk", surface_k1=0.0, surface_k2=0.0)
    # Saunderson's textbook k1 = 0.04, k2 = 0.6 (index about 1.5), not fitted.
    sa = MixingModel("kubelka-munk", surface_k1=0.04, surface_k2=0.6, additive_share=0.2)
    out = [
        Family(
            "previous: KM per linear-RGB channel, floor 1e-4",
            dataclasses.replace(km0, representation="linear-rgb", match_inlets=False),
        ),
        Family("linear-RGB average", MixingModel("linear", "linear-rgb")),
        Family(
            "Yule–Nielsen, linear RGB (n)",
            MixingModel("yule-nielsen", "linear-rgb", yn_n=3.5),
            ("yn_n",),
            ((1.0, 10.0),),
        ),
        Family(
            "KM, linear RGB + Saunderson (k1, k2)",
            dataclasses.replace(km0, representation="linear-rgb", surface_k1=0.02),
            ("surface_k1", "surface_k2"),
            ((0.0, 0.06), (0.0, 0.9)),
        ),
        Family(
            "KM, Otsu 2018 spectra + Saunderson (k1, k2)",
            dataclasses.replace(km0, surface_k1=0.02),
            ("surface_k1", "surface_k2"),
            ((0.0, 0.06), (0.0, 0.9)),
        ),
        Family(
            "KM, Smits 1999 spectra + Saunderson + averaged share (a)",
            dataclasses.replace(sa, representation="smits1999"),
            ("additive_share",),
            ((0.0, 1.0),),
        ),
        Family(
            "KM, Mallett 2019 spectra + Saunderson + averaged share (a)",
            dataclasses.replace(sa, representation="mallett2019"),
            ("additive_share",),
            ((0.0, 1.0),),
        ),
        Family(
            "KM, Otsu 2018 spectra + Saunderson + averaged share (a)",
            sa,
            ("additive_share",),
            ((0.0, 1.0),),
        ),
        Family(
            "**in use**: two-constant KM (S ∝ Y^p), Otsu 2018 + Saunderson + averaged share "
            "(p, a; body floor 0.01, soft onset below 40 % shares, power 2.5)",
            dataclasses.replace(sa, scatter_power=0.4, floor=0.01, **ONSET),
            ("scatter_power", "additive_share"),
            ((-3.0, 3.0), (0.0, 1.0)),
        ),
        Family(
            "two-constant KM as above, plain shares (no onset)",
            dataclasses.replace(sa, scatter_power=0.4, floor=0.01),
            ("scatter_power", "additive_share"),
            ((-3.0, 3.0), (0.0, 1.0)),
        ),
        Family(
            "two-constant KM as above, onset below 25 % (the data's smallest share), power 2.5",
            dataclasses.replace(
                sa, scatter_power=0.4, floor=0.01, small_share=0.25, small_share_power=2.5
            ),
            ("scatter_power", "additive_share"),
            ((-3.0, 3.0), (0.0, 1.0)),
        ),
        Family(
            "two-constant KM as above, squared shares instead of the onset (the model before)",
            dataclasses.replace(sa, scatter_power=0.2, floor=0.01, ratio_power=2.0),
            ("scatter_power", "additive_share"),
            ((-3.0, 3.0), (0.0, 1.0)),
        ),
        Family(
            "two-constant KM as in use, floor 1e-4 (p, a)",
            dataclasses.replace(sa, scatter_power=0.4, **ONSET),
            ("scatter_power", "additive_share"),
            ((-3.0, 3.0), (0.0, 1.0)),
        ),
        Family(
            "KM, Otsu 2018 + Saunderson + averaged share, all fitted (k1, k2, a)",
            sa,
            ("surface_k1", "surface_k2", "additive_share"),
            ((0.0, 0.08), (0.0, 0.95), (0.0, 1.0)),
        ),
    ]
    if meng:
        out.append(
            Family(
                "KM, Meng 2015 spectra + Saunderson + averaged share (a)",
                dataclasses.replace(sa, representation="meng2015"),
                ("additive_share",),
                ((0.0, 1.0),),
            )
        )
    return out


def describe(model: MixingModel) -> str:
    parts = [model.family, model.representation]
    if model.family == "yule-nielsen":
        parts.append(f"n={model.yn_n:g}")
    if model.family == "kubelka-munk":
        parts.append(f"k1={model.surface_k1:g} k2={model.surface_k2:g}")
        if model.scatter_power:
            parts.append(f"p={model.scatter_power:g}")
        parts.append(f"floor={model.floor:g}")
        if model.ratio_power != 1.0:
            parts.append(f"ratio power={model.ratio_power:g}")
        if model.small_share:
            parts.append(f"onset below {model.small_share:g} (power {model.small_share_power:g})")
    if model.additive_share:
        parts.append(f"a={model.additive_share:g}")
    return " ".join(parts)


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class Data:
    hexes: tuple[str, ...]  # every base filament's hex, the columns of ``weights``
    filament: tuple[str, ...]  # the filament (brand + name) of each column
    weights: np.ndarray  # (mixes, filaments) ratios
    target: np.ndarray  # (mixes, 3) measured CIELAB
    parts: np.ndarray  # (mixes,) number of filaments in the mix


def load(path: str) -> Data:
    with open(path, encoding="utf-8") as fh:
        rows = [json.loads(line) for line in fh if line.strip()]
    bases = [r for r in rows if len(r["combinations"]) == 1]
    hexes = tuple(r["hex"].lower() for r in bases)
    # "2 - Prusament PLA Prusa Orange": the series number is not the filament.
    filament = tuple(r.get("note", r["hex"]).split(" - ", 1)[-1] for r in bases)
    col = {h: i for i, h in enumerate(hexes)}
    mixes = [r for r in rows if len(r["combinations"]) > 1]
    w = np.zeros((len(mixes), len(hexes)))
    for i, r in enumerate(mixes):
        for c in r["combinations"]:
            w[i, col[c["hex"].lower()]] += float(c["ratio"])
    target = np.array([[r["lab"][k] for k in "Lab"] for r in mixes], float)
    parts = np.array([len(r["combinations"]) for r in mixes])
    return Data(hexes, filament, w, target, parts)


def predict(data: Data, model: MixingModel, rows: np.ndarray) -> np.ndarray:
    # One prepared set of all filaments: a mix's zero weights contribute
    # nothing, so this is exactly the prediction from its own filaments.
    return mixing.predict_lab(data.hexes, data.weights[rows], model)


def fit(data: Data, family: Family, rows: np.ndarray) -> MixingModel:
    if not family.fit:
        return family.model
    lo = np.array([b[0] for b in family.bounds])
    hi = np.array([b[1] for b in family.bounds])

    def model_at(x: np.ndarray) -> MixingModel:
        values = np.clip(x, lo, hi)
        return dataclasses.replace(family.model, **dict(zip(family.fit, map(float, values))))

    def loss(x: np.ndarray) -> float:
        m = model_at(x)
        return float(np.mean(color.delta_e00(predict(data, m, rows), data.target[rows])))

    x0 = np.array([getattr(family.model, p) for p in family.fit], float)
    res = minimize(loss, x0, method="Nelder-Mead", options={"xatol": 1e-3, "fatol": 1e-3})
    return model_at(res.x)


def cross_validate(data: Data, family: Family) -> tuple[np.ndarray, np.ndarray, MixingModel]:
    """(errors, parts) of every held-out prediction, and the model fitted to all."""
    errors, parts = [], []
    every = np.arange(len(data.target))
    for name in sorted(set(data.filament)):
        cols = [i for i, f in enumerate(data.filament) if f == name]
        test = every[(data.weights[:, cols] > 0).any(axis=1)]
        if not len(test):
            continue
        train = np.setdiff1d(every, test)
        model = fit(data, family, train)
        errors.append(color.delta_e00(predict(data, model, test), data.target[test]))
        parts.append(data.parts[test])
    full = fit(data, family, every)
    return np.concatenate(errors), np.concatenate(parts), full


def _folds(data: Data, rows: np.ndarray):
    """(test, train) row indices, one pair per filament left out of ``rows``."""
    for name in sorted(set(data.filament)):
        cols = [i for i, f in enumerate(data.filament) if f == name]
        test = rows[(data.weights[rows][:, cols] > 0).any(axis=1)]
        if len(test):
            yield test, np.setdiff1d(rows, test)


#: The body-reflectance floors the model's floor was chosen among.
FLOORS = (1e-4, 1e-3, 3e-3, 1e-2, 3e-2)


def nested_floor(data: Data, family: Family) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Cross-validation with the floor chosen inside each fold (nested).

    For each filament left out, every floor of :data:`FLOORS` is scored by a
    leave-one-filament-out cross-validation on the remaining filaments
    alone (mean ΔE00), the best is fitted to them, and the left-out mixes
    are predicted: the choice of the floor never sees them.
    """
    errors, parts, chosen = [], [], []
    for test, train in _folds(data, np.arange(len(data.target))):
        scores = []
        for floor in FLOORS:
            fam = dataclasses.replace(family, model=dataclasses.replace(family.model, floor=floor))
            inner = [
                color.delta_e00(predict(data, fit(data, fam, itrain), itest), data.target[itest])
                for itest, itrain in _folds(data, train)
            ]
            scores.append(float(np.mean(np.concatenate(inner))))
        floor = FLOORS[int(np.argmin(scores))]
        fam = dataclasses.replace(family, model=dataclasses.replace(family.model, floor=floor))
        model = fit(data, fam, train)
        errors.append(color.delta_e00(predict(data, model, test), data.target[test]))
        parts.append(data.parts[test])
        chosen.append(floor)
    return np.concatenate(errors), np.concatenate(parts), chosen


def _stats(e: np.ndarray) -> str:
    if not len(e):
        return "-"
    return f"{np.median(e):.1f} / {np.percentile(e, 95):.1f} / {e.max():.1f}"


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


def error_table(data: Data, fams: list[Family]) -> str:
    rows = []
    for fam in fams:
        t0 = time.perf_counter()
        err, parts, full = cross_validate(data, fam)
        inside = color.delta_e00(predict(data, full, np.arange(len(data.target))), data.target)
        constants = ", ".join(f"{p}={getattr(full, p):.3g}" for p in fam.fit) or "-"
        step, random_step, m2 = ramp_figures(full)
        rows.append(
            [
                fam.label,
                constants,
                _stats(err[parts == 2]),
                _stats(err[parts == 3]),
                f"{np.median(err):.1f} / {np.percentile(err, 95):.1f}",
                f"{np.median(inside):.1f} / {np.percentile(inside, 95):.1f}",
                f"{step:.1f}",
                f"{random_step:.1f}",
                f"{m2:.1f}",
            ]
        )
        sys.stderr.write(f"{fam.label}: {time.perf_counter() - t0:.0f} s\n")
    return markdown_table(
        [
            "family",
            "constants (fitted to all)",
            "2 filaments: median / p95 / max",
            "3 filaments: median / p95 / max",
            "all mixes: median / p95",
            "in sample: median / p95",
            "largest 5 % ramp step (C, M, Y)",
            "largest 5 % ramp step (60 random pairs)",
            "2 % M in Y: ΔE00 from Y",
        ],
        rows,
    )


# --------------------------------------------------------------------------- speed


def _slic_seconds(repeat: int) -> float:
    from octoprint_impression.core.image import segment

    lab = color.srgb_to_lab(test_image("chelsea", (500, 500)))
    paint = np.ones((500, 500), bool)

    def once() -> float:
        t0 = time.perf_counter()
        segment.superpixels(lab, paint, size_px=23, compactness=10)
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


def speed_table(fams: list[Family], repeat: int) -> str:
    from octoprint_impression.core import palette as palette_module

    slic_s = _slic_seconds(repeat)
    rows = []
    for fam in fams:
        if fam.model.representation == "meng2015":
            continue  # seconds a colour: cold times would say nothing new
        row = [fam.label]
        for pal in _palettes():
            mixes = palette_module.gamut_mixes(pal, 0.1)
            ratios = np.array([m.ratios for m in mixes], float)
            hexes = [i.color for i in pal.inlets]

            def cold(hexes=hexes, ratios=ratios, fam=fam) -> float:
                mixing._prepare.cache_clear()
                mixing._reflectance.cache_clear()
                t0 = time.perf_counter()
                mixing.predict_lab(hexes, ratios, fam.model)
                return time.perf_counter() - t0

            def warm(hexes=hexes, ratios=ratios, fam=fam) -> float:
                t0 = time.perf_counter()
                mixing.predict_lab(hexes, ratios, fam.model)
                return time.perf_counter() - t0

            c = median([cold() for _ in range(repeat)])
            w = median([warm() for _ in range(repeat)])
            row += [f"{1000 * c:.1f} / {1000 * w:.2f}", f"{c / slic_s:.3f} / {w / slic_s:.4f}"]
        rows.append(row)
    # And what the plugin calls: palette.plan_mixes with the model in use, cold.
    row = ["palette.plan_mixes (in use, with names and hex)"]
    for pal in _palettes():
        mixes = palette_module.gamut_mixes(pal, 0.1)

        def plan(pal=pal, mixes=mixes) -> float:
            mixing._prepare.cache_clear()
            mixing._reflectance.cache_clear()
            t0 = time.perf_counter()
            palette_module.plan_mixes(pal, mixes)
            return time.perf_counter() - t0

        c = median([plan() for _ in range(repeat)])
        row += [f"{1000 * c:.1f}", f"{c / slic_s:.3f}"]
    rows.append(row)
    head = (
        f"One SLIC pass on a 500×500 grid (chelsea, default method) in this run: "
        f"{1000 * slic_s:.0f} ms (median of {repeat}).\n\n"
    )
    return head + markdown_table(
        [
            "family",
            "66 mixes (3 inlets) ms cold / warm",
            "÷ SLIC",
            "1001 mixes (5 inlets) ms cold / warm",
            "÷ SLIC",
        ],
        rows,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=DEFAULT_DATA, help="the measured mixes (JSON lines)")
    parser.add_argument(
        "--meng",
        action="store_true",
        help="also Meng 2015 spectra (slow: seconds per colour, minutes in all)",
    )
    parser.add_argument("--repeat", type=int, default=5, help="timing repeats (median)")
    parser.add_argument("--quick", action="store_true", help="fewer timing repeats")
    parser.add_argument(
        "--nested-floor",
        action="store_true",
        help="also the model in use with its floor chosen by nested cross-validation "
        "(a few minutes)",
    )
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    if not os.path.isfile(args.data):
        sys.stderr.write(f"error: no data file {args.data}\n")
        return 2
    data = load(args.data)
    fams = families(args.meng)
    repeat = 3 if args.quick else args.repeat
    out = [
        f"Mixing model: {len(data.target)} measured mixes of {len(data.hexes)} base filaments "
        f"({len(set(data.filament))} distinct), `{os.path.basename(args.data)}`. ΔE00 of "
        "predictions for mixes containing a filament that was left out of the fit "
        "(leave-one-filament-out; a mix is predicted once per filament of it), then the "
        "same constants fitted to all mixes (in sample). Target: median ≤ 5, p95 ≤ 15 "
        f"out of sample. In use (`core/mixing.py`): {describe(DEFAULT_MODEL)}.",
        "",
        error_table(data, fams),
        "",
    ]
    if args.nested_floor:
        in_use = next(f for f in fams if f.label.startswith("**in use**"))
        err, parts, chosen = nested_floor(data, in_use)
        out += [
            "Model in use with its floor chosen inside each fold (nested "
            f"leave-one-filament-out among {', '.join(f'{f:g}' for f in FLOORS)}): "
            f"2 filaments {_stats(err[parts == 2])}, 3 filaments {_stats(err[parts == 3])}, "
            f"all mixes {np.median(err):.1f} / {np.percentile(err, 95):.1f}; floors chosen: "
            + ", ".join(f"{f:g} ×{chosen.count(f)}" for f in sorted(set(chosen)))
            + ".",
            "",
        ]
    out += [
        "Prediction time (`mixing.predict_lab`; cold: spectra recovered for a new set of "
        "inlets; warm: cached), as a ratio to one SLIC pass:",
        "",
        speed_table(fams, repeat),
        "",
    ]
    sys.stdout.write("\n".join(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
