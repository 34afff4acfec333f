"""What the CLI leaves for the user: file modes, counted nouns, the message for a wrong file."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from octoprint_impression.cli import count
from octoprint_impression.core.fileio import atomic_output


def _cli(*args: str, umask: int = 0o022) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "octoprint_impression", *args],
        capture_output=True,
        text=True,
        timeout=180,
        preexec_fn=lambda: os.umask(umask),
    )


@pytest.fixture(scope="module")
def two_colour_png(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A picture of two flat colours: a plan of one or two mixes."""
    rgb = np.zeros((24, 24, 3), np.uint8)
    rgb[:, :12] = (0, 160, 224)
    rgb[:, 12:] = (230, 0, 126)
    path = tmp_path_factory.mktemp("in") / "two.png"
    Image.fromarray(rgb).save(path)
    return path


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_convert_output_follows_the_umask(two_colour_png: Path, tmp_path: Path, umask: int) -> None:
    out = tmp_path / "job.gcode"
    proc = _cli("convert", str(two_colour_png), "-o", str(out), "--width-mm", "12", umask=umask)
    assert proc.returncode == 0, proc.stderr
    # What `open(path, "w")` or `touch` would give: readable by OctoPrint's user with 022.
    assert _mode(out) == 0o666 & ~umask


def test_atomic_output_gives_the_mode_of_a_plain_open(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        with atomic_output(tmp_path / "a.txt") as fh:
            fh.write("x")
        with open(tmp_path / "b.txt", "w") as fh:
            fh.write("x")
    finally:
        os.umask(old)
    assert _mode(tmp_path / "a.txt") == _mode(tmp_path / "b.txt") == 0o640


def test_count_says_one_thing_in_the_singular() -> None:
    assert count(1, "mix", "mixes") == "1 mix"
    assert count(2, "mix", "mixes") == "2 mixes"
    assert count(0, "tick") == "0 ticks"
    assert count(1, "tick") == "1 tick"


def test_calibration_ladder_rows_count_their_ticks(tmp_path: Path) -> None:
    proc = _cli("calibrate", "retraction", "-o", str(tmp_path / "r.gcode"))
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line.lstrip().startswith("row")]
    assert rows, proc.stdout
    assert "(1 tick)" in rows[0] and "(2 ticks)" in rows[1]
    assert "(1 ticks)" not in proc.stdout


