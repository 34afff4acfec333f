"""A mix written as text, ``"1:0:0"``: one ratio per inlet, any scale.

The "after print" mix (``machine.after_print_mix``) is a single line of the settings
tab, so it is text rather than a list of numbers; this module reads it, and writes the
factors every dialect sends (:func:`normalised_ratios`, :func:`format_ratios`).  It needs
no numeric stack: the plugin shell uses it inside OctoPrint's own process.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Optional

from .errors import ConfigError

__all__ = ["RATIO_DIGITS", "format_ratios", "normalised_ratios", "parse_ratios", "ratios_problem"]

#: Decimals of a mix factor (0.1 %: finer than Marlin's 8-bit AVR mixer).
RATIO_DIGITS = 3

#: Ratios are separated by colons (RepRapFirmware's and Kalico's own notation), commas or
#: blanks; a decimal comma would be ambiguous, so only the point is a decimal separator.
_SEPARATORS = re.compile(r"\s*[:,;]\s*|\s+")


def ratios_problem(ratios: Sequence[float], n_inlets: int) -> Optional[str]:
    """What is wrong with a mix's ``ratios`` for ``n_inlets`` inlets, or None.

    >>> ratios_problem((1e308, 1e308, 0), 3)
    'the ratios add up beyond any number; scale them down'
    """
    if len(ratios) != n_inlets:
        return f"needs one ratio per inlet ({n_inlets}), got {len(ratios)}"
    if any(r < 0 for r in ratios):
        return "ratios must not be negative"
    if sum(ratios) <= 0:
        return "at least one ratio must be above zero"
    if not math.isfinite(sum(ratios)):
        return "the ratios add up beyond any number; scale them down"
    return None


def parse_ratios(text: str, n_inlets: int) -> Optional[tuple[float, ...]]:
    """The ratios of ``text`` (``"30:40:30"``), or None for an empty text.

    Parameters
    ----------
    text
        One ratio per inlet, separated by ``:`` (or ``,`` or blanks); any scale.
    n_inlets
        How many ratios there must be.

    Returns
    -------
    tuple of float or None
        The ratios as written (not normalised); None when ``text`` is blank.

    Raises
    ------
    ValueError
        A word that is not a number, a negative or infinite ratio, the wrong number of
        ratios, or all of them zero; the message says what to write instead.

    >>> parse_ratios("1:0:0", 3)
    (1.0, 0.0, 0.0)
    >>> parse_ratios("  ", 3) is None
    True
    """
    stripped = text.strip()
    if not stripped:
        return None
    example = ":".join(["1"] + ["0"] * (n_inlets - 1))
    words = _SEPARATORS.split(stripped)
    values = []
    for word in words:
        try:
            value = float(word)
        except ValueError:
            raise ValueError(
                f"{word!r} is not a number; write one ratio per inlet, e.g. {example}"
            ) from None
        if not math.isfinite(value) or value < 0:
            raise ValueError(f"ratios must be finite and not negative, got {word}")
        values.append(value)
    if len(values) != n_inlets:
        raise ValueError(
            f"needs one ratio per inlet ({n_inlets}), got {len(values)}; e.g. {example}"
        )
    if sum(values) <= 0:
        raise ValueError("at least one ratio must be above zero")
    return tuple(values)


def normalised_ratios(ratios: Sequence[float], digits: int = RATIO_DIGITS) -> tuple[float, ...]:
    """Scale ratios to sum 1 and round them so the rounded values still sum to 1.

    Largest-remainder rounding: each factor is floored to ``digits`` decimals
    and the missing units go to the factors with the largest remainders.

    Raises
    ------
    ConfigError
        If a ratio is negative or all are zero (never send an all-zero mix).

    >>> normalised_ratios((1, 1, 1))
    (0.334, 0.333, 0.333)
    """
    if any(r < 0 or not math.isfinite(r) for r in ratios):
        raise ConfigError("palette.mixes", f"mix ratios must be finite and >= 0, got {ratios}")
    total = float(sum(ratios))
    if total <= 0:
        raise ConfigError("palette.mixes", "a mix must not be all zero")
    unit = 10**digits
    scaled = [r / total * unit for r in ratios]
    floors = [math.floor(s) for s in scaled]
    missing = unit - sum(floors)
    by_remainder = sorted(range(len(scaled)), key=lambda i: (floors[i] - scaled[i], i))
    for i in by_remainder[:missing]:
        floors[i] += 1
    return tuple(f / unit for f in floors)


def format_ratios(ratios: Sequence[float], digits: int = RATIO_DIGITS) -> str:
    """``"0.3:0.4:0.3"``: the colon-separated text :func:`parse_ratios` reads back.

    >>> format_ratios((1.0, 0.0, 0.25))
    '1:0:0.25'
    """
    out = []
    for r in ratios:
        text = f"{r:.{digits}f}".rstrip("0").rstrip(".")
        out.append(text if text not in ("", "-0") else "0")
    return ":".join(out)
