"""Read G-code the way a mixing firmware executes it.

The reader knows nothing about our writer's internals: it interprets the text.
It keeps the machine state a firmware keeps (absolute/relative positioning,
absolute/relative E, G92 offsets, the feed rate, virtual tools and the active
mix) and turns every motion command into one row of :class:`Moves`.

Mix commands, by dialect (as each firmware's G-code reference describes them):

* Marlin virtual tools: ``M163 S<i> P<f>`` fills a collector (negative
  values clamp to 0), ``M164 S<t>`` commits it (normalised) to v-tool ``t``
  (the active one without ``S``), ``T<t>`` selects a v-tool.  At boot v-tool
  ``t`` is pure filament ``t``; v-tools beyond the inlets are filament 1.
* Marlin direct: ``M165 A B C D H I`` (missing factors are 0, none at all
  keeps the mix) and the same letters on ``G0``/``G1``.
* RepRapFirmware: ``M567 P<tool> E<a>:<b>:…`` sets a tool's factors, which
  multiply E (not normalised: their sum scales the flow), ``T<n>`` selects.
* Kalico: ``SET_MIXING_EXTRUDER FACTORS=a:b:…`` (normalised to sum 1).

Positioning follows Marlin: ``G90``/``G91`` set every axis including E,
``M82``/``M83`` only E.  Comments ``;LAYER:n``, ``;MIX:<name>`` and
``;TYPE:<kind>`` are read as annotations (layer, intended section, feature).
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

__all__ = ["MAX_INLETS", "Moves", "read_gcode"]

#: Marlin's mixing letters, in inlet order; also the most inlets we track.
MIX_LETTERS = "ABCDHI"
MAX_INLETS = len(MIX_LETTERS)

#: Words of a plain motion command (anything else on a G1 may be a mix factor).
_MOTION = frozenset("XYZEF")


@dataclass
class Moves:
    """Every motion command of a file, one row each, in execution order.

    Attributes
    ----------
    start, end
        ``float`` arrays (n, 3): physical X, Y, Z in mm before and after.
    e
        ``float`` (n,): filament fed in mm (negative = retraction).
    feed_mm_s
        ``float`` (n,): commanded feed rate.
    mix
        ``int`` (n,): index into :attr:`mixes` of the mix commanded while the
        move ran (what enters the mixing chamber).
    layer, section, kind
        ``int`` (n,): the last ``;LAYER:`` number (−1 before any), the index
        into :attr:`section_names` of the last ``;MIX:`` comment (−1 before
        any), and the index into :attr:`kinds` of the last ``;TYPE:``.
    line
        ``int`` (n,): 1-based line number, for messages.
    mixes
        Distinct mixes seen, each a tuple of :data:`MAX_INLETS` factors
        normalised to sum 1.
    mix_flow
        Per mix, the firmware's flow multiplier (RepRapFirmware multiplies E
        by the sum of the factors; 1 for the other dialects).
    n_inlets
        Inlets referred to by the file (at least the caller's minimum).
    section_names, kinds
        Names from ``;MIX:`` and ``;TYPE:`` comments.
    filament_diameter_mm
        Used to turn E into volume.
    warnings
        Commands the reader could not honour (unknown G/M codes are ignored
        silently, as a firmware would, except those that move: G2/G3, G20).
    """

    start: np.ndarray
    end: np.ndarray
    e: np.ndarray
    feed_mm_s: np.ndarray
    mix: np.ndarray
    layer: np.ndarray
    section: np.ndarray
    kind: np.ndarray
    line: np.ndarray
    mixes: list[tuple[float, ...]]
    mix_flow: list[float]
    n_inlets: int
    section_names: list[str]
    kinds: list[str]
    filament_diameter_mm: float = 1.75
    warnings: list[str] = field(default_factory=list)
    lines_total: int = 0

    @property
    def n(self) -> int:
        return int(self.e.shape[0])

    @property
    def filament_area_mm2(self) -> float:
        return math.pi * (self.filament_diameter_mm / 2.0) ** 2

    @functools.cached_property
    def xy_length(self) -> np.ndarray:
        d = self.end[:, :2] - self.start[:, :2]
        return np.hypot(d[:, 0], d[:, 1])

    def ratios(self, n_inlets: int | None = None) -> np.ndarray:
        """``float`` (m, n_inlets): the distinct mixes as an array."""
        k = n_inlets or self.n_inlets
        return np.array([m[:k] for m in self.mixes], dtype=float).reshape(-1, k)


def _normalise(factors: list[float]) -> tuple[float, ...] | None:
    total = sum(factors)
    if total <= 0:
        return None
    return tuple(f / total for f in factors)


def _floats(text: str) -> list[float]:
    return [max(float(v), 0.0) for v in text.split(":") if v.strip() != ""]


class _State:
    """The firmware's registers while reading."""

    def __init__(self, n_inlets: int) -> None:
        self.pos = [0.0, 0.0, 0.0]  # physical mm
        self.offset = [0.0, 0.0, 0.0]  # physical = logical + offset
        self.e_pos = 0.0  # logical E for absolute mode
        self.abs_xyz = True
        self.abs_e = True  # Marlin boots in absolute E
        self.feed = 1200.0 / 60.0  # a neutral default until the first F
        self.collector = [0.0] * MAX_INLETS
        # Marlin's reset_vtools(): v-tool t is filament t, others filament 1.
        self.vtools: dict[int, tuple[float, ...]] = {}
        self.flow: dict[int, float] = {}
        self.tool = 0
        self.n_inlets = n_inlets
        self.mix = self.default_tool_mix(0)
        self.mix_flow = 1.0

    def default_tool_mix(self, tool: int) -> tuple[float, ...]:
        idx = tool if tool < self.n_inlets else 0
        return tuple(1.0 if i == idx else 0.0 for i in range(MAX_INLETS))

    def tool_mix(self, tool: int) -> tuple[float, ...]:
        return self.vtools.get(tool) or self.default_tool_mix(tool)


@dataclass
class _Reader:
    """Everything read so far: the firmware's registers, the distinct mixes,
    the annotations in force and the rows collected.

    Rows are collected as numpy blocks (from runs of plain moves parsed at
    once, see :func:`_motion_block`) and, for everything else, one tuple per
    move in :attr:`rows`.
    """

    st: _State
    max_inlet: int
    mixes: list[tuple[float, ...]] = field(default_factory=list)
    mix_flow: list[float] = field(default_factory=list)
    mix_index: dict[tuple[tuple[float, ...], float], int] = field(default_factory=dict)
    cur_mix: int = 0
    layer: int = -1
    section: int = -1
    kind: int = -1
    section_names: list[str] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)
    kind_index: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    blocks: list[np.ndarray] = field(default_factory=list)
    rows: list[tuple[float, ...]] = field(default_factory=list)
    pending: list[str] = field(default_factory=list)
    pending_no: list[int] = field(default_factory=list)

    def mix_id(self) -> int:
        """The index of the state's mix among the distinct ones (added if new)."""
        st = self.st
        key = (tuple(round(v, 9) for v in st.mix), round(st.mix_flow, 9))
        idx = self.mix_index.get(key)
        if idx is None:
            idx = self.mix_index[key] = len(self.mixes)
            self.mixes.append(st.mix)
            self.mix_flow.append(st.mix_flow)
        return idx

    def set_mix(self, mix: tuple[float, ...] | None, flow: float = 1.0) -> None:
        if mix is None:
            return
        self.st.mix = mix
        self.st.mix_flow = flow
        self.cur_mix = self.mix_id()

    def warn(self, lineno: int, message: str) -> None:
        self.warnings.append(f"line {lineno}: {message}")

    def flush_rows(self) -> None:
        """Turn the rows read one by one so far into a block."""
        if self.rows:
            self.blocks.append(np.array(self.rows, dtype=np.float64).reshape(-1, 13))
            self.rows = []

    def flush(self) -> None:
        """Parse the pending run of plain moves at once."""
        if not self.pending:
            return
        tags = (self.cur_mix, self.layer, self.section, self.kind)
        block = _motion_block(self.pending, self.pending_no, self.st, tags)
        if block is None:  # something unusual in the run: read it line by line
            for raw, no in zip(self.pending, self.pending_no):
                _slow_motion(self, raw, no)
        else:
            self.flush_rows()
            self.blocks.append(block)
        self.pending.clear()
        self.pending_no.clear()

    def comment(self, c: str) -> None:
        """Read the annotations ``;LAYER:``, ``;MIX:`` and ``;TYPE:``."""
        if c.startswith("LAYER:"):
            try:
                self.layer = int(c[6:].split()[0])
            except (ValueError, IndexError):
                pass
        elif c.startswith("MIX:"):
            self.section_names.append(c[4:].strip())
            self.section = len(self.section_names) - 1
        elif c.startswith("TYPE:"):
            name = c[5:].strip()
            idx = self.kind_index.get(name)
            if idx is None:
                idx = self.kind_index[name] = len(self.kinds)
                self.kinds.append(name)
            self.kind = idx

    def moves(self, filament_diameter_mm: float, n_inlets: int, lines_total: int) -> Moves:
        """The collected rows as :class:`Moves`."""
        self.flush()
        self.flush_rows()
        table = np.concatenate(self.blocks) if self.blocks else np.zeros((0, 13))
        ints = table[:, 8:].astype(np.int32)
        return Moves(
            start=np.ascontiguousarray(table[:, 0:3]),
            end=np.ascontiguousarray(table[:, 3:6]),
            e=np.ascontiguousarray(table[:, 6]),
            feed_mm_s=np.ascontiguousarray(table[:, 7]),
            mix=np.ascontiguousarray(ints[:, 0]),
            layer=np.ascontiguousarray(ints[:, 1]),
            section=np.ascontiguousarray(ints[:, 2]),
            kind=np.ascontiguousarray(ints[:, 3]),
            line=np.ascontiguousarray(ints[:, 4]),
            mixes=self.mixes,
            mix_flow=self.mix_flow,
            n_inlets=max(self.max_inlet + 1, n_inlets),
            section_names=self.section_names,
            kinds=self.kinds,
            filament_diameter_mm=filament_diameter_mm,
            warnings=self.warnings,
            lines_total=lines_total,
        )


