"""Mix commands per firmware (``machine.dialect``).

Each dialect answers two questions: what to send once at the start of the job
(:meth:`Dialect.preamble`) and what to send to switch to a mix
(:meth:`Dialect.select`).  Ratios are always normalised to sum 1 and written
with :data:`RATIO_DIGITS` decimals; a mix is never all zero (the palette
validation refuses it and :func:`normalised_ratios` checks again, because an
all-zero mix divides by zero in Marlin's ``normalize()``).

Dialects (as each firmware's G-code reference describes its mix commands):

``marlin-inplace`` (the default)
    One virtual tool, ``T<machine.first_vtool>`` (T0), selected once in the
    preamble; a switch redefines that active tool in place, ``M163 S<inlet>
    P<ratio>`` per inlet then ``M164 S<tool>``.  Marlin's ``M164`` writes the
    tool's mix when the line is parsed and the planner copies the active mix
    into each move when the move is planned (``Mixer::populate_block``), so
    the new mix applies to the moves that follow and never to moves already
    buffered: the same timing as ``T<n>``, checked step by step against real
    Marlin in ``tests/firmware``.  Because the job sends no ``T<n>`` beyond
    that one tool, OctoPrint's default printer profile (one extruder, whose
    ``serial.sanityCheckTools`` drops every higher ``T<n>``) delivers every
    mix.  Works on Geeetech and ZONESTAR builds (no ``M165`` needed).
``marlin-vtools``
    Every mix of the job is stored once as a virtual tool, ``M163 S<inlet>
    P<ratio>`` per inlet then ``M164 S<tool>``, tools numbered from
    ``machine.first_vtool``; a switch is ``T<tool>``.  Works on Geeetech and
    ZONESTAR builds, where ``M165`` is not compiled in, and ZONESTAR resets its
    tools after each print, so they are defined at the start of every job.
    Marlin has ``MIXING_VIRTUAL_TOOLS 16`` by default: more tools than that is
    a :class:`ConfigError`.
``marlin-direct``
    ``M165 A… B… C…`` sets the current tool's mix at once (needs
    ``DIRECT_MIXING_IN_G1``).
``reprapfirmware``
    ``M567 P0 E<a>:<b>:<c>``.  It assumes tool 0 is a mixing tool defined in
    ``config.g`` (e.g. ``M563 P0 D0:1:2 H1``); ``T0`` is selected at the start.
    RepRapFirmware does not normalise, so the factors written sum to 1.
``kalico``
    ``SET_MIXING_EXTRUDER FACTORS=a:b:c`` (Kalico's ``[mixing_extruder]``).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..colorplan.model import PlanMix
from ..config import DIALECTS, MARLIN_INPLACE, MARLIN_VTOOLS, Settings
from ..errors import ConfigError
from ..ratios import RATIO_DIGITS, normalised_ratios
from .delivery import RRF_MIXING_TOOL, dialect_tools
from .format import format_number

__all__ = [
    "MARLIN_MIXING_VIRTUAL_TOOLS",
    "RATIO_DIGITS",
    "Dialect",
    "get_dialect",
    "normalised_ratios",
]

#: Marlin's default ``MIXING_VIRTUAL_TOOLS``.
MARLIN_MIXING_VIRTUAL_TOOLS = 16
#: ``M165`` parameter letter per inlet (Marlin's ``MIXING_STEPPERS`` order).
_M165_LETTERS = "ABCDHI"


def _factors(ratios: Sequence[float], sep: str) -> str:
    return sep.join(format_number(r, RATIO_DIGITS) for r in normalised_ratios(ratios))


class Dialect:
    """Base class: one mix-command flavour.

    Parameters
    ----------
    mixes
        The job's mixes; ``select(i)`` switches to ``mixes[i]``.
    settings
        For ``machine.first_vtool`` and the number of inlets.
    """

    name = ""

    def __init__(self, mixes: Sequence[PlanMix], settings: Settings) -> None:
        self.mixes = tuple(mixes)
        self.settings = settings
        n_inlets = len(settings.palette.inlets)
        for mix in self.mixes:
            if len(mix.ratios) != n_inlets:
                raise ConfigError(
                    "palette.mixes",
                    f"mix {mix.name!r} has {len(mix.ratios)} ratios for {n_inlets} inlets",
                )
            normalised_ratios(mix.ratios)  # refuses an all-zero mix

    def preamble(self) -> list[str]:
        """Lines sent once, before the first mix is selected."""
        return []

    def select(self, mix: int) -> list[str]:
        """Lines that switch to ``mixes[mix]``."""
        raise NotImplementedError

    def describe(self, mix: int) -> str:
        """Short text for the header: which command or tool a mix uses."""
        return " ".join(self.select(mix))

    def tools(self) -> frozenset[int]:
        """The tool numbers this job selects with ``T<n>`` (a host may drop unknown ones).

        The rule per dialect lives in :func:`.delivery.dialect_tools`, which the plugin
        shell uses without loading the writer's numeric stack.
        """
        return dialect_tools(self.settings, len(self.mixes))


def _m163_m164(ratios: Sequence[float], tool: int) -> list[str]:
    """``M163 S<inlet> P<ratio>`` per inlet, then ``M164 S<tool>`` (commit to ``tool``)."""
    lines = [
        f"M163 S{inlet} P{format_number(ratio, RATIO_DIGITS)}"
        for inlet, ratio in enumerate(normalised_ratios(ratios))
    ]
    lines.append(f"M164 S{tool}")
    return lines


def _check_marlin_tool(tool: int, field: str) -> None:
    if tool >= MARLIN_MIXING_VIRTUAL_TOOLS:
        raise ConfigError(
            field,
            f"T{tool} is beyond Marlin's {MARLIN_MIXING_VIRTUAL_TOOLS} virtual tools (T0..T"
            f"{MARLIN_MIXING_VIRTUAL_TOOLS - 1} by default)",
        )


class MarlinInplace(Dialect):
    name = MARLIN_INPLACE

    def __init__(self, mixes: Sequence[PlanMix], settings: Settings) -> None:
        super().__init__(mixes, settings)
        self.tool = settings.machine.first_vtool
        _check_marlin_tool(self.tool, "machine.first_vtool")

    def preamble(self) -> list[str]:
        return [f"T{self.tool}"]

    def select(self, mix: int) -> list[str]:
        return _m163_m164(self.mixes[mix].ratios, self.tool)

    def describe(self, mix: int) -> str:
        return f"M163/M164 S{self.tool}"


class MarlinVtools(Dialect):
    name = MARLIN_VTOOLS

    def __init__(self, mixes: Sequence[PlanMix], settings: Settings) -> None:
        super().__init__(mixes, settings)
        first = settings.machine.first_vtool
        last = first + len(self.mixes) - 1
        if last >= MARLIN_MIXING_VIRTUAL_TOOLS:
            raise ConfigError(
                "machine.first_vtool" if first else "palette.mixes",
                f"the job needs {len(self.mixes)} virtual tools from T{first}, up to T{last}, "
                f"but Marlin has {MARLIN_MIXING_VIRTUAL_TOOLS} (T0..T"
                f"{MARLIN_MIXING_VIRTUAL_TOOLS - 1}) by default; use fewer mixes "
                "(image.k), a lower machine.first_vtool, or the marlin-direct dialect",
            )

    def tool(self, mix: int) -> int:
        return self.settings.machine.first_vtool + mix

    def preamble(self) -> list[str]:
        lines = []
        for i, mix in enumerate(self.mixes):
            lines.extend(_m163_m164(mix.ratios, self.tool(i)))
        return lines

    def select(self, mix: int) -> list[str]:
        return [f"T{self.tool(mix)}"]


class MarlinDirect(Dialect):
    name = "marlin-direct"

    def select(self, mix: int) -> list[str]:
        ratios = normalised_ratios(self.mixes[mix].ratios)
        args = " ".join(
            f"{letter}{format_number(r, RATIO_DIGITS)}" for letter, r in zip(_M165_LETTERS, ratios)
        )
        return [f"M165 {args}"]


class RepRapFirmware(Dialect):
    name = "reprapfirmware"
    #: The mixing tool, defined by the user's ``M563 P0 D0:1:2 H1`` in config.g.
    tool = RRF_MIXING_TOOL

    def preamble(self) -> list[str]:
        return [f"T{self.tool}"]

    def select(self, mix: int) -> list[str]:
        return [f"M567 P{self.tool} E{_factors(self.mixes[mix].ratios, ':')}"]


class Kalico(Dialect):
    name = "kalico"

    def select(self, mix: int) -> list[str]:
        return [f"SET_MIXING_EXTRUDER FACTORS={_factors(self.mixes[mix].ratios, ':')}"]


_BY_NAME = {
    cls.name: cls for cls in (MarlinInplace, MarlinVtools, MarlinDirect, RepRapFirmware, Kalico)
}
assert set(_BY_NAME) == set(DIALECTS), "every configurable dialect needs a class"


def _dialect_class(name: str) -> type[Dialect]:
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ConfigError(
            "machine.dialect", f"must be one of {', '.join(DIALECTS)}; got {name!r}"
        ) from None


def get_dialect(mixes: Sequence[PlanMix], settings: Settings) -> Dialect:
    """The dialect of ``settings.machine.dialect`` for a job's mixes.

    Raises
    ------
    ConfigError
        Unknown dialect, a mix with the wrong number of ratios or all zero,
        or (marlin-vtools, marlin-inplace) a tool beyond Marlin's virtual tools.
    """
    return _dialect_class(settings.machine.dialect)(mixes, settings)
