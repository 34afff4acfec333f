"""Every measurement of the project in one command; writes ``benchmarks/RESULTS.md``.

Usage::

    .venv/bin/python benchmarks/run.py            # full run (about 5-10 minutes)
    .venv/bin/python benchmarks/run.py --quick    # smoke run (under a minute; prints only)

For each test image (photographs and painting-like images that ship with
scikit-image, plus the paper's six squares) one child process converts it
through ``core.pipeline.convert`` with the default settings (the paper's six
mixes, contour paths, switch-ahead on), then, from the same colour plan or
toolpath, the variants: switch-ahead off, a calibrated 20 mm³ chamber with
and without switch-ahead, the "walk" strategy and palette mode "auto".
Every G-code file is simulated (``core.simulate.evaluate``): the predicted
top layer against the source (ΔE00), coverage, the wrong-colour area from
the mixing chamber's lag, travel, print time and the purge-tower baseline.
The peak RSS is that of the child process right after the first conversion
(so it is the conversion's own peak).  Nothing here is a test: it prints
tables and writes them; no figure is asserted.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import resource
import sys
import tempfile
import time
from typing import Any

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)

from common import markdown_table, run_child  # noqa: E402

RESULTS = os.path.join(HERE, "RESULTS.md")
#: A chamber volume for a hotend calibrated to a real mixing chamber (the
#: default assumes the paper's 35 points, about 0.56 mm³).
CALIBRATED_MM3 = 20.0

# (name, source, painting width in mm); sources are skimage.data files or "six".
FULL_CASES = [
    ("astronaut", "astronaut.png", 100),
    ("coffee", "coffee.png", 100),
    ("chelsea", "chelsea.png", 100),
    ("rocket", "rocket.jpg", 100),
    ("ihc (painting-like)", "ihc.png", 100),
    ("logo (flat, alpha)", "logo.png", 100),
    ("six squares", "six", 60),
]
QUICK_CASES = [("six squares", "six", 30), ("chelsea", "chelsea.png", 40)]
#: The large case: a 200 × 200 mm painting (on a 230 mm bed, so the prime line fits).
BIG_CASE = ("astronaut 200×200 mm", "astronaut.png", 200)
#: The per-issue scripts, run with ``--with-issue-benches``.
ISSUE_BENCHES = [
    ("bench_plan.py", ["--quick"], "Colour plan"),
    (
        "bench_toolpath.py",
        ["--width", "0"],
        "Toolpaths and G-code against the paper's intent, default size (fitted to the bed)",
    ),
    ("bench_toolpath.py", ["--width", "80"], "Toolpaths and G-code against the paper's intent"),
    ("bench_convert.py", ["--quick"], "Conversion, contour and walk"),
    (
        "bench_stages.py",
        ["--repeat", "5", "--photos", "coffee,astronaut,chelsea"],
        "The progressive preview's stages against one SLIC pass",
    ),
    ("bench_serial.py", ["--rounds", "2"], "Serial line rate while slicing"),
    ("bench_mixing.py", ["--quick", "--nested-floor"], "Mixing model"),
    ("bench_picture.py", [], "The picture: strokes, lightness structure, colour"),
    ("bench_calibration.py", ["--quick"], "Calibration: one photographed card against the hotend"),
]


# --------------------------------------------------------------------------- child


def _overrides(settings: Any, pairs: dict[str, Any]) -> Any:
    from octoprint_impression.core.config import (
        apply_overrides,
        settings_from_dict,
        settings_to_dict,
    )

    return settings_from_dict(apply_overrides(settings_to_dict(settings), pairs))


def _slim(figures: dict[str, Any]) -> dict[str, Any]:
    out = {k: v for k, v in figures.items() if k not in ("per_layer", "warnings")}
    return out


def _evaluate(path: str, settings: Any, image: Any, chamber: float | None) -> tuple[dict, float]:
    from octoprint_impression.core.simulate import SimParams, evaluate

    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    t0 = time.perf_counter()
    ev = evaluate(text, settings, image, SimParams(chamber_mm3=chamber))
    return _slim(ev.figures), time.perf_counter() - t0


def _write(toolpath: Any, settings: Any, path: str) -> tuple[dict, float]:
    from octoprint_impression.core.fileio import atomic_output
    from octoprint_impression.core.gcode.writer import write_gcode

    t0 = time.perf_counter()
    with atomic_output(path, "w") as fh:
        stats = write_gcode(toolpath, settings, fh)
    return stats.to_dict(), time.perf_counter() - t0


def child(case: dict[str, Any]) -> dict[str, Any]:
    """Measure one image (runs in its own process)."""
    from octoprint_impression.core.config import settings_from_dict
    from octoprint_impression.core.image.io import load_image
    from octoprint_impression.core.pipeline import convert
    from octoprint_impression.core.toolpath.planner import plan_toolpath

    settings = settings_from_dict(case["settings"])
    tmp = tempfile.mkdtemp(prefix="impression-bench-")
    out: dict[str, Any] = {"name": case["name"]}

    g_base = os.path.join(tmp, "base.gcode")
    t0 = time.perf_counter()
    res = convert(case["image"], settings, g_base)
    out["convert_s"] = time.perf_counter() - t0
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out["stats"] = {k: res.stats[k] for k in ("grid", "painting_mm", "times_s", "estimates")}
    out["mixes"] = [m["name"] for m in res.stats["mixes"]]
    out["bytes"] = os.path.getsize(g_base)
    image = load_image(case["image"], max_pixels=settings.image.max_pixels)
    out["image_px"] = list(image.source_size)
    base, out["simulate_s"] = _evaluate(g_base, settings, image, None)
    out["base"] = base
    if case.get("big"):
        return out
    chamber = base["chamber_mm3"]

    variants: dict[str, Any] = {}
    off = _overrides(settings, {"switch_ahead.points_single": 0, "switch_ahead.points_mixed": 0})
    path = os.path.join(tmp, "nosa.gcode")
    _write(res.toolpath, off, path)
    # The same chamber as the base run: without switch-ahead the default
    # (points_mixed × a point's volume) would be zero.
    variants["no_switch_ahead"] = _evaluate(path, off, image, chamber)[0]

    cal = _overrides(settings, {"switch_ahead.transition_volume_mm3": CALIBRATED_MM3})
    path = os.path.join(tmp, "cal.gcode")
    _write(res.toolpath, cal, path)
    variants["calibrated"] = _evaluate(path, cal, image, CALIBRATED_MM3)[0]
    variants["calibrated_off"] = _evaluate(
        os.path.join(tmp, "nosa.gcode"), off, image, CALIBRATED_MM3
    )[0]

    walk = _overrides(settings, {"toolpath.strategy": "walk"})
    t0 = time.perf_counter()
    tp = plan_toolpath(res.plan, walk)
    walk_tp_s = time.perf_counter() - t0
    path = os.path.join(tmp, "walk.gcode")
    est, walk_g_s = _write(tp, walk, path)
    variants["walk"] = {
        **_evaluate(path, walk, image, None)[0],
        "toolpath_s": walk_tp_s,
        "gcode_s": walk_g_s,
        "estimates": est,
    }

    auto = _overrides(settings, {"image.palette_mode": "auto", "image.intent": "perceptual"})
    path = os.path.join(tmp, "auto.gcode")
    t0 = time.perf_counter()
    res_auto = convert(case["image"], auto, path)
    variants["auto"] = {
        **_evaluate(path, auto, image, None)[0],
        "convert_s": time.perf_counter() - t0,
        "mixes": [m["name"] for m in res_auto.stats["mixes"]],
    }
    out["variants"] = variants
    out["peak_rss_all_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    for name in os.listdir(tmp):
        os.unlink(os.path.join(tmp, name))
    os.rmdir(tmp)
    return out


# --------------------------------------------------------------------------- parent


def _images(cases: list[tuple[str, str, int]], directory: str) -> list[dict[str, Any]]:
    """Write each case's image as a file and give it its settings."""
    from PIL import Image
    from skimage import data as skdata

    from octoprint_impression.core.config import Settings
    from octoprint_impression.core.palette import palette_colors

    data_dir = os.path.dirname(skdata.__file__)
    out = []
    for name, source, width in cases:
        path = os.path.join(directory, f"{len(out)}.png")
        if source == "six":
            # The paper's six squares: each square exactly one of the six mixes.
            colours = [m.rgb_hex for m in palette_colors(Settings().palette)]
            rgb = np.zeros((200, 300, 3), np.uint8)
            for i, hx in enumerate(colours):
                r, c = divmod(i, 3)
                rgb[r * 100 : (r + 1) * 100, c * 100 : (c + 1) * 100] = [
                    int(hx[k : k + 2], 16) for k in (1, 3, 5)
                ]
            Image.fromarray(rgb).save(path)
        else:
            Image.open(os.path.join(data_dir, source)).save(path)
        # The paper's six, the default before issue 13, so the "auto" columns (today's
        # default: auto, perceptual) show the gain beside it.
        settings: dict[str, Any] = {
            "placement": {"width_mm": width},
            "image": {"palette_mode": "nearest", "intent": "colorimetric"},
        }
        if width > 180:
            settings["machine"] = {"bed_width_mm": 230, "bed_depth_mm": 230}
        out.append({"name": name, "image": path, "settings": settings, "source": source})
    return out


