"""G-code safety and limits at the CLI: temperatures, layers, height, templates and names."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from harness.corpus import assert_no_user_text
from harness.gcode import read_gcode
from octoprint_impression.cli import main


@pytest.fixture
def photo(bad_corpus: dict[str, Path]) -> Path:
    return bad_corpus["photo.png"]


def _convert(capsys, photo: Path, out: Path, *sets: str, settings: Path | None = None):
    argv = ["convert", str(photo), "-o", str(out), "--width-mm", "20"]
    for s in sets:
        argv += ["--set", s]
    if settings is not None:
        argv += ["--settings", str(settings)]
    code = main(argv)
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    "sets, words",
    [
        (["print.nozzle_temp_c=261"], ["print.nozzle_temp_c", "max_temp_c"]),
        (
            ["print.nozzle_temp_c=100", "print.bed_temp_c=120", "machine.max_temp_c=110"],
            ["print.bed_temp_c", "110"],
        ),
        (["print.nozzle_temp_c=-5"], ["print.nozzle_temp_c"]),
        (["print.layers=51"], ["print.layers", "50"]),
        (["print.layers=30", "machine.max_height_mm=5"], ["max_height_mm"]),
        (["image.max_pixels=1000"], ["image.max_pixels"]),
        (["machine.bed_width_mm=15"], ["bed"]),
    ],
)
def test_limits_are_refused_with_the_setting_named(
    capsys, photo: Path, tmp_path: Path, sets: list[str], words: list[str]
) -> None:
    out = tmp_path / "out.gcode"
    code, err = _convert(capsys, photo, out, *sets)
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, err
    assert not out.exists()


def test_a_raised_temperature_limit_allows_a_hotter_nozzle(
    capsys, photo: Path, tmp_path: Path
) -> None:
    out = tmp_path / "hot.gcode"
    code, err = _convert(capsys, photo, out, "machine.max_temp_c=300", "print.nozzle_temp_c=280")
    assert code == 0, err
    temps = [
        float(m.group(1))
        for _, c in read_gcode(out.read_text()).commands
        if (m := re.fullmatch(r"M10[49] S(\d+(?:\.\d+)?).*", c))
    ]
    assert max(temps) == 280


def test_the_name_placeholder_of_a_template_carries_no_commands(
    capsys, bad_corpus: dict[str, Path], tmp_path: Path
) -> None:
    """``{name}`` in the admin's template is the sanitised file name, on the template's line."""
    hostile = tmp_path / "x\nG28\rM104 S300\x07.png"
    hostile.write_bytes(bad_corpus["photo.png"].read_bytes())
    settings = tmp_path / "s.json"
    settings.write_text(
        json.dumps({"machine": {"start_gcode": "G28\nM117 {name}\n", "end_gcode": "M84\n"}})
    )
    out = tmp_path / "out.gcode"
    code, err = _convert(capsys, hostile, out, settings=settings)
    assert code == 0, err
    text = out.read_text()
    assert_no_user_text(text, hostile.name)
    m117 = [line for line in text.splitlines() if line.startswith("M117")]
    assert len(m117) == 1 and m117[0].startswith("M117 x G28 M104 S300"), m117
