"""The G-code writer on small hand-made toolpaths.

Golden files (``tests/core/golden/*.gcode``) pin the whole output of one job
per dialect, line by line; they were read and checked by hand.  To rewrite
them after a deliberate change: ``IMPRESSION_REGEN_GOLDEN=1 pytest
tests/core/test_gcode_writer.py`` and review the diff.  The other tests
check the paper's rules on exact, hand-computed coordinates through a small
G-code reader (:func:`harness.gcode.read_gcode`).
"""

from __future__ import annotations

import difflib
import io
import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness.gcode import Job, Move, read_gcode
from harness.toolpaths import CM, C, Y, polyline, sample_toolpath, straight, toolpath
from octoprint_impression.core.config import Settings, settings_from_dict
from octoprint_impression.core.errors import Cancelled, ConfigError, PlacementError
from octoprint_impression.core.gcode.writer import SHORT_HOP_MM, check_settings, write_gcode
from octoprint_impression.core.progress import Progress
from octoprint_impression.core.toolpath.model import (
    MAX_WIPE_SHARE,
    ExtrusionPath,
    Section,
    Toolpath,
)

GOLDEN = Path(__file__).parent / "golden"
PITCH = 0.2
E_PER_MM_03 = 0.4 * 0.3 / (math.pi * 0.875**2)  # first layer, 0.4 mm line, 1.75 mm filament


def write(tp: Toolpath, settings: Settings | None = None, **kw) -> tuple[str, object]:
    buf = io.StringIO()
    stats = write_gcode(tp, settings or _settings(), buf, **kw)
    return buf.getvalue(), stats


def _settings(**groups) -> Settings:
    """Settings with these groups; the dialect is marlin-vtools unless given.

    The rules below are read off one ``T<n>`` line per mix switch.
    """
    machine = {"dialect": "marlin-vtools", **groups.pop("machine", {})}
    return settings_from_dict({"machine": machine, **groups})


# --------------------------------------------------------------------------- golden files

GOLDEN_CASES = {
    "marlin-inplace": {"machine": {"dialect": "marlin-inplace"}},
    "marlin-vtools": {},
    "marlin-direct": {"machine": {"dialect": "marlin-direct"}},
    "reprapfirmware": {"machine": {"dialect": "reprapfirmware"}},
    "kalico": {"machine": {"dialect": "kalico"}},
    # Everything else that changes the output: hop, mirror, own position,
    # transition volume, no prime line, templates with placeholders.
    "variant": {
        "retraction": {"z_hop_mm": 0.4},
        "placement": {"mirror": True, "center_x_mm": 50, "center_y_mm": 60},
        "switch_ahead": {"transition_volume_mm3": 0.5},
        "print": {"prime_line": False, "nozzle_temp_c": 205, "bed_temp_c": 0},
        "machine": {
            "start_gcode": "G28\nM117 {name} {layers} layers {bed_width_mm}x{bed_depth_mm}",
            "end_gcode": "M117 done at {nozzle_temp_c}/{bed_temp_c}\nM84",
        },
    },
}


@pytest.mark.parametrize("case", sorted(GOLDEN_CASES))
def test_golden_gcode(case):
    text, _ = write(sample_toolpath(), _settings(**GOLDEN_CASES[case]), source_name="squares.png")
    path = GOLDEN / f"{case}.gcode"
    if os.environ.get("IMPRESSION_REGEN_GOLDEN"):
        GOLDEN.mkdir(exist_ok=True)
        path.write_text(text, encoding="utf-8")
    expected = path.read_text(encoding="utf-8")
    if text != expected:
        diff = "\n".join(
            difflib.unified_diff(
                expected.splitlines(), text.splitlines(), "golden", "written", lineterm=""
            )
        )
        pytest.fail(f"G-code differs from {path.name}:\n{diff}")


# --------------------------------------------------------------------------- early retraction

# The sample painting is 10 x 6 mm centred on the 200 x 200 bed: offset (95, 97).
OX, OY = 95.0, 97.0


def _moves_between(job: Job, x0: float, x1: float, y: float) -> list[Move]:
    return [
        m
        for m in job.moves
        if m.command == "G1"
        and abs(m.end[1] - y) < 1e-9
        and min(x0, x1) - 1e-9 <= m.end[0] <= max(x0, x1) + 1e-9
    ]


