"""Text the admin or the user puts into a job: comments, start/end templates, temperatures.

Checked before the expensive stages run (:func:`check_settings`) and used by
the writer (:mod:`.writer`) for its header and its start and end sections.
"""

from __future__ import annotations

import re
import string
import unicodedata
from collections.abc import Mapping
from typing import Any

from ..config import Settings
from ..errors import ConfigError
from .placement import check_height

__all__ = [
    "check_settings",
    "check_temperatures",
    "render_template",
    "sanitize_comment",
    "template_values",
]


def sanitize_comment(text: str, max_chars: int = 200) -> str:
    """User text made safe for a G-code comment: one line, no control characters.

    >>> sanitize_comment("a\\nb\\x00c\\td")
    'a b c d'
    """
    out = []
    for ch in text:
        if ch in "\r\n\t" or unicodedata.category(ch).startswith(("C", "Z")):
            out.append(" ")
        else:
            out.append(ch)
    return " ".join("".join(out).split())[:max_chars]


def _number(value: float) -> int | float:
    """A whole float as int so ``{nozzle_temp_c}`` renders ``220``, not ``220.0``."""
    return int(value) if float(value).is_integer() else float(value)


def render_template(
    template: str, values: Mapping[str, Any], field: str, max_temp_c: float | None = None
) -> list[str]:
    """Fill ``{placeholder}`` fields of a G-code template and split it into lines.

    Parameters
    ----------
    template
        The admin's G-code; ``{{`` and ``}}`` stand for literal braces.
    values
        Placeholder values (:func:`template_values`).
    field
        Setting name for error messages, e.g. ``"machine.start_gcode"``.
    max_temp_c
        When given, a heater command of the template (``M104 S…``, ``M140``, ``M568``,
        ``G10`` …) above it is refused, as the print settings' temperatures are.

    Raises
    ------
    ConfigError
        Naming the unknown placeholder, or a malformed template.
    """
    try:
        parsed = list(string.Formatter().parse(template))
    except ValueError as exc:
        raise ConfigError(
            field, f"malformed placeholder ({exc}); write literal braces as {{{{ and }}}}"
        ) from None
    known = ", ".join("{" + k + "}" for k in values)
    for _literal, name, _spec, _conv in parsed:
        if name is not None and name not in values:
            raise ConfigError(field, f"unknown placeholder {{{name}}}; known: {known}")
    try:
        text = template.format_map(dict(values))
    except (ValueError, KeyError, IndexError, AttributeError, TypeError) as exc:
        raise ConfigError(field, f"cannot fill the template: {exc}") from None
    lines = []
    for raw in text.splitlines():
        line = "".join(ch for ch in raw if ch == "\t" or unicodedata.category(ch) != "Cc")
        line = line.strip()
        if line:
            lines.append(line)
    if max_temp_c is not None:
        _check_template_temperatures(lines, max_temp_c, field)
    return lines


def check_temperatures(settings: Settings) -> None:
    """Refuse temperatures above ``machine.max_temp_c`` (or below zero)."""
    p, m = settings.print, settings.machine
    for name in ("nozzle_temp_c", "bed_temp_c"):
        value = getattr(p, name)
        if value > m.max_temp_c:
            raise ConfigError(
                f"print.{name}", f"{value:g} °C exceeds machine.max_temp_c ({m.max_temp_c:g} °C)"
            )
        if value < 0:
            raise ConfigError(f"print.{name}", "must not be negative")


def template_values(settings: Settings, layers: int, name: str) -> dict[str, Any]:
    """The placeholders of the start and end templates (``machine.start_gcode`` / ``end_gcode``)."""
    p, m = settings.print, settings.machine
    return {
        "nozzle_temp_c": _number(p.nozzle_temp_c),
        "bed_temp_c": _number(p.bed_temp_c),
        "bed_width_mm": _number(m.bed_width_mm),
        "bed_depth_mm": _number(m.bed_depth_mm),
        "layers": layers,
        "name": name,
    }


def check_settings(settings: Settings) -> None:
    """Refuse what the writer would refuse, before the expensive stages run.

    Temperatures, the start/end templates and the print's height (where the painting
    lands needs its size: the print grid is checked as soon as it is sized).

    Raises
    ------
    ConfigError, PlacementError
    """
    check_temperatures(settings)
    check_height(settings)
    values = template_values(settings, settings.print.layers, "")
    m = settings.machine
    render_template(m.start_gcode, values, "machine.start_gcode", m.max_temp_c)
    render_template(m.end_gcode, values, "machine.end_gcode", m.max_temp_c)


#: Commands that set a heater (Marlin, RepRapFirmware, Kalico) and the words holding
#: a temperature: the templates' own numbers are held to ``machine.max_temp_c`` too.
_HEATERS = re.compile(r"^(?:M104|M109|M140|M190|M141|M191|M568|G10)(?!\d)", re.IGNORECASE)
#: ``G10 L2``/``L20`` set work offsets (their R is a rotation), not temperatures.
_OFFSETS = re.compile(r"^G10\D.*(?<![A-Z])L\d", re.IGNORECASE)
#: ``S200``, ``R150``, also written without a space (``M104S200``) or as RepRapFirmware's
#: list for several tools (``S200:210``).
_TEMPERATURE = re.compile(r"(?<![A-Z])[SR](-?\d+(?:\.\d*)?(?::-?\d+(?:\.\d*)?)*)", re.IGNORECASE)


def _check_template_temperatures(lines: list[str], max_temp_c: float, where: str) -> None:
    for line in lines:
        code = line.split(";", 1)[0].strip()
        if not _HEATERS.match(code) or _OFFSETS.match(code):
            continue
        for word in _TEMPERATURE.findall(code):
            if max(float(v) for v in word.split(":")) > max_temp_c:
                raise ConfigError(where, f"{code!r} exceeds machine.max_temp_c ({max_temp_c:g} °C)")