#: Lines the block parser takes: plain G0/G1 as our writer (and most slicers) write them.
_PLAIN = ("G1 ", "G0 ")
_LETTERS = np.frombuffer(b"GXYZEF", dtype=np.uint8)


def _motion_block(
    lines: list[str], numbers: list[int], st: _State, tags: tuple[int, int, int, int]
) -> np.ndarray | None:
    """Rows for a run of ``G0``/``G1`` lines with absolute XYZ and relative E,
    parsed with numpy at once (each word's first byte is its letter; blanked,
    the rest is numbers numpy parses in C); ``None`` if the run holds anything
    else (a mixing factor, a bad number): the caller reads it line by line.
    Updates the state's position and feed rate to the run's end.
    """
    code = [ln.split(";", 1)[0] if ";" in ln else ln for ln in lines]
    try:
        text = np.frombuffer(" ".join(code).upper().encode("ascii"), np.uint8).copy()
        first = text > 32  # letters and digits: not a space or a tab
        first[1:] &= text[:-1] <= 32
        letters = text[first]
        text[first] = 32
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a word that is not a number: line by line
            values = np.fromstring(text.tobytes().decode("ascii"), sep=" ")
    except (UnicodeEncodeError, ValueError, DeprecationWarning):
        return None
    is_g = letters == ord("G")
    n = len(lines)
    if values.size != letters.size or int(is_g.sum()) != n or not np.isin(letters, _LETTERS).all():
        return None
    line_of = np.cumsum(is_g) - 1

    def column(letter: str) -> np.ndarray:
        col = np.full(n, np.nan)
        m = letters == ord(letter)
        col[line_of[m]] = values[m]
        return col

    def ffill(col: np.ndarray, first: float) -> np.ndarray:
        col = np.concatenate([[first], col])
        idx = np.where(np.isnan(col), 0, np.arange(col.size))
        return col[np.maximum.accumulate(idx)][1:]

    f = column("F")
    f[f <= 0] = np.nan
    feed = ffill(f / 60.0, st.feed)
    end = np.column_stack([ffill(column(a) + st.offset[i], st.pos[i]) for i, a in enumerate("XYZ")])
    start = np.vstack([np.asarray(st.pos, dtype=float)[None], end[:-1]])
    de = np.nan_to_num(column("E"), nan=0.0)
    keep = (end != start).any(axis=1) | (de != 0.0)
    st.pos = [float(v) for v in end[-1]]
    st.feed = float(feed[-1])
    out = np.empty((int(keep.sum()), 13))
    out[:, 0:3] = start[keep]
    out[:, 3:6] = end[keep]
    out[:, 6] = de[keep]
    out[:, 7] = feed[keep]
    out[:, 8:12] = tags
    out[:, 12] = np.asarray(numbers, dtype=np.float64)[keep]
    return out