def test_early_retraction_wipes_over_the_last_15_points_of_a_path():
    # 104 steps: 40 along y = 1, 24 up x = 9, 40 back along y = 5.8.
    path = polyline((1, 1), (9, 1), (9, 5.8), (1, 5.8))
    tp = toolpath((Section(0, (path,)), Section(1, (straight(1, 5, 9, 5),))))
    job = read_gcode(write(tp)[0])
    second_section = job.lines.index(";MIX:C+M")
    first = [m for m in job.moves if m.end[1] > 10 and m.line_no < second_section]
    extruding = [m for m in first if m.e > 0 and m.xy_length > 0]
    wiping = [m for m in first if m.e < 0 and m.xy_length > 0]
    # extrusion stops 15 points (3 mm) before the end ...
    assert extruding[-1].end[:2] == pytest.approx((OX + 4, OY + 5.8))
    assert sum(m.xy_length for m in extruding) == pytest.approx(89 * PITCH)
    # The material of all 104 points goes out before the wipe: the melt still
    # under pressure lays the wiped points down (the paper's premise).
    assert sum(m.e for m in extruding) == pytest.approx(104 * PITCH * E_PER_MM_03, abs=1e-5)
    # ... and the nozzle goes on to the end retracting exactly 4 mm on the way,
    assert wiping[-1].end[:2] == pytest.approx((OX + 1, OY + 5.8))
    assert sum(m.xy_length for m in wiping) == pytest.approx(15 * PITCH)
    assert sum(m.e for m in wiping) == pytest.approx(-4.0, abs=1e-9)
    # no faster than the retraction speed (35 mm/s of filament).
    for m in wiping:
        e_speed = abs(m.e) / (m.xy_length / (m.feed_mm_min / 60))
        assert e_speed <= 35.0 + 1e-6
    # The travel to the next path is retracted, then the filament goes back before extruding.
    travel = next(m for m in job.travels if m.line_no > wiping[-1].line_no)
    assert travel.retracted_before
    after = [m for m in job.moves if m.line_no > travel.line_no]
    assert after[0].xy_length == 0 and after[0].e == pytest.approx(4.0)


def test_a_retraction_point_inside_a_merged_segment_splits_it():
    # L path: 20 steps up, then 40 steps left along one merged segment; 60 steps,
    # so it wipes 15 % of itself (9 points): index 51, 31 steps into the second segment.
    tp = toolpath((Section(0, (polyline((9, 1.4), (9, 5.4), (1, 5.4)),)),), mixes=(C,), layers=1)
    job = read_gcode(write(tp)[0])
    extruding = [m for m in job.extrusions if m.end[2] == 0.3 and m.end[1] > OY + 1]
    wiping = [m for m in job.moves if m.e < 0 and m.xy_length > 0]
    assert extruding[-1].end[:2] == pytest.approx((OX + 9 - 31 * PITCH, OY + 5.4))
    assert wiping[0].start[:2] == pytest.approx((OX + 9 - 31 * PITCH, OY + 5.4))
    assert wiping[-1].end[:2] == pytest.approx((OX + 1, OY + 5.4))
    assert sum(m.xy_length for m in wiping) == pytest.approx(9 * PITCH)


@pytest.mark.parametrize("steps", [10, 40, 99])
def test_a_short_path_wipes_over_at_most_its_set_share(steps):
    # The paper's premise: the melt keeps flowing while the filament is pulled
    # back; the wipe may cover at most MAX_WIPE_SHARE (15 %) of a path, so the
    # rest is extruded on purpose, however short the path is.
    tp = toolpath((Section(0, (_steps_path(steps),)),), mixes=(C,), layers=1)
    job = read_gcode(write(tp)[0])
    path_moves = [m for m in job.moves if m.end[1] > 10 and m.xy_length > 0 and m.command == "G1"]
    extruding = [m for m in path_moves if m.e > 0]
    wiping = [m for m in path_moves if m.e < 0]
    share = MAX_WIPE_SHARE
    assert sum(m.xy_length for m in extruding) == pytest.approx((1 - share) * steps * PITCH)
    assert sum(m.xy_length for m in wiping) == pytest.approx(share * steps * PITCH)
    # The whole retraction is still pulled (the wipe is slower, not shorter in E).
    assert sum(m.e for m in wiping) == pytest.approx(-4.0)
    for m in wiping:
        assert abs(m.e) / (m.xy_length / (m.feed_mm_min / 60)) <= 35.0 + 1e-6


