"""``python -m octoprint_impression plan``: outputs, stats and bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from octoprint_impression.cli import main


@pytest.fixture()
def picture(tmp_path):
    rng = np.random.default_rng(3)
    arr = np.zeros((60, 90, 4), np.uint8)
    arr[..., 0] = np.linspace(0, 255, 90)[None, :]
    arr[..., 1] = np.linspace(255, 0, 60)[:, None]
    arr[..., 2] = rng.integers(0, 40, (60, 90))
    arr[..., 3] = 255
    arr[:10, :10, 3] = 0  # a transparent corner
    path = tmp_path / "picture.png"
    Image.fromarray(arr, "RGBA").save(path)
    return path


def test_plan_writes_preview_and_stats(tmp_path, picture, capsys):
    preview, stats = tmp_path / "out.png", tmp_path / "out.json"
    rc = main(
        ["plan", str(picture), "--width-mm", "18", "--preview", str(preview), "--stats", str(stats)]
    )
    assert rc == 0
    st = json.loads(stats.read_text())
    assert st["grid"] == [60, 90]
    assert st["width_mm"] == pytest.approx(18) and st["height_mm"] == pytest.approx(12)
    im = Image.open(preview)
    assert im.format == "PNG" and im.size == (90, 60)
    alpha = np.asarray(im.convert("RGBA"))[..., 3]  # a palette PNG: the viewer's pixels
    assert (alpha[:10, :10] == 0).all() and (alpha[20:, 20:] == 255).all()
    assert "grid 60×90" in capsys.readouterr().out


def test_height_settings_file_and_overrides(tmp_path, picture):
    settings = tmp_path / "s.json"
    settings.write_text(json.dumps({"image": {"k": 3}, "print": {"line_width_mm": 0.5}}))
    stats = tmp_path / "st.json"
    rc = main(
        [
            "plan",
            str(picture),
            "--height-mm",
            "15",
            "--settings",
            str(settings),
            "--set",
            "image.palette_mode=auto",
            "--stats",
            str(stats),
        ]
    )
    assert rc == 0
    st = json.loads(stats.read_text())
    assert st["grid"] == [60, 90] and st["cell_pitch_mm"] == 0.25
    assert st["palette_mode"] == "auto" and st["clusters"] <= 3


@pytest.mark.parametrize(
    ("content", "args", "message"),
    [
        (b"", [], "empty"),
        (b"hello, I am text", [], "not an image"),
        (None, ["--set", "image.k=40"], "image.k"),
        (None, ["--set", "nonsense"], "key=value"),
        (None, ["--width-mm", "900"], "does not fit"),
        (None, ["--settings", "/nonexistent/s.json"], "cannot read settings"),
    ],
)
def test_bad_input_exits_2_with_one_error_line_and_no_output(
    tmp_path, picture, capsys, content, args, message
):
    image = picture
    if content is not None:
        image = tmp_path / "bad.png"
        image.write_bytes(content)
    preview, stats = tmp_path / "p.png", tmp_path / "s.json"
    rc = main(["plan", str(image), *args, "--preview", str(preview), "--stats", str(stats)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]
    assert not preview.exists() and not stats.exists()
    assert not list(tmp_path.glob(".impression-*"))  # no half-written temporaries


def test_missing_image_and_unwritable_output(tmp_path, picture, capsys):
    assert main(["plan", str(tmp_path / "none.png")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["plan", str(picture), "--preview", str(tmp_path / "no" / "dir.png")]) == 2
    assert "no such directory" in capsys.readouterr().err


def test_real_process_prints_no_traceback(tmp_path):
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"\xff\xd8\xff\xe0 truncated")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "octoprint_impression",
            "plan",
            str(bad),
            "--stats",
            str(tmp_path / "s.json"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: ")
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "s.json").exists()
