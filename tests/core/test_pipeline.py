"""The whole pipeline on real photographs (scikit-image's sample images, small).

Properties every job must have, whatever the picture: extrusion inside the
bed, no long travel without retraction, mix commands only for the plan's
mixes in the dialect's syntax, one section per mix per layer, safe
temperatures and height; and OctoPrint's own analysis
(``octoprint.util.gcodeInterpreter``, allowed in tests, never in core) of the
file agrees with our estimates.
"""

from __future__ import annotations

import io
import json
import os
import re

import numpy as np
import pytest
import skimage.data
from skimage.transform import resize

from harness.gcode import read_gcode
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.errors import Cancelled, PlacementError
from octoprint_impression.core.gcode.writer import write_gcode
from octoprint_impression.core.image.io import LoadedImage
from octoprint_impression.core.pipeline import convert, preview
from octoprint_impression.core.progress import Progress

PHOTOS = {
    "astronaut": lambda: skimage.data.astronaut(),
    "coffee": lambda: skimage.data.coffee(),
}

DIALECT_SYNTAX = {
    "marlin-vtools": re.compile(r"^T(\d+)$"),
    "marlin-direct": re.compile(
        r"^M165 A(\d(?:\.\d{1,3})?) B(\d(?:\.\d{1,3})?) C(\d(?:\.\d{1,3})?)$"
    ),
    "reprapfirmware": re.compile(
        r"^M567 P0 E(\d(?:\.\d{1,3})?):(\d(?:\.\d{1,3})?):(\d(?:\.\d{1,3})?)$"
    ),
    "kalico": re.compile(
        r"^SET_MIXING_EXTRUDER FACTORS=(\d(?:\.\d{1,3})?):(\d(?:\.\d{1,3})?):(\d(?:\.\d{1,3})?)$"
    ),
}
VTOOL_DEFINITION = re.compile(r"^(M163 S[0-2] P\d(?:\.\d{1,3})?|M164 S(\d+))$")


def _photo(name: str, width_px: int = 96) -> LoadedImage:
    rgb = PHOTOS[name]()
    h = round(rgb.shape[0] * width_px / rgb.shape[1])
    small = resize(rgb, (h, width_px), anti_aliasing=True)
    return LoadedImage.from_array(small.astype(np.float32))


def _settings(strategy: str, **groups):
    data = {"placement": {"width_mm": 30}, "toolpath": {"strategy": strategy}}
    for key, value in groups.items():
        data.setdefault(key, {}).update(value)
    return settings_from_dict(data)


@pytest.fixture(scope="module", params=[("astronaut", "contour"), ("coffee", "walk")], ids=str)
def job(request, tmp_path_factory):
    name, strategy = request.param
    settings = _settings(strategy)
    out = tmp_path_factory.mktemp("job") / f"{name}.gcode"
    result = convert(_photo(name), settings, out, source_name=f"{name}.png")
    return settings, result, out


def test_every_extrusion_lies_on_the_painting_inside_the_bed(job):
    settings, result, out = job
    moves = read_gcode(out.read_text()).moves
    bed_w, bed_d = settings.machine.bed_width_mm, settings.machine.bed_depth_mm
    w, h = result.plan.width_mm, result.plan.height_mm
    x0, y0 = (bed_w - w) / 2, (bed_d - h) / 2
    painting = [m for m in moves if m.e > 0 and m.xy_length > 0 and m.end[1] > 5]
    assert painting
    for m in painting:
        for x, y, z in (m.start, m.end):
            assert x0 - 1e-3 <= x <= x0 + w + 1e-3 and y0 - 1e-3 <= y <= y0 + h + 1e-3
            assert 0 < z <= settings.machine.max_height_mm
    assert max(m.end[2] for m in moves) <= settings.machine.max_height_mm
    area = result.gcode.painting_area
    assert x0 - 1e-3 <= area["minX"] < area["maxX"] <= x0 + w + 1e-3
    assert y0 - 1e-3 <= area["minY"] < area["maxY"] <= y0 + h + 1e-3


