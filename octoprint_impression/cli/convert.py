"""``convert``: an image to G-code for a mixing hotend, the main job without a server.

``python -m octoprint_impression convert IMAGE -o OUT.gcode [--width-mm W |
--height-mm H] [--settings FILE] [--set key=value …] [--preview OUT.png]
[--stats OUT.json]``

The default printer is ``Settings()``: a 200 × 200 mm bed, the default
palette (cyan, magenta, yellow and their 50/50 pairs) and the
"marlin-inplace" dialect.  Every output is written atomically and only when
the whole conversion succeeds; bad input exits with code 2 and one line
``error: …``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys

from ..core.fileio import atomic_output
from ..core.progress import Progress
from . import (
    UsageError,
    add_settings_arguments,
    check_input_file,
    check_output_file,
    command,
    count,
    load_settings,
    progress_printer,
)

_EPILOG = """\
examples:
  python -m octoprint_impression convert photo.jpg -o photo.gcode --width-mm 150
  python -m octoprint_impression convert photo.jpg -o photo.gcode \\
      --set toolpath.strategy=walk --set machine.dialect=reprapfirmware --stats photo.json

default printer: Settings() defaults, a 200 x 200 mm bed, the default palette
(Cyan, Magenta, Yellow and their 50/50 pairs), 3 layers of 0.4 mm lines, 220 C.

dialects (machine.dialect): marlin-inplace (T0, each mix redefines it with
M163/M164 S0, default), marlin-vtools (M163/M164 per mix then Tn; OctoPrint
needs a printer profile with that many tools), marlin-direct (M165),
reprapfirmware (M567, needs a mixing tool 0 from M563), kalico
(SET_MIXING_EXTRUDER).
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = _EPILOG
    parser.add_argument(
        "image", metavar="IMAGE", help="the picture: PNG, JPEG, BMP, TIFF, WebP or GIF"
    )
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUT.gcode",
        help="G-code file to write (replaced only when the conversion succeeds)",
    )
    size = parser.add_mutually_exclusive_group()
    size.add_argument(
        "--width-mm",
        type=float,
        metavar="W",
        help="painting width in mm, height from the aspect ratio "
        "(default: fit the bed inside placement.fit_margin_mm)",
    )
    size.add_argument(
        "--height-mm", type=float, metavar="H", help="painting height in mm, width from the aspect"
    )
    add_settings_arguments(parser)
    parser.add_argument(
        "--preview",
        metavar="OUT.png",
        help="also write the colour plan as a PNG, one pixel per print cell "
        "(no paint transparent, excluded cells black)",
    )
    parser.add_argument(
        "--stats",
        metavar="OUT.json",
        help='also write the figures as JSON: "grid" [rows, cols], "estimates" (time, '
        'filament per inlet, switches, retractions, travel), "times_s" per stage, plan '
        "and toolpath stats",
    )


def run(args: argparse.Namespace) -> int:
    check_input_file(args.image)
    check_output_file(args.output, "G-code")
    check_output_file(args.preview, "preview")
    check_output_file(args.stats, "stats")
    settings = load_settings(
        args.settings,
        args.overrides,
        **{"placement.width_mm": args.width_mm, "placement.height_mm": args.height_mm},
    )
    # The numeric stack loads here, once the input is checked: it takes seconds (tens on
    # a Raspberry Pi), and a usage error should not wait for it.
    from ..core.colorplan.picture import plan_to_png
    from ..core.pipeline import convert

    show = progress_printer("convert")
    try:
        result = convert(
            args.image,
            settings,
            args.output,
            progress=Progress(show) if show else Progress(),
            source_name=os.path.basename(args.image),
        )
    except OSError as exc:  # a full disk, a vanished directory: no file is left behind
        raise UsageError(f"cannot write {args.output}: {exc.strerror or exc}") from None
    written = [args.output]
    try:
        if args.stats:
            with atomic_output(args.stats, "w") as fh:
                json.dump(result.stats, fh, indent=2)
                fh.write("\n")
            written.append(args.stats)
        if args.preview:
            png = plan_to_png(result.plan)
            with atomic_output(args.preview, "wb") as fh:
                fh.write(png)
            written.append(args.preview)
    except OSError as exc:
        for path in written:  # all or nothing
            with contextlib.suppress(OSError):
                os.unlink(path)
        raise UsageError(f"cannot write output: {exc.strerror or exc}") from None
    g = result.gcode
    rows, cols = result.plan.grid
    hours, rest = divmod(int(round(g.estimated_print_time_s)), 3600)
    sys.stdout.write(
        f"{args.output}: {result.plan.width_mm:.1f} x {result.plan.height_mm:.1f} mm, "
        f"grid {rows} x {cols}, {count(g.layers, 'layer')}, "
        f"{count(len(result.plan.mixes), 'mix', 'mixes')}, {count(g.lines, 'line')}; "
        f"about {hours} h {rest // 60:02d} min, "
        f"{g.filament_length_mm / 1000:.2f} m of filament, {count(g.switches, 'switch', 'switches')}\n"
    )
    return 0


command("convert", "convert an image into G-code for a mixing hotend")(sys.modules[__name__])
