"""The bad-input corpus through ``python -m octoprint_impression convert``.

Valid files give a painting; every other file ends with exit code 2, one ``error:`` line
naming the problem, no traceback and no output file.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from harness.corpus import ALL_CASES, assert_no_user_text, corpus, expectation
from harness.gcode import read_gcode
from octoprint_impression.cli import main


def _convert(capsys: pytest.CaptureFixture[str], image: Path, out: Path, *extra: str):
    code = main(["convert", str(image), "-o", str(out), "--width-mm", "24", *extra])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize("name", ALL_CASES)
def test_corpus_through_the_cli(
    bad_corpus: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    out = tmp_path / "out.gcode"
    stats = tmp_path / "out.json"
    code, stdout, stderr = _convert(capsys, bad_corpus[name], out, "--stats", str(stats))
    want = expectation(name)
    assert "Traceback" not in stderr + stdout
    if want == "ok":
        assert code == 0, stderr
        job = read_gcode(out.read_text(encoding="utf-8"))
        assert job.extrusions, "a painting with nothing extruded"
        assert json.loads(stats.read_text())["painting_mm"][0] == pytest.approx(24.0)
    else:
        assert code == 2, (code, stdout, stderr)
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), stderr
        for word in want:
            assert word in lines[0].lower(), lines[0]
        assert sorted(p.name for p in tmp_path.iterdir()) == [], "an output was left behind"


def test_exif_rotation_turns_the_painting(
    bad_corpus: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Stored 48 x 32 px with orientation 6: shown (and painted) 32 x 48, portrait.
    stats = tmp_path / "s.json"
    code, _, err = _convert(
        capsys, bad_corpus["exif_rotated.jpg"], tmp_path / "r.gcode", "--stats", str(stats)
    )
    assert code == 0, err
    width, height = json.loads(stats.read_text())["painting_mm"]
    assert height == pytest.approx(width * 48 / 32, rel=0.02)


@pytest.mark.parametrize("name", sorted(corpus.NAMED))
def test_unsafe_file_names_through_the_cli(
    bad_corpus: dict[str, Path], tmp_path: Path, name: str
) -> None:
    """A file name is only ever a comment: one line, no control characters, no commands."""
    folder = tmp_path / "in" / "sub"
    folder.mkdir(parents=True)
    src = folder / name  # "../escape.png" lands in tmp_path/in, reached through "sub/.."
    src.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(bad_corpus[corpus.NAMED[name]], src)
    out = tmp_path / "out.gcode"
    proc = subprocess.run(
        [sys.executable, "-m", "octoprint_impression", "convert", str(src), "-o", str(out)]
        + ["--width-mm", "20"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    text = out.read_text(encoding="utf-8")
    assert_no_user_text(text, Path(name).name)