def _steps_path(steps: int) -> ExtrusionPath:
    """A path of ``steps`` cell steps inside the 10 x 6 mm painting (a zig-zag of 40-step rows)."""
    pts, y, x, left = [(1.0, 1.0)], 1.0, 1.0, steps
    going = 1
    while left > 0:
        run = min(left, 40)
        x += going * run * PITCH
        pts.append((round(x, 6), y))
        left -= run
        if left > 0:
            y += 2 * PITCH
            left -= 2
            pts.append((round(x, 6), round(y, 6)))
            going = -going
    return polyline(*pts)


def test_every_travel_retracts_except_a_short_hop_over_the_own_area():
    # Without the planner's word that the hop stays on its own mix, even a
    # 0.4 mm hop is retracted (the paper: "each no extrusion movement").
    plain = toolpath((Section(0, (straight(1, 1, 9, 1), straight(9, 1.4, 1, 1.4))),), (C,), 1)
    job = read_gcode(write(plain)[0])
    assert job.travels and all(m.retracted_before for m in job.travels[1:])
    # With it, the hop is travelled unretracted and the path extruded to its end ...
    text, stats = write(sample_toolpath())
    job = read_gcode(text)
    hop = [m for m in job.travels if m.xy_length <= 2.0 and not m.retracted_before]
    assert len(hop) == 2, "the 0.4 mm hop between the first two paths, on both layers"
    before_hop = max((m for m in job.moves if m.line_no < hop[0].line_no), key=lambda m: m.line_no)
    assert before_hop.e > 0 and before_hop.end[0] == pytest.approx(OX + 9)
    assert all(m.retracted_before for m in job.travels if m not in hop[:2])
    assert stats.travels_over_2mm_without_retraction == 0
    # ... but never one longer than SHORT_HOP_MM, whatever the planner said.
    far = replace(straight(1, 1, 9, 1), hop_after=True)
    job = read_gcode(write(toolpath((Section(0, (far, straight(9, 4, 1, 4))),), (C,), 1))[0])
    assert all(m.retracted_before for m in job.travels[1:])


def test_without_retraction_long_travels_are_counted():
    _, stats = write(sample_toolpath(), _settings(retraction={"length_mm": 0}))
    assert stats.retractions == 0
    assert stats.travels_over_2mm_without_retraction > 0


# --------------------------------------------------------------------------- switch-ahead


def _switch_position(job: Job, command: str) -> tuple[float, float]:
    n = next(n for n, c in job.mix_commands() if c == command and n > job.moves[0].line_no)
    before = max((m for m in job.moves if m.line_no < n), key=lambda m: m.line_no)
    return before.end[:2]


def test_switch_to_a_blend_is_issued_35_extruded_points_ahead_across_paths():
    # Section C: two 40-step paths, each wiping its last 6 points (15 %), so
    # each extrudes 34.  The next mix C+M blends two inlets: 35 extruded points
    # ahead = 34 of the last path + 1 of the one before (its index 33).
    paths = (straight(1, 1, 9, 1), straight(1, 4, 9, 4))
    tp = toolpath((Section(0, paths), Section(1, (straight(1, 5, 9, 5),))), layers=1)
    text, stats = write(tp)
    job = read_gcode(text)
    assert _switch_position(job, "T1") == pytest.approx((OX + 1 + 33 * PITCH, OY + 1))
    assert stats.switches_short == 0


def test_switch_to_a_single_filament_is_issued_15_extruded_points_ahead():
    paths = (straight(1, 1, 9, 1), straight(1, 4, 9, 4))
    tp = toolpath((Section(1, paths), Section(0, (straight(1, 5, 9, 5),))), layers=1)
    job = read_gcode(write(tp)[0])
    # The last path extrudes its first 34 points: 15 before that is index 19.
    assert _switch_position(job, "T0") == pytest.approx((OX + 1 + 19 * PITCH, OY + 4))


