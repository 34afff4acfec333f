"""Toolpaths and their G-code against the paper's intent, contour and walk.

Usage::

    .venv/bin/python benchmarks/bench_toolpath.py             # 1 run each, 80 mm photographs
    .venv/bin/python benchmarks/bench_toolpath.py --width 0   # the default size: fit the bed
    .venv/bin/python benchmarks/bench_toolpath.py --runs 3 --width 50
    .venv/bin/python benchmarks/bench_toolpath.py --json out.json

Cases: the paper's six squares (each square one of the six default mixes,
60 mm) and three busy photographs that ship with scikit-image: "astronaut"
(a portrait before a flag and hardware), "motorcycle" (``motorcycle_left``,
a cluttered garage interior) and "rocket" (a launch pad behind foliage).
Each photograph runs with the default settings and with palette mode
"distinct" (every cluster its own mix, so all six mixes are used).  For each
case and strategy the colour plan is made once, the toolpath is planned
(``--runs`` times; the median time is printed next to a baseline measured in
the same run: one SLIC pass on the same grid) and written to G-code with the
default settings, and the G-code is read back by the simulator's reader.

Figures (all from the written G-code unless said otherwise):

* ``switch min/short``: for each mix switch, the extruded length between the
  mix command and the end of that mix's extrusion, in points (line mm over
  the point pitch): the smallest over all switches, and how many switches
  got fewer than the points asked for (the paper: 15 before C, M or Y, 35
  before a blend);
* ``wipe %``: path length travelled while retracting over all path length;
* ``travel %``: travel over extruded length (XY, the park move excluded);
* ``vol/area``: extruded volume of layer 1 (a 0.2 mm layer) over painted area
  × layer height: 1.00 is exactly one layer of material;
* ``stack %``: seams (where the filament is pushed back before a path, and
  where extrusion stops and the wipe-retraction begins) of a layer that lie
  within half a line width of a seam of the layer below;
* ``cross``: travels that pass over another mix's printed area (a cell of
  another mix, sampled every half line) without being retracted;
* ``cover %``: painted cells printed (not excluded), from the toolpath;
* ``excl.``: excluded cells of one layer.

Nothing is asserted.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import statistics
import sys
import time
from typing import Any

import numpy as np
from scipy.spatial import cKDTree
from skimage.segmentation import slic

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from octoprint_impression.core.colorplan.planner import make_color_plan  # noqa: E402
from octoprint_impression.core.config import Settings, settings_from_dict  # noqa: E402
from octoprint_impression.core.gcode.writer import write_gcode  # noqa: E402
from octoprint_impression.core.image.io import LoadedImage  # noqa: E402
from octoprint_impression.core.palette import palette_colors  # noqa: E402
from octoprint_impression.core.simulate.reader import read_gcode  # noqa: E402
from octoprint_impression.core.toolpath.planner import plan_toolpath  # noqa: E402

#: (label, skimage.data file, palette mode; None: the default)
PHOTOS = (
    ("astronaut", "astronaut.png", None),
    ("astronaut 6 mixes", "astronaut.png", "distinct"),
    ("motorcycle", "motorcycle_left.png", None),
    ("motorcycle 6 mixes", "motorcycle_left.png", "distinct"),
    ("rocket", "rocket.jpg", None),
    ("rocket 6 mixes", "rocket.jpg", "distinct"),
)


def six_squares() -> np.ndarray:
    """The paper's six squares: each square exactly one of the six default mixes."""
    colours = [m.rgb_hex for m in palette_colors(Settings().palette)]
    rgb = np.zeros((200, 300, 3), np.float32)
    for i, hx in enumerate(colours):
        r, c = divmod(i, 3)
        rgb[r * 100 : (r + 1) * 100, c * 100 : (c + 1) * 100] = [
            int(hx[k : k + 2], 16) / 255.0 for k in (1, 3, 5)
        ]
    return rgb


def photo(name: str) -> np.ndarray:
    from skimage import data as skdata
    from skimage import io as skio

    path = os.path.join(os.path.dirname(skdata.__file__), name)
    return skio.imread(path)[..., :3].astype(np.float32) / 255.0


