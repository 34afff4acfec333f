"""Calibration prints: the same rules as a painting, and the setting each row tests.

Every job is written to G-code and read back by the test reader of the
writer's tests (:func:`harness.gcode.read_gcode`) and by OctoPrint's own
``gcodeInterpreter``: extrusions inside the bed and the card, a retraction
before every travel over 2 mm, one mix per square and one ``;MIX:`` section
per mix per layer on the swatch cards; and on the ladders, each row wipes
over its own number of points and length, or switches its own number of
points ahead.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.gcode import read_gcode
from octoprint_impression.core.calibration import calibration_gcode, save_calibration
from octoprint_impression.core.calibration.ladders import retraction_ladder, switch_ladder
from octoprint_impression.core.calibration.swatches import card_layout, gamut_card, swatch_card
from octoprint_impression.core.config import (
    Settings,
    apply_overrides,
    settings_from_dict,
    settings_to_dict,
)
from octoprint_impression.core.errors import ConfigError, PlacementError

PITCH = 0.2  # cell pitch of the default 0.4 mm line


def _jobs():
    s = Settings()
    return {
        "swatches": lambda: swatch_card(s),
        "gamut": lambda: gamut_card(s, step=0.5),
        # 21 mixes: more than Marlin's virtual tools, so another dialect.
        "gamut-direct": lambda: gamut_card(
            settings_from_dict({"machine": {"dialect": "marlin-direct"}}), step=0.2
        ),
        "retraction": lambda: retraction_ladder(s, points=(5, 15, 25), lengths_mm=(2.0, 5.0)),
        "switch-single": lambda: switch_ladder(s, kind="single", points=(5, 25, 45)),
        "switch-blend": lambda: switch_ladder(s, kind="blend", points=(5, 25, 45)),
    }


@pytest.fixture(scope="module", params=sorted(_jobs()))
def written(request):
    job = _jobs()[request.param]()
    text, stats = calibration_gcode(job)
    return request.param, job, text, stats


def _section_of_lines(lines):
    """Per line: (layer, mix name of the current ;MIX: section)."""
    out, layer, mix = [], None, None
    for line in lines:
        if line.startswith(";LAYER:"):
            layer = int(line[7:])
        elif line.startswith(";MIX:"):
            mix = line[5:]
        elif line.startswith(";TYPE:PRIME"):
            mix = "prime"
        out.append((layer, mix))
    return out


def test_every_extrusion_is_inside_the_bed_and_the_print(written):
    _, job, text, stats = written
    s = job.settings
    moves = read_gcode(text).moves
    w, h = job.toolpath.width_mm, job.toolpath.height_mm
    x0, y0 = (s.machine.bed_width_mm - w) / 2, (s.machine.bed_depth_mm - h) / 2
    where = _section_of_lines(text.splitlines())
    printed = [m for m in moves if m.e > 0 and m.xy_length > 0 and where[m.line_no][1] != "prime"]
    assert printed
    for m in printed:
        for x, y, z in (m.start, m.end):
            assert x0 - 1e-3 <= x <= x0 + w + 1e-3 and y0 - 1e-3 <= y <= y0 + h + 1e-3
            assert 0 < z <= s.machine.max_height_mm
    assert stats.lines == len(text.splitlines())


def test_a_retraction_before_every_travel_over_2mm(written):
    name, job, text, stats = written
    shortest = min([k.get("length_mm", job.settings.retraction.length_mm) for k in job.key])
    gcode = read_gcode(text, shortest)
    long_travels = [m for m in gcode.travels if m.xy_length > 2.0]
    assert long_travels
    assert all(m.retracted_before for m in long_travels)
    assert stats.travels_over_2mm_without_retraction == 0
    for m in gcode.extrusions:
        assert not m.retracted_before, f"{name}: line {m.line_no + 1} extrudes while retracted"
    # Every push-back returns exactly what was pulled since the last extrusion,
    # also where the next row retracts another length.
    pulled = 0.0
    pushes = 0
    for m in gcode.moves:
        if m.e < 0:
            pulled += -m.e
        elif m.e > 0 and m.xy_length == 0:
            assert m.e == pytest.approx(pulled, abs=1e-4), f"line {m.line_no + 1}"
            pulled = 0.0
            pushes += 1
        elif m.e > 0:
            assert pulled == pytest.approx(0.0, abs=1e-4)
    assert pushes >= stats.retractions - 2  # the prime's and the final park's are not pushed back


def test_octoprints_gcode_interpreter_reads_it(written, tmp_path):
    from octoprint.util.gcodeInterpreter import gcode as GcodeInterpreter

    _, job, text, stats = written
    path = tmp_path / "calibration.gcode"
    path.write_text(text)
    interpreter = GcodeInterpreter()
    interpreter.load(str(path), max_extruders=20)
    result = interpreter.get_result()
    assert sum(result["extrusion_length"]) == pytest.approx(stats.filament_length_mm, rel=0.05)
    assert result["dimensions"]["height"] == pytest.approx(job.toolpath.layers[-1].z_mm, abs=0.01)
    area = result["printing_area"]
    assert area["maxX"] <= job.settings.machine.bed_width_mm
    assert area["maxY"] <= job.settings.machine.bed_depth_mm


@pytest.mark.parametrize("kind", ["swatches", "gamut", "gamut-direct"])
def test_one_mix_per_square_and_one_section_per_mix_per_layer(kind):
    job = _jobs()[kind]()
    text, _ = calibration_gcode(job)
    lines = text.splitlines()
    where = _section_of_lines(lines)
    sections: dict[int, list[str]] = {}
    for line, (layer, _) in zip(lines, where):
        if line.startswith(";MIX:"):
            sections.setdefault(layer, []).append(line[5:])
    names = [k["name"] for k in job.key]
    assert sorted(sections) == [0, 1, 2]  # three layers
    for layer, mixes in sections.items():
        assert sorted(mixes) == sorted(names), f"layer {layer}: {mixes}"
    # Each square is printed by its mix's section, and fully inside its box.
    boxes = {k["name"]: k["bed_mm"] for k in job.key}
    for m in read_gcode(text).extrusions:
        layer, mix = where[m.line_no]
        if mix == "prime":
            continue
        bx0, by0, bx1, by1 = boxes[mix]
        for x, y, _z in (m.start, m.end):
            assert bx0 - 1e-3 <= x <= bx1 + 1e-3 and by0 - 1e-3 <= y <= by1 + 1e-3, (mix, x, y)
    # The painting's switch-ahead: each next mix is commanded inside the section
    # before it (its points ahead of that section's end), never at a boundary.
    gcode = read_gcode(text)
    first_select = min(n for n, _ in gcode.mix_commands())
    ahead = [n for n, _ in gcode.mix_commands() if n > first_select]
    n_sections = sum(len(v) for v in sections.values())
    assert len(ahead) == n_sections - 1 - (len(sections) - 1)  # no switch at a layer change
    for n in ahead:
        assert where[n][1] != "prime" and not lines[n - 1].startswith(";")
    # The key is in the G-code.
    swatch = [line for line in lines if line.startswith(";SWATCH:")]
    assert len(swatch) == len(job.key)
    for line, k in zip(swatch, job.key):
        bx0, by0, bx1, by1 = k["bed_mm"]
        assert (
            line
            == f";SWATCH:{k['index']} {k['name']} at X{bx0:.2f}..{bx1:.2f} Y{by0:.2f}..{by1:.2f}"
        )


def test_the_swatch_card_follows_the_palettes_colour_order():
    job = swatch_card(Settings())
    layout = card_layout(Settings())
    assert [k["name"] for k in job.key] == [s.name for s in layout.squares]
    assert sorted(k["name"] for k in job.key) == sorted(m.name for m in Settings().palette.mixes)
    # Neighbours in print order are closer in colour than in the palette's listed order.
    from octoprint_impression.core.color import delta_e00

    def path_cost(labs):
        labs = np.array(labs)
        return float(delta_e00(labs[:-1], labs[1:]).sum())

    by_name = {s.name: s.plan_lab for s in layout.squares}
    listed = [by_name[m.name] for m in Settings().palette.mixes]
    assert path_cost([s.plan_lab for s in layout.squares]) < path_cost(listed)
    # 2 x 3 squares of 10 mm with 1 mm gaps.
    assert job.summary["card_mm"] == [32.0, 21.0]


def _wipes(gcode):
    """Groups of consecutive wipe moves (XY motion with E < 0): (start y, E sum, XY length)."""
    out, cur = [], None
    for m in gcode.moves:
        if m.e < 0 and m.xy_length > 0:
            if cur is None:
                cur = [m.start[1], 0.0, 0.0]
            cur[1] += m.e
            cur[2] += m.xy_length
        elif cur is not None:
            out.append(tuple(cur))
            cur = None
    return out


def test_each_retraction_row_wipes_over_its_points_with_its_length():
    job = retraction_ladder(Settings(), points=(5, 15, 25), lengths_mm=(2.0, 5.0))
    text, _ = calibration_gcode(job)
    wipes = _wipes(read_gcode(text, 2.0))
    assert len(job.key) == 6
    for row in job.key:
        _, y0, _, y1 = row["bed_mm"]
        mine = [w for w in wipes if y0 - 1e-3 <= w[0] <= y1 + 1e-3]
        assert mine, row
        for _, e, _length in mine:
            assert e == pytest.approx(-row["length_mm"], abs=1e-3)
        # The squares' wipes are the full number of points (ticks are short:
        # they wipe over their second half).
        longest = max(length for _, _, length in mine)
        assert longest == pytest.approx(row["points"] * PITCH, rel=0.3)
    # Row n carries n tally ticks: short paths at the left, before the squares.
    assert [row["ticks"] for row in job.key] == [1, 2, 3, 4, 5, 6]
    assert job.key[0]["apply"] == {"retraction.points": 5, "retraction.length_mm": 2.0}


def _switch_distances(job, text):
    """Per row: XY length extruded from the command of mix B to the end of A's section."""
    lines = text.splitlines()
    gcode = read_gcode(text, 2.0)
    b_name = job.key[0]["to"]
    select_b = {n for n, c in gcode.mix_commands()}
    # The B command lines: mix commands issued while section A is current.
    where = _section_of_lines(lines)
    a_name = job.key[0]["from"]
    out = []
    for row in job.key:
        _, y0, _, y1 = row["bed_mm"]
        found = None
        for n in sorted(select_b):
            layer, mix = where[n]
            if layer != 2 or mix != a_name:
                continue
            nxt = next(m for m in gcode.moves if m.line_no > n)
            if y0 - 1e-3 <= nxt.start[1] <= y1 + 1e-3:
                found = n
        assert found is not None, row
        end = next(i for i in range(found, len(lines)) if lines[i] == f";MIX:{b_name}")
        out.append(sum(m.xy_length for m in gcode.moves
                       if found < m.line_no < end and m.command == "G1" and m.e > 0))  # fmt: skip
    return out