def test_a_transition_volume_sets_the_points_ahead():
    # 0.5 mm3 / (0.4 x 0.3 x 0.2 mm3 per point) = 20.8 -> 21 extruded points
    # before the last extrusion of a 40-step path (index 34): index 13.
    settings = _settings(switch_ahead={"transition_volume_mm3": 0.5})
    tp = toolpath(
        (Section(0, (straight(1, 1, 9, 1),)), Section(1, (straight(1, 5, 9, 5),))), layers=1
    )
    job = read_gcode(write(tp, settings)[0])
    assert _switch_position(job, "T1") == pytest.approx((OX + 1 + 13 * PITCH, OY + 1))


def _extruded_after_switches(job: Job) -> list[float]:
    """For every mix switch: extruded length from the command to its section's end."""
    marks = [n for n, line in enumerate(job.lines) if line.startswith(";MIX:")]
    out = []
    for n, _cmd in job.mix_commands()[1:]:
        end = next((k for k in marks if k > n), len(job.lines))
        out.append(sum(m.xy_length for m in job.extrusions if n < m.line_no < end))
    return out


@pytest.mark.parametrize(
    ("single", "mixed"), [(15, 35), (0, 0), (5, 40)], ids=["paper", "zero", "other"]
)
def test_every_switch_extrudes_its_points_before_the_mix_ends(single, mixed):
    # Paths of several lengths (wiping 15 % of themselves or a full 15 points)
    # and a short hop: the extruded length between each mix command and the
    # end of the current mix's extrusion is exactly the points asked for.
    c = (
        replace(polyline((1, 1), (9, 1), (9, 2)), hop_after=True),
        polyline((9, 2.4), (1, 2.4), (1, 3.4)),
        straight(1, 4.2, 4, 4.2),
    )
    cm = (polyline((1, 5), (9, 5), (9, 5.8)), straight(6, 4.2, 9, 4.2))
    y = (straight(5, 3.2, 9, 3.2), polyline((2, 0.4), (9, 0.4), (9, 0.8)))
    tp = toolpath((Section(0, c), Section(1, cm), Section(2, y)), mixes=(C, CM, Y), layers=3)
    s = _settings(switch_ahead={"points_single": single, "points_mixed": mixed})
    text, stats = write(tp, s)
    job = read_gcode(text)
    # Layer order C, CM, Y / Y, CM, C / C, CM, Y: switches to CM, Y, CM, C, CM, Y.
    wanted = [mixed, single, mixed, single, mixed, single]
    got = _extruded_after_switches(job)
    assert len(got) == len(wanted) == stats.switches
    for length, points in zip(got, wanted):
        assert length == pytest.approx(points * PITCH, abs=1e-6)
    assert stats.switches_short == 0


def test_a_section_shorter_than_the_switch_ahead_is_reported():
    # 20 steps extruding 17 points cannot hold 35 points ahead: the command
    # comes at the section's start, and the stats say so.
    tp = toolpath(
        (Section(0, (straight(1, 1, 5, 1),)), Section(1, (straight(1, 5, 9, 5),))), layers=1
    )
    text, stats = write(tp)
    job = read_gcode(text)
    assert _extruded_after_switches(job) == [pytest.approx(17 * PITCH)]
    assert stats.switches_short == 1


def test_a_section_may_state_its_own_switch_ahead():
    paths = (straight(1, 1, 9, 1),)
    sec = Section(0, paths, switch_points=4)
    tp = toolpath((sec, Section(1, (straight(1, 5, 9, 5),))), layers=1)
    job = read_gcode(write(tp)[0])
    assert _extruded_after_switches(job) == [pytest.approx(4 * PITCH)]


def test_a_path_may_state_its_own_retraction():
    own = replace(straight(1, 1, 9, 1), retract_points=4, retract_mm=2.5)
    tp = toolpath((Section(0, (own, straight(1, 4, 9, 4))),), mixes=(C,), layers=1)
    job = read_gcode(write(tp)[0], retract_mm=2.5)
    wiping = [m for m in job.moves if m.e < 0 and m.xy_length > 0]
    first = [m for m in wiping if m.end[1] == pytest.approx(OY + 1)]
    assert sum(m.xy_length for m in first) == pytest.approx(4 * PITCH)
    assert sum(m.e for m in first) == pytest.approx(-2.5)
    # The push-back returns what this path pulled, not the settings' 4 mm.
    push = next(m for m in job.moves if m.line_no > first[-1].line_no and m.e > 0)
    assert push.xy_length == 0 and push.e == pytest.approx(2.5)
    second = [m for m in wiping if m.end[1] == pytest.approx(OY + 4)]
    assert sum(m.e for m in second) == pytest.approx(-4.0)


