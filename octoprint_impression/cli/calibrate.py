"""``calibrate``: test prints for a new hotend, filament or temperature, and their results.

``python -m octoprint_impression calibrate swatches|retraction|switch -o OUT.gcode
[--settings FILE] [--set key=value …] [--key OUT.json]`` writes a test print:

* ``swatches``: one square per palette mix (``--gamut STEP``: every ratio on a
  grid of that step), concentric rings, 3 layers, in the palette's colour
  order; the key (which square is which) is printed and written as
  ``;SWATCH:`` comments;
* ``retraction``: rows of squares joined by travels, each row another early
  retraction (points before the path end × length); row n has n ticks;
* ``switch``: rows switching from one mix to another at 5 … 45 points ahead
  (``--kind single`` into a single filament, ``blend`` into a blend).

``calibrate measure [PHOTO] [--corners "x,y;x,y;x,y;x,y"] [--color NAME=COLOUR …]
[--json OUT.json] [--refit] [--settings-out FILE]`` reads measured colours
back: from a photo of the swatch card (found in the photo or at the given
corners, white-balanced against what it lies on) or typed, shows ΔE00 between
prediction and measurement, and writes the settings with the measured
colours (and with ``--refit`` the refitted mixing model).

Outputs are written atomically and only when everything succeeded; bad input
exits with code 2 and one line ``error: …``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
from typing import Any

from ..core.calibration import CalibrationJob, save_calibration
from ..core.calibration.ladders import (
    DEFAULT_RETRACTION_LENGTHS_MM,
    DEFAULT_RETRACTION_POINTS,
    DEFAULT_SWITCH_POINTS,
    retraction_ladder,
    switch_ladder,
)
from ..core.calibration.measure import measure_photo, parse_corners
from ..core.calibration.refit import refit_palette
from ..core.calibration.report import calibration_summary, calibration_text
from ..core.calibration.swatches import card_layout, gamut_card, swatch_card
from ..core.calibration.typed import apply_measurements, compare
from ..core.config import settings_to_dict
from ..core.fileio import atomic_output
from ..core.image.io import load_image
from . import (
    UsageError,
    add_settings_arguments,
    check_input_file,
    check_output_file,
    command,
    count,
    load_settings,
)

_EPILOG = """\
examples:
  python -m octoprint_impression calibrate swatches -o card.gcode --key card.json
  python -m octoprint_impression calibrate retraction -o retract.gcode --points 5,10,15,20
  python -m octoprint_impression calibrate switch -o switch.gcode --kind single
  python -m octoprint_impression calibrate measure card.jpg --settings printer.json \\
      --settings-out printer.json --refit
  python -m octoprint_impression calibrate measure --color "C=#1090d0" --color "C+M=lab(35,25,-45)"

