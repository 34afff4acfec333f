"""The G-code writer: a Toolpath becomes a diamond-hotend print with no purge tower.

:func:`write_gcode` streams one job to a text stream:

1. A header of comments (settings summary, the source name stripped of
   control characters), temperatures (``M140``/``M104``, then after the
   start template ``M190``/``M109``), the machine's start template (homing),
   ``G21``/``G90``/``M83``, the dialect's preamble (Marlin virtual tools), the
   first mix, and an optional prime line (``;TYPE:PRIME``, counted as waste).
2. Per layer (``;LAYER:n``) and section (``;MIX:<name>``, ``;TYPE:FILL``), the
   paths with two tricks of the paper:

   *Early retraction* (:mod:`.wipe`): each path stops extruding a few points
   before its end and wipe-retracts over them; the filament is pushed back
   at the start of the next path.  Every travel is retracted except a hop of
   at most :data:`SHORT_HOP_MM` that the planner found to stay over the
   mix's own area (``ExtrusionPath.hop_after``).

   *Switch-ahead* (:mod:`.switch_ahead`): the next section's mix is
   commanded a number of *extruded* points before the current section's
   last extrusion, so the transition is printed inside the area being
   finished.  A path or section may carry its own retraction or
   switch-ahead (the calibration ladders); ``ExtrusionPath.flow`` scales
   single segments (the walker's diagonals).

   Both place a point by interpolating ``ExtrusionPath.point_index`` along a
   merged segment, which the writer splits there.  Every path is followed
   vertex by vertex (a closed ring repeats its first vertex).
3. Park (raise Z, move to the back-left corner), cool (``M104 S0``,
   ``M140 S0``), put the mixing tools back (:mod:`.restore`: the firmware's defaults
   or ``machine.after_print_mix``), the end template, and a footer with the estimates.

Placement (:mod:`.placement`): centred on the bed or placed, mirrored or not;
what does not fit is a :class:`PlacementError`, never clipped.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import TextIO

import numpy as np

from ..config import Settings
from ..errors import NothingToPrint
from ..progress import Progress
from ..toolpath.model import SHORT_HOP_MM, ExtrusionPath, Layer, Section, Toolpath
from .counters import WriterCounters, job_stats
from .dialects import get_dialect, normalised_ratios
from .estimate import GcodeStats
from .format import XYZ_DIGITS, GcodeFormatter, format_number
from .header import footer_comments, header_comments
from .placement import (
    PRIME_KEEP_OUT_MM,
    PRIME_LENGTH_MM,
    PRIME_WIDTH_FACTOR,
    PRIME_X_MM,
    PRIME_Y_MM,
    place,
)
from .restore import plan_for_settings
from .switch_ahead import switch_place, switch_points
from .templates import (
    check_settings,
    check_temperatures,
    render_template,
    sanitize_comment,
    template_values,
)
from .wipe import PathEnd, extrusion_mm, insert_cuts, path_ends, wipe_moves

__all__ = [
    "PRIME_KEEP_OUT_MM",
    "SHORT_HOP_MM",
    "GcodeWriter",
    "check_settings",
    "render_template",
    "sanitize_comment",
    "write_gcode",
]

#: Feed rate of Z moves (layer changes, hops, park); most Z axes top out near 10 mm/s.
Z_SPEED_MM_S = 10.0
#: Height the nozzle rises to before the first travel and above the print to park.
SAFE_Z_MM = 5.0
PARK_LIFT_MM = 10.0


@dataclass(frozen=True)
class LayerFeed:
    """What every path of a section is printed with."""

    z_mm: float
    #: Filament per mm of line (the layer's height, the line width, the flow).
    e_per_mm: float
    speed_mm_s: float


class GcodeWriter:
    """Stateful writer of one job; use :func:`write_gcode`.

    It keeps the state a printer has (position through the formatter,
    retracted or not, the current mix) and measures every move as written
    (:attr:`counters`).  Its verbs (:meth:`travel`, :meth:`extrude`,
    :meth:`retract`, :meth:`unretract`, :meth:`change_mix`) are the only
    places that write moves or mix changes and count them.
    """

    def __init__(
        self,
        toolpath: Toolpath,
        settings: Settings,
        stream: TextIO,
        *,
        source_name: str | None = None,
    ) -> None:
        self.tp = toolpath
        self.s = settings
        self.fmt = GcodeFormatter(stream)
        self.source_name = sanitize_comment(source_name) if source_name else ""
        check_temperatures(settings)
        if not any(
            path for layer in toolpath.layers for sec in layer.sections for path in sec.paths
        ):
            raise NothingToPrint("the toolpath has no path to print")
        for layer in toolpath.layers:
            for sec in layer.sections:
                if not 0 <= sec.mix < len(toolpath.mixes):
                    raise ValueError(f"section mix {sec.mix} is not one of the toolpath's mixes")
        self.dialect = get_dialect(toolpath.mixes, settings)
        self.restore = plan_for_settings(settings, len(toolpath.mixes))
        self._ratios = [normalised_ratios(m.ratios) for m in toolpath.mixes]
        self.placement = place(toolpath, settings)
        # Painting to bed: bed X = off_x + sign_x · x, bed Y = off_y + y.
        self.off_x = self.placement.off_x
        self.sign_x = self.placement.sign_x
        self.off_y = self.placement.off_y

        p, r = settings.print, settings.retraction
        self.filament_area_mm2 = math.pi * (p.filament_diameter_mm / 2.0) ** 2
        self.retract_mm = r.length_mm
        self.retract_points = r.points
        self.retract_speed = r.speed_mm_s
        self.z_hop = r.z_hop_mm
        self.travel_speed = p.travel_speed_mm_s

        # printer state
        self.retracted = False
        self.pulled_mm = self.retract_mm  # what the current retraction pulled
        self.mix: int | None = None
        self.counters = WriterCounters(len(toolpath.mixes))

    # ------------------------------------------------------------------ verbs

    def _z_move(self, z: float) -> None:
        f = self.fmt
        f.move("G0", z=z, feed_mm_s=Z_SPEED_MM_S)
        if f.x is not None:
            self.counters.travel_box.add(f.x, f.y, f.z)  # type: ignore[arg-type]

    def retract(self, length_mm: float | None = None) -> None:
        """Pull the filament back in place (``retraction.length_mm`` unless given)."""
        length = self.retract_mm if length_mm is None else length_mm
        if self.retracted or length <= 0:
            return
        e = self.fmt.move("G1", e=-length, feed_mm_s=self.retract_speed)
        self.counters.fed(e or 0.0, self.mix)
        self._retracted(length)

    def _retracted(self, length_mm: float) -> None:
        self.retracted = True
        self.pulled_mm = length_mm
        self.counters.retractions += 1

    def unretract(self) -> None:
        """Push back exactly what the last retraction pulled (a path may pull its own length)."""
        if not self.retracted:
            return
        length = self.pulled_mm
        e = self.fmt.move("G1", e=length, feed_mm_s=self.retract_speed)
        self.counters.fed(e or 0.0, self.mix)
        self.retracted = False

    def travel(self, x: float, y: float, z: float) -> None:
        """Travel to ``(x, y)`` at layer height ``z``, retracting when it is long."""
        f, c = self.fmt, self.counters
        qx, qy = round(x, XYZ_DIGITS), round(y, XYZ_DIGITS)
        known = f.x is not None and f.y is not None
        dist = math.hypot(qx - f.x, qy - f.y) if known else 0.0  # type: ignore[operator]
        same_z = f.z is not None and round(z, XYZ_DIGITS) == f.z
        if known and dist == 0.0 and same_z:
            return
        if known and (dist > SHORT_HOP_MM or not same_z):
            self.retract()
        hop = self.retracted and self.z_hop > 0 and dist > 0.0
        if f.z is None:  # after homing: clear the bed before the first travel
            self._z_move(min(max(SAFE_Z_MM, z), self.s.machine.max_height_mm))
        elif f.z < z and not same_z:
            self._z_move(z + self.z_hop if hop else z)  # go up before moving across
        elif hop:
            self._z_move(f.z + self.z_hop)
        if not known or dist > 0.0:
            f.move("G0", x=qx, y=qy, feed_mm_s=self.travel_speed)
            if known:
                c.travel_mm += dist
                c.travels += 1
                if dist > SHORT_HOP_MM and not self.retracted:
                    c.long_unretracted += 1
            c.travel_box.add(qx, qy, f.z)  # type: ignore[arg-type]
        if f.z != round(z, XYZ_DIGITS):
            self._z_move(z)

    def change_mix(self, mix: int) -> None:
        """Command ``mix`` (the dialect's lines); what is fed from now on is counted on it."""
        self.fmt.lines_bulk(self.dialect.select(mix))
        self.mix = mix
        self.counters.selects += 1

    def extrude(
        self,
        qx: np.ndarray,
        qy: np.ndarray,
        e_mm: np.ndarray,
        feeds_mm_min: list[int],
        switch: tuple[int, int] | None = None,
    ) -> None:
        """``G1`` moves to the quantised vertices ``qx``/``qy`` with ``e_mm`` each.

        ``switch`` is ``(move, mix)``: the mix is changed before that move.
        """
        f = self.fmt
        cut = len(qx) if switch is None else min(switch[0], len(qx))
        f.g1_xy(qx[:cut], qy[:cut], e_mm[:cut], feeds_mm_min[:cut])
        if switch is not None:
            self.change_mix(switch[1])
            f.g1_xy(qx[cut:], qy[cut:], e_mm[cut:], feeds_mm_min[cut:])

    # ------------------------------------------------------------------ a path

    def _path(
        self,
        path: ExtrusionPath,
        feed: LayerFeed,
        end: PathEnd,
        switch: tuple[float, int] | None,
    ) -> None:
        """One path: travel, unretract, extrude, switch-ahead, wipe-retract.

        ``end`` is from :func:`~.wipe.path_ends`; ``switch`` is ``(point
        index, mix)`` of a switch-ahead in this path.  Vectorised per path
        (numpy for positions, lengths, E and times; Python only to join the
        words of each line), since a large painting has a few hundred
        thousand moves.
        """
        f, c = self.fmt, self.counters
        xs = self.off_x + self.sign_x * path.points[:, 0]
        ys = self.off_y + path.points[:, 1]
        idx = path.point_index.astype(float)
        steps = float(idx[-1])

        self.travel(float(xs[0]), float(ys[0]), feed.z_mm)
        self.unretract()

        t_switch = None if switch is None else min(max(switch[0], 0.0), steps)
        t_wipe = steps - end.wipe_points if end.retract and end.wipe_points > 0 else None
        flow = None if path.flow is None else np.asarray(path.flow, float)
        xs, ys, flow, p_switch, p_wipe = insert_cuts(idx, xs, ys, flow, t_switch, t_wipe)
        qx = f.quantise_xy(xs)
        qy = f.quantise_xy(ys)
        qx[0], qy[0] = f.x, f.y  # where the travel left us, to the digit
        d = np.hypot(np.diff(qx), np.diff(qy))
        n_seg = len(d)
        split = n_seg if p_wipe is None else p_wipe  # segments before it extrude

        # Extrusion: the formatter rounds and carries (rounding never accumulates).
        e_ext, ext_total = f.carry_e(extrusion_mm(d, split, flow, feed.e_per_mm))
        wipe_speed, e_wipe, wipe_total = wipe_moves(
            d[split:], end.retract_mm, feed.speed_mm_s, self.retract_speed
        )
        feeds = [int(round(feed.speed_mm_s * 60.0))] * split
        feeds += [int(round(wipe_speed * 60.0))] * (n_seg - split)

        mix_before = self.mix
        switch_move = None if p_switch is None or switch is None else (p_switch, switch[1])
        self.extrude(qx[1:], qy[1:], np.concatenate([e_ext, e_wipe]), feeds, switch_move)

        e_before = float(np.sum(e_ext[:p_switch])) if p_switch is not None else ext_total
        c.fed_across_switch(ext_total, e_before, mix_before, self.mix)  # type: ignore[arg-type]
        c.extrude_mm += float(d[:split].sum())
        if split:
            bx, by = qx[: split + 1], qy[: split + 1]
            for box in (c.print_box, c.painting_box):
                box.add(float(bx.min()), float(by.min()), f.z)  # type: ignore[arg-type]
                box.add(float(bx.max()), float(by.max()), f.z)  # type: ignore[arg-type]
        if wipe_total > 0.0:
            # the wipe's E went to the mix active during it (after any switch before it)
            c.fed(-end.retract_mm if len(e_wipe) else 0.0, self.mix)
            c.wipe_mm += wipe_total
            self._retracted(end.retract_mm)
        elif end.retract:
            self.retract(end.retract_mm)

    # ------------------------------------------------------------------ job parts

    def _header(self) -> None:
        lines = header_comments(
            self.s, self.tp, self.source_name, self.restore, self.dialect, self._ratios
        )
        for line in lines:
            self.fmt.comment(line)

    def _start(self, start_lines: list[str]) -> None:
        f, p = self.fmt, self.s.print
        nozzle, bed = format_number(p.nozzle_temp_c, 1), format_number(p.bed_temp_c, 1)
        f.line(f"M140 S{bed} ; bed temperature")
        f.line(f"M104 S{nozzle} ; nozzle temperature")
        for line in start_lines:
            f.line(line)
        f.forget_position()
        if p.bed_temp_c > 0:
            f.line(f"M190 S{bed} ; wait for the bed")
        if p.nozzle_temp_c > 0:
            f.line(f"M109 S{nozzle} ; wait for the nozzle")
        f.line("G21 ; millimetres")
        f.line("G90 ; absolute positioning")
        f.line("M83 ; relative extrusion")
        for line in self.dialect.preamble():
            f.line(line)

    def _prime(self, z: float) -> None:
        f, p, m = self.fmt, self.s.print, self.s.machine
        length = min(PRIME_LENGTH_MM, m.bed_width_mm - 2 * PRIME_X_MM)
        f.comment("TYPE:PRIME")
        self.travel(PRIME_X_MM, PRIME_Y_MM, z)
        self.unretract()
        e_per_mm = PRIME_WIDTH_FACTOR * p.line_width_mm * z * p.flow / self.filament_area_mm2
        x0, y0 = f.x, f.y
        e = f.move(
            "G1",
            x=PRIME_X_MM + length,
            e=length * e_per_mm,
            feed_mm_s=p.first_layer_speed_mm_s,
            carry=True,
        )
        self.counters.fed(e or 0.0, self.mix)
        self.counters.prime_e += e or 0.0
        self.counters.print_box.add(x0, y0, z)  # type: ignore[arg-type]
        self.counters.print_box.add(f.x, f.y, z)  # type: ignore[arg-type]
        self.retract()

    def _end(self, end_lines: list[str]) -> None:
        f, m = self.fmt, self.s.machine
        f.comment("park and cool")
        self.retract()
        if f.z is not None:
            self._z_move(min(f.z + PARK_LIFT_MM, m.max_height_mm))
        old_x, old_y = f.x, f.y
        f.move("G0", x=0.0, y=m.bed_depth_mm, feed_mm_s=self.travel_speed)
        if old_x is not None:
            d = math.hypot(f.x - old_x, f.y - old_y)  # type: ignore[operator]
            self.counters.travel_mm += d
        self.counters.travel_box.add(f.x, f.y, f.z if f.z is not None else 0.0)  # type: ignore[arg-type]
        f.line("M104 S0 ; nozzle off")
        f.line("M140 S0 ; bed off")
        # The next print, from any slicer, must not extrude this job's last mix.
        f.comment("restore the mixing tools")
        for line in self.restore.lines():
            f.line(line)
        for line in end_lines:
            f.line(line)

    # ------------------------------------------------------------------ the job

    def run(self, progress: Progress = Progress()) -> GcodeStats:
        """Write the whole job; returns its statistics."""
        tp, p = self.tp, self.s.print
        values = template_values(self.s, len(tp.layers), self.source_name)
        m = self.s.machine
        start_lines = render_template(m.start_gcode, values, "machine.start_gcode", m.max_temp_c)
        end_lines = render_template(m.end_gcode, values, "machine.end_gcode", m.max_temp_c)
        progress.check()

        flat = [(li, si) for li, layer in enumerate(tp.layers) for si in range(len(layer.sections))]
        flat = [(li, si) for li, si in flat if tp.layers[li].sections[si].paths]
        total_points = sum(
            path.n_points for layer in tp.layers for sec in layer.sections for path in sec.paths
        )
        done_points = 0
        next_report = 0

        self._header()
        self._start(start_lines)
        first_layer = tp.layers[flat[0][0]]
        self.change_mix(tp.layers[flat[0][0]].sections[flat[0][1]].mix)
        if p.prime_line:
            self._prime(first_layer.z_mm)

        for pos, (li, si) in enumerate(flat):
            layer = tp.layers[li]
            if pos == 0 or flat[pos - 1][0] != li:
                self.fmt.comment(f"LAYER:{layer.index}")
            nxt = flat[pos + 1] if pos + 1 < len(flat) else None
            next_section = tp.layers[nxt[0]].sections[nxt[1]] if nxt else None
            for path in self._section(layer, layer.sections[si], next_section):
                done_points += path.n_points
                if done_points >= next_report:
                    progress.report(done_points / total_points)
                    next_report = done_points + max(1, total_points // 100)

        self._end(end_lines)
        stats = job_stats(self.counters, self.fmt, self.s, self._ratios, self.mix, len(tp.layers))
        for line in footer_comments(stats):
            self.fmt.comment(line)
        progress.report(1.0)
        return replace(stats, lines=self.fmt.lines, bytes=self.fmt.bytes)

    def _section(
        self, layer: Layer, section: Section, next_section: Section | None
    ) -> Iterator[ExtrusionPath]:
        """Write one section's paths (yielding each once written), with its switch-ahead."""
        p, tp = self.s.print, self.tp
        self.fmt.comment(f"MIX:{sanitize_comment(tp.mixes[section.mix].name, 60)}")
        self.fmt.comment("TYPE:FILL")
        if self.mix != section.mix:
            self.change_mix(section.mix)
        first = layer.index == 0
        feed = LayerFeed(
            z_mm=layer.z_mm,
            e_per_mm=p.line_width_mm * layer.height_mm * p.flow / self.filament_area_mm2,
            speed_mm_s=p.first_layer_speed_mm_s if first else p.print_speed_mm_s,
        )
        paths = section.paths
        ends = path_ends(paths, [*paths[1:], None], self.retract_mm, self.retract_points)
        switch_path, switch = -1, None
        if next_section is not None and next_section.mix != section.mix:
            n_ahead = section.switch_points
            if n_ahead is None:
                n_ahead = switch_points(self.s.switch_ahead, tp, next_section.mix, layer.height_mm)
            switch_path, switch_at, in_full = switch_place(paths, ends, n_ahead)
            switch = (switch_at, next_section.mix)
            if not in_full:
                self.counters.switches_short += 1
        for pi, path in enumerate(paths):
            self._path(path, feed, ends[pi], switch if pi == switch_path else None)
            yield path


def write_gcode(
    toolpath: Toolpath,
    settings: Settings,
    stream: TextIO,
    *,
    source_name: str | None = None,
    progress: Progress = Progress(),
) -> GcodeStats:
    """Write the G-code of a toolpath to a text stream.

    Parameters
    ----------
    toolpath
        Layers, sections and paths in painting coordinates (mm).
    settings
        Print, retraction, switch-ahead, placement and machine settings.
    stream
        Text stream; the writer only calls ``write``.  Use
        :func:`~octoprint_impression.core.fileio.atomic_output` for a file.
    source_name
        Shown in a header comment (control characters removed) and as
        ``{name}`` in the templates.
    progress
        Reports 0..1 per path written; cancel raises :class:`Cancelled`.

    Returns
    -------
    GcodeStats
        Lines, bytes, estimated time, filament per inlet, switches,
        retractions, travel, bounding boxes (see :class:`GcodeStats`).

    Raises
    ------
    ConfigError
        A temperature above ``machine.max_temp_c``, an unknown template
        placeholder, more mixes than Marlin's virtual tools, an all-zero mix.
    PlacementError
        The painting (with the prime line's strip) does not fit the bed, or
        Z would exceed ``machine.max_height_mm``.
    NothingToPrint
        The toolpath has no path.
    """
    writer = GcodeWriter(toolpath, settings, stream, source_name=source_name)
    return writer.run(progress)
