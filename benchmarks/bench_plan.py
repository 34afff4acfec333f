"""Benchmark of the colour plan (issue 3): time, memory and colour error.

Usage::

    .venv/bin/python benchmarks/bench_plan.py [--repeat N] [--slic] [--quick]

Prints markdown tables:

1. **Plan per grid** (the paper's 250×187, 500×500, 1000×1000): wall time and
   peak RSS of the whole ``python -m octoprint_impression plan`` process
   (median of ``--repeat`` runs) beside a baseline process that only imports
   the libraries, loads the image and runs one SLIC pass on the same grid;
   superpixels; the plan's mean ΔE00 against the resampled image beside the
   per-pixel baseline (every cell to its nearest mix among the same six mixes,
   no superpixels, no cleanup).
2. **Time per stage** from the plan's own stats.
3. **auto against the fixed six** on photographs from ``skimage.data``.
3a. **Modes and rendering intents** (issue 13) on eight photographs that ship
   with scikit-image: per configuration the plan's and the predicted print's
   mean ΔE00, the floor (every cell its nearest mix among the best k of the
   whole gamut, no regions), the lightness correlation of picture and plan /
   print after a 1 mm blur, and the mixes used.  Targets with the defaults on
   every photograph: print lightness r ≥ 0.85, print ΔE00 ≤ 1.2× the floor,
   at least 4 mixes.
3b. **Which filaments to load** (issue 13): ``suggest_spools`` for 40 spools and
   3 inlets against one SLIC pass on the same grid (target ≤ 10×).
4. With ``--slic``: scikit-image's ``slic`` against OpenCV's ``ximgproc``
   SLIC/SLICO on the same grids (time, superpixels, boundary recall on a
   synthetic image with known edges, colour error, and the plan's ΔE00).

   Measured on the same grids (``benchmarks/bench_plan.py --only-slic --repeat 5``;
   photos from skimage.data; 23-cell superpixels, compactness 10; boundary
   recall within one cell on a synthetic image of flat Voronoi cells plus noise;
   "ΔE00 to mean" is each cell against its superpixel's mean colour; CPU
   seconds, medians of 5, because the 2-core machine was shared and wall times
   swung by 3×)::

       grid       method     CPU s  superpixels  recall  ΔE00 to mean  plan ΔE00  merged
       250×187    skimage    0.066      1658      0.998      2.92        21.4        3
       250×187    cv2-slic   0.052      1811      0.999      2.54        21.3       12
       250×187    cv2-slico  0.064      1834      0.989      3.00        21.3        2
       500×500    skimage    0.363      9222      0.997      2.49        27.2       47
       500×500    cv2-slic   0.268      9824      0.999      2.15        27.1       70
       500×500    cv2-slico  0.356      9939      0.990      2.67        27.2       31
       1000×1000  skimage    1.44      38567      0.999      1.79        27.1       60
       1000×1000  cv2-slic   1.60      39753      0.999      1.59        27.1      134
       1000×1000  cv2-slico  2.03      39807      0.993      1.87        27.2       54

   They tie on time, boundary recall and the plan's colour error; OpenCV's SLIC
   has a lower error to the superpixel mean partly because it makes 6-9 % more
   superpixels, and it leaves two to four times as many small regions to merge.  We
   keep **scikit-image**: it segments only the painted cells (a ``mask``;
   OpenCV's segments transparent cells too) and its compactness is on the
   documented CIELAB scale of the ``image.compactness`` setting.  The OpenCV
   variants live here (:func:`slic_with`), not in the plugin.

Targets (issue 3): plan process ≤ 2× the baseline process; peak RSS ≤ 250 MB
at 500×500; plan ΔE00 within 15 % of the per-pixel baseline; auto ≥ 20 %
lower ΔE00 than the fixed six on photographs.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from common import (
    PHOTOS,
    markdown_table,
    median,
    run_child,
    save_test_image,
    test_image,
)

from octoprint_impression.core import color
from octoprint_impression.core.colorplan import planner as colorplan_module
from octoprint_impression.core.colorplan.planner import make_color_plan
from octoprint_impression.core.config import Settings, settings_from_dict
from octoprint_impression.core.image import segment
from octoprint_impression.core.image.grid import grid_spec, resample
from octoprint_impression.core.image.io import LoadedImage, load_image
from octoprint_impression.core.palette import palette_colors

PITCH_MM = 0.2  # default 0.4 mm line
#: (label, photo, (cols, rows))
GRIDS = [
    ("paper 250×187", "coffee", (250, 187)),
    ("500×500", "astronaut", (500, 500)),
    ("1000×1000", "astronaut", (1000, 1000)),
]

BASELINE = """
import sys, numpy, cv2, skimage, PIL, scipy
from PIL import Image
from octoprint_impression.core import color
from octoprint_impression.core.image.segment import superpixels
rgb = numpy.asarray(Image.open(sys.argv[1]).convert("RGB"), dtype=numpy.float32) / 255
lab = color.srgb_to_lab(rgb)
sp = superpixels(lab, numpy.ones(lab.shape[:2], bool), size_px=23.0, compactness=10.0, bands=False)
print(sp.count)
"""


def per_pixel_delta_e(lab: np.ndarray, paint: np.ndarray, mix_lab: np.ndarray) -> float:
    """Mean ΔE00 of every painted cell to its nearest mix (exact, on unique colours)."""
    pix = lab[paint]
    uniq, inverse = np.unique(np.round(pix, 3), axis=0, return_inverse=True)
    d = color.delta_e00(uniq[:, None, :], mix_lab[None, :, :]).min(axis=1)
    return float(d[inverse.ravel()].mean())


def resampled_lab(image: LoadedImage | str, settings: Settings):
    img = image if isinstance(image, LoadedImage) else load_image(image, max_pixels=10**9)
    rgb, paint = resample(img, grid_spec(img.source_size, settings))
    return color.srgb_to_lab(rgb), paint


def bench_grids(repeat: int, tmp: str, quick: bool) -> None:
    rows, stage_rows = [], []
    stages = None
    cand = {m.name: m.lab for m in colorplan_module.auto_candidates(Settings())}
    for label, photo, (cols, nrows) in GRIDS[:2] if quick else GRIDS:
        path = save_test_image(
            photo, os.path.join(tmp, f"{photo}_{cols}x{nrows}.png"), (cols, nrows)
        )
        width_mm = cols * PITCH_MM
        stats_path = os.path.join(tmp, "stats.json")
        runs = [
            run_child(
                [
                    "python",
                    "-m",
                    "octoprint_impression",
                    "plan",
                    path,
                    "--width-mm",
                    str(width_mm),
                    "--stats",
                    stats_path,
                ]
            )
            for _ in range(repeat)
        ]
        if any(r.returncode for r in runs):
            raise SystemExit(f"plan failed: {runs[0].stderr}")
        base = [run_child(["python", "-c", BASELINE, path]) for _ in range(repeat)]
        if any(r.returncode for r in base):
            raise SystemExit(f"baseline failed: {base[0].stderr}")
        with open(stats_path, encoding="utf-8") as fh:
            st = json.load(fh)
        settings = settings_from_dict({"placement": {"width_mm": width_mm}})
        lab, paint = resampled_lab(path, settings)
        # The per-pixel baseline uses the mixes the plan chose.
        px = per_pixel_delta_e(lab, paint, np.array([cand[n] for n in st["mixes"]]))
        plan_s, base_s = median([r.seconds for r in runs]), median([r.seconds for r in base])
        plan_cpu = median([r.cpu_seconds for r in runs])
        base_cpu = median([r.cpu_seconds for r in base])
        rows.append(
            [
                label,
                f"{st['grid'][0]}×{st['grid'][1]}",
                plan_s,
                base_s,
                plan_cpu,
                base_cpu,
                f"{plan_cpu / base_cpu:.2f}",
                max(r.peak_rss_mb for r in runs),
                max(r.peak_rss_mb for r in base),
                st["superpixels"],
                len(st["mixes"]),
                st["mean_delta_e00"],
                px,
                f"{100 * (st['mean_delta_e00'] / px - 1):+.0f} %",
            ]
        )
        stages = list(st["times_s"])
        stage_rows.append([label, *[st["times_s"][s] for s in stages], sum(st["times_s"].values())])
    print("### Plan per grid (default settings: k = 6, auto, perceptual intent)\n")
    print(
        "Whole processes (interpreter start, imports, load, plan, JSON out) against a baseline "
        "process that imports the libraries, loads the image and runs one SLIC pass.  CPU = "
        "user + system seconds of the child, the fairer figure when the machine is shared.\n"
    )
    print(
        markdown_table(
            [
                "grid",
                "cells",
                "plan wall s",
                "baseline wall s",
                "plan CPU s",
                "baseline CPU s",
                "CPU ratio",
                "plan RSS MB",
                "baseline RSS MB",
                "superpixels",
                "mixes used",
                "plan ΔE00",
                "per-pixel ΔE00",
                "plan vs per-pixel",
            ],
            rows,
        )
    )
    print("\n### Time per stage (s, from the plan's stats, one run)\n")
    print(markdown_table(["grid", *(stages or []), "total"], stage_rows))


CMYKW = {
    "inlets": [
        {"name": "Cyan", "color": "#00a0e0"},
        {"name": "Magenta", "color": "#e0007a"},
        {"name": "Yellow", "color": "#ffe000"},
        {"name": "Black", "color": "#202020"},
        {"name": "White", "color": "#f4f4f4"},
    ],
    "mixes": [{"name": "W", "ratios": [0, 0, 0, 0, 1]}],
}


def bench_auto(quick: bool) -> None:
    rows = []
    for name in PHOTOS[:1] if quick else PHOTOS:
        image = LoadedImage.from_array(test_image(name))
        col = {"intent": "colorimetric"}
        fixed_set = settings_from_dict(
            {"placement": {"width_mm": 100}, "image": {"palette_mode": "nearest", **col}}
        )
        auto_set = settings_from_dict(
            {"placement": {"width_mm": 100}, "image": {"palette_mode": "auto", **col}}
        )
        wide_set = settings_from_dict(
            {
                "placement": {"width_mm": 100},
                "image": {"palette_mode": "auto", **col},
                "palette": CMYKW,
            }
        )
        t0 = time.perf_counter()
        fixed = make_color_plan(image, fixed_set)
        t1 = time.perf_counter()
        auto = make_color_plan(image, auto_set)
        t2 = time.perf_counter()
        wide = make_color_plan(image, wide_set)
        t3 = time.perf_counter()
        lab, paint = resampled_lab(image, fixed_set)
        six = np.array([m.lab for m in palette_colors(fixed_set.palette)])
        chosen = np.array([m.lab for m in auto.mixes])
        f, a = fixed.stats["mean_delta_e00"], auto.stats["mean_delta_e00"]
        everything = np.array([m.lab for m in colorplan_module.auto_candidates(auto_set)])
        rows.append(
            [
                name,
                f"{fixed.grid[0]}×{fixed.grid[1]}",
                f,
                per_pixel_delta_e(lab, paint, six),
                a,
                per_pixel_delta_e(lab, paint, chosen),
                per_pixel_delta_e(lab, paint, everything),
                f"{100 * (1 - a / f):.0f} %",
                wide.stats["mean_delta_e00"],
                f"{100 * (1 - wide.stats['mean_delta_e00'] / f):.0f} %",
                t1 - t0,
                t2 - t1,
                t3 - t2,
                ", ".join(auto.stats["mixes"]),
            ]
        )
    print("\n### auto against the fixed six (k = 6, 100 mm wide, auto_step 0.1, colorimetric)\n")
    print(
        "CMY: the default three inlets, 66 candidates; 'all 66 per-pixel' is the floor any "
        "choice of mixes can reach.  CMYKW: five inlets (adds black and white), 1001 candidates.\n"
    )
    print(
        markdown_table(
            [
                "photo",
                "cells",
                "six ΔE00",
                "six per-pixel",
                "auto ΔE00",
                "auto per-pixel (same mixes)",
                "all 66 per-pixel",
                "auto lower by",
                "CMYKW auto ΔE00",
                "CMYKW lower by",
                "six s",
                "auto s",
                "CMYKW s",
                "auto chose",
            ],
            rows,
        )
    )


#: Photographs that ship inside installed packages (scikit-image's data directory):
#: (label, file name).  camera is a greyscale photograph (printed as grey mixes).
INTENT_PHOTOS = [
    ("astronaut", "astronaut.png"),
    ("chelsea", "chelsea.png"),
    ("coffee", "coffee.png"),
    ("rocket", "rocket.jpg"),
    ("motorcycle", "motorcycle_left.png"),
    ("hubble", "hubble_deep_field.jpg"),
    ("retina", "retina.jpg"),
    ("camera (grey)", "camera.png"),
]
#: (label, settings overrides) of the configurations compared; the first is the default.
INTENT_CONFIGS = [
    ("auto, perceptual (default)", {}),
    ("auto, colorimetric", {"image": {"intent": "colorimetric"}}),
    ("paper's six, perceptual", {"image": {"palette_mode": "nearest"}}),
    ("paper's six, colorimetric", {"image": {"palette_mode": "nearest", "intent": "colorimetric"}}),
    ("distinct, perceptual", {"image": {"palette_mode": "distinct"}}),
    ("distinct, colorimetric", {"image": {"palette_mode": "distinct", "intent": "colorimetric"}}),
]
INTENT_WIDTH_MM = 100.0
#: The blur of the lightness correlation ("is the structure still there").
BLUR_MM = 1.0


def _photo(file_name: str) -> LoadedImage:
    import skimage

    path = os.path.join(os.path.dirname(skimage.__file__), "data", file_name)
    return load_image(path, max_pixels=10**9)


def _blurred_corr(a: np.ndarray, b: np.ndarray, mask: np.ndarray, sigma_px: float) -> float:
    """Pearson correlation of two lightness maps blurred by a Gaussian (masked)."""
    from scipy.ndimage import gaussian_filter

    m = mask.astype(np.float64)
    den = np.maximum(gaussian_filter(m, sigma_px), 1e-9)
    fa = gaussian_filter(np.where(mask, a, 0.0), sigma_px) / den
    fb = gaussian_filter(np.where(mask, b, 0.0), sigma_px) / den
    x, y = fa[mask], fb[mask]
    if x.std() < 1e-9 or y.std() < 1e-9:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


def _plan_lightness_corr(plan, image: LoadedImage, settings: Settings) -> float:
    lab, paint = resampled_lab(image, settings)
    mix_l = np.array([m.lab[0] for m in plan.mixes])
    painted = (plan.cells >= 0) & paint
    plan_l = np.where(painted, mix_l[np.maximum(plan.cells, 0)], 0.0)
    return _blurred_corr(lab[..., 0], plan_l, painted, BLUR_MM / plan.cell_pitch_mm)


def _print_lightness_corr(ev, image: LoadedImage) -> float:
    from octoprint_impression.core.simulate.figures import image_on_grid

    top = ev.sim.renders["top"]
    src = image_on_grid(image.rgb, image.paint, top.grid, ev.rect_mm)
    src_l = color.srgb_to_lab(src.rgb8.astype(np.float64) / 255.0)[..., 0]
    printed = top.lab[..., 0]
    mask = src.paint & np.isfinite(printed)
    return _blurred_corr(src_l, np.nan_to_num(printed), mask, BLUR_MM * top.grid.px_per_mm)


def _floor(image: LoadedImage, settings: Settings) -> float:
    """Every cell its nearest mix among the best k of the whole gamut; no regions."""
    from octoprint_impression.core.image.mapping import choose_mixes

    lab, paint = resampled_lab(image, settings)
    cand = np.array([m.lab for m in colorplan_module.auto_candidates(settings)])
    cells = lab[paint]
    chosen, _ = choose_mixes(cells, np.ones(len(cells)), cand, settings.image.k)
    return per_pixel_delta_e(lab, paint, cand[chosen])


def bench_intent(quick: bool) -> list[dict]:
    """Per photograph, mode and intent: plan and predicted print against the picture."""
    from octoprint_impression.core.pipeline import preview

    photos = INTENT_PHOTOS[:2] if quick else INTENT_PHOTOS
    configs = INTENT_CONFIGS[:4] if quick else INTENT_CONFIGS
    rows, summary = [], []
    for label, file_name in photos:
        image = _photo(file_name)
        base = {"placement": {"width_mm": INTENT_WIDTH_MM}}
        floor = _floor(image, settings_from_dict(base))
        for name, over in configs:
            settings = settings_from_dict({**base, **over})
            t0 = time.perf_counter()
            res = preview(image, settings, predict=True)
            seconds = time.perf_counter() - t0
            plan, ev = res.plan, res.predicted
            printed = ev.figures["top"]["delta_e"]["mean"]
            row = {
                "photo": label,
                "config": name,
                "plan_de": plan.stats["mean_delta_e00"],
                "print_de": printed,
                "floor": floor,
                "plan_corr": _plan_lightness_corr(plan, image, settings),
                "print_corr": _print_lightness_corr(ev, image),
                "mixes": len(plan.mixes),
                "seconds": seconds,
            }
            summary.append(row)
            rows.append(
                [
                    label,
                    name,
                    row["plan_de"],
                    printed,
                    floor,
                    f"{printed / floor:.2f}",
                    f"{row['plan_corr']:.3f}",
                    f"{row['print_corr']:.3f}",
                    row["mixes"],
                    f"{seconds:.1f}",
                ]
            )
    print(
        f"\n### Modes and rendering intents on photographs ({INTENT_WIDTH_MM:g} mm wide, k = 6)\n"
    )
    print(
        "Plan ΔE00: every painted cell against its mix; print ΔE00: the simulated top layer "
        "of the job's own G-code (mixing-chamber lag included) against the picture; floor: "
        "every cell its nearest mix among the best 6 of the whole gamut (66 mixes), no "
        f"regions.  Lightness correlation: Pearson r of the picture's and the plan's (or "
        f"print's) CIELAB L* after a {BLUR_MM:g} mm Gaussian blur.  Targets for the default: "
        "print r ≥ 0.85, print ΔE00 ≤ 1.2 × floor, at least 4 mixes.\n"
    )
    print(
        markdown_table(
            [
                "photo",
                "configuration",
                "plan ΔE00",
                "print ΔE00",
                "floor ΔE00",
                "print / floor",
                "plan L* r",
                "print L* r",
                "mixes",
                "s",
            ],
            rows,
        )
    )
    by_config: dict[str, list[dict]] = {}
    for row in summary:
        by_config.setdefault(row["config"], []).append(row)
    agg = []
    for name, items in by_config.items():
        agg.append(
            [
                name,
                float(np.mean([r["print_de"] for r in items])),
                max(r["print_de"] / r["floor"] for r in items),
                min(r["print_corr"] for r in items),
                float(np.mean([r["print_corr"] for r in items])),
                min(r["mixes"] for r in items),
            ]
        )
    print("\n### Summary over the photographs\n")
    print(
        markdown_table(
            [
                "configuration",
                "mean print ΔE00",
                "worst print / floor",
                "lowest print L* r",
                "mean print L* r",
                "fewest mixes",
            ],
            agg,
        )
    )
    return summary


#: 40 filament colours of the kind a shop sells (name, nominal sRGB).
SPOOLS_40 = [
    ("Cyan", "#00a0e0"), ("Magenta", "#e0007a"), ("Yellow", "#ffe000"), ("Black", "#202020"),
    ("White", "#f4f4f4"), ("Red", "#d0202a"), ("Orange", "#f07818"), ("Green", "#20a040"),
    ("Blue", "#1840b0"), ("Navy", "#1a2350"), ("Sky", "#70b8e8"), ("Teal", "#008080"),
    ("Lime", "#9ad020"), ("Olive", "#707020"), ("Brown", "#6a4020"), ("Tan", "#c8a070"),
    ("Beige", "#e8d8b0"), ("Skin", "#f0c0a0"), ("Pink", "#f090b8"), ("Purple", "#6a2a90"),
    ("Violet", "#9060c0"), ("Grey", "#808080"), ("Silver", "#b8b8b8"), ("Dark grey", "#404040"),
    ("Gold", "#c8a020"), ("Mint", "#90e0c0"), ("Coral", "#f07060"), ("Maroon", "#701828"),
    ("Forest", "#205028"), ("Ochre", "#c08020"), ("Lavender", "#c0a8e0"), ("Turquoise", "#30c0c0"),
    ("Peach", "#f8b888"), ("Cream", "#f8f0d0"), ("Rust", "#a04018"), ("Plum", "#702050"),
    ("Steel", "#5878a0"), ("Sand", "#d8c090"), ("Ivory", "#fffff0"), ("Ruby", "#a01030"),
]  # fmt: skip
SUGGEST_PHOTOS = ["chelsea.png", "astronaut.png", "coffee.png"]


def bench_suggest(repeat: int, quick: bool) -> None:
    """The spool suggestion: 40 spools, 3 inlets, against one SLIC pass on the same grid."""
    from octoprint_impression.core.colorplan.planner import prepare_picture
    from octoprint_impression.core.config import Spool
    from octoprint_impression.core.suggest import suggest_spools

    spools = [Spool(n, h) for n, h in SPOOLS_40]
    settings = Settings()  # fitted to the bed: the grid a default job plans on
    rows = []
    for file_name in SUGGEST_PHOTOS[:1] if quick else SUGGEST_PHOTOS:
        image = _photo(file_name)
        prepared = prepare_picture(image, settings)
        lab = prepared.image8.image_lab()
        paint = prepared.image8.index >= 0
        slic_s, _ = _timed_call(
            lambda lab=lab, paint=paint: segment.superpixels(
                lab, paint, size_px=23.0, compactness=10.0, bands=False
            ),
            repeat,
        )
        sug_s, sug = _timed_call(
            lambda image=image: suggest_spools(image, spools, settings, 3, 5), repeat
        )
        best = sug.sets[0]
        # The full plan (cleanup included) of the best set, and of the default CMY.
        from octoprint_impression.core.config import settings_to_dict

        tree = settings_to_dict(settings)
        tree["palette"] = settings_to_dict(Settings(palette=best.palette))["palette"]
        full = make_color_plan(prepared, settings_from_dict(tree))
        cmy = make_color_plan(prepared, settings)
        rows.append(
            [
                file_name.split(".")[0],
                f"{prepared.spec.rows}×{prepared.spec.cols}",
                sug.stats["sets_total"],
                sug.stats["mixes_predicted"],
                slic_s,
                sug_s,
                f"{sug_s / slic_s:.1f}",
                ", ".join(best.names),
                best.mean_delta_e00,
                full.stats["mean_delta_e00"],
                cmy.stats["mean_delta_e00"],
            ]
        )
    print("\n### Which filaments to load: 40 spools, 3 inlets (default grid, fitted to the bed)\n")
    print(
        "suggest: the whole `suggest_spools` call (load, resample, SLIC, screen all sets on a "
        "sample, refine 40, plan the best 5) against one SLIC pass on the same grid, median of "
        f"{repeat}; target ≤ 10×.  Best set's ΔE00: the suggestion's figure (plan before cleanup) "
        "and the full plan with that palette, beside the default C/M/Y inlets.\n"
    )
    print(
        markdown_table(
            [
                "photo",
                "grid",
                "sets",
                "mixes predicted",
                "SLIC s",
                "suggest s",
                "ratio",
                "best set",
                "its ΔE00 (suggest)",
                "its ΔE00 (plan)",
                "C/M/Y plan ΔE00",
            ],
            rows,
        )
    )


def _timed_call(fn, repeat: int):
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return median(times), result


def _synthetic(n: int, seed: int = 0):
    """Flat Voronoi cells of random CIELAB colours plus noise; the true labels."""
    import cv2

    rng = np.random.default_rng(seed)
    mask = np.ones((n, n), np.uint8)
    for x, y in rng.integers(0, n, (max(8, n * n // 900), 2)):
        mask[y, x] = 0
    _, truth = cv2.distanceTransformWithLabels(mask, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_CCOMP)
    m = int(truth.max()) + 1
    cols = np.column_stack(
        [rng.uniform(30, 90, m), rng.uniform(-50, 50, m), rng.uniform(-50, 50, m)]
    )
    return cols[truth] + rng.normal(0, 4, (n, n, 3)), truth


def _boundaries(lab: np.ndarray) -> np.ndarray:
    b = np.zeros(lab.shape, bool)
    b[:, 1:] |= lab[:, 1:] != lab[:, :-1]
    b[1:, :] |= lab[1:] != lab[:-1]
    return b


#: The SLIC implementations compared: the plugin's and OpenCV's two.
SLIC_METHODS = ("skimage", "cv2-slic", "cv2-slico")


def slic_with(
    method: str, lab: np.ndarray, paint: np.ndarray, *, size_px: float, compactness: float
) -> segment.Superpixels:
    """Superpixels by ``method``: the plugin's (:func:`segment.superpixels`) or
    OpenCV's ``ximgproc`` SLIC / SLICO (its ``ruler`` given the same compactness)."""
    import cv2

    if method == "skimage":
        return segment.superpixels(
            lab, paint, size_px=size_px, compactness=compactness, bands=False
        )
    algo = cv2.ximgproc.SLICO if method == "cv2-slico" else cv2.ximgproc.SLIC
    region = max(2, round(float(np.sqrt(size_px))))
    engine = cv2.ximgproc.createSuperpixelSLIC(
        np.ascontiguousarray(lab, np.float32),
        algorithm=algo,
        region_size=region,
        ruler=float(compactness),
    )
    engine.iterate(10)
    engine.enforceLabelConnectivity(25)
    return segment.superpixels_from_labels(engine.getLabels(), lab, paint)