def _median_time(fn, runs: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(runs):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def gcode_figures(text: str, plan: Any, settings: Settings, tp: Any) -> dict[str, Any]:
    """The figures of the module docstring that come from the G-code."""
    mv = read_gcode(text)
    kinds = mv.kinds
    fill = np.array([kinds[k] == "FILL" if k >= 0 else False for k in mv.kind])
    xy = mv.xy_length
    ext = fill & (mv.e > 0) & (xy > 0)
    wipe = fill & (mv.e < 0) & (xy > 0)
    trav = fill & (mv.e == 0) & (xy > 0)
    pitch = tp.point_pitch_mm
    sa = settings.switch_ahead

    # Switches: where the commanded mix changes inside the painting.
    switches = []
    idx = np.flatnonzero(fill)
    for a, b in zip(idx[:-1], idx[1:]):
        if mv.mix[b] != mv.mix[a]:
            sec = mv.section[a]
            rest = np.arange(b, mv.n)
            rest = rest[mv.section[rest] == sec]
            # up to the section's end: the first move of another section
            other = np.flatnonzero(mv.section[b:] != sec)
            stop = b + (int(other[0]) if len(other) else mv.n - b)
            run = np.arange(b, stop)
            length = float(xy[run][ext[run]].sum())
            wanted = sa.points_mixed if _blend(mv.mixes[mv.mix[b]]) else sa.points_single
            switches.append((length / pitch, wanted))
    switch_min = min((s for s, _ in switches), default=float("nan"))
    short = sum(1 for s, w in switches if s < w - 0.5)

    # Travels over another mix's area without retraction.
    fed = np.cumsum(mv.e)
    fed_max = np.maximum.accumulate(fed)
    before = np.concatenate(([0.0], fed_max[:-1] - fed[:-1]))
    off_x, off_y, sign = _offsets(text, tp, settings)
    cross = 0
    rows, cols = plan.grid
    cp = plan.cell_pitch_mm
    for i in np.flatnonzero(trav & (before < 0.5 * settings.retraction.length_mm)):
        (x0, y0), (x1, y1) = mv.start[i, :2], mv.end[i, :2]
        n = max(int(8 * xy[i] / cp) + 1, 2)
        t = np.linspace(0, 1, n)
        px = (x0 + t * (x1 - x0) - off_x) * sign
        py = y0 + t * (y1 - y0) - off_y
        c = np.clip((px / cp).astype(int), 0, cols - 1)
        r = np.clip(((plan.height_mm - py) / cp).astype(int), 0, rows - 1)
        own = mv.mix[i]
        m = plan.cells[r, c]
        # the section's mix, as the plan numbers it
        sec_mix = _section_mix(tp, mv.section_names[mv.section[i]])
        if np.any((m >= 0) & (m != sec_mix)):
            cross += 1
        del own

    # Volume per area on layer 1 (0.2 mm layers).
    layer1 = ext & (mv.layer == 1)
    vol = float(mv.e[layer1].sum()) * mv.filament_area_mm2
    painted = float((plan.cells >= 0).sum()) * cp * cp
    vol_area = vol / (painted * settings.print.layer_height_mm)

    return {
        "switches": len(switches),
        "switch_min_points": round(switch_min, 1),
        "switches_short": short,
        "wipe_share": float(xy[wipe].sum() / max(xy[wipe].sum() + xy[ext].sum(), 1e-9)),
        "travel_ratio": float(xy[trav].sum() / max(xy[ext].sum(), 1e-9)),
        "vol_per_area": vol_area,
        "unretracted_crossings": cross,
    }


def _blend(ratios: tuple[float, ...]) -> bool:
    return sum(1 for r in ratios if r > 1e-9) >= 2


def _offsets(text: str, tp: Any, settings: Settings) -> tuple[float, float, float]:
    from octoprint_impression.core.calibration.job import bed_transform

    off_x, sign_x, off_y = bed_transform(tp, settings)
    return off_x, off_y, sign_x


def _section_mix(tp: Any, name: str) -> int:
    for i, m in enumerate(tp.mixes):
        if m.name == name:
            return i
    return -1


def stacking(text: str, tol_mm: float) -> float:
    """Share of a layer's seams within ``tol_mm`` of a seam of the layer below.

    Seams are where the nozzle pushes the filament back before a path (a
    start) and where extrusion stops and the wipe-retraction begins (a
    retraction point): the spots that show when they pile up.
    """
    mv = read_gcode(text)
    fill = np.array([mv.kinds[k] == "FILL" if k >= 0 else False for k in mv.kind])
    xy = mv.xy_length
    start = fill & (mv.e > 0) & (xy == 0)
    wipe = fill & (mv.e < 0) & (xy > 0)
    first_wipe = wipe & ~np.concatenate(([False], wipe[:-1]))
    seam = start | first_wipe
    hits = total = 0
    prev = None
    for layer in range(int(mv.layer.max()) + 1):
        sel = seam & (mv.layer == layer)
        pts = mv.start[sel, :2]
        if prev is not None and len(pts) and len(prev):
            d, _ = cKDTree(prev).query(pts)
            hits += int((d <= tol_mm).sum())
            total += len(pts)
        prev = pts
    return hits / total if total else 0.0


def run_case(label: str, rgb: np.ndarray, width: float, mode: str | None, runs: int) -> list[dict]:
    image = LoadedImage.from_array(rgb)
    img = {} if mode is None else {"palette_mode": mode}
    # Width 0: no width, the default placement (the painting fitted to the bed).
    place = {"width_mm": width} if width > 0 else {}
    base = settings_from_dict({"placement": place, "image": img})
    plan = make_color_plan(image, base)
    rows, cols = plan.grid
    lab = np.random.default_rng(0).random((rows, cols, 3))
    n_seg = max(int((plan.cells >= 0).sum() / base.image.superpixel_size_px), 1)
    t_slic, _ = _median_time(
        lambda: slic(lab, n_segments=n_seg, channel_axis=-1), max(1, min(runs, 3))
    )
    painted = int((plan.cells >= 0).sum())
    out = []
    for strategy in ("contour", "walk"):
        s = settings_from_dict(
            {
                "placement": place,
                "image": img,
                "toolpath": {"strategy": strategy},
            }
        )
        t_tp, tp = _median_time(lambda s=s: plan_toolpath(plan, s), runs)
        buf = io.StringIO()
        write_gcode(tp, s, buf)
        fig = gcode_figures(buf.getvalue(), plan, s, tp)
        fig.update(
            case=label,
            strategy=strategy,
            grid=f"{rows}x{cols}",
            mixes=len({int(m) for m in np.unique(plan.cells) if m >= 0}),
            toolpath_s=t_tp,
            slic_s=t_slic,
            stacking=stacking(buf.getvalue(), tp.line_width_mm / 2),
            coverage=1.0 - tp.stats["points_excluded"] / max(painted, 1),
            excluded=tp.stats["points_excluded"],
            paths=tp.stats["paths"],
        )
        out.append(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument(
        "--width",
        type=float,
        default=80.0,
        help="photograph width in mm; 0: the default placement (fitted to the 200 mm bed: 180 mm)",
    )
    ap.add_argument("--only", nargs="*", help="case labels to run")
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args(argv)

    cases: list[tuple[str, np.ndarray, float, str | None]] = [
        ("six squares", six_squares(), 60.0, "nearest")
    ]
    for label, name, mode in PHOTOS:
        cases.append((label, photo(name), args.width, mode))
    if args.only:
        cases = [c for c in cases if c[0] in args.only]

    head = (
        f"| {'case':18} | {'strategy':8} | {'mixes':>5} | {'paths':>6} | {'switch min/short':>16} "
        f"| {'wipe %':>6} | {'travel %':>8} | {'vol/area':>8} | {'stack %':>7} | {'cross':>5} "
        f"| {'cover %':>7} | {'toolpath s':>10} | {'/ SLIC':>6} |"
    )
    print(head)
    print("|" + "|".join("-" * (len(c)) for c in head.split("|")[1:-1]) + "|")
    rows = []
    for label, rgb, width, mode in cases:
        for f in run_case(label, rgb, width, mode, args.runs):
            rows.append(f)
            sw = f"{f['switch_min_points']:.0f} / {f['switches_short']} of {f['switches']}"
            print(
                f"| {f['case']:18} | {f['strategy']:8} | {f['mixes']:5d} | {f['paths']:6d} "
                f"| {sw:>16} | {100 * f['wipe_share']:6.1f} | {100 * f['travel_ratio']:8.1f} "
                f"| {f['vol_per_area']:8.2f} | {100 * f['stacking']:7.1f} "
                f"| {f['unretracted_crossings']:5d} | {100 * f['coverage']:7.1f} "
                f"| {f['toolpath_s']:10.2f} | {f['toolpath_s'] / f['slic_s']:6.2f} |"
            )
            sys.stdout.flush()
    print(
        "\nswitch: extruded points between each mix command and the end of that mix's "
        "extrusion (smallest; switches short of the points asked for); wipe: path length "
        "travelled while retracting; travel: over extruded length; vol/area: layer 1 "
        "volume over painted area x 0.2 mm; stack: seams (push-backs, wipe starts) on one "
        "of the layer below; cross: unretracted travels over another mix; cover: painted cells printed; "
        "toolpath s over one SLIC pass on the same grid."
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