def _params(words: list[str]) -> dict[str, str]:
    return {w[0]: w[1:] for w in words if w}


def _target(st: _State, p: dict[str, float]) -> list[float]:
    """The physical XYZ a move with words ``p`` goes to."""
    p0 = st.pos
    x = p.get("X")
    y = p.get("Y")
    z = p.get("Z")
    if st.abs_xyz:
        off = st.offset
        return [
            p0[0] if x is None else x + off[0],
            p0[1] if y is None else y + off[1],
            p0[2] if z is None else z + off[2],
        ]
    return [
        p0[0] if x is None else p0[0] + x,
        p0[1] if y is None else p0[1] + y,
        p0[2] if z is None else p0[2] + z,
    ]


def _slow_motion(r: _Reader, raw: str, lineno: int) -> None:
    """Read one ``G0``/``G1`` in any mode, with Marlin's mixing letters."""
    st = r.st
    code = raw.split(";", 1)[0] if ";" in raw else raw
    words = code.upper().split()
    try:
        p = {w[0]: float(w[1:]) for w in words[1:]}
    except ValueError:
        r.warn(lineno, f"bad number in {code.strip()!r}")
        return
    f = p.get("F")
    if f is not None and f > 0:
        st.feed = f / 60.0
    if not p.keys() <= _MOTION:
        direct = {c: max(v, 0.0) for c, v in p.items() if c in MIX_LETTERS}
        if direct:
            factors = [direct.get(c, 0.0) for c in MIX_LETTERS]
            r.max_inlet = max(r.max_inlet, max(MIX_LETTERS.index(c) for c in direct))
            r.set_mix(_normalise(factors))
    p0 = st.pos
    new = _target(st, p)
    e = p.get("E")
    if e is None:
        de = 0.0
    elif st.abs_e:
        de = e - st.e_pos
        st.e_pos = e
    else:
        de = e
    if new == p0 and de == 0.0:
        return
    r.rows.append((*p0, *new, de, st.feed, r.cur_mix, r.layer, r.section, r.kind, lineno))
    st.pos = new