@pytest.mark.parametrize("kind", ["single", "blend"])
def test_each_switch_row_commands_the_next_mix_its_points_ahead(kind):
    # One T<n> line per switch (the reader's mix commands).
    vtools = settings_from_dict({"machine": {"dialect": "marlin-vtools"}})
    job = switch_ladder(vtools, kind=kind, points=(5, 25, 45))
    text, _ = calibration_gcode(job)
    distances = _switch_distances(job, text)
    for row, d in zip(job.key, distances):
        # Counted in extruded points: a point is one cell step (0.2 mm; a step
        # between rings can be diagonal).
        assert row["points"] * PITCH * 0.95 <= d <= row["points"] * PITCH * 1.5, (row, d)
    assert distances == sorted(distances)
    setting = "switch_ahead.points_single" if kind == "single" else "switch_ahead.points_mixed"
    assert job.key[1]["apply"] == {setting: 25}
    to = {m.name: m for m in Settings().palette.mixes}[job.key[0]["to"]]
    assert (sum(r > 0 for r in to.ratios) >= 2) == (kind == "blend")


def test_the_transition_volume_gives_back_the_rows_points():
    job = switch_ladder(Settings(), kind="blend")
    s = job.settings
    per_point = s.print.line_width_mm * s.print.layer_height_mm * PITCH
    for row in job.key:
        assert row["transition_volume_mm3"] == pytest.approx(row["points"] * per_point, abs=1e-4)
        # The writer's rule for switch_ahead.transition_volume_mm3 (ceil of volume / per point).
        assert math.ceil(row["transition_volume_mm3"] / per_point - 1e-6) == row["points"]
    assert [r["points"] for r in job.key] == [5, 10, 15, 20, 25, 30, 35, 40, 45]


