"""``simulate``: predict what a G-code file prints on a mixing hotend, with figures.

``python -m octoprint_impression simulate GCODE [--image SOURCE] [--json OUT.json]
[--render OUT.png] [--settings FILE] [--set k=v] [--chamber-mm3 V]``

The G-code is read as a mixing firmware would read it; the mixing chamber is
a first-in-first-out volume, so colours land late.  ``--render`` writes the
predicted top layer (bare bed transparent), ``--render-first`` the first
layer, ``--heatmap`` the ΔE00 of the top layer against ``--image``.
``--json`` has every figure.  Give the settings the file was converted with
(palette colours, placement, switch-ahead), or the defaults are assumed.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from typing import Any

from ..core.fileio import atomic_output
from ..core.simulate import SimParams, evaluate
from ..core.simulate.model import DEFAULT_PX_PER_MM
from ..core.simulate.pictures import heatmap_rgba, png_bytes, render_rgba
from ..core.simulate.purge import PURGE_VOLUME_PER_SWITCH_MM3
from . import (
    UsageError,
    add_settings_arguments,
    check_input_file,
    check_output_file,
    command,
    count,
    load_settings,
)

#: A G-code file larger than this is refused (a painting of a whole bed is ~50 MB).
MAX_GCODE_BYTES = 1 << 30


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("gcode", metavar="GCODE", help="a G-code file (e.g. from convert)")
    parser.add_argument("--image", metavar="SOURCE", help="the source image, for ΔE00 and coverage")
    add_settings_arguments(parser)
    parser.add_argument("--json", metavar="OUT.json", help="write every figure as JSON")
    parser.add_argument("--render", metavar="OUT.png", help="write the predicted top layer")
    parser.add_argument("--render-first", metavar="OUT.png", help="write the predicted first layer")
    parser.add_argument(
        "--heatmap", metavar="OUT.png", help="write the top layer's ΔE00 against --image (0 to 20)"
    )
    parser.add_argument(
        "--chamber-mm3",
        type=float,
        metavar="V",
        help="mixing-chamber (transition) volume; default: switch_ahead.transition_volume_mm3, "
        "else switch_ahead.points_mixed points of the file's extrusion",
    )
    parser.add_argument(
        "--px-per-mm",
        type=float,
        default=DEFAULT_PX_PER_MM,
        metavar="N",
        help=f"render resolution (default {DEFAULT_PX_PER_MM:g})",
    )
    parser.add_argument(
        "--purge-mm3",
        type=float,
        action="append",
        metavar="V",
        help="purge volume of the purge-tower baseline (repeatable; default the chamber "
        "volume, 60, 90 and 100)",
    )


def _read_gcode(path: str) -> str:
    check_input_file(path)
    if os.path.getsize(path) > MAX_GCODE_BYTES:
        raise UsageError(f"{path} is larger than {MAX_GCODE_BYTES >> 20} MB")
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            text = fh.read()
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror or exc}") from None
    if not _is_gcode(text):
        raise UsageError(f"{path} is not G-code (no G or M command in it)")
    return text


#: A G-code command at the start of a line (after an optional line number).
_COMMAND_RE = re.compile(r"^\s*(?:N\d+\s*)?[GMT]\d", re.IGNORECASE | re.MULTILINE)


def _is_gcode(text: str) -> bool:
    """Whether ``text`` reads as G-code: text with at least one G, M or T command.

    An image or other binary file has NUL bytes near its start; a text file
    without a single command is not a job either.
    """
    return "\x00" not in text[:4096] and _COMMAND_RE.search(text) is not None


def _summary(fig: dict[str, Any]) -> str:
    minutes = fig["time_s"] / 60
    parts = [
        f"{count(fig['layers'], 'layer')}, {count(fig['gcode_lines'], 'line')}, {minutes:.1f} min",
        f"travel {100 * fig['travel_share']:.1f} % of the path",
        f"wrong colour {fig['wrong_color_mm2']:.1f} mm² (chamber {fig['chamber_mm3']:g} mm³)",
    ]
    if "top" in fig:
        top = fig["top"]
        parts.append(
            f"top layer ΔE00 mean {top['delta_e']['mean']:.2f} / p95 {top['delta_e']['p95']:.2f}, "
            f"coverage {100 * top['coverage']:.1f} %"
        )
    towers = fig.get("purge_tower") or []
    if towers:
        t = max(towers, key=lambda d: d["purge_mm3"] == PURGE_VOLUME_PER_SWITCH_MM3)
        parts.append(
            f"a purge tower ({t['purge_mm3']:g} mm³ × {t['switches']}) would waste "
            f"{t['waste_g']:.2f} g and take {100 * (t['time_ratio'] - 1):.1f} % longer"
        )
    return "; ".join(parts) + "\n"


def run(args: argparse.Namespace) -> int:
    text = _read_gcode(args.gcode)
    if args.image:
        check_input_file(args.image)
    for path in (args.json, args.render, args.render_first, args.heatmap):
        check_output_file(path)
    if args.heatmap and not args.image:
        raise UsageError("--heatmap needs --image")
    if args.chamber_mm3 is not None and not 0 <= args.chamber_mm3 <= 10_000:
        raise UsageError("--chamber-mm3 must be within 0..10000")
    if not 0.5 <= args.px_per_mm <= 50:
        raise UsageError("--px-per-mm must be within 0.5..50")
    if args.purge_mm3 and any(not 0 < v <= 10_000 for v in args.purge_mm3):
        raise UsageError("--purge-mm3 must be within 0..10000")
    settings = load_settings(args.settings, args.overrides)
    image = None
    if args.image:
        from ..core.image.io import load_image

        image = load_image(args.image, max_pixels=settings.image.max_pixels)
    params = SimParams(chamber_mm3=args.chamber_mm3, px_per_mm=args.px_per_mm)
    ev = evaluate(text, settings, image, params, purge_mm3=args.purge_mm3)

    outputs: list[tuple[str, bytes]] = []
    if args.json:
        outputs.append((args.json, (json.dumps(ev.figures, indent=2) + "\n").encode()))
    if args.render:
        outputs.append((args.render, png_bytes(render_rgba(ev.sim.renders["top"]))))
    if args.render_first:
        outputs.append((args.render_first, png_bytes(render_rgba(ev.sim.renders["first"]))))
    if args.heatmap:
        outputs.append((args.heatmap, png_bytes(heatmap_rgba(ev.maps["delta_e_top"]))))
    written: list[str] = []
    try:
        for path, data in outputs:
            with atomic_output(path, "wb") as fh:
                fh.write(data)
            written.append(path)
    except OSError as exc:
        for path in written:  # all or nothing
            os.unlink(path)
        raise UsageError(f"cannot write output: {exc.strerror or exc}") from None
    sys.stdout.write(_summary(ev.figures))
    return 0


command("simulate", "predict the print of a G-code file and measure it")(sys.modules[__name__])