# Handlers of the other commands: each takes the reader, the command's
# upper-case words, their letter → value map, the code text and the line.
_Handler = Callable[[_Reader, list[str], dict[str, str], str, int], None]


def _positioning(r: _Reader, words: list[str], p: dict[str, str], code: str, lineno: int) -> None:
    # As Marlin: G90/G91 set every axis including E, M82/M83 only E.
    cmd = words[0]
    absolute = cmd in ("G90", "M82")
    if cmd[0] == "G":
        r.st.abs_xyz = absolute
    r.st.abs_e = absolute


def _g92(r: _Reader, words: list[str], p: dict[str, str], code: str, lineno: int) -> None:
    st = r.st
    if not any(a in p for a in "XYZE"):
        p = {a: "0" for a in "XYZE"}
    try:
        for axis, letter in enumerate("XYZ"):
            if letter in p:
                st.offset[axis] = st.pos[axis] - float(p[letter] or 0)
        if "E" in p:
            st.e_pos = float(p["E"] or 0)
    except ValueError:
        r.warn(lineno, f"bad G92 {code.strip()!r}")


def _g28(r: _Reader, words: list[str], p: dict[str, str], code: str, lineno: int) -> None:
    axes = [i for i, a in enumerate("XYZ") if a in p] or [0, 1, 2]
    for axis in axes:
        r.st.pos[axis] = 0.0
        r.st.offset[axis] = 0.0


def _m163(r: _Reader, words: list[str], p: dict[str, str], code: str, lineno: int) -> None:
    try:
        i = int(float(p.get("S", "0")))
        r.st.collector[i] = max(float(p.get("P", "0")), 0.0)
        r.max_inlet = max(r.max_inlet, i)
    except (ValueError, IndexError):
        r.warn(lineno, f"bad M163 {code.strip()!r}")


def _m164(r: _Reader, words: list[str], p: dict[str, str], code: str, lineno: int) -> None:
    st = r.st
    try:
        tool = int(float(p["S"])) if p.get("S") else st.tool
    except ValueError:
        r.warn(lineno, f"bad M164 {code.strip()!r}")
        return
    mix = _normalise(st.collector)
    if mix is None:
        # Marlin divides by the largest factor: an all-zero mix is a
        # firmware fault, never a colour.
        r.warn(lineno, "M164 commits an all-zero mix")
        return
    st.vtools[tool] = mix
    if tool == st.tool:
        r.set_mix(mix)


def _m165(r: _Reader, words: list[str], p: dict[str, str], code: str, lineno: int) -> None:
    present = [c for c in MIX_LETTERS if c in p]
    if not present:
        return
    try:
        factors = [max(float(p[c] or 0), 0.0) if c in p else 0.0 for c in MIX_LETTERS]
    except ValueError:
        r.warn(lineno, f"bad M165 {code.strip()!r}")
        return
    r.max_inlet = max(r.max_inlet, max(MIX_LETTERS.index(c) for c in present))
    mix = _normalise(factors)
    if mix is None:
        r.warn(lineno, "M165 sets an all-zero mix")
        return
    r.st.vtools[r.st.tool] = mix
    r.set_mix(mix)