def test_picked_rows_are_valid_settings():
    base = settings_to_dict(Settings())
    for job in (retraction_ladder(Settings()), switch_ladder(Settings(), kind="single")):
        for row in job.key:
            chosen = settings_from_dict(apply_overrides(base, row["apply"]))
            for dotted, value in row["apply"].items():
                group, name = dotted.split(".")
                assert getattr(getattr(chosen, group), name) == value


def test_ladders_print_the_rows_back_to_front_with_their_comments():
    job = retraction_ladder(Settings(), points=(5, 15), lengths_mm=(4.0,))
    text, _ = calibration_gcode(job)
    rows = [line for line in text.splitlines() if line.startswith(";ROW:")]
    assert rows == [
        f";ROW:{r['row']} retraction {r['points']} points, {r['length_mm']:g} mm at "
        f"Y{r['bed_mm'][1]:.2f}..{r['bed_mm'][3]:.2f}"
        for r in job.key
    ]
    assert job.key[0]["bed_mm"][1] > job.key[1]["bed_mm"][3]  # row 1 behind row 2


def test_bad_requests_are_clear_errors(tmp_path):
    s = Settings()
    with pytest.raises(ConfigError, match="no mix named"):
        retraction_ladder(s, mix="Purple")
    with pytest.raises(ConfigError, match="switches into a blend"):
        switch_ladder(s, kind="blend", mixes=("C", "M"))
    with pytest.raises(ConfigError, match="two single-filament"):
        only_blends = settings_from_dict(
            {"palette": {"mixes": [{"name": "CM", "ratios": [1, 1, 0]},
                                   {"name": "MY", "ratios": [0, 1, 1]}]}}
        )  # fmt: skip
        switch_ladder(only_blends, kind="single")
    with pytest.raises(ConfigError, match="spacing_mm"):
        retraction_ladder(s, spacing_mm=1.0)
    small_bed = settings_from_dict({"machine": {"bed_width_mm": 40, "bed_depth_mm": 40}})
    with pytest.raises(PlacementError, match="does not fit"):
        retraction_ladder(small_bed)
    # A job that cannot be written leaves no file.
    out = tmp_path / "x.gcode"
    hot = settings_from_dict({"print": {"nozzle_temp_c": 250}})
    job = swatch_card(hot)
    job = type(job)(job.kind, job.toolpath, settings_from_dict(
        {"machine": {"start_gcode": "G28 {nope}"}}), job.key, job.comments)  # fmt: skip
    with pytest.raises(ConfigError, match="unknown placeholder"):
        save_calibration(job, out)
    assert not out.exists() and not list(tmp_path.iterdir())


def test_mirror_and_position_move_the_key_with_the_print():
    s = settings_from_dict({"placement": {"mirror": True, "center_x_mm": 60, "center_y_mm": 70}})
    job = swatch_card(s)
    text, _ = calibration_gcode(job)
    boxes = {k["name"]: k["bed_mm"] for k in job.key}
    where = _section_of_lines(text.splitlines())
    for m in read_gcode(text).extrusions:
        mix = where[m.line_no][1]
        if mix == "prime":
            continue
        bx0, by0, bx1, by1 = boxes[mix]
        assert bx0 - 1e-3 <= m.end[0] <= bx1 + 1e-3 and by0 - 1e-3 <= m.end[1] <= by1 + 1e-3
    xs = [b[0] for b in boxes.values()] + [b[2] for b in boxes.values()]
    assert min(xs) == pytest.approx(60 - 16) and max(xs) == pytest.approx(60 + 16)
    # Mirrored: the first square (back left on the card) is at the back right.
    first = job.key[0]["bed_mm"]
    assert first == pytest.approx([66, 70.5, 76, 80.5])