def test_a_one_mix_painting_says_1_mix(tmp_path: Path) -> None:
    flat = tmp_path / "flat.png"
    Image.fromarray(np.full((16, 16, 3), (0, 160, 224), np.uint8)).save(flat)
    proc = _cli(
        "convert", str(flat), "-o", str(tmp_path / "flat.gcode"), "--width-mm", "10",
        "--set", "image.k=2",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "1 mixes" not in proc.stdout and "1 layers" not in proc.stdout
    assert " mix," in proc.stdout or " mixes," in proc.stdout


def test_simulate_on_an_image_says_it_is_not_gcode(two_colour_png: Path) -> None:
    proc = _cli("simulate", str(two_colour_png))
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"error: {two_colour_png} is not G-code (no G or M command in it)"


def test_simulate_on_text_without_commands_says_it_is_not_gcode(tmp_path: Path) -> None:
    notes = tmp_path / "notes.gcode"
    notes.write_text("; only a comment\nhello\n")
    proc = _cli("simulate", str(notes))
    assert proc.returncode == 2 and "is not G-code" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_one_mix_prediction_is_counted_in_the_singular(tmp_path: Path) -> None:
    src = tmp_path / "one.jsonl"
    src.write_text('{"combinations": [{"hex": "#00a0e0", "ratio": 1}]}\n')
    out = tmp_path / "out.jsonl"
    proc = _cli("mix", "predict", str(src), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"1 prediction written to {out}\n"


# What each command's usage error leaves unloaded: the numeric stack takes seconds to load
# (tens on a Raspberry Pi), and a typo should be answered at once.
_NUMERIC = ("numpy", "scipy", "colour", "cv2", "skimage")
_USAGE_ERRORS = [
    (["mix", "predict", "--inlet", "#123456"], "1 --inlet but 0 --ratio"),
    (["mix", "predict", "--inlet", "#12345", "--ratio", "1"], "not a hex colour"),
    (["convert", "missing.png", "-o", "out.gcode"], "no such file"),
    (["plan", "missing.png"], "no such file"),
    (["suggest", "missing.png", "--spools", "spools.json"], "no such file"),
]


@pytest.mark.parametrize(("args", "message"), _USAGE_ERRORS)
def test_a_usage_error_is_answered_before_the_numeric_stack_loads(
    tmp_path: Path, args: list[str], message: str
) -> None:
    probe = (
        "import sys\n"
        "from octoprint_impression.cli import main\n"
        f"code = main({args!r})\n"
        f"print(code, [m for m in {_NUMERIC!r} if m in sys.modules])\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert run.stdout.strip() == "2 []", (run.stdout, run.stderr)
    assert run.stderr.count("\n") == 1 and run.stderr.startswith("error: ")
    assert message in run.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv",
    [
        ["plan", "in.png", "--preview", "in.png"],
        ["plan", "in.png", "--preview", "-", "--stats", "-"],  # "-" is a file here too
        ["plan", "in.png", "--stats", "same", "--preview", "same"],
        ["simulate", "x.gcode", "--render", "x.gcode"],
        ["simulate", "x.gcode", "--image", "in.png", "--heatmap", "in.png"],
        ["simulate", "x.gcode", "--json", "j", "--render", "./j"],
        ["suggest", "in.png", "--spools", "spools.json", "--json", "in.png"],
        ["suggest", "in.png", "--spools", "spools.json", "--json", "spools.json"],
        ["convert", "in.png", "-o", "in.png"],
        ["convert", "in.png", "-o", "printer.json", "--settings", "printer.json"],
        ["calibrate", "swatches", "-o", "printer.json", "--settings", "printer.json"],
        ["calibrate", "swatches", "-o", "card.gcode", "--key", "card.gcode"],
    ],
)
def test_no_output_overwrites_an_input_or_another_output(
    argv: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    from octoprint_impression.cli import main

    monkeypatch.chdir(tmp_path)
    inputs = {"in.png": b"\x89PNG picture", "x.gcode": b"G1 X1\n", "spools.json": b"[]",
              "printer.json": b"{}"}  # fmt: skip
    for name, data in inputs.items():
        (tmp_path / name).write_bytes(data)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert "overwrite" in err[0] or "different file" in err[0]
    # Nothing written, nothing changed.
    assert sorted(os.listdir(tmp_path)) == sorted(inputs)
    for name, data in inputs.items():
        assert (tmp_path / name).read_bytes() == data


def test_settings_out_may_update_the_settings_file_in_place(tmp_path: Path) -> None:
    import argparse

    from octoprint_impression.cli import check_distinct_files

    settings = tmp_path / "printer.json"
    settings.write_text("{}")
    same = argparse.Namespace(photo=str(tmp_path / "card.jpg"), settings=str(settings),
                              settings_out=str(settings), json=None)  # fmt: skip
    check_distinct_files(same)  # no error: the documented in-place update


@pytest.mark.parametrize(
    "name, data, words",
    [
        ("u16.yaml", "image:\n  k: 4\n".encode("utf-16"), ["not UTF-8"]),
        ("bad.yaml", b"image:\n  k: [4\n", ["line 3, column 1", "expected"]),
    ],
)
def test_a_settings_file_that_cannot_be_read_gives_one_error_line(
    name: str, data: bytes, words: list[str], tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from octoprint_impression.cli import main

    settings = tmp_path / name
    settings.write_bytes(data)
    out = tmp_path / "x.gcode"
    image = tmp_path / "in.png"
    Image.new("RGB", (8, 8), (10, 20, 30)).save(image)
    assert main(["convert", str(image), "-o", str(out), "--settings", str(settings)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: settings file")
    for word in words:
        assert word in err[0]
    assert not out.exists()


def test_a_settings_file_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    from octoprint_impression.cli import load_settings

    for name in ("bom.json", "bom.yaml"):
        path = tmp_path / name
        text = '{"image": {"k": 4}}' if name.endswith("json") else "image:\n  k: 4\n"
        path.write_bytes(b"\xef\xbb\xbf" + text.encode())
        assert load_settings(str(path)).image.k == 4


def test_an_output_that_is_no_file_name_and_a_directory_as_input_are_refused_first(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    from octoprint_impression.cli import main

    image = tmp_path / "in.png"
    Image.new("RGB", (8, 8), (10, 20, 30)).save(image)
    (tmp_path / "adir").mkdir()
    cases = [
        (["convert", str(image), "-o", ""], "give a file name"),
        (["convert", str(image), "-o", str(tmp_path / "newdir") + "/"], "give a file name"),
        (["convert", str(tmp_path / "adir"), "-o", str(tmp_path / "x.gcode")], "is a directory"),
    ]
    for argv, words in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and words in err[0], err
    assert sorted(os.listdir(tmp_path)) == ["adir", "in.png"]