def test_no_travel_over_2mm_without_retraction(job):
    settings, result, out = job
    gcode = read_gcode(out.read_text(), settings.retraction.length_mm)
    long_travels = [m for m in gcode.travels if m.xy_length > 2.0]
    assert long_travels
    assert all(m.retracted_before for m in long_travels)
    assert result.gcode.travels_over_2mm_without_retraction == 0
    # Every path is unretracted before it extrudes.
    for m in gcode.extrusions:
        assert not m.retracted_before, f"line {m.line_no + 1} extrudes while retracted"


def test_one_section_per_mix_per_layer_and_temperatures_are_safe(job):
    settings, result, out = job
    lines = out.read_text().splitlines()
    layers: dict[int, list[str]] = {}
    current = None
    for line in lines:
        if line.startswith(";LAYER:"):
            current = int(line[7:])
            layers[current] = []
        elif line.startswith(";MIX:"):
            layers[current].append(line[5:])
    assert sorted(layers) == list(range(settings.print.layers))
    plan_names = [m.name for m in result.plan.mixes]
    for index, names in layers.items():
        assert len(names) == len(set(names)), f"layer {index} has a mix twice: {names}"
        assert set(names) <= set(plan_names)
    # Consecutive layers run the order backwards: no switch at a layer change.
    for index in range(1, len(layers)):
        assert layers[index][0] == layers[index - 1][-1]
    for line in lines:
        m = re.match(r"^M(104|109|140|190) S(\d+(?:\.\d+)?)", line)
        if m:
            assert float(m.group(2)) <= settings.machine.max_temp_c


@pytest.mark.parametrize("dialect", sorted(DIALECT_SYNTAX))
def test_mix_commands_are_the_plans_mixes_in_the_dialects_syntax(job, dialect):
    settings, result, _ = job
    settings = _settings(settings.toolpath.strategy, machine={"dialect": dialect})
    buf = io.StringIO()
    write_gcode(result.toolpath, settings, buf)
    gcode = read_gcode(buf.getvalue())
    plan_ratios = [tuple(round(r, 3) for r in m.ratios) for m in result.plan.mixes]
    syntax = DIALECT_SYNTAX[dialect]
    # The print's commands; the end's restore of the mixing tools (after the last move)
    # is checked in test_gcode_restore.py.
    printing = [c for n, c in gcode.commands if n < gcode.moves[-1].line_no]
    mix_lines = [c for c in printing if re.match(r"^(T\d|M16[345]|M567|SET_MIX)", c)]
    selects = [c for c in mix_lines if syntax.match(c)]
    assert selects, "at least the first mix is commanded"
    if dialect == "marlin-vtools":
        definitions = [c for c in mix_lines if VTOOL_DEFINITION.match(c)]
        assert len(definitions) == 4 * len(plan_ratios)  # 3 x M163 + M164 per mix
        assert set(mix_lines) == set(definitions) | set(selects)
        tools = {int(syntax.match(c).group(1)) for c in selects}
        assert tools <= set(range(len(plan_ratios)))
    elif dialect == "reprapfirmware":
        assert mix_lines[0] == "T0" and all(syntax.match(c) for c in mix_lines[1:])
    else:
        assert mix_lines == selects
    if dialect != "marlin-vtools":
        for c in selects:
            factors = tuple(float(v) for v in syntax.match(c).groups())
            assert factors in plan_ratios
            assert sum(factors) == pytest.approx(1.0, abs=1e-9) and max(factors) > 0