def test_each_switch_falls_in_the_section_before_the_mix_it_selects():
    text, stats = write(sample_toolpath())
    job = read_gcode(text)
    marks = [(n, line[5:]) for n, line in enumerate(job.lines) if line.startswith(";MIX:")]
    tool_of = {"C": "T0", "C+M": "T1"}
    commands = job.mix_commands()
    # The first mix is commanded before anything is printed (and before the prime line).
    assert commands[0][1] == tool_of[marks[0][1]] and commands[0][0] < marks[0][0]
    assert commands[0][0] < job.lines.index(";TYPE:PRIME")
    # Every later one inside the section before its own, and only where the mix changes.
    changes = [(k, name) for k, (_, name) in enumerate(marks) if k and name != marks[k - 1][1]]
    assert [c for _, c in commands[1:]] == [tool_of[name] for _, name in changes]
    for (n, _), (k, _) in zip(commands[1:], changes):
        assert marks[k - 1][0] < n < marks[k][0]
    assert stats.switches == len(changes) == 2


# --------------------------------------------------------------------------- start, end, placement


def test_start_heats_homes_and_end_parks_and_cools():
    job = read_gcode(write(sample_toolpath())[0])
    cmds = [c for _, c in job.commands]
    assert cmds.index("M140 S60") < cmds.index("M104 S220") < cmds.index("G28")
    assert cmds.index("G28") < cmds.index("M190 S60") < cmds.index("M109 S220")
    assert cmds.index("M109 S220") < cmds.index("M83") < cmds.index("T0")
    # Then Marlin's boot state for the two tools the job redefined (Mixer::reset_vtools:
    # tool t is pure filament t + 1), T0 selected, and the end template.
    restore = ["M163 S0 P1", "M163 S1 P0", "M163 S2 P0", "M164 S0"]
    restore += ["M163 S0 P0", "M163 S1 P1", "M163 S2 P0", "M164 S1", "T0"]
    assert cmds[-13:] == ["M104 S0", "M140 S0", *restore, "M107", "M84"]
    assert [c for _, c in job.after_last_move] == ["M164 S0 1:0:0", "T0"]
    last = job.moves[-1]
    assert last.end[:2] == (0.0, 200.0) and last.end[2] >= 0.5 + 10 - 1e-9
    assert job.moves[-2].end[2] > job.moves[-3].end[2]  # raised before moving across


def test_prime_line_is_waste_along_the_front_edge():
    text, stats = write(sample_toolpath())
    job = read_gcode(text)
    prime_at = job.lines.index(";TYPE:PRIME")
    prime = next(m for m in job.extrusions if m.line_no > prime_at)
    assert prime.end[1] == prime.start[1] == 3.0 and prime.xy_length == pytest.approx(80.0)
    assert stats.waste_mm3 == pytest.approx(prime.e * math.pi * 0.875**2, rel=1e-6)
    _, no_prime = write(sample_toolpath(), _settings(print={"prime_line": False}))
    assert no_prime.waste_mm3 == 0.0


def test_first_layer_has_its_own_speed_and_extrusion_per_mm():
    settings = _settings(print={"flow": 1.1})
    tp = sample_toolpath()
    job = read_gcode(write(tp, settings)[0])
    area = math.pi * 0.875**2
    for z, speed, height in ((0.3, 20, 0.3), (0.5, 40, 0.2)):
        ext = [m for m in job.extrusions if m.end[2] == pytest.approx(z) and m.end[1] > 10]
        assert all(m.feed_mm_min == speed * 60 for m in ext)
        # A path extruded to its end (before the hop) at one line of material per mm ...
        hop_path = [m for m in ext if m.end[1] == pytest.approx(OY + 1)]
        for m in hop_path:
            assert m.e / m.xy_length == pytest.approx(0.4 * height * 1.1 / area, rel=2e-3)
        # ... and each layer puts down exactly its paths' volume (wiped parts included).
        length = sum(p.length_mm for s in tp.layers[0].sections for p in s.paths)
        assert sum(m.e for m in ext) * area == pytest.approx(length * 0.4 * height * 1.1, rel=1e-3)


