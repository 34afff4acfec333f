"""``mix``: what the mixing model predicts a mix of filaments prints.

``python -m octoprint_impression mix predict RECIPES.jsonl -o OUT.jsonl`` reads
one JSON object a line, each with ``combinations: [{"hex": "#rrggbb",
"ratio": r}, …]`` (the schema of the measured filament-mix data; other keys
are passed through), and writes the same objects with ``"predicted": {"L":
…, "a": …, "b": …}`` (CIELAB, D65) and ``"predicted_hex"`` added.  Blank lines
are skipped.  A bad line (not JSON, a bad hex colour, a negative or all-zero
ratio) stops the command with ``error: line N: …`` and exit code 2, and no
output file is written.

With ``--settings SETTINGS`` the predictions are that printer's: its
palette's calibrated colour model (:func:`..core.palette.colour_model`, the
prior corrected by the stored measurements), and a line may give ``"ratios":
[r1, …]``, one per inlet of the settings' palette, instead of
``combinations``; a ``combinations`` line whose colours are all inlets of the
palette is predicted by the same calibrated model.  ``"hex"`` is the
predicted colour as ``#rrggbb`` (``"predicted_hex"``, the same, is kept for
older readers).

``python -m octoprint_impression mix predict --inlet '#00a0e0' --inlet
'#e0007a' --ratio 50 --ratio 50`` prints one prediction for a person.

Without settings the model is :data:`..core.mixing.DEFAULT_MODEL`, the prior
the plugin uses for every mix of an uncalibrated palette.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import TYPE_CHECKING, Any

from ..core.config import HEX_COLOR_RE, PaletteParams
from ..core.fileio import atomic_output
from . import (
    UsageError,
    add_settings_arguments,
    check_input_file,
    check_output_file,
    command,
    count,
    load_settings,
)

if TYPE_CHECKING:
    import numpy as np

#: A recipe: the filaments' hexes and their ratios.
Recipe = tuple[tuple[str, ...], tuple[float, ...]]

#: A recipes file larger than this is refused (a million recipes is ~100 MB).
MAX_RECIPES_BYTES = 256 << 20


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=("predict",), help="what to do (predict)")
    parser.add_argument(
        "recipes",
        nargs="?",
        metavar="RECIPES.jsonl",
        help="one JSON object a line with combinations [{hex, ratio}, …]",
    )
    parser.add_argument(
        "-o", "--output", metavar="OUT.jsonl", help="where to write the predictions (JSON lines)"
    )
    parser.add_argument(
        "--inlet",
        action="append",
        default=[],
        metavar="#RRGGBB",
        help="a filament colour (repeat per filament; without RECIPES.jsonl)",
    )
    parser.add_argument(
        "--ratio",
        action="append",
        default=[],
        type=str,
        metavar="R",
        help="its share, any scale (one per --inlet, in the same order)",
    )
    add_settings_arguments(parser)


def _check_hex(value: Any, where: str) -> str:
    match = HEX_COLOR_RE.match(value.strip()) if isinstance(value, str) else None
    if match is None or not match.group(1):  # the recipes' form is #rrggbb
        raise UsageError(f"{where}: {value!r} is not a hex colour #rrggbb")
    return value.strip().lower()


def _check_sum(ratios: tuple[float, ...] | list[float], where: str) -> None:
    total = sum(ratios)
    if total <= 0:
        raise UsageError(f"{where}: the ratios are all zero")
    if not math.isfinite(total):
        raise UsageError(f"{where}: the ratios add up beyond any number; scale them down")


def _check_ratio(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UsageError(f"{where}: ratio {value!r} is not a number")
    r = float(value)
    if not math.isfinite(r) or r < 0:
        raise UsageError(f"{where}: ratio {value!r} must be a finite number >= 0")
    return r


def _palette_recipe(obj: dict[str, Any], where: str, palette: PaletteParams | None) -> Recipe:
    """A ``ratios`` line: one ratio per inlet of the settings' palette."""
    if palette is None:
        raise UsageError(f"{where}: 'ratios' are per inlet of a palette: give --settings")
    values = obj["ratios"]
    n = len(palette.inlets)
    if not isinstance(values, list) or len(values) != n:
        raise UsageError(f"{where}: 'ratios' must be a list of {n} numbers, one per inlet")
    ratios = tuple(_check_ratio(v, f"{where}: ratios[{j}]") for j, v in enumerate(values))
    _check_sum(ratios, where)
    return tuple(i.color.lower() for i in palette.inlets), ratios


def _recipe(obj: Any, where: str, palette: PaletteParams | None = None) -> Recipe:
    """The hexes and ratios of one recipe object, or UsageError."""
    if not isinstance(obj, dict):
        raise UsageError(f"{where}: expected a JSON object")
    if "ratios" in obj and "combinations" not in obj:
        return _palette_recipe(obj, where, palette)
    combos = obj.get("combinations")
    if not isinstance(combos, list) or not combos:
        raise UsageError(f"{where}: 'combinations' must be a non-empty list")
    hexes, ratios = [], []
    for j, c in enumerate(combos):
        if not isinstance(c, dict):
            raise UsageError(f"{where}: combinations[{j}] must be an object with hex and ratio")
        hexes.append(_check_hex(c.get("hex"), f"{where}: combinations[{j}]"))
        ratios.append(_check_ratio(c.get("ratio"), f"{where}: combinations[{j}]"))
    _check_sum(ratios, where)
    return tuple(hexes), tuple(ratios)