def _m567(r: _Reader, words: list[str], p: dict[str, str], code: str, lineno: int) -> None:
    st = r.st
    try:
        tool = int(float(p.get("P", str(st.tool)) or st.tool))
        factors = _floats(p.get("E", ""))
    except ValueError:
        r.warn(lineno, f"bad M567 {code.strip()!r}")
        return
    if not factors:
        return
    r.max_inlet = max(r.max_inlet, len(factors) - 1)
    factors = (factors + [0.0] * MAX_INLETS)[:MAX_INLETS]
    mix = _normalise(factors)
    if mix is None:
        r.warn(lineno, "M567 sets an all-zero mix")
        return
    st.vtools[tool] = mix
    st.flow[tool] = sum(factors)
    if tool == st.tool:
        r.set_mix(mix, sum(factors))


def _set_mixing_extruder(
    r: _Reader, words: list[str], p: dict[str, str], code: str, lineno: int
) -> None:
    kv = dict(w.split("=", 1) for w in words[1:] if "=" in w)
    kv = {k.upper(): v for k, v in kv.items()}
    if "FACTORS" not in kv:
        return
    try:
        factors = _floats(kv["FACTORS"])
    except ValueError:
        r.warn(lineno, f"bad FACTORS in {code.strip()!r}")
        return
    r.max_inlet = max(r.max_inlet, len(factors) - 1)
    mix = _normalise((factors + [0.0] * MAX_INLETS)[:MAX_INLETS])
    if mix is None:
        r.warn(lineno, "SET_MIXING_EXTRUDER sets an all-zero mix")
        return
    r.set_mix(mix)


def _not_simulated(r: _Reader, words: list[str], p: dict[str, str], code: str, lineno: int) -> None:
    r.warn(lineno, f"{words[0]} is not simulated")


#: Command → handler; other commands are ignored, as a firmware would.
_HANDLERS: dict[str, _Handler] = {
    "M83": _positioning,
    "M82": _positioning,
    "G90": _positioning,
    "G91": _positioning,
    "G92": _g92,
    "G28": _g28,
    "M163": _m163,
    "M164": _m164,
    "M165": _m165,
    "M567": _m567,
    "SET_MIXING_EXTRUDER": _set_mixing_extruder,
    "G2": _not_simulated,
    "G3": _not_simulated,
    "G5": _not_simulated,
    "G20": _not_simulated,
}


def _command(r: _Reader, raw: str, lineno: int) -> None:
    """Read one line that is neither a comment nor a batched plain move."""
    code = raw.split(";", 1)[0] if ";" in raw else raw
    words = code.upper().split()
    if not words:
        return
    cmd = words[0]
    if cmd == "G1" or cmd == "G0":
        _slow_motion(r, raw, lineno)
        return
    if cmd[0] == "T" and cmd[1:].isdigit():
        st = r.st
        st.tool = int(cmd[1:])
        r.set_mix(st.tool_mix(st.tool), st.flow.get(st.tool, 1.0))
        return
    handler = _HANDLERS.get(cmd)
    if handler is not None:
        handler(r, words, _params(words[1:]), code, lineno)


def read_gcode(
    text: str | Iterable[str], *, n_inlets: int = 3, filament_diameter_mm: float = 1.75
) -> Moves:
    """Interpret G-code text into :class:`Moves`.

    Parameters
    ----------
    text
        The whole file, or an iterable of its lines.
    n_inlets
        The minimum number of inlets (the palette's); more are counted when
        the file refers to them.
    filament_diameter_mm
        To convert E into volume.

    Returns
    -------
    Moves
        One row per G0/G1 that moves an axis or E.
    """
    lines = text.splitlines() if isinstance(text, str) else text
    st = _State(n_inlets)
    r = _Reader(st, max_inlet=n_inlets - 1)
    r.cur_mix = r.mix_id()
    pending = r.pending
    pending_no = r.pending_no
    lineno = 0
    for raw in lines:
        lineno += 1
        if not raw:
            continue
        if raw.startswith(_PLAIN) and st.abs_xyz and not st.abs_e:
            pending.append(raw)
            pending_no.append(lineno)
            continue
        r.flush()
        if raw[0] == ";":
            r.comment(raw[1:].strip())
        else:
            _command(r, raw, lineno)
    return r.moves(filament_diameter_mm, n_inlets, lineno)
