"""``plan``: an image to its colour plan, with an optional preview and stats.

``python -m octoprint_impression plan IMAGE [--width-mm W | --height-mm H]
[--settings FILE] [--set k=v] [--preview OUT.png] [--stats OUT.json]``

The preview is one pixel per print cell in its mix's colour (no paint
transparent, excluded strands black); the stats are the plan's figures with
``"grid": [rows, cols]``.  Nothing is written unless the whole plan succeeds.
"""

from __future__ import annotations

import argparse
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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("image", metavar="IMAGE", help="PNG, JPEG, BMP, TIFF, WebP or GIF")
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--width-mm", type=float, metavar="W", help="painting width in mm")
    size.add_argument("--height-mm", type=float, metavar="H", help="painting height in mm")
    add_settings_arguments(parser)
    parser.add_argument("--preview", metavar="OUT.png", help="write the plan as a PNG")
    parser.add_argument("--stats", metavar="OUT.json", help="write the plan's stats as JSON")


def run(args: argparse.Namespace) -> int:
    check_input_file(args.image)
    check_output_file(args.preview)
    check_output_file(args.stats)
    settings = load_settings(
        args.settings,
        args.overrides,
        **{"placement.width_mm": args.width_mm, "placement.height_mm": args.height_mm},
    )
    # The numeric stack loads here, once the input is checked: it takes seconds (tens on
    # a Raspberry Pi), and a usage error should not wait for it.
    from ..core.colorplan.picture import plan_to_png
    from ..core.colorplan.planner import make_color_plan

    show = progress_printer("plan")
    plan = make_color_plan(args.image, settings, Progress(show) if show else Progress())
    png = plan_to_png(plan) if args.preview else None
    try:
        if args.stats:
            with atomic_output(args.stats, "w") as fh:
                json.dump(plan.stats, fh, indent=2, sort_keys=False)
                fh.write("\n")
        if png is not None:
            with atomic_output(args.preview, "wb") as fh:
                fh.write(png)
    except OSError as exc:
        if args.stats and png is not None and os.path.exists(args.stats):
            os.unlink(args.stats)  # all or nothing
        raise UsageError(f"cannot write output: {exc.strerror or exc}") from None
    rows, cols = plan.grid
    st = plan.stats
    sys.stdout.write(
        f"{plan.width_mm:.1f}×{plan.height_mm:.1f} mm, grid {rows}×{cols} cells of "
        f"{plan.cell_pitch_mm:g} mm; {count(st['superpixels'], 'superpixel')}, "
        f"{count(len(plan.mixes), 'mix', 'mixes')} ({', '.join(st['order'])}); "
        f"mean ΔE00 {st['mean_delta_e00']:.2f}\n"
    )
    return 0


command("plan", "plan the colours of an image: cells, mixes and print order")(sys.modules[__name__])