def test_mirror_and_position_move_the_painting():
    tp = toolpath((Section(0, (straight(1, 1, 9, 1),)),), mixes=(C,), layers=1)
    s = _settings(placement={"mirror": True, "center_x_mm": 30, "center_y_mm": 40})
    job = read_gcode(write(tp, s)[0])
    ext = [m for m in job.extrusions if m.end[1] > 10]
    # Painting x=1 maps to 30 + 5 - 1 = 34 when mirrored; y=1 to 40 - 3 + 1 = 38.
    assert ext[0].start[:2] == pytest.approx((34.0, 38.0))
    assert ext[-1].end[0] < ext[0].start[0]


@pytest.mark.parametrize(
    "groups",
    [
        {"placement": {"center_x_mm": 196}},  # off the right edge
        {"placement": {"center_y_mm": 4}},  # on the prime line's strip
        {"machine": {"bed_width_mm": 10, "bed_depth_mm": 100}},
        {"machine": {"max_height_mm": 1.0}},  # the sixth layer is at 1.3 mm
    ],
)
def test_a_painting_that_does_not_fit_is_refused_not_clipped(groups):
    tp = toolpath(sample_toolpath().layers[0].sections, layers=6)
    with pytest.raises(PlacementError):
        write(tp, _settings(**groups))


def test_the_prime_strip_is_free_without_a_prime_line():
    _, stats = write(
        sample_toolpath(), _settings(placement={"center_y_mm": 4}, print={"prime_line": False})
    )
    assert stats.printing_area["minY"] == pytest.approx(4 - 3 + 1)


def test_temperatures_above_the_machine_limit_are_refused():
    s = Settings()
    too_hot = replace(s, print=replace(s.print, nozzle_temp_c=280.0))
    with pytest.raises(ConfigError, match="max_temp_c"):
        write(sample_toolpath(), too_hot)


@pytest.mark.parametrize(
    "field, template",
    [
        ("start_gcode", "G28\nM104 S999\nM140 S60"),
        ("start_gcode", "M190 R300 ; the bed"),
        ("end_gcode", "G10 P0 S290 R150"),  # RepRapFirmware's tool temperatures
        ("start_gcode", "M104S999"),
        ("start_gcode", "M104 T0S999"),
        ("start_gcode", "G10 P0 S200:999"),  # one temperature per tool
    ],
)
def test_a_template_hotter_than_the_machine_limit_is_refused(field, template):
    with pytest.raises(ConfigError, match="max_temp_c") as info:
        write(sample_toolpath(), _settings(machine={field: template}))
    assert info.value.field == f"machine.{field}"
    # Marlin's G10 is a retraction, G10 L2 sets a work offset (R: a rotation).
    fine = "M104 S{nozzle_temp_c}\nG10 S1\nM104 T1 S0\nG10 L2 P1 X0 Y0 R300\nM109 R200"
    check_settings(_settings(machine={field: fine}))


@pytest.mark.parametrize(
    ("template", "match"),
    [("G28\nM117 {nozle_temp_c}", r"\{nozle_temp_c\}"), ("M117 {", "malformed")],
)
def test_template_errors_name_the_problem(template, match):
    with pytest.raises(ConfigError, match=match) as info:
        write(sample_toolpath(), _settings(machine={"start_gcode": template}))
    assert info.value.field == "machine.start_gcode"


def test_the_source_name_cannot_inject_gcode():
    text, _ = write(sample_toolpath(), source_name="evil\nG28 X0\r\nM104 S300\x00.png")
    assert not any(line.startswith(("G28 X0", "M104 S300")) for line in text.splitlines())
    assert ";source: evil G28 X0 M104 S300 .png" in text.splitlines()


# --------------------------------------------------------------------------- stats, cancel


