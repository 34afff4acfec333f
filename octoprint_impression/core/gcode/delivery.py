"""Will the printer receive every mix command?  Which ``T<n>`` a host would drop.

OctoPrint's serial layer refuses to queue or send ``T<n>`` when ``n`` is not below the
selected printer profile's extruder count (``serial.sanityCheckTools``, on by default), and
its default printer profile has one extruder.  A job whose mixes are virtual tools
(``marlin-vtools``: ``T0``, ``T1``, …) then prints every mix as the first one, with only a
"Suppressed command" line in the terminal.  The functions here answer, without OctoPrint:

- which tools a job selects: :func:`tools_in_gcode` (a written file, scanned as the host
  reads it) or :func:`tools_for_settings` (what the next job could select, an upper bound);
- which of them a host with ``extruder_count`` tools and the sanity check would drop:
  :func:`check_tools`.

The plugin shell (``octoprint_impression/delivery.py``) feeds in OctoPrint's printer profile
and settings and turns the verdict into messages, a paused print and a one-click fix.
"""

from __future__ import annotations

import mmap
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Optional

from ..config import DIALECTS, GAMUT_PALETTE_MODES, MARLIN_INPLACE, MARLIN_VTOOLS, Settings
from ..errors import ConfigError

__all__ = [
    "Delivery",
    "GcodeTools",
    "check_tools",
    "dialect_tools",
    "max_mixes",
    "tools_for_settings",
    "tools_in_gcode",
]

#: The tool RepRapFirmware's mixing set-up uses (``M563 P0 …`` in config.g).
RRF_MIXING_TOOL = 0

#: ``T<n>`` as the first word of a line (an optional line number before it), as OctoPrint's
#: ``regexes_parameters["intT"]`` finds it in a command that is a tool change.
_TOOL_LINE = re.compile(rb"^[ \t]*(?:N\d+[ \t]+)?[Tt](\d+)(?=[ \t;*\r\n]|$)", re.MULTILINE)
#: The writer's header names the dialect (``;dialect: marlin-vtools``).
_DIALECT = re.compile(rb"^;\s*dialect:\s*([A-Za-z0-9_-]+)", re.MULTILINE)
_HEADER_BYTES = 16_384


@dataclass(frozen=True)
class GcodeTools:
    """The tools a G-code file selects, and the dialect its header names (if any)."""

    tools: frozenset[int]
    dialect: Optional[str]


@dataclass(frozen=True)
class Delivery:
    """The verdict for one job against one host set-up.

    Attributes
    ----------
    tools
        Tool numbers the job selects, sorted.
    dropped
        Those the host would not send (sorted); empty when every mix arrives.
    needed_extruders
        The extruder count a printer profile needs so that nothing is dropped.
    """

    tools: tuple[int, ...]
    dropped: tuple[int, ...]
    needed_extruders: int

    @property
    def ok(self) -> bool:
        return not self.dropped


def tools_in_gcode(path: str | os.PathLike[str]) -> GcodeTools:
    """Scan a G-code file for its ``T<n>`` lines (memory-mapped: a 100 MB job takes < 1 s).

    Comments are never tool changes: ``; T1`` does not start with ``T``.
    """
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if size == 0:
            return GcodeTools(frozenset(), None)
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
            tools = frozenset(int(m.group(1)) for m in _TOOL_LINE.finditer(data))
            head = data[:_HEADER_BYTES]
    m = _DIALECT.search(head)
    return GcodeTools(tools, m.group(1).decode("ascii") if m else None)


def dialect_tools(settings: Settings, n_mixes: int) -> frozenset[int]:
    """The ``T<n>`` numbers a job of ``n_mixes`` mixes in ``settings.machine.dialect`` selects.

    ``marlin-inplace`` selects its one tool, ``marlin-vtools`` one tool per mix from
    ``machine.first_vtool``, both T0 at the end (:mod:`.restore`: the tool Marlin boots
    with), ``reprapfirmware`` its mixing tool; the others none.
    (Here rather than in :mod:`.dialects` so that the plugin shell can ask without loading
    the writer's numeric stack; ``tests/core/test_delivery.py`` checks it against the
    written G-code of every dialect.)

    Raises
    ------
    ConfigError
        Unknown dialect.
    """
    name = settings.machine.dialect
    first = settings.machine.first_vtool
    if name == MARLIN_INPLACE:
        return frozenset({first, 0})
    if name == MARLIN_VTOOLS:
        return frozenset({*range(first, first + max(n_mixes, 1)), 0})
    if name == "reprapfirmware":
        return frozenset({RRF_MIXING_TOOL})
    if name in DIALECTS:
        return frozenset()
    raise ConfigError("machine.dialect", f"must be one of {', '.join(DIALECTS)}; got {name!r}")


def max_mixes(settings: Settings) -> int:
    """The most mixes a job sliced with ``settings`` can use.

    ``image.k`` clusters; a mode that chooses from the gamut (``auto``) has as many mixes,
    the others (``nearest``/``distinct``) pick them from the palette's mixes.
    """
    k = settings.image.k
    if settings.image.palette_mode in GAMUT_PALETTE_MODES:
        return k
    return max(1, min(k, len(settings.palette.mixes)))


def tools_for_settings(settings: Settings) -> frozenset[int]:
    """The tools the next job sliced with ``settings`` may select (an upper bound)."""
    return dialect_tools(settings, max_mixes(settings))


def check_tools(
    tools: Iterable[int], extruder_count: int, *, sanity_check_tools: bool = True
) -> Delivery:
    """Which of ``tools`` a host drops that only sends ``T<n>`` for ``n < extruder_count``.

    Parameters
    ----------
    tools
        Tool numbers the job selects.
    extruder_count
        The printer profile's ``extruder.count``.
    sanity_check_tools
        OctoPrint's ``serial.sanityCheckTools``; when off, it sends every ``T<n>``.

    >>> check_tools([0, 1, 2], 1).dropped
    (1, 2)
    >>> check_tools([0], 1).ok
    True
    """
    used = tuple(sorted(set(tools)))
    dropped = tuple(t for t in used if t >= extruder_count) if sanity_check_tools else ()
    needed = max(used) + 1 if used else 1
    return Delivery(used, dropped, needed)
