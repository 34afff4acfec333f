"""Put the mixing tools back: the end of a job, and a cancelled one.

A painting redefines the firmware's mixing tools (``marlin-inplace`` rewrites T0 at every
switch, ``marlin-vtools`` stores one mix per tool).  Left so, the user's next ordinary
print, from another slicer, extrudes the painting's last mix.  The writer therefore ends
every job with the lines :meth:`RestorePlan.lines` gives, and the plugin sends the same
lines when such a job is cancelled (OctoPrint's ``afterPrintCancelled`` script hook).

What "back" means, per dialect (read in each firmware's source):

``marlin-inplace``, ``marlin-vtools``
    Marlin's boot state (``Mixer::reset_vtools``): virtual tool *t* is pure filament
    *t + 1* for *t* below the number of inlets, every further tool pure filament 1; T0 is
    active.  Every tool the job redefined, and T0, is rewritten to that
    (``M163 S<inlet> P<ratio>`` per inlet, ``M164 S<tool>``), then ``T0`` is selected.
    Marlin has no G-code for ``reset_vtools`` (only its LCD menu calls it).
``marlin-direct``
    ``M165`` rewrites the active tool; the job never selects another, so that tool
    (T0 after boot) gets filament 1 only.
``reprapfirmware``
    ``M567 P0 E1:0:…``: RepRapFirmware's default mix of a tool is all first drive.
``kalico``
    ``SET_MIXING_EXTRUDER ENABLE=0``: Kalico's ``[mixing_extruder]`` starts disabled (the
    main extruder alone moves); disabling restores every stepper's own rotation distance.

With an "after print" mix (``machine.after_print_mix``) T0, the active tool of the
dialects above, gets that mix instead of filament 1 (Kalico: it stays enabled with it).

So that a cancel sends exactly what the job's end would have sent, the writer records the
plan in a header comment, ``;restore: dialect=… inlets=… tools=… after=…``, and the cancel
reads it back from the file (:func:`plan_from_gcode`): reproducible from the file alone,
whatever the settings are when the print is cancelled.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Optional

from ..config import DIALECTS, MARLIN_INPLACE, MARLIN_VTOOLS, Settings
from ..errors import ConfigError
from ..ratios import format_ratios, normalised_ratios, parse_ratios

__all__ = [
    "HEADER_KEY",
    "RestorePlan",
    "firmware_default",
    "plan_for_settings",
    "plan_from_gcode",
    "plan_from_header",
]

#: The header comment's key (``;restore: …``).
HEADER_KEY = "restore"
#: Marlin's default ``MIXING_VIRTUAL_TOOLS``: a header naming more tools is not ours.
_MAX_TOOLS = 16
#: The header lies within the first bytes of a job (the ``;dialect:`` line's neighbour).
_HEADER_BYTES = 16_384
_HEADER = re.compile(
    r"^;\s*restore:\s*dialect=(?P<dialect>[a-z-]+)\s+inlets=(?P<inlets>\d)"
    r"\s+tools=(?P<tools>[\d,]*)\s+after=(?P<after>default|[\d.:]+)\s*$",
    re.MULTILINE,
)
#: ``M165`` parameter letter per inlet (Marlin's ``MIXING_STEPPERS`` order).
_M165_LETTERS = "ABCDHI"


def firmware_default(dialect: str, tool: int, n_inlets: int) -> tuple[float, ...]:
    """The mix a tool has when the firmware starts (see the module's docstring).

    >>> firmware_default("marlin-vtools", 1, 3), firmware_default("marlin-vtools", 5, 3)
    ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
    """
    inlet = tool if dialect.startswith("marlin-") and tool < n_inlets else 0
    return tuple(1.0 if i == inlet else 0.0 for i in range(n_inlets))


def _ratio_text(ratios: Sequence[float]) -> str:
    """Ratios scaled to sum 1, as ``0.3:0.4:0.3`` (RepRapFirmware does not normalise)."""
    return format_ratios(normalised_ratios(ratios))


@dataclass(frozen=True)
class RestorePlan:
    """What one job leaves redefined, and what to put back.

    Attributes
    ----------
    dialect
        ``machine.dialect`` of the job.
    n_inlets
        The hotend's inlets (one ratio each).
    tools
        The Marlin virtual tools the job redefined (sorted); empty for the others.
    after_mix
        The mix T0 gets instead of its firmware default, or None.
    """

    dialect: str
    n_inlets: int
    tools: tuple[int, ...] = ()
    after_mix: Optional[tuple[float, ...]] = None

    def header(self) -> str:
        """The header comment's text (without the ``;``) that :func:`plan_from_header` reads."""
        tools = ",".join(str(t) for t in self.tools)
        after = "default" if self.after_mix is None else _ratio_text(self.after_mix)
        return f"{HEADER_KEY}: dialect={self.dialect} inlets={self.n_inlets} tools={tools} after={after}"

    def _t0_mix(self) -> tuple[float, ...]:
        if self.after_mix is not None:
            return self.after_mix
        return firmware_default(self.dialect, 0, self.n_inlets)

    def lines(self) -> list[str]:
        """The G-code that puts the mixing tools back (the same at the end and on a cancel)."""
        if self.dialect in (MARLIN_INPLACE, MARLIN_VTOOLS):
            out = []
            for tool in sorted({0, *self.tools}):
                ratios = self._t0_mix() if tool == 0 else self._default(tool)
                words = _ratio_text(ratios).split(":")
                out += [f"M163 S{i} P{w}" for i, w in enumerate(words)]
                out.append(f"M164 S{tool}")
            return [*out, "T0"]
        if self.dialect == "marlin-direct":
            words = _ratio_text(self._t0_mix()).split(":")
            return ["M165 " + " ".join(f"{a}{w}" for a, w in zip(_M165_LETTERS, words))]
        if self.dialect == "reprapfirmware":
            return [f"M567 P0 E{_ratio_text(self._t0_mix())}"]
        if self.after_mix is None:  # kalico
            return ["SET_MIXING_EXTRUDER ENABLE=0"]
        return [f"SET_MIXING_EXTRUDER FACTORS={_ratio_text(self.after_mix)}"]

    def _default(self, tool: int) -> tuple[float, ...]:
        return firmware_default(self.dialect, tool, self.n_inlets)


def plan_for_settings(settings: Settings, n_mixes: int) -> RestorePlan:
    """The plan of a job of ``n_mixes`` mixes written with ``settings``.

    Raises
    ------
    ConfigError
        Unknown dialect.
    """
    dialect = settings.machine.dialect
    if dialect not in DIALECTS:
        raise ConfigError("machine.dialect", f"must be one of {', '.join(DIALECTS)}")
    n_inlets = len(settings.palette.inlets)
    first = settings.machine.first_vtool
    tools: tuple[int, ...] = ()
    if dialect == MARLIN_INPLACE:
        tools = (first,)  # rewritten at every switch
    elif dialect == MARLIN_VTOOLS:
        tools = tuple(range(first, first + max(n_mixes, 1)))  # one per mix
    after = parse_ratios(settings.machine.after_print_mix, n_inlets)
    # normalised now, so the plan read back from the header is this one
    return RestorePlan(
        dialect, n_inlets, tools, None if after is None else normalised_ratios(after)
    )


def plan_from_header(text: str) -> Optional[RestorePlan]:
    """The plan a job's ``;restore:`` header comment records, or None (not one of ours).

    A header that does not parse, or names an unknown dialect or impossible tools, is
    not trusted: None, so that nothing is sent on the strength of a hand-edited file.
    """
    m = _HEADER.search(text)
    if not m or m.group("dialect") not in DIALECTS:
        return None
    n_inlets = int(m.group("inlets"))
    if not 2 <= n_inlets <= len(_M165_LETTERS):
        return None
    tools = tuple(sorted({int(t) for t in m.group("tools").split(",") if t}))
    if len(tools) > _MAX_TOOLS or any(t >= _MAX_TOOLS for t in tools):
        return None
    after = None
    if m.group("after") != "default":
        try:
            after = parse_ratios(m.group("after"), n_inlets)
        except ValueError:
            return None
        after = normalised_ratios(after)  # type: ignore[arg-type]
    return RestorePlan(m.group("dialect"), n_inlets, tools, after)


def plan_from_gcode(path: str | os.PathLike[str]) -> Optional[RestorePlan]:
    """:func:`plan_from_header` of a G-code file's first bytes (None for a foreign file)."""
    with open(path, "rb") as fh:
        head = fh.read(_HEADER_BYTES)
    return plan_from_header(head.decode("utf-8", errors="replace"))
