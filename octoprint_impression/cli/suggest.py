"""``suggest``: which of my spools should I load for this picture?

``python -m octoprint_impression suggest IMAGE --spools spools.json [--inlets 3]
[--top 5] [--json OUT] [--width-mm W | --height-mm H] [--settings FILE] [--set k=v]``

``spools.json`` is a list of ``{"name": …, "color": "#rrggbb", "measured_color": …}``
(``measured_color`` optional; hex or CIELAB), or a settings tree whose
``spools`` holds that list.  Prints the best sets as a table; ``--json`` writes
them with their figures, their mixes and the palette each would load.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..core.config import settings_from_dict
from ..core.errors import ConfigError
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
    parser.add_argument(
        "--spools", required=True, metavar="SPOOLS.json", help="the list of spools (JSON)"
    )
    parser.add_argument("--inlets", type=int, default=3, help="the hotend's inlets, 2 to 5")
    parser.add_argument("--top", type=int, default=5, help="how many sets to show (default 5)")
    parser.add_argument("--json", metavar="OUT.json", help="write the sets as JSON")
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--width-mm", type=float, metavar="W", help="painting width in mm")
    size.add_argument("--height-mm", type=float, metavar="H", help="painting height in mm")
    add_settings_arguments(parser)


def _read_spools(path: str) -> Any:
    check_input_file(path)
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError) as exc:
        raise UsageError(f"spool list {path} is not valid JSON: {exc}") from None
    if isinstance(data, dict):
        data = data.get("spools")
    if not isinstance(data, list):
        raise UsageError(f"spool list {path} must be a JSON list of spools (or hold 'spools')")
    try:
        return settings_from_dict({"spools": data}).spools
    except ConfigError as exc:
        raise UsageError(f"spool list {path}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    check_input_file(args.image)
    check_output_file(args.json)
    spools = _read_spools(args.spools)
    settings = load_settings(
        args.settings,
        args.overrides,
        **{"placement.width_mm": args.width_mm, "placement.height_mm": args.height_mm},
    )
    from ..core.suggest import suggest_spools, suggestion_to_dict

    show = progress_printer("suggest")
    result = suggest_spools(
        args.image,
        spools,
        settings,
        inlets=args.inlets,
        top=args.top,
        progress=Progress(show) if show else Progress(),
    )
    if args.json:
        try:
            with atomic_output(args.json, "w") as fh:
                json.dump(suggestion_to_dict(result), fh, indent=2)
                fh.write("\n")
        except OSError as exc:
            raise UsageError(f"cannot write output: {exc.strerror or exc}") from None
    st = result.stats
    out = [
        f"{st['sets_total']:,} {'set' if st['sets_total'] == 1 else 'sets'} of {st['inlets']} "
        f"from {count(st['spools'], 'spool')}; "
        f"best {len(result.sets)} by predicted mean ΔE00 "
        f"({sum(st['times_s'].get(k, 0) for k in ('prepare', 'screen', 'refine', 'plan')):.1f} s)",
        f"{'rank':>4}  {'ΔE00':>6}  {'mixes':>5}  spools",
    ]
    for i, s in enumerate(result.sets):
        out.append(f"{i + 1:>4}  {s.mean_delta_e00:>6.2f}  {len(s.mixes):>5}  {', '.join(s.names)}")
    sys.stdout.write("\n".join(out) + "\n")
    return 0


command("suggest", "which spools to load for an image: the best sets by predicted ΔE00")(
    sys.modules[__name__]
)