def test_octoprints_analysis_agrees_with_our_estimates(job):
    from octoprint.util.gcodeInterpreter import gcode as GcodeInterpreter

    _, result, out = job
    interpreter = GcodeInterpreter()
    interpreter.load(str(out), max_extruders=20)
    theirs = interpreter.get_result()
    ours = result.analysis
    for key in ("width", "depth", "height"):
        assert ours["dimensions"][key] == pytest.approx(theirs["dimensions"][key], rel=0.05)
    for key in ("minX", "minY", "maxX", "maxY", "maxZ"):
        assert ours["printingArea"][key] == pytest.approx(theirs["printing_area"][key], rel=0.05)
    # OctoPrint counts each T<n> as its own extruder; the nozzle is one.
    length = sum(theirs["extrusion_length"])
    volume = sum(theirs["extrusion_volume"])
    assert ours["filament"]["tool0"]["length"] == pytest.approx(length, rel=0.05)
    assert ours["filament"]["tool0"]["volume"] == pytest.approx(volume, rel=0.05)
    # Their time ignores acceleration (ours is longer for short moves) but runs a
    # wipe-retraction over its E length, not its XY length as the firmware does
    # (ours is shorter there: 284 of OctoPrint's 489 s on the coffee walk are
    # wipes, 47 s by XY): the same order, not the same number.
    their_s = theirs["total_time"] * 60
    assert 0.5 * their_s <= ours["estimatedPrintTime"] <= 3 * their_s


def test_filament_per_inlet_adds_up_and_follows_the_mixes(job):
    _, result, _ = job
    g = result.gcode
    assert sum(u.length_mm for u in g.inlets) == pytest.approx(g.filament_length_mm, rel=1e-9)
    used = {i for m in result.plan.mixes for i, r in enumerate(m.ratios) if r > 0}
    for i, usage in enumerate(g.inlets):
        assert (usage.length_mm > 0) == (i in used)
    assert g.switches >= len(result.plan.mixes) - 1
    assert g.extrude_length_mm > 0 and g.lines > 0


def test_stats_are_json_with_the_grid_and_times(job):
    _, result, _ = job
    stats = json.loads(json.dumps(result.stats, allow_nan=False))
    assert stats["grid"] == list(result.plan.grid)
    assert set(stats["times_s"]) == {"load_plan", "toolpath", "gcode", "total"}
    assert stats["estimates"]["lines"] == result.gcode.lines
    assert stats["estimates"]["estimated_print_time_s"] == result.analysis["estimatedPrintTime"]


def test_preview_gives_the_figures_of_the_real_job(job):
    settings, result, _ = job
    name = "astronaut" if settings.toolpath.strategy == "contour" else "coffee"
    shown = preview(_photo(name), settings, source_name=f"{name}.png")
    assert shown.gcode == result.gcode
    assert shown.plan.grid == result.plan.grid


def test_cancel_while_writing_leaves_no_file(tmp_path):
    out = tmp_path / "cancelled.gcode"
    seen = []

    def cancelled() -> bool:
        return bool(seen) and seen[-1] > 0.9  # inside the G-code stage

    with pytest.raises(Cancelled):
        convert(
            _photo("astronaut", 64),
            _settings("contour"),
            out,
            progress=Progress(seen.append, cancelled),
        )
    assert 0.85 < seen[-1] < 1.0
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize(
    ("groups", "says"),
    [
        ({"placement": {"width_mm": 60, "center_y_mm": 30}}, "clear of the front edge"),
        ({"placement": {"width_mm": 60, "center_x_mm": 180}}, "does not fit the 200 x 200"),
        ({"machine": {"max_height_mm": 1.0}, "print": {"layers": 6}}, "above machine.max_height"),
    ],
)
def test_a_painting_that_cannot_be_printed_is_refused_before_it_is_planned(tmp_path, groups, says):
    """What the writer would refuse is refused when the grid is sized, not after the plan
    and toolpaths: at most the image's loading is reported done."""
    seen: list[float] = []
    with pytest.raises(PlacementError, match=says):
        convert(_photo("astronaut", 64), _settings("contour", **groups), tmp_path / "out.gcode",
                progress=Progress(seen.append))  # fmt: skip
    assert max(seen, default=0.0) <= 0.1, seen
    assert os.listdir(tmp_path) == []


def test_a_failure_leaves_an_existing_file_untouched(tmp_path):
    out = tmp_path / "old.gcode"
    out.write_text("; an older job\n")
    too_big = _settings("contour", placement={"width_mm": 300})
    with pytest.raises(PlacementError):
        convert(_photo("astronaut", 64), too_big, out)
    assert out.read_text() == "; an older job\n"
    assert sorted(os.listdir(tmp_path)) == ["old.gcode"]
