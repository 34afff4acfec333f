"""Benchmark of the whole conversion (issue 4): image → plan → toolpath → G-code.

Usage::

    .venv/bin/python benchmarks/bench_convert.py [--repeat N] [--quick]

Contour and walk side by side on two cases:

* the paper's case: a 250×187 image (``coffee``) as a 250×187-cell painting
  (50 × 37.4 mm at 0.2 mm cells, 0.4 mm lines) on the default 200 × 200 mm bed;
* a 200 × 200 mm painting (``astronaut``, 1000×1000 cells) on a 220 × 220 mm
  bed (the default bed has no room for a 200 mm painting plus the prime line).

Each run is a child process ``python -m octoprint_impression convert … --stats``
(median wall time of ``--repeat`` runs, peak RSS of the child); the stage times,
G-code size, estimates, breaks and excluded cells come from its ``--stats``.
The baseline, measured in the same run, is a child process that only imports
the libraries, loads the image already resampled to the same grid and runs
one SLIC pass (as ``bench_plan.py``).

Targets (for the 200 × 200 mm painting, 3 layers, 0.4 mm lines): ≤ 2× the
SLIC-only process and ≤ 300 MB peak RSS ("Seconds, not a minute"; issue 4
asked for 4× and 400 MB), travel ≤ 15 % of the extruded
length, ≤ 50 G-code lines per second of printing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from common import markdown_table, median, run_child, save_test_image

#: (label, photo, source size (w, h) or None, painting width mm, grid (cols, rows), extra --set)
CASES = [
    ("paper 250×187", "coffee", (250, 187), 50.0, (250, 187), []),
    (
        "200×200 mm",
        "astronaut",
        None,
        200.0,
        (1000, 1000),
        ["machine.bed_width_mm=220", "machine.bed_depth_mm=220"],
    ),
]
STRATEGIES = ("contour", "walk")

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

TARGETS = {"ratio": 2.0, "rss_mb": 300.0, "travel": 0.15, "lines_per_s": 50.0}


def _convert(image: str, width_mm: float, strategy: str, extra: list[str], workdir: str):
    out = os.path.join(workdir, f"{strategy}.gcode")
    stats_path = os.path.join(workdir, f"{strategy}.json")
    args = ["python", "-m", "octoprint_impression", "convert", image, "-o", out]
    args += ["--width-mm", str(width_mm), "--stats", stats_path]
    for pair in [f"toolpath.strategy={strategy}", *extra]:
        args += ["--set", pair]
    run = run_child(args)
    if run.returncode != 0:
        raise SystemExit(f"convert failed: {run.stderr.strip()}")
    with open(stats_path, encoding="utf-8") as fh:
        stats = json.load(fh)
    return run, stats


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per measurement (median)")
    parser.add_argument("--quick", action="store_true", help="one run each")
    opts = parser.parse_args()
    repeat = 1 if opts.quick else max(1, opts.repeat)

    rows = []
    verdicts = []
    with tempfile.TemporaryDirectory() as tmp:
        # One run unmeasured, so every module's bytecode exists (as after pip install).
        label, photo, source_size, width_mm, grid, extra = CASES[0]
        _convert(save_test_image(photo, f"{tmp}/warm.png", source_size), width_mm, "walk", [], tmp)
        for label, photo, source_size, width_mm, grid, extra in CASES:
            image = save_test_image(photo, os.path.join(tmp, f"{photo}.png"), source_size)
            grid_png = save_test_image(photo, os.path.join(tmp, f"{photo}-grid.png"), grid)
            base_runs = [run_child(["python", "-c", BASELINE, grid_png]) for _ in range(repeat)]
            if any(r.returncode for r in base_runs):
                raise SystemExit(f"baseline failed: {base_runs[0].stderr.strip()}")
            base_s = median([r.seconds for r in base_runs])
            base_cpu = median([r.cpu_seconds for r in base_runs])
            for strategy in STRATEGIES:
                runs = [_convert(image, width_mm, strategy, extra, tmp) for _ in range(repeat)]
                wall = median([r.seconds for r, _ in runs])
                cpu = median([r.cpu_seconds for r, _ in runs])
                rss = max(r.peak_rss_mb for r, _ in runs)
                stats = runs[-1][1]
                times = {k: median([s["times_s"][k] for _, s in runs]) for k in stats["times_s"]}
                est, tp = stats["estimates"], stats["toolpath"]
                rows_, cols_ = stats["grid"]
                row = {
                    "case": label,
                    "strategy": strategy,
                    "grid": f"{cols_}×{rows_}",
                    "wall_s": wall,
                    "load_plan_s": times["load_plan"],
                    "toolpath_s": times["toolpath"],
                    "gcode_s": times["gcode"],
                    "slic_only_s": base_s,
                    "ratio": wall / base_s,
                    "cpu_ratio": cpu / base_cpu,
                    "rss_mb": rss,
                    "lines": est["lines"],
                    "mb": est["bytes"] / 1e6,
                    "print_h": est["estimated_print_time_s"] / 3600,
                    "lines_per_s": est["lines_per_second"],
                    "travel": est["travel_ratio"],
                    "breaks": tp.get("breaks", 0),
                    "excluded": tp.get("points_excluded", 0),
                    "switches": est["switches"],
                    "retractions": est["retractions"],
                }
                rows.append(row)
                if label.startswith("200"):
                    for key, limit in [("cpu_ratio", TARGETS["ratio"]), *TARGETS.items()]:
                        ok = row[key] <= limit
                        verdicts.append(
                            f"- {strategy}: {key} = {row[key]:.3g} (target ≤ {limit:g}): "
                            f"{'met' if ok else 'NOT met'}"
                        )

    headers = [
        "case", "strategy", "grid", "wall s", "load+plan s", "toolpath s", "G-code s",
        "SLIC-only s", "× SLIC", "CPU × SLIC", "peak RSS MB", "G-code lines", "MB", "print h",
        "lines/s printing", "travel/extrusion", "breaks", "excluded cells", "switches",
        "retractions",
    ]  # fmt: skip
    keys = [
        "case", "strategy", "grid", "wall_s", "load_plan_s", "toolpath_s", "gcode_s",
        "slic_only_s", "ratio", "cpu_ratio", "rss_mb", "lines", "mb", "print_h", "lines_per_s", "travel",
        "breaks", "excluded", "switches", "retractions",
    ]  # fmt: skip
    print(f"## convert benchmark (median of {repeat} run(s) per row; CPUs: {os.cpu_count()})\n")
    print(markdown_table(headers, [[r[k] for k in keys] for r in rows]))
    print(
        "\n× SLIC: wall seconds over the SLIC-only process's; CPU × SLIC: the same in CPU "
        "seconds (user + system of each child), which a busy machine inflates less."
    )
    print("\nTargets for the 200 × 200 mm painting:\n")
    print("\n".join(verdicts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