def _run(case: dict[str, Any]) -> dict[str, Any]:
    run = run_child(["python", os.path.abspath(__file__), "--child", json.dumps(case)])
    if run.returncode != 0:
        raise SystemExit(f"benchmark child for {case['name']} failed:\n{run.stderr[-3000:]}")
    result = json.loads(run.stdout.strip().splitlines()[-1])
    result["child_s"] = run.seconds
    result["child_rss_mb"] = run.peak_rss_mb
    return result


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    names = ["numpy", "scipy", "scikit-image", "opencv-contrib-python-headless"]
    names += ["colour-science", "Pillow", "OctoPrint"]
    out = {}
    for n in names:
        try:
            out[n] = md.version(n)
        except md.PackageNotFoundError:
            out[n] = "-"
    return out


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _pct(a: float, b: float) -> str:
    return f"{100 * (a - b) / b:+.0f} %" if b else "-"


def _de(d: dict[str, Any] | None, key: str = "mean") -> str:
    if not d or d.get(key) is None:
        return "-"
    return f"{d[key]:.1f}"


def report(
    results: list[dict[str, Any]],
    big: dict[str, Any] | None,
    elapsed: float,
    quick: bool,
    load: tuple[float, float],
    extra: list[tuple[str, str]] | None = None,
) -> str:
    v = _versions()
    lines = [
        "# Benchmark results",
        "",
        f"Generated by `benchmarks/run.py{' --quick' if quick else ''}` on "
        f"{dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC in {elapsed / 60:.1f} min.",
        "",
        f"Machine: {_cpu()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}; "
        f"Python {platform.python_version()}; "
        + ", ".join(f"{k} {val}" for k, val in v.items())
        + f". Load average (1 min) {load[0]:.1f} at the start, {load[1]:.1f} at the end: "
        "times are wall times of one run each and grow with other work on the machine.",
        "",
        "Reproduce: `make serve` or `make test` once (creates `.venv`), then "
        "`.venv/bin/python benchmarks/run.py --with-issue-benches` (add `--quick` for a "
        "smoke run). README links this page; nothing copies it by hand.",
        "",
        "Settings unless stated: the paper's six mixes (C, M, Y and the 50/50 pairs; palette "
        'mode "nearest", colorimetric intent: the defaults before issue 13; the "auto" columns '
        "are today's defaults, auto with the perceptual intent), contour paths, 3 layers of "
        "0.4 mm lines, switch-ahead 15/35 points, "
        "early retraction 15 points, marlin-vtools. Images are from scikit-image's bundled "
        "data. Print times come from the one print-time model that the simulator and the "
        "writer's estimate (the time OctoPrint shows) share: moves planned as Marlin's planner "
        "plans them (1000 mm/s², 8 mm/s classic jerk per axis, look-ahead; heating not "
        "included), so the two columns agree to within 0.1 %.",
        "",
        "## Time per stage, memory and G-code size",
        "",
    ]
    rows = []
    for r in results + ([big] if big else []):
        t = r["stats"]["times_s"]
        est = r["stats"]["estimates"]
        b = r["base"]
        w, h = r["stats"]["painting_mm"]
        rows.append(
            [
                r["name"],
                f"{r['image_px'][0]}×{r['image_px'][1]}",
                f"{w:.0f}×{h:.0f}",
                "×".join(str(x) for x in r["stats"]["grid"]),
                f"{t['load_plan']:.2f}",
                f"{t['toolpath']:.2f}",
                f"{t['gcode']:.2f}",
                f"{t['total']:.2f}",
                f"{r['peak_rss_mb']:.0f}",
                f"{r['simulate_s']:.2f}",
                f"{b['gcode_lines']:,}",
                f"{r['bytes'] / 1e6:.1f}",
                f"{b['time_s'] / 60:.0f} / {est['estimated_print_time_s'] / 60:.0f}",
                f"{b['gcode_lines_per_s']:.1f}",
            ]
        )
    lines.append(
        markdown_table(
            [
                "image",
                "px",
                "mm",
                "grid",
                "load+plan s",
                "toolpath s",
                "G-code s",
                "convert s",
                "peak RSS MB",
                "simulate s",
                "G-code lines",
                "MB",
                "print min (sim / writer)",
                "lines per s of printing",
            ],
            rows,
        )  # fmt: skip
    )
    lines += [
        "",
        "## Fidelity: predicted top layer against the source (ΔE00)",
        "",
        "ΔE00 over the painted and covered pixels of the predicted top layer (8 px/mm) against "
        "the source resampled to the same grid. *Ceiling*: every print cell its nearest mix "
        "among the same mixes, drawn as perfect cells (the best those mixes can do at that "
        "size). Coverage: share of the painted area that gets material.",
        "",
    ]
    rows = []
    for r in results:
        b, a = r["base"], r["variants"]["auto"]
        rows.append(
            [
                r["name"],
                len(r["mixes"]),
                f"{_de(b['top'].get('delta_e'))} / {_de(b['top'].get('delta_e'), 'p95')}",
                _de(b.get("ceiling")),
                f"{100 * b['top']['coverage']:.1f}",
                len(a["mixes"]),
                f"{_de(a['top'].get('delta_e'))} / {_de(a['top'].get('delta_e'), 'p95')}",
                _de(a.get("ceiling")),
                _pct(a["top"]["delta_e"]["mean"], b["top"]["delta_e"]["mean"]),
                f"{_de(b['first'].get('delta_e'))}",
            ]
        )
    lines.append(
        markdown_table(
            [
                "image",
                "six: mixes used",
                "six: ΔE00 mean / p95",
                "six: ceiling",
                "coverage %",
                "auto: mixes",
                "auto: ΔE00 mean / p95",
                "auto: ceiling",
                "auto vs six",
                "first layer ΔE00 (six)",
            ],
            rows,
        )  # fmt: skip
    )
    lines += [
        "",
        "## Transitions: area printed in a wrong colour, switch-ahead on and off",
        "",
        "Mixing chamber simulated as plug flow: the deposited ratio is the one commanded one "
        "chamber volume earlier. *Default chamber*: the writer's own assumption "
        "(`switch_ahead.points_mixed` points of extrusion). *Calibrated*: "
        f"`switch_ahead.transition_volume_mm3 = {CALIBRATED_MM3:g}` for both the writer and "
        "the simulated chamber. Wrong area is summed over all layers (line length × width).",
        "",
    ]
    rows = []
    for r in results:
        b, var = r["base"], r["variants"]
        off, cal, cal_off = var["no_switch_ahead"], var["calibrated"], var["calibrated_off"]
        rows.append(
            [
                r["name"],
                b["mix_switches"],
                f"{b['chamber_mm3']:.2f}",
                f"{b['wrong_color_mm2']:.0f}",
                f"{off['wrong_color_mm2']:.0f}",
                _pct(b["wrong_color_mm2"], off["wrong_color_mm2"]),
                f"{cal['wrong_color_mm2']:.0f}",
                f"{cal_off['wrong_color_mm2']:.0f}",
                _pct(cal["wrong_color_mm2"], cal_off["wrong_color_mm2"]),
                f"{_de(b['top'].get('delta_e'))} / {_de(off['top'].get('delta_e'))}",
            ]
        )
    lines.append(
        markdown_table(
            [
                "image",
                "switches",
                "default chamber mm³",
                "wrong mm² (on)",
                "wrong mm² (off)",
                "on vs off",
                f"wrong mm² {CALIBRATED_MM3:g} mm³ (on)",
                f"wrong mm² {CALIBRATED_MM3:g} mm³ (off)",
                "on vs off",
                "top ΔE00 on / off",
            ],
            rows,
        )  # fmt: skip
    )
    lines += [
        "",
        "## No purge tower against a purge tower",
        "",
        "The same job with a tower beside the painting: each switch travels there, purges "
        "the given volume as a line of the layer's width and height at the layer's print "
        "speed, and travels back (no tower layers without a switch, no zig-zag: kind to the "
        "tower). Waste in grams of PLA (1.24 g/cm³); ours is the prime line only.",
        "",
    ]
    rows = []
    for r in results:
        b = r["base"]
        towers = {t["purge_mm3"]: t for t in b["purge_tower"]}
        row = [r["name"], b["mix_switches"], f"{b['waste_g']:.2f}"]
        for vol in (60.0, 90.0, 100.0):
            t = towers.get(vol)
            row.append(f"{t['waste_g']:.2f}" if t else "-")
        t90 = towers.get(90.0)
        row += [
            f"{b['time_s'] / 60:.1f}",
            f"{t90['time_s'] / 60:.1f}" if t90 else "-",
            f"{100 * (t90['time_ratio'] - 1):+.1f} %" if t90 else "-",
            f"{t90['tower_side_mm']:.0f}" if t90 else "-",
        ]
        rows.append(row)
    lines.append(
        markdown_table(
            [
                "image",
                "switches",
                "our waste g",
                "tower waste g (60 mm³)",
                "(90 mm³)",
                "(100 mm³)",
                "our print min",
                "with tower min (90 mm³)",
                "tower costs",
                "tower side mm",
            ],
            rows,
        )  # fmt: skip
    )
    lines += ["", "## Contour against walk", ""]
    rows = []
    for r in results:
        b, w = r["base"], r["variants"]["walk"]
        t = r["stats"]["times_s"]
        for name, f, tp_s, n_lines in (
            ("contour", b, t["toolpath"], b["gcode_lines"]),
            ("walk", w, w["toolpath_s"], w["gcode_lines"]),
        ):
            rows.append(
                [
                    r["name"],
                    name,
                    f"{tp_s:.2f}",
                    f"{n_lines:,}",
                    f"{100 * f['travel_share']:.1f}",
                    f["travels_over_2mm_unretracted"],
                    f["retractions"],
                    f"{f['time_s'] / 60:.1f}",
                    f"{100 * f['top']['coverage']:.1f}",
                    _de(f["top"].get("delta_e")),
                    f"{f['gcode_lines_per_s']:.1f}",
                ]
            )
    lines.append(
        markdown_table(
            [
                "image",
                "strategy",
                "toolpath s",
                "G-code lines",
                "travel % of path",
                "travels > 2 mm unretracted",
                "retractions",
                "print min",
                "coverage %",
                "top ΔE00",
                "lines per s",
            ],
            rows,
        )  # fmt: skip
    )
    for title, text in extra or []:
        lines += ["", f"## {title}", "", text.strip()]
    lines.append("")
    return "\n".join(lines)