After a ladder, store the row you pick with --set, e.g. --set retraction.points=15.
"""


def _numbers(text: str, kind: type, what: str) -> tuple[Any, ...]:
    try:
        values = tuple(kind(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what}: expected comma-separated numbers") from None
    if not values:
        raise argparse.ArgumentTypeError(f"{what}: give at least one number")
    return values


def _ints(text: str) -> tuple[int, ...]:
    return _numbers(text, int, "points")


def _floats(text: str) -> tuple[float, ...]:
    return _numbers(text, float, "lengths")


def _mm(text: str, *, zero: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value < 0 or (value == 0 and not zero):
        bound = "at least 0" if zero else "more than 0"
        raise argparse.ArgumentTypeError(f"must be a length in mm {bound}, got {text}")
    return value


def _side_mm(text: str) -> float:
    return _mm(text, zero=False)


def _gap_mm(text: str) -> float:
    return _mm(text, zero=True)


def _iso_date(text: str) -> str:
    import datetime

    try:
        return datetime.date.fromisoformat(text.strip()).isoformat()
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a date as YYYY-MM-DD") from None


def _step(text: str) -> float:
    try:
        step = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 < step <= 1:
        raise argparse.ArgumentTypeError(f"the ratio step must be within (0, 1], got {text}")
    return step


def _output_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="OUT.gcode",
                   help="G-code file to write (replaced only when everything succeeds)")  # fmt: skip
    p.add_argument("--key", metavar="OUT.json",
                   help="also write the key (squares or rows, their settings) as JSON")  # fmt: skip
    p.add_argument("--layers", type=int, default=3, help="layers printed (default 3)")
    add_settings_arguments(p)


def _card_args(p: argparse.ArgumentParser, square_default: float | None) -> None:
    p.add_argument("--gamut", type=_step, metavar="STEP",
                   help="full-gamut card: every ratio on a grid of STEP (e.g. 0.25)")  # fmt: skip
    p.add_argument("--square-mm", type=_side_mm, default=square_default,
                   help="square side (default 10 mm, 6 mm on a gamut card)")  # fmt: skip
    p.add_argument("--gap-mm", type=_gap_mm, default=1.0, help="gap between squares (default 1 mm)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = _EPILOG
    sub = parser.add_subparsers(dest="what", metavar="WHAT", parser_class=type(parser))
    sub.required = True

    p = sub.add_parser("swatches", help="one square per palette mix (or the whole gamut)")
    _output_args(p)
    _card_args(p, None)

    p = sub.add_parser("retraction", help="rows of squares, one early-retraction setting per row")
    _output_args(p)
    p.add_argument("--points", type=_ints, default=DEFAULT_RETRACTION_POINTS,
                   help="points before the path end, comma-separated (default 5,10,15,20,25)")  # fmt: skip
    p.add_argument("--lengths", type=_floats, default=DEFAULT_RETRACTION_LENGTHS_MM,
                   help="retraction lengths in mm, comma-separated (default 2,4,6)")  # fmt: skip
    p.add_argument("--mix", help="mix to print (default: the palette's first)")

    p = sub.add_parser("switch", help="rows switching between two mixes at 5..45 points ahead")
    _output_args(p)
    p.add_argument("--kind", choices=("single", "blend"), default="blend",
                   help="switch into a single filament or into a blend (default blend)")  # fmt: skip
    p.add_argument("--points", type=_ints, default=DEFAULT_SWITCH_POINTS,
                   help="points ahead, comma-separated (default 5,10,...,45)")  # fmt: skip
    p.add_argument(
        "--mixes", metavar="A,B", help="the two mixes (default: chosen from the palette)"
    )

    p = sub.add_parser("measure", help="measured colours from a photo of the card or typed in")
    p.add_argument("photo", nargs="?", metavar="PHOTO", help="photo of the printed swatch card")
    p.add_argument("--corners", metavar="X,Y;X,Y;X,Y;X,Y",
                   help="the card's corners in the photo (pixels): top left, top right, bottom "
                   "right, bottom left (default: find the card)")  # fmt: skip
    p.add_argument("--reference", choices=("surround", "gaps"), default="surround",
                   help="white balance against what the card lies on (surround) or the gaps "
                   "between its squares (default surround)")  # fmt: skip
    p.add_argument("--reference-color", default="#ffffff", metavar="COLOUR",
                   help="the reference's true colour, hex or lab(L,a,b); 'none': neutral of "
                   "unknown lightness (default #ffffff, white paper)")  # fmt: skip
    p.add_argument("--no-orient", action="store_true",
                   help="take the corners in the given order (no search over turns)")  # fmt: skip
    p.add_argument("--color", dest="colors", action="append", default=[], metavar="NAME=COLOUR",
                   help="a typed measurement, e.g. 'C+M=lab(35,25,-45)' or 'C=#1090d0'")  # fmt: skip
    _card_args(p, None)
    p.add_argument("--json", metavar="OUT.json", help="write the measurements and ΔE00 as JSON")
    p.add_argument("--refit", action="store_true",
                   help="refit the mixing model (inlet colours) to the measured mixes")  # fmt: skip
    p.add_argument("--settings-out", metavar="FILE",
                   help="write the settings (JSON) with the measured colours stored")  # fmt: skip
    p.add_argument(
        "--date", type=_iso_date, help="measurement date to store, YYYY-MM-DD (default: today)"
    )
    add_settings_arguments(p)


def _write_json(path: str, data: Any) -> None:
    with atomic_output(path, "w") as fh:
        json.dump(data, fh, indent=2, ensure_ascii=False)
        fh.write("\n")


def _make_job(args: argparse.Namespace) -> CalibrationJob:
    settings = load_settings(args.settings, args.overrides)
    if args.what == "swatches":
        if args.gamut is not None:
            return gamut_card(settings, step=args.gamut, square_mm=args.square_mm or 6.0,
                              gap_mm=args.gap_mm, layers=args.layers)  # fmt: skip
        return swatch_card(settings, square_mm=args.square_mm or 10.0, gap_mm=args.gap_mm,
                           layers=args.layers)  # fmt: skip
    if args.what == "retraction":
        return retraction_ladder(settings, points=args.points, lengths_mm=args.lengths,
                                 mix=args.mix, layers=args.layers)  # fmt: skip
    mixes = None
    if args.mixes:
        parts = [p.strip() for p in args.mixes.split(",")]
        if len(parts) != 2 or not all(parts):
            raise UsageError("--mixes: give two mix names, A,B")
        mixes = (parts[0], parts[1])
    return switch_ladder(settings, kind=args.kind, points=args.points, mixes=mixes,
                         layers=args.layers)  # fmt: skip


def _run_print(args: argparse.Namespace) -> int:
    check_output_file(args.output, "G-code")
    check_output_file(args.key, "key")
    job = _make_job(args)
    try:
        stats = save_calibration(job, args.output, source_name=os.path.basename(args.output))
    except OSError as exc:
        raise UsageError(f"cannot write {args.output}: {exc.strerror or exc}") from None
    if args.key:
        try:
            _write_json(args.key, job.to_dict())
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.unlink(args.output)  # all or nothing
            raise UsageError(f"cannot write {args.key}: {exc.strerror or exc}") from None
    out = sys.stdout
    w, h = job.toolpath.width_mm, job.toolpath.height_mm
    minutes = int(round(stats.estimated_print_time_s / 60))
    out.write(f"{args.output}: {job.kind}, {w:.1f} x {h:.1f} mm, "
              f"{count(len(job.toolpath.layers), 'layer')}, {count(stats.lines, 'line')}, "
              f"about {minutes} min\n")  # fmt: skip
    for k in job.key:
        x0, y0, x1, y1 = k["bed_mm"]
        at = f"X{x0:.1f}..{x1:.1f} Y{y0:.1f}..{y1:.1f}"
        if "apply" in k:
            setting = ", ".join(f"{key}={value}" for key, value in k["apply"].items())
            extra = f" ({k['transition_volume_mm3']:g} mm3)" if "transition_volume_mm3" in k else ""
            out.write(f"  row {k['row']:2d} ({count(k['ticks'], 'tick')}) {at}: {setting}{extra}\n")
        else:
            out.write(f"  square {k['index']:2d} {k['name']} {at}\n")
    return 0


def _parse_colors(pairs: list[str]) -> dict[str, str]:
    out = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise UsageError(f"--color {pair!r}: expected NAME=COLOUR")
        out[name.strip()] = value.strip()
    return out


def _run_measure(args: argparse.Namespace) -> int:
    if args.corners and not args.photo:
        raise UsageError("--corners needs a PHOTO")
    if not args.photo and not args.colors:
        raise UsageError("give a PHOTO of the swatch card or --color NAME=COLOUR measurements")
    check_output_file(args.json, "JSON")
    check_output_file(args.settings_out, "settings")
    if args.photo:
        check_input_file(args.photo)
    settings = load_settings(args.settings, args.overrides)
    measured: dict[str, Any] = _parse_colors(args.colors)
    report: dict[str, Any] = {}
    grid_mixes: tuple[Any, ...] = ()
    if args.gamut is not None:
        # Typed or read: a gamut card's squares are named by the grid (C25+M75 …).
        from ..core.calibration.swatches import check_gamut_fits
        from ..core.palette import gamut_mixes

        check_gamut_fits(settings, args.gamut, args.square_mm or 6.0, args.gap_mm)
        grid_mixes = gamut_mixes(settings.palette, args.gamut)
    if args.photo:
        corners = parse_corners(args.corners) if args.corners else None
        image = load_image(args.photo, max_pixels=settings.image.max_pixels)
        if args.gamut is not None:
            layout = card_layout(settings, mixes=grid_mixes,
                                 square_mm=args.square_mm or 6.0, gap_mm=args.gap_mm)  # fmt: skip
        else:
            layout = card_layout(settings, square_mm=args.square_mm or 10.0, gap_mm=args.gap_mm)
        ref = None if args.reference_color.strip().lower() == "none" else args.reference_color
        result = measure_photo(image.rgb, layout, corners=corners, reference=args.reference,
                               reference_color=ref, orient=not args.no_orient)  # fmt: skip
        report["photo"] = result.to_dict()
        for name, lab in result.measured.items():
            measured.setdefault(name, lab)
    # A gamut card's grid mixes that are not palette mixes are stored as
    # palette.measurements: they calibrate the model like the palette's own.
    palette = apply_measurements(settings.palette, measured, date=args.date,
                                 extra_mixes=grid_mixes)  # fmt: skip
    rows = compare(palette, measured)
    report["compare"] = rows
    if args.refit:
        stored = {m.name: m.measured_color for m in palette.mixes if m.measured_color}
        grid_measured = {n: v for n, v in measured.items() if n not in stored}
        refit = refit_palette(palette, {**grid_measured, **stored}, extra_mixes=grid_mixes)
        report["refit"] = refit.to_dict()
        palette = refit.palette
    report["calibration"] = calibration_summary(palette)
    import dataclasses

    new_settings = dataclasses.replace(settings, palette=palette)
    written = []
    try:
        if args.json:
            _write_json(args.json, report)
            written.append(args.json)
        if args.settings_out:
            _write_json(args.settings_out, settings_to_dict(new_settings))
            written.append(args.settings_out)
    except OSError as exc:
        for path in written:
            with contextlib.suppress(OSError):
                os.unlink(path)
        raise UsageError(f"cannot write output: {exc.strerror or exc}") from None
    out = sys.stdout
    if "photo" in report:
        ph = report["photo"]
        how = "found" if ph["found"] else "given"
        out.write(f"card corners {how}: "
                  + "; ".join(f"{x:.0f},{y:.0f}" for x, y in ph["corners_px"])
                  + f" (reference {ph['reference']['photo_hex']} -> "
                  f"{ph['reference']['target_hex']})\n")  # fmt: skip
    out.write(f"{'mix':<12} {'measured':>8} {'predicted':>9}  ΔE00\n")
    for r in rows:
        out.write(f"{r['name']:<12} {r['measured_hex']:>8} {r['predicted_hex']:>9} "
                  f"{r['delta_e00']:5.1f}\n")  # fmt: skip
    if args.refit:
        rf = report["refit"]
        inlets = ", ".join(f"{i['name']} {i['before_hex']}->{i['after_hex']}" for i in rf["inlets"])
        out.write(f"refit: mean ΔE00 {rf['mean_before']:.2f} -> {rf['mean_after']:.2f}; {inlets}\n")
    out.write(calibration_text(report["calibration"]) + "\n")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.what == "measure":
        return _run_measure(args)
    return _run_print(args)


command("calibrate", "test prints (swatch card, retraction and switch-ahead ladders) and "
        "measured colours back into the palette")(sys.modules[__name__])  # fmt: skip
