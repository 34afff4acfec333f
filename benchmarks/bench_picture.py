"""Does the picture survive?  Thin strokes, stars and contrast in the predicted print.

Usage::

    .venv/bin/python benchmarks/bench_picture.py                 # strokes + photographs
    .venv/bin/python benchmarks/bench_picture.py --only strokes retina
    .venv/bin/python benchmarks/bench_picture.py --only thin    # vessels, lettering
    .venv/bin/python benchmarks/bench_picture.py --set image.dither=true
    .venv/bin/python benchmarks/bench_picture.py --png benchmarks/images/after

Every case is printed 100 mm wide with the default settings (plus ``--set``
overrides), through the whole pipeline (plan, toolpath, G-code), and the
G-code is read back by the print simulator (``preview(..., predict=True)``):
the figures are those of the predicted print's top layer, not of the plan.

* **Strokes**: a synthetic picture of strokes 0.6-2 mm wide and 20 mm long,
  upright and slanted, dark red on an orange ground and cream on a night sky.
  A stroke's *contrast* is the ΔE00 between the mean colour on the stroke and
  the mean colour of the ground 1.5-3 mm around it; *kept* is the print's
  contrast over the source's.  Targets: a 2 mm stroke keeps at least 40 % of
  its source contrast; a stroke of 0.8 mm or wider keeps at least 70 % of
  what the 2 mm stroke keeps, dark on light and light on dark.
* **Photographs** that ship with scikit-image: portrait, close-ups, a
  landscape-like outdoor scene, a star field and the retina.  *L\\* r*: Pearson
  correlation of the picture's and the print's L\\* after a 1 mm Gaussian blur;
  ΔE00 at 1 mm and 2 mm: mean ΔE00 of print against picture after that blur
  (what a viewer sees from further away); *floor*: every cell its nearest
  mix among the best 6 of the whole gamut, no regions; travel and
  retractions from the simulator.  Targets: L* r ≥ 0.85 on portraits,
  landscapes and close-ups, ≥ 0.75 on the star field; at least 4 mixes; print
  ΔE00 at most 1.35 × the floor.
* **Thin dark structure** (``--only thin``): the retina's vessels, hand-drawn
  lettering and the cameraman's tripod legs, found by a ridge filter on the
  source at print scale (:mod:`vessels`); *kept dark*: the share of their
  length whose planned lightness is darker than the surround by at least
  half of the source's contrast; *own mix*: the share of their cells whose
  mix differs from the surround's.
* The colour plan's own stage times (``times_s``), so the cost of the
  segmentation refinement shows.

Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import numpy as np
from scipy import ndimage

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))

from bench_plan import _blurred_corr, _floor, _photo, resampled_lab  # noqa: E402
from common import markdown_table  # noqa: E402
from vessels import score_vessels, vessel_mask  # noqa: E402

from octoprint_impression.core import color  # noqa: E402
from octoprint_impression.core.colorplan.picture import plan_preview_rgba  # noqa: E402
from octoprint_impression.core.config import apply_overrides, settings_from_dict  # noqa: E402
from octoprint_impression.core.image.io import LoadedImage  # noqa: E402
from octoprint_impression.core.pipeline import preview  # noqa: E402
from octoprint_impression.core.simulate.figures import image_on_grid  # noqa: E402

WIDTH_MM = 100.0
#: Source pixels per mm of the synthetic strokes picture (finer than the print grid).
STROKE_PX_PER_MM = 10
STROKE_WIDTHS_MM = (0.6, 0.8, 1.0, 1.5, 2.0)
#: (panel, ground sRGB, stroke sRGB)
PANELS = (
    ("dark on light", (0.94, 0.54, 0.14), (0.50, 0.08, 0.09)),
    ("light on dark", (0.08, 0.11, 0.23), (0.95, 0.91, 0.77)),
)
#: (label, kind, skimage.data file)
PHOTOS = (
    ("astronaut", "portrait", "astronaut.png"),
    ("chelsea", "close-up", "chelsea.png"),
    ("coffee", "close-up", "coffee.png"),
    ("ihc", "close-up", "ihc.png"),
    ("rocket", "landscape", "rocket.jpg"),
    ("motorcycle", "close-up", "motorcycle_left.png"),
    ("hubble", "star field", "hubble_deep_field.jpg"),
    ("retina", "close-up", "retina.jpg"),
)
#: Pictures whose thin dark structure is scored (:mod:`vessels`): the retina's
#: vessels, and two the code was not tuned on: hand-drawn lettering and the
#: cameraman's tripod legs.  (label, kind, skimage.data file)
THIN_PHOTOS = (
    ("retina", "vessels", "retina.jpg"),
    ("text", "lettering", "text.png"),
    ("camera", "tripod legs", "camera.png"),
)


def strokes_picture() -> tuple[LoadedImage, np.ndarray, list[tuple[int, str, float]]]:
    """The strokes picture, its stroke-id map (0: ground) and (id, panel, width) per stroke.

    Strokes are drawn anti-aliased (coverage by distance to the centre line),
    upright and slanted 30° (so no stroke is aligned with the print grid by
    luck), each 20 mm long.
    """
    ppm = STROKE_PX_PER_MM
    panel_h = 32
    h, w = panel_h * len(PANELS) * ppm, int(WIDTH_MM * ppm)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64) / ppm + 0.5 / ppm
    rgb = np.zeros((h, w, 3))
    ids = np.zeros((h, w), np.int32)
    strokes = []
    for p, (panel, ground, ink) in enumerate(PANELS):
        y0 = p * panel_h
        rows = (yy >= y0) & (yy < y0 + panel_h)
        # A ground that varies (a lightness ramp, and grain) as a photograph's
        # does: the mixes must cover the ground's range too, and quantisation
        # noise appears that the cleanup should remove.  The ramp runs along
        # the strokes, so every width crosses all of it.
        ramp = 0.8 + 0.4 * (yy[rows] - y0) / panel_h
        rgb[rows] = np.clip(np.asarray(ground)[None, :] * ramp[:, None], 0, 1)
        sid = 0
        for i, width in enumerate(STROKE_WIDTHS_MM):
            for j, angle in enumerate((0.0, 30.0)):
                cx = 6.0 + (2 * i + j) * 9.7
                cy = y0 + panel_h / 2
                a = np.deg2rad(angle)
                # Distance along and across the stroke's axis.
                along = (xx - cx) * np.sin(a) + (yy - cy) * np.cos(a)
                across = (xx - cx) * np.cos(a) - (yy - cy) * np.sin(a)
                inside = rows & (np.abs(along) <= 10.0)
                cover = np.clip(width / 2 - np.abs(across) + 0.5 / ppm, 0, 1 / ppm) * ppm
                cover = np.where(inside, cover, 0.0)
                rgb = rgb * (1 - cover[..., None]) + np.asarray(ink) * cover[..., None]
                sid = len(strokes) + 1
                ids[inside & (np.abs(across) <= width / 2)] = sid
                strokes.append((sid, panel, width))
    grain = np.random.default_rng(0).normal(0.0, 0.015, rgb.shape)
    rgb = np.clip(rgb + grain, 0, 1)
    return LoadedImage.from_array(rgb.astype(np.float32)), ids, strokes


def _on_render(ids: np.ndarray, grid: Any, rect_mm: tuple[float, ...]) -> np.ndarray:
    """Nearest-sample a source-pixel map onto a render grid (no mirror)."""
    x0, y0, x1, y1 = rect_mm
    cols = grid.x0_mm + (np.arange(grid.width_px) + 0.5) / grid.px_per_mm
    rows = grid.y1_mm - (np.arange(grid.height_px) + 0.5) / grid.px_per_mm
    u = np.floor((cols - x0) / (x1 - x0) * ids.shape[1]).astype(int)
    v = np.floor((y1 - rows) / (y1 - y0) * ids.shape[0]).astype(int)
    ok_u = (u >= 0) & (u < ids.shape[1])
    ok_v = (v >= 0) & (v < ids.shape[0])
    out = ids[np.clip(v, 0, ids.shape[0] - 1)][:, np.clip(u, 0, ids.shape[1] - 1)]
    return np.where(ok_v[:, None] & ok_u[None, :], out, -1)


def _run(image: LoadedImage, overrides: list[str]) -> tuple[Any, float]:
    data = apply_overrides({"placement": {"width_mm": WIDTH_MM}}, overrides)
    settings = settings_from_dict(data)
    t0 = time.perf_counter()
    res = preview(image, settings, predict=True)
    return res, time.perf_counter() - t0


def _source_lab(image: LoadedImage, ev: Any) -> tuple[np.ndarray, np.ndarray]:
    top = ev.sim.renders["top"]
    src = image_on_grid(image.rgb, image.paint, top.grid, ev.rect_mm)
    return color.srgb_to_lab(src.rgb8.astype(np.float64) / 255.0), src.paint


def bench_strokes(overrides: list[str], png: str | None) -> list[dict[str, Any]]:
    """Contrast kept per stroke width and panel."""
    image, ids, strokes = strokes_picture()
    res, seconds = _run(image, overrides)
    ev = res.predicted
    top = ev.sim.renders["top"]
    on = _on_render(ids, top.grid, ev.rect_mm)
    src_lab, _ = _source_lab(image, ev)
    printed = top.lab
    bare = ~np.isfinite(printed[..., 0])
    px = top.grid.px_per_mm
    rows = []
    for sid, panel, width in strokes:
        mask = on == sid
        dist = ndimage.distance_transform_edt(~mask) / px
        ring = (dist > 1.5) & (dist <= 3.0) & (on == 0)
        kept = []
        for lab in (src_lab, printed):
            inner = lab[mask & ~bare].mean(axis=0)
            outer = lab[ring & ~bare].mean(axis=0)
            kept.append(float(color.delta_e00(inner[None], outer[None])[0]))
        rows.append({"panel": panel, "width_mm": width, "source": kept[0], "print": kept[1]})
    table, out = [], []
    for panel, *_ in PANELS:
        ref = np.mean(
            [r["print"] / r["source"] for r in rows if r["panel"] == panel and r["width_mm"] == 2.0]
        )
        for width in STROKE_WIDTHS_MM:
            sel = [r for r in rows if r["panel"] == panel and r["width_mm"] == width]
            frac = float(np.mean([r["print"] / r["source"] for r in sel]))
            out.append({"panel": panel, "width_mm": width, "kept": frac, "of_2mm": frac / ref})
            table.append([panel, width, f"{frac:.0%}", f"{frac / ref:.0%}"])
    print(f"\n### Strokes ({WIDTH_MM:g} mm wide, {len(res.plan.mixes)} mixes, {seconds:.1f} s)\n")
    print(markdown_table(["panel", "width mm", "contrast kept", "of the 2 mm stroke's"], table))
    if png:
        _save_pngs(png, "strokes", image, res)
    return out


def _blurred_de(src_lab: np.ndarray, printed: np.ndarray, mask: np.ndarray, sigma: float) -> float:
    m = mask.astype(float)
    den = np.maximum(ndimage.gaussian_filter(m, sigma), 1e-9)

    def blur(lab: np.ndarray) -> np.ndarray:
        return np.stack(
            [
                ndimage.gaussian_filter(np.where(mask, lab[..., c], 0.0), sigma) / den
                for c in range(3)
            ],
            axis=-1,
        )

    return float(color.delta_e00(blur(src_lab)[mask], blur(printed)[mask]).mean())


def bench_photos(names: list[str] | None, overrides: list[str], png: str | None) -> list[dict]:
    """Lightness correlation, blurred ΔE00, floor, mixes, travel per photograph."""
    rows, out = [], []
    for label, kind, file_name in PHOTOS:
        if names and label not in names:
            continue
        image = _photo(file_name)
        res, seconds = _run(image, overrides)
        ev = res.predicted
        top = ev.sim.renders["top"]
        src_lab, src_paint = _source_lab(image, ev)
        printed = np.nan_to_num(top.lab)
        mask = src_paint & np.isfinite(top.lab[..., 0])
        px = top.grid.px_per_mm
        corr = _blurred_corr(src_lab[..., 0], printed[..., 0], mask, 1.0 * px)
        de1 = _blurred_de(src_lab, printed, mask, 1.0 * px)
        de2 = _blurred_de(src_lab, printed, mask, 2.0 * px)
        floor = _floor(image, settings_from_dict({"placement": {"width_mm": WIDTH_MM}}))
        print_de = ev.figures["top"]["delta_e"]["mean"]
        fig = ev.figures
        # The preview prepares the picture (SLIC and the edge split) before the
        # plan, so those times are the preview's, not the plan's own.
        plan_t = {**res.plan.stats["times_s"], **res.stats["times_s"]}
        row = {
            "photo": label,
            "kind": kind,
            "print_corr": corr,
            "de_1mm": de1,
            "de_2mm": de2,
            "print_de": print_de,
            "floor": floor,
            "mixes": len(res.plan.mixes),
            "travel_share": fig["travel_share"],
            "retractions": fig["retractions"],
            "superpixels_s": plan_t.get("superpixels"),
            "seconds": seconds,
        }
        out.append(row)
        rows.append(
            [
                label,
                kind,
                f"{corr:.3f}",
                f"{de1:.2f}",
                f"{de2:.2f}",
                f"{print_de:.2f}",
                f"{floor:.2f}",
                f"{print_de / floor:.2f}",
                row["mixes"],
                f"{fig['travel_share']:.1%}",
                fig["retractions"],
                f"{plan_t.get('superpixels', 0):.2f}",
                f"{seconds:.1f}",
            ]
        )
        if png:
            _save_pngs(png, label, image, res)
    print(f"\n### Photographs ({WIDTH_MM:g} mm wide, predicted print's top layer)\n")
    print(
        markdown_table(
            [
                "photo",
                "kind",
                "L* r 1 mm",
                "ΔE00 1 mm",
                "ΔE00 2 mm",
                "print ΔE00",
                "floor",
                "print / floor",
                "mixes",
                "travel",
                "retractions",
                "SLIC+refine s",
                "s",
            ],
            rows,
        )
    )
    return out


def bench_thin(names: list[str] | None, overrides: list[str]) -> list[dict]:
    """Thin dark structure kept in the plan (:mod:`vessels`): vessels, lettering, tripod legs."""
    from octoprint_impression.core.colorplan.planner import make_color_plan

    rows, out = [], []
    for label, kind, file_name in THIN_PHOTOS:
        if names and label not in names:
            continue
        image = _photo(file_name)
        settings = settings_from_dict(
            apply_overrides({"placement": {"width_mm": WIDTH_MM}}, overrides)
        )
        lab, paint = resampled_lab(image, settings)
        plan = make_color_plan(image, settings)
        cell = plan.cell_pitch_mm
        mask = vessel_mask(lab[..., 0], paint, cell)
        mix_l = np.array([m.lab[0] for m in plan.mixes])
        cells = plan.cells.astype(np.int64)
        planned = np.where(cells >= 0, mix_l[np.maximum(cells, 0)], 0.0)
        score = score_vessels(lab[..., 0], planned, mask, paint, cell, cells)
        row = {"photo": label, "kind": kind, "kept": score.kept, "own_mix": score.own_mix}
        row["length_mm"] = score.length_mm
        out.append(row)
        rows.append(
            [label, kind, f"{score.length_mm:.0f}", f"{score.kept:.0%}", f"{score.own_mix:.0%}"]
        )
    print(f"\n### Thin dark structure ({WIDTH_MM:g} mm wide, the colour plan)\n")
    head = ["picture", "structure", "length mm", "kept dark", "own mix"]
    print(markdown_table(head, rows))
    return out


def _save_pngs(folder: str, label: str, image: LoadedImage, res: Any) -> None:
    """source | plan | predicted print side by side, 4 px per mm, as one small PNG."""
    from PIL import Image

    ev = res.predicted
    top = ev.sim.renders["top"]
    src = image_on_grid(image.rgb, image.paint, top.grid, ev.rect_mm)
    x0, y0, x1, y1 = ev.rect_mm
    g = top.grid
    c0 = int(round((x0 - g.x0_mm) * g.px_per_mm))
    r0 = int(round((g.y1_mm - y1) * g.px_per_mm))
    c1 = c0 + int(round((x1 - x0) * g.px_per_mm))
    r1 = r0 + int(round((y1 - y0) * g.px_per_mm))
    size = (c1 - c0, r1 - r0)
    panes = [
        Image.fromarray(src.rgb8[r0:r1, c0:c1]),
        Image.fromarray(plan_preview_rgba(res.plan)[..., :3]).resize(size, Image.NEAREST),
        Image.fromarray(np.nan_to_num(top.rgb[r0:r1, c0:c1] * 255).astype(np.uint8)
                        if top.rgb.dtype != np.uint8 else top.rgb[r0:r1, c0:c1]),
    ]  # fmt: skip
    scale = 400 / size[0]
    small = [p.resize((400, int(size[1] * scale)), Image.LANCZOS) for p in panes]
    sheet = Image.new("RGB", (3 * 400 + 20, small[0].height), "white")
    for i, p in enumerate(small):
        sheet.paste(p, (i * 410, 0))
    os.makedirs(folder, exist_ok=True)
    sheet.save(os.path.join(folder, f"{label}.png"), optimize=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="'strokes' and/or photograph labels")
    ap.add_argument(
        "--set", nargs="*", default=[], help="settings overrides, e.g. image.dither=true"
    )
    ap.add_argument("--png", help="write source | plan | print sheets to this folder")
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args(argv)
    only = args.only or []
    result: dict[str, Any] = {"settings": args.set}
    if not only or "strokes" in only:
        result["strokes"] = bench_strokes(args.set, args.png)
    photos = [n for n in only if n not in ("strokes", "thin")]
    if not only or photos:
        result["photos"] = bench_photos(photos or None, args.set, args.png)
    if not only or "thin" in only:
        result["thin"] = bench_thin(None, args.set)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=1)
    _print_sheets()
    return 0


#: The committed before/after sheets (source | plan | predicted print), relative to
#: benchmarks/RESULTS.md: "before" made at f11e60d, the release before thin strokes were kept.
SHEETS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "images", "picture")


def _print_sheets() -> None:
    """Links to the committed before/after sheets, for the results page."""
    if not os.path.isdir(SHEETS):
        return
    names = sorted({f.rsplit("_", 1)[0] for f in os.listdir(SHEETS) if f.endswith(".png")})
    if not names:
        return
    print("\n### Before and after (source | colour plan | predicted print)\n")
    print("Before: f11e60d; after: `--png` of this script at the time the sheets were made.\n")
    for name in names:
        print(f"**{name}** before / after:\n")
        print(f"![{name} before](images/picture/{name}_before.png)")
        print(f"![{name} after](images/picture/{name}_after.png)\n")


if __name__ == "__main__":
    raise SystemExit(main())