def _issue_headings() -> list[str]:
    """The section heading of every per-issue script run, as the report writes them."""
    return [
        f"## {title} (`{' '.join([f'benchmarks/{script}', *args])}`)"
        for script, args, title in ISSUE_BENCHES
    ]


def _only_issue_bench(script: str, out: str) -> int:
    """Rerun one per-issue script and replace (or append) its sections in ``out``.

    A script listed more than once (with different arguments) runs each time.
    """
    from octoprint_impression.core.fileio import atomic_output

    match = [b for b in ISSUE_BENCHES if b[0] == script]
    if not match:
        names = ", ".join(dict.fromkeys(b[0] for b in ISSUE_BENCHES))
        sys.stderr.write(f"error: {script} is not one of {names}\n")
        return 2
    for script, script_args, title in match:
        cmd = " ".join([f"benchmarks/{script}", *script_args])
        run = run_child(["python", os.path.join(HERE, script), *script_args])
        if run.returncode != 0:
            sys.stderr.write(f"error: {cmd} failed:\n{run.stderr[-2000:]}\n")
            return 2
        heading = f"## {title} (`{cmd}`)"
        section = f"{heading}\n\n{run.stdout.strip()}\n"
        text = ""
        if os.path.exists(out):
            with open(out, encoding="utf-8") as fh:
                text = fh.read()
        if heading in text:
            head, rest = text.split(heading, 1)
            # The section runs to the next script's heading: a script prints "## "
            # headings of its own, which are part of its section.
            ends = [rest.find(f"\n{h}") for h in _issue_headings() if h != heading]
            nxt = min((e for e in ends if e >= 0), default=-1)
            tail = rest[nxt + 1 :] if nxt >= 0 else ""
            text = f"{head}{section}" + (f"\n{tail}" if tail else "")
        else:
            text = f"{text.rstrip()}\n\n{section}"
        with atomic_output(out, "w") as fh:
            fh.write(text)
        sys.stdout.write(section)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a small smoke run (~1 min)")
    parser.add_argument(
        "--out",
        help="where to write the results (default benchmarks/RESULTS.md; with --quick "
        "nothing is written unless --out is given, so a smoke run never replaces the "
        "full results)",
    )
    parser.add_argument(
        "--with-issue-benches",
        action="store_true",
        help="also run bench_plan.py, bench_toolpath.py, bench_convert.py, "
        "bench_serial.py and bench_mixing.py (short settings) and append their tables",
    )
    parser.add_argument(
        "--only-issue-bench",
        metavar="SCRIPT",
        help="run just this one of the per-issue scripts (e.g. bench_mixing.py) and replace "
        "its section of RESULTS.md (or --out), leaving the rest as it is",
    )
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        sys.stdout.write(json.dumps(child(json.loads(args.child))) + "\n")
        return 0
    if args.only_issue_bench:
        return _only_issue_bench(args.only_issue_bench, args.out or RESULTS)
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="impression-bench-") as tmp:
        cases = _images(QUICK_CASES if args.quick else FULL_CASES, tmp)
        results = []
        for case in cases:
            sys.stderr.write(f"measuring {case['name']} …\n")
            results.append(_run(case))
        big = None
        if not args.quick:
            sys.stderr.write(f"measuring {BIG_CASE[0]} …\n")
            (case,) = _images([BIG_CASE], tmp)
            case["big"] = True
            big = _run(case)
    extra = []
    if args.with_issue_benches:
        for script, script_args, title in ISSUE_BENCHES:
            cmd = " ".join([f"benchmarks/{script}", *script_args])
            sys.stderr.write(f"running {cmd} …\n")
            run = run_child(["python", os.path.join(HERE, script), *script_args])
            text = run.stdout if run.returncode == 0 else f"(failed: {run.stderr[-500:]})"
            extra.append((f"{title} (`{cmd}`)", text))
    elapsed = time.perf_counter() - t0
    body = report(results, big, elapsed, args.quick, (load0, os.getloadavg()[0]), extra)
    from octoprint_impression.core.fileio import atomic_output

    out = args.out or (None if args.quick else RESULTS)
    if out:
        with atomic_output(out, "w") as fh:
            fh.write(body)
    sys.stdout.write(body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