def _read_recipes(
    path: str, palette: PaletteParams | None = None
) -> list[tuple[dict[str, Any], tuple[str, ...], tuple[float, ...]]]:
    check_input_file(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_RECIPES_BYTES + 1)
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror or exc}") from None
    if len(data) > MAX_RECIPES_BYTES:
        raise UsageError(f"{path} is larger than {MAX_RECIPES_BYTES >> 20} MB")
    out = []
    for n, raw in enumerate(data.split(b"\n"), start=1):
        where = f"line {n}"
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise UsageError(f"{where}: not UTF-8 text") from None
        if not text.strip():
            continue
        try:
            obj = json.loads(text)
        except ValueError as exc:
            raise UsageError(f"{where}: not JSON ({exc.msg})") from None
        hexes, ratios = _recipe(obj, where, palette)
        out.append((obj, hexes, ratios))
    if not out:
        raise UsageError(f"{path} holds no recipe")
    return out


def _on_palette(recipe: Recipe, inlets: tuple[str, ...]) -> tuple[float, ...] | None:
    """The recipe as one ratio per palette inlet, or None if it uses another filament."""
    hexes, ratios = recipe
    if len(set(hexes)) != len(hexes) or not set(hexes) <= set(inlets):
        return None
    share = dict(zip(hexes, ratios))
    return tuple(share.get(h, 0.0) for h in inlets)


def predict_recipes(recipes: list[Recipe], palette: PaletteParams | None = None) -> np.ndarray:
    """CIELAB ``(n, 3)`` for ``(hexes, ratios)`` recipes, batched per set of filaments.

    Recipes of the ``palette``'s inlets are predicted by its calibrated
    colour model; every other recipe (and every recipe without a palette)
    by the prior.
    """
    # The numeric stack loads here, once the input is checked: it takes seconds (tens on
    # a Raspberry Pi), and a usage error or --help should not wait for it.
    import numpy as np

    from ..core import mixing
    from ..core.palette import colour_model

    out = np.zeros((len(recipes), 3))
    groups: dict[tuple[str, ...], list[int]] = {}
    inlets = tuple(i.color.lower() for i in palette.inlets) if palette else ()
    own: list[int] = []
    own_ratios: list[tuple[float, ...]] = []
    for i, recipe in enumerate(recipes):
        mapped = _on_palette(recipe, inlets) if palette else None
        if mapped is not None:
            own.append(i)
            own_ratios.append(mapped)
        else:
            groups.setdefault(recipe[0], []).append(i)
    if own and palette is not None:
        out[own] = colour_model(palette).predict_lab(np.array(own_ratios, dtype=np.float64))
    for hexes, rows in groups.items():
        ratios = np.array([recipes[i][1] for i in rows], dtype=np.float64)
        out[rows] = mixing.predict_lab(hexes, ratios)
    return out


def _with_prediction(obj: dict[str, Any], lab: np.ndarray) -> dict[str, Any]:
    from ..core import color

    return {
        **obj,
        "predicted": {k: round(float(v), 2) for k, v in zip("Lab", lab)},
        "hex": color.lab_to_hex(lab),
        "predicted_hex": color.lab_to_hex(lab),
    }


def _one(args: argparse.Namespace) -> int:
    if len(args.inlet) < 1:
        raise UsageError("give RECIPES.jsonl or at least one --inlet")
    if len(args.ratio) != len(args.inlet):
        raise UsageError(f"{len(args.inlet)} --inlet but {len(args.ratio)} --ratio: one each")
    hexes = tuple(_check_hex(h, f"--inlet {i + 1}") for i, h in enumerate(args.inlet))
    ratios = []
    for i, text in enumerate(args.ratio):
        try:
            value = float(text)
        except ValueError:
            raise UsageError(f"--ratio {i + 1}: {text!r} is not a number") from None
        ratios.append(_check_ratio(value, f"--ratio {i + 1}"))
    _check_sum(ratios, "--ratio")
    palette = None
    if args.settings or args.overrides:  # as for a recipes file
        palette = load_settings(args.settings, args.overrides).palette
    lab = predict_recipes([(hexes, tuple(ratios))], palette)[0]
    from ..core import color

    total = sum(ratios)
    parts = " + ".join(f"{100 * r / total:.0f} % {h}" for h, r in zip(hexes, ratios) if r)
    sys.stdout.write(
        f"{parts}: predicted {color.lab_to_hex(lab)} "
        f"(L {lab[0]:.1f}, a {lab[1]:.1f}, b {lab[2]:.1f})\n"
    )
    return 0


def run(args: argparse.Namespace) -> int:
    if args.recipes is None:
        if args.output:
            raise UsageError("-o needs RECIPES.jsonl")
        return _one(args)
    if args.inlet or args.ratio:
        raise UsageError("give either RECIPES.jsonl or --inlet/--ratio, not both")
    check_output_file(args.output)
    palette = None
    if args.settings or args.overrides:
        palette = load_settings(args.settings, args.overrides).palette
    recipes = _read_recipes(args.recipes, palette)
    labs = predict_recipes([(h, r) for _o, h, r in recipes], palette)
    lines = [
        json.dumps(_with_prediction(obj, lab), ensure_ascii=False) + "\n"
        for (obj, _h, _r), lab in zip(recipes, labs)
    ]
    if args.output:
        try:
            with atomic_output(args.output, "w") as fh:
                fh.writelines(lines)
        except OSError as exc:
            raise UsageError(f"cannot write {args.output}: {exc.strerror or exc}") from None
        sys.stdout.write(f"{count(len(lines), 'prediction')} written to {args.output}\n")
    else:
        sys.stdout.writelines(lines)
    return 0


command("mix", "predict the colour of filament mixes with the mixing model")(sys.modules[__name__])
