"""``python -m octoprint_impression calibrate …``: outputs, exit codes, no file on bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from harness.card_photos import PAPER_HEX, TILT, render_photo, true_colours
from harness.gcode import read_gcode
from octoprint_impression.cli import main
from octoprint_impression.core import color
from octoprint_impression.core.calibration.swatches import card_layout
from octoprint_impression.core.calibration.typed import parse_measured
from octoprint_impression.core.config import Settings, settings_from_dict


def test_swatches_via_python_m_writes_gcode_and_key(tmp_path):
    out, key = tmp_path / "card.gcode", tmp_path / "card.json"
    proc = subprocess.run(
        [sys.executable, "-m", "octoprint_impression", "calibrate", "swatches", "-o", str(out),
         "--key", str(key)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    data = json.loads(key.read_text())
    assert data["kind"] == "swatches" and len(data["key"]) == 6
    lines = out.read_text().splitlines()
    swatch = [line for line in lines if line.startswith(";SWATCH:")]
    assert [line.split()[1] for line in swatch] == [k["name"] for k in data["key"]]
    assert proc.stdout.splitlines()[0].startswith(f"{out}: swatches, 32.0 x 21.0 mm, 3 layers")
    assert sum(1 for line in lines if line == ";LAYER:2") == 1


@pytest.mark.parametrize(
    ("args", "expect"),
    [
        (["swatches", "--gamut", "0.5"], ";SWATCH:5 "),
        (["retraction", "--points", "5,20", "--lengths", "3"], ";ROW:2 retraction 20 points, 3 mm"),
        (["switch", "--kind", "single", "--points", "10,30"], ";ROW:2 switch 30 points ahead"),
        (["switch", "--mixes", "Y,M+Y", "--layers", "2"], "switch-ahead ladder (blend), Y to M+Y"),
    ],
)
def test_each_calibration_print(tmp_path, capsys, args, expect):
    out = tmp_path / "cal.gcode"
    assert main(["calibrate", *args, "-o", str(out)]) == 0
    text = out.read_text()
    assert expect in text
    assert capsys.readouterr().out.startswith(f"{out}: ")


def test_a_gamut_card_beyond_marlins_virtual_tools_prints_in_place(tmp_path, capsys):
    """The default marlin-inplace redefines T0 for each mix, so a card of more mixes
    than Marlin has virtual tools (66 at step 0.1, Marlin has 16) is printable, and
    every one of its mixes reaches the G-code as a redefinition of T0, no other tool."""
    out = tmp_path / "gamut.gcode"
    assert main(["calibrate", "swatches", "--gamut", "0.1", "-o", str(out)]) == 0
    text = out.read_text()
    assert sum(line.startswith(";SWATCH:") for line in text.splitlines()) == 66
    selections = {sel for _, sel in read_gcode(text).mix_commands()}
    assert len(selections) == 66 and all(s.startswith("M164 S0 ") for s in selections)
    tools = {ln.split(";")[0].strip() for ln in text.splitlines() if ln.startswith("T")}
    assert tools <= {"T0"}
    assert capsys.readouterr().out.startswith(f"{out}: gamut")


def test_a_gamut_card_beyond_the_virtual_tools_of_marlin_vtools_is_written_in_place(tmp_path):
    """marlin-vtools keeps one virtual tool per mix, and 66 gamut mixes exceed Marlin's 16:
    the card is written with each mix set into T0 instead, and says so."""
    out = tmp_path / "gamut.gcode"
    args = ["calibrate", "swatches", "--gamut", "0.1", "--set", "machine.dialect=marlin-vtools"]
    assert main([*args, "-o", str(out)]) == 0
    text = out.read_text()
    selections = {sel for _, sel in read_gcode(text).mix_commands()}
    assert len(selections) == 66 and all(s.startswith("M164 S0 ") for s in selections)
    assert {ln.split(";")[0].strip() for ln in text.splitlines() if ln.startswith("T")} <= {"T0"}
    assert (
        ";CALIBRATION: written marlin-inplace: its 66 squares would need T0..T65, beyond " in text
    )


def test_settings_and_overrides_reach_the_print(tmp_path):
    settings = tmp_path / "printer.json"
    settings.write_text(json.dumps({"machine": {"dialect": "kalico"}}))
    out = tmp_path / "r.gcode"
    code = main(["calibrate", "retraction", "-o", str(out), "--settings", str(settings),
                 "--set", "print.nozzle_temp_c=205", "--points", "10"])  # fmt: skip
    assert code == 0
    text = out.read_text()
    assert "M109 S205" in text and "SET_MIXING_EXTRUDER FACTORS=" in text


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["retraction", "--mix", "Purple"], "no mix named 'Purple'"),
        (["retraction", "--points", "a,b"], "points: expected comma-separated numbers"),
        (["switch", "--mixes", "C"], "--mixes: give two mix names"),
        (["swatches", "--set", "machine.bed_width_mm=20"], "does not fit"),
        (["swatches", "--settings", "{missing}"], "cannot read settings file"),
        (["swatches", "--set", "image.k=99"], "image.k: must be at most 16"),
    ],
)
def test_bad_input_is_one_error_line_exit_2_and_no_file(tmp_path, capsys, args, message):
    out = tmp_path / "bad.gcode"
    args = [a.replace("{missing}", str(tmp_path / "nope.json")) for a in args]
    code = _main(["calibrate", *args, "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert _error_line(err) and message in err, err
    assert list(tmp_path.iterdir()) == []


def _main(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own errors (usage line, then the error line)
        return int(exc.code)


def _error_line(err: str) -> bool:
    """One ``error:`` line (after argparse's usage, for a malformed option)."""
    lines = err.splitlines()
    return (
        lines[-1].startswith("error: ")
        and sum(ln.startswith("error: ") for ln in lines) == 1
        and (len(lines) == 1 or lines[0].startswith("usage: "))
    )


def test_an_unwritable_output_directory_is_refused(tmp_path, capsys):
    code = main(["calibrate", "swatches", "-o", str(tmp_path / "no" / "card.gcode")])
    assert code == 2 and "no such directory" in capsys.readouterr().err


@pytest.fixture(scope="module")
def photo(tmp_path_factory):
    layout = card_layout(Settings())
    lab = true_colours(layout, seed=5)
    image, corners = render_photo(layout, lab, quad=TILT)
    path = tmp_path_factory.mktemp("photo") / "card.png"
    Image.fromarray(image).save(path)
    return path, corners, {s.name: v for s, v in zip(layout.squares, lab)}


def test_measure_a_photo_stores_the_colours_in_the_settings(tmp_path, capsys, photo):
    path, _, truth = photo
    report, settings_out = tmp_path / "m.json", tmp_path / "printer.json"
    code = main(["calibrate", "measure", str(path), "--reference-color", PAPER_HEX,
                 "--json", str(report), "--settings-out", str(settings_out), "--refit",
                 "--date", "2026-12-13"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    assert out.startswith("card corners found: ") and "refit: mean ΔE00" in out
    data = json.loads(report.read_text())
    assert data["photo"]["found"] and len(data["compare"]) == 6
    stored = settings_from_dict(json.loads(settings_out.read_text()))
    for mix in stored.palette.mixes:
        assert mix.measured_date == "2026-12-13"
        lab = np.array(parse_measured(mix.measured_color))
        assert color.delta_e00(lab, truth[mix.name]) < 3.0
    assert [i.color for i in stored.palette.inlets] != [i.color for i in Settings().palette.inlets]


def test_measure_with_given_corners_and_typed_colours(tmp_path, capsys, photo):
    path, corners, truth = photo
    text = ";".join(f"{x:.1f},{y:.1f}" for x, y in corners)
    report = tmp_path / "m.json"
    code = main(["calibrate", "measure", str(path), "--corners", text, "--reference-color",
                 PAPER_HEX, "--color", "C=lab(50, -20, -40)", "--json", str(report)])  # fmt: skip
    assert code == 0
    data = json.loads(report.read_text())
    assert not data["photo"]["found"]
    rows = {r["name"]: r for r in data["compare"]}
    assert rows["C"]["measured_lab"] == [50.0, -20.0, -40.0]  # typed wins over the photo
    assert color.delta_e00(np.array(rows["M"]["measured_lab"]), truth["M"]) < 3.0
    assert "ΔE00" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "give a PHOTO"),
        (["--corners", "1,2;3,4;5,6;7,8"], "--corners needs a PHOTO"),
        (["{blank}"], "no card found"),
        (["{photo}", "--corners", "1,2;3,4"], "four x,y pairs"),
        (["--color", "C"], "expected NAME=COLOUR"),
        (["--color", "Q=#000000"], "no mix named 'Q'"),
        (["--color", "C=blueish"], "neither an sRGB hex"),
        (["{photo}", "--reference-color", "pink"], "reference_color"),
    ],
)
def test_measure_bad_input(tmp_path, capsys, photo, args, message):
    blank = tmp_path / "blank.png"
    Image.fromarray(np.full((200, 300, 3), 180, np.uint8)).save(blank)
    out = tmp_path / "out.json"
    args = [a.replace("{blank}", str(blank)).replace("{photo}", str(photo[0])) for a in args]
    code = _main(["calibrate", "measure", *args, "--settings-out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and _error_line(err) and message in err, err
    assert not out.exists()


def test_measure_a_gamut_card_refits_from_every_square(tmp_path, capsys):
    from octoprint_impression.core.palette import gamut_mixes

    layout = card_layout(Settings(), mixes=gamut_mixes(Settings().palette, 0.25), square_mm=6)
    lab = true_colours(layout, seed=11)
    image, _ = render_photo(layout, lab, quad=TILT)
    path = tmp_path / "gamut.png"
    Image.fromarray(image).save(path)
    report = tmp_path / "g.json"
    code = main(["calibrate", "measure", str(path), "--gamut", "0.25", "--reference-color",
                 PAPER_HEX, "--refit", "--json", str(report)])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    data = json.loads(report.read_text())
    assert len(data["photo"]["squares"]) == 15
    assert len(data["compare"]) == 15  # every square is compared and stored
    assert len(data["refit"]["mixes"]) == 15  # every square feeds the refit
    # The calibration's own figure: each square predicted from the other 14.
    assert data["calibration"]["measured"] == 15
    assert data["calibration"]["leave_one_out"]["count"] == 15
    assert "leave one out" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, words",
    [
        # 5,151 squares: counted and refused, where building them ran out of memory
        (["swatches", "--gamut", "0.01"], ["5,151 squares", "bed"]),
        (["swatches", "--gap-mm", "1e6"], ["does not fit", "bed"]),
        (["swatches", "--square-mm", "nan"], ["--square-mm", "mm"]),
        (["swatches", "--square-mm", "0"], ["--square-mm", "more than 0"]),
        (["swatches", "--gap-mm", "nan"], ["--gap-mm", "at least 0"]),
        (["measure", "--gamut", "0.01", "--color", "C=#112233"], ["squares", "bed"]),
        (["measure", "--color", "C=#112233", "--date", "notadate"], ["--date", "YYYY-MM-DD"]),
    ],
)
def test_a_card_that_cannot_be_printed_is_refused_before_any_work(
    tmp_path, capsys, args: list[str], words: list[str]
) -> None:
    out = tmp_path / "card.gcode"
    argv = ["calibrate", *args] + (["-o", str(out)] if args[0] != "measure" else [])
    try:
        code = main(argv)
    except SystemExit as exc:  # a usage error from the argument parser
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    line = [ln for ln in err.splitlines() if ln.startswith("error: ")]
    assert len(line) == 1 and "Traceback" not in err
    for word in words:
        assert word in line[0], line[0]
    assert not out.exists()


def test_five_inlets_at_a_fine_step_are_counted_not_built() -> None:
    from octoprint_impression.core.calibration.swatches import check_gamut_fits
    from octoprint_impression.core.errors import PlacementError

    inlets = [{"name": n, "color": c} for n, c in
              zip("CMYKW", ("#00a0e0", "#e0007a", "#ffe000", "#202020", "#f0f0f0"))]  # fmt: skip
    mixes = [{"name": n, "ratios": [1 if i == k else 0 for i in range(5)]}
             for k, n in enumerate("CMYKW")]  # fmt: skip
    settings = settings_from_dict({"palette": {"inlets": inlets, "mixes": mixes}})
    with pytest.raises(PlacementError, match="4,598,126 squares"):
        check_gamut_fits(settings, 0.01, 6.0, 1.0)
    check_gamut_fits(settings, 0.25, 6.0, 1.0)  # 35 squares fit
    # Counted in whole cells, as the card is laid out: 30 × 30 squares of 6 mm, 1 mm
    # apart, take exactly 209 mm (floats made 7 mm a hair more, and 29 columns).
    three = settings_from_dict({"machine": {"bed_width_mm": 209, "bed_depth_mm": 209}})
    check_gamut_fits(three, 1 / 40, 6.0, 1.0)  # 861 squares: they fit
    with pytest.raises(PlacementError, match="at most 900"):  # 903 do not
        check_gamut_fits(three, 1 / 41, 6.0, 1.0)