def bench_slic(repeat: int, quick: bool) -> None:
    import cv2

    rows = []
    for label, photo, (cols, nrows) in GRIDS[:2] if quick else GRIDS:
        lab = color.srgb_to_lab(test_image(photo, (cols, nrows)))
        paint = np.ones(lab.shape[:2], bool)
        synth, truth = _synthetic(max(cols, nrows))
        synth_paint = np.ones(truth.shape, bool)
        true_b = _boundaries(truth)
        image = LoadedImage.from_array(test_image(photo, (cols, nrows)))
        settings = settings_from_dict({"placement": {"width_mm": cols * PITCH_MM}})
        for method in SLIC_METHODS:
            times, cpu = [], []
            for _ in range(repeat):
                t0, c0 = time.perf_counter(), time.process_time()
                sp = slic_with(method, lab, paint, size_px=23, compactness=10)
                times.append(time.perf_counter() - t0)
                cpu.append(time.process_time() - c0)
            rng = np.random.default_rng(0)
            idx = rng.choice(
                lab.shape[0] * lab.shape[1], min(lab.size // 3, 200_000), replace=False
            )
            err = color.delta_e00(lab.reshape(-1, 3)[idx], sp.mean_lab[sp.labels.ravel()[idx]])
            ssp = slic_with(method, synth, synth_paint, size_px=23, compactness=10)
            near = cv2.dilate(_boundaries(ssp.labels).astype(np.uint8), np.ones((3, 3), np.uint8))
            recall = float((true_b & (near > 0)).sum() / true_b.sum())
            # The plan made with this SLIC: the colour-plan stage's one call swapped.
            old = colorplan_module.superpixels
            colorplan_module.superpixels = functools.partial(slic_with, method)
            try:
                plan = make_color_plan(image, settings)
            finally:
                colorplan_module.superpixels = old
            rows.append(
                [
                    label,
                    method,
                    median(times),
                    median(cpu),
                    sp.count,
                    recall,
                    float(err.mean()),
                    plan.stats["mean_delta_e00"],
                    plan.stats["regions_merged"],
                ]
            )
    print("\n### SLIC implementations (size 23 cells, compactness 10)\n")
    print(
        markdown_table(
            [
                "grid",
                "method",
                "wall s",
                "CPU s",
                "superpixels",
                "boundary recall",
                "ΔE00 to sp. mean",
                "plan ΔE00",
                "regions merged",
            ],
            rows,
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--slic", action="store_true", help="also compare SLIC implementations")
    parser.add_argument("--quick", action="store_true", help="skip the 1000×1000 grid")
    parser.add_argument("--only-slic", action="store_true", help="only the SLIC comparison")
    parser.add_argument(
        "--only-intent", action="store_true", help="only the modes/intents and suggestion tables"
    )
    args = parser.parse_args()
    if args.only_slic:
        bench_slic(args.repeat, args.quick)
        return
    if args.only_intent:
        bench_intent(args.quick)
        bench_suggest(args.repeat, args.quick)
        return
    print(
        "Colour-plan benchmark; SLIC in use: skimage; "
        f"{os.cpu_count()} CPUs; median of {args.repeat}\n"
    )
    with tempfile.TemporaryDirectory(prefix="bench-plan-") as tmp:
        bench_grids(args.repeat, tmp, args.quick)
    bench_auto(args.quick)
    bench_intent(args.quick)
    bench_suggest(args.repeat, args.quick)
    if args.slic:
        bench_slic(args.repeat, args.quick)


if __name__ == "__main__":
    main()