def test_stats_count_what_was_written():
    text, stats = write(sample_toolpath())
    job = read_gcode(text)
    assert stats.lines == len(job.lines)
    assert stats.bytes == len(text.encode("utf-8"))
    assert stats.retractions == sum(1 for m in job.moves if m.e < 0 and m.xy_length == 0) + len(
        {
            # wipe-retractions: one per run of consecutive negative-E moves along a path
            m.line_no
            for i, m in enumerate(job.moves)
            if m.e < 0 and m.xy_length > 0 and not (job.moves[i - 1].e < 0)
        }
    )
    fed = sum(m.e for m in job.moves)
    assert stats.filament_length_mm == pytest.approx(fed + 4.0, abs=1e-4)  # ends retracted
    assert sum(u.length_mm for u in stats.inlets) == pytest.approx(stats.filament_length_mm)
    assert stats.inlets[2].length_mm == 0.0  # no mix uses yellow
    area = stats.printing_area
    ext = job.extrusions
    assert area["maxX"] == max(max(m.start[0], m.end[0]) for m in ext)
    assert area["minY"] == min(min(m.start[1], m.end[1]) for m in ext)


def test_cancel_stops_the_writer():
    calls = []
    progress = Progress(calls.append, lambda: len(calls) >= 2)
    with pytest.raises(Cancelled):
        write(sample_toolpath(), progress=progress)


# --------------------------------------------------------------------------- random toolpaths

_STEPS = [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (1, -1), (-1, -1)]


@st.composite
def random_paths(draw):
    """Random walks of cell steps on a 10 x 6 mm painting, merged where collinear."""
    paths = []
    for _ in range(draw(st.integers(1, 4))):
        col, row = draw(st.integers(0, 49)), draw(st.integers(0, 29))
        pts, idx = [(col, row)], [0]
        last_dir = None
        for _ in range(draw(st.integers(1, 60))):
            dx, dy = draw(st.sampled_from(_STEPS))
            col2, row2 = min(max(col + dx, 0), 49), min(max(row + dy, 0), 29)
            if (col2, row2) == (col, row):
                continue
            col, row = col2, row2
            if (dx, dy) == last_dir:
                pts[-1], idx[-1] = (col, row), idx[-1] + 1  # merged step
            else:
                pts.append((col, row))
                idx.append(idx[-1] + 1)
            last_dir = (dx, dy)
        if len(pts) >= 2:
            xy = (np.array(pts, float) + 0.5) * PITCH
            paths.append(ExtrusionPath(xy, np.array(idx)))
    return tuple(paths) or (straight(1, 1, 2, 1),)


@settings(max_examples=40, deadline=None)
@given(
    a=random_paths(),
    b=random_paths(),
    retract_points=st.integers(0, 20),
    single=st.integers(0, 40),
    mixed=st.integers(0, 40),
    hop=st.sampled_from([0.0, 0.4]),
)
def test_random_toolpaths_keep_the_rules(a, b, retract_points, single, mixed, hop):
    tp = toolpath((Section(0, a), Section(1, b)), mixes=(C, CM), layers=2)
    s = _settings(
        retraction={"points": retract_points, "z_hop_mm": hop},
        switch_ahead={"points_single": single, "points_mixed": mixed},
    )
    text, stats = write(tp, s)
    job = read_gcode(text)
    # Extrusion only on the painting (or the prime line) and never while retracted.
    for m in job.extrusions:
        assert not m.retracted_before
        if m.end[1] > 10:
            for x, y, _z in (m.start, m.end):
                assert OX - 1e-3 <= x <= OX + 10 + 1e-3 and OY - 1e-3 <= y <= OY + 6 + 1e-3
    for m in job.travels:
        assert m.xy_length <= SHORT_HOP_MM or m.retracted_before
    assert stats.travels_over_2mm_without_retraction == 0
    # Every retraction is undone before the next extrusion, and filament adds up.
    fed = sum(m.e for m in job.moves)
    assert fed == pytest.approx(stats.filament_length_mm - 4.0, abs=1e-4)
    extruded = sum(m.xy_length for m in job.extrusions if m.end[1] > 10)
    assert extruded == pytest.approx(stats.extrude_length_mm, abs=1e-6)
    # The mix changes exactly where the sections change, in the section before.
    assert [c for _, c in job.mix_commands()] == ["T0", "T1", "T0"]
    assert stats.lines == len(job.lines)
