"""``python -m octoprint_impression mix predict`` through the real command line."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from octoprint_impression.core import color, mixing

DATA = os.path.join(os.path.dirname(__file__), "..", "data", "filament-mixes")


def _cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "octoprint_impression", "mix", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


RECIPES = [
    {
        "id": "c+m",
        "combinations": [{"hex": "#00a0e0", "ratio": 0.5}, {"hex": "#e0007a", "ratio": 0.5}],
    },
    {"combinations": [{"hex": "#ffe000", "ratio": 3}, {"hex": "#00A0E0", "ratio": 1}]},
    {"note": "pure", "combinations": [{"hex": "#e0007a", "ratio": 1}]},
]


def test_predicts_a_file_and_passes_other_keys_through(tmp_path):
    src = tmp_path / "recipes.jsonl"
    src.write_text("\n".join(json.dumps(r) for r in RECIPES) + "\n\n")
    out = tmp_path / "out.jsonl"
    run = _cli("predict", str(src), "-o", str(out))
    assert run.returncode == 0, run.stderr
    assert run.stderr == ""
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(rows) == 3
    assert rows[0]["id"] == "c+m" and rows[2]["note"] == "pure"
    for row, recipe in zip(rows, RECIPES):
        assert row["combinations"] == recipe["combinations"]
        hexes = [c["hex"] for c in recipe["combinations"]]
        ratios = [c["ratio"] for c in recipe["combinations"]]
        want = mixing.predict_lab(hexes, np.array([ratios]))[0]
        got = np.array([row["predicted"][k] for k in "Lab"])
        assert np.abs(got - want).max() < 0.01
        assert row["predicted_hex"] == color.lab_to_hex(got) or (
            color.delta_e00(
                color.srgb_to_lab(np.array(color.hex_to_rgb(row["predicted_hex"]))), got
            )
            < 1
        )
    # A pure filament prints its own colour; cyan + magenta is a blue-violet.
    assert row["predicted_hex"] == "#e0007a"
    hue = np.degrees(np.arctan2(rows[0]["predicted"]["b"], rows[0]["predicted"]["a"])) % 360
    assert 240 < hue < 330


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("{not json", "not JSON"),
        ('{"combinations": [{"hex": "#12345", "ratio": 1}]}', "not a hex colour"),
        ('{"combinations": [{"hex": "#123456", "ratio": -1}]}', ">= 0"),
        (
            '{"combinations": [{"hex": "#123456", "ratio": 0}, {"hex": "#654321", "ratio": 0}]}',
            "all zero",
        ),  # fmt: skip
        ('{"combinations": [{"hex": "#123456", "ratio": "half"}]}', "not a number"),
        ('{"combinations": []}', "non-empty list"),
        (
            '{"combinations": [{"hex": "#123456", "ratio": 1e308}, {"hex": "#654321", "ratio": 1e308}]}',
            "scale them down",
        ),  # fmt: skip
        ("[1, 2]", "JSON object"),
    ],
)
def test_a_bad_line_stops_with_its_number_and_no_output(tmp_path, line, message):
    src = tmp_path / "recipes.jsonl"
    src.write_text(json.dumps(RECIPES[0]) + "\n\n" + line + "\n" + json.dumps(RECIPES[1]) + "\n")
    out = tmp_path / "out.jsonl"
    run = _cli("predict", str(src), "-o", str(out))
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1, run.stderr
    assert lines[0].startswith("error: line 3: ") and message in lines[0]
    assert "Traceback" not in run.stderr
    assert not out.exists()
    assert os.listdir(tmp_path) == ["recipes.jsonl"]  # no temporary left behind either


def test_one_mix_for_a_person():
    run = _cli(
        "predict", "--inlet", "#00a0e0", "--inlet", "#e0007a", "--ratio", "50", "--ratio", "50"
    )
    assert run.returncode == 0, run.stderr
    want = mixing.predict_lab(["#00a0e0", "#e0007a"], np.array([[1.0, 1.0]]))[0]
    assert color.lab_to_hex(want) in run.stdout
    assert "50 % #00a0e0 + 50 % #e0007a" in run.stdout
    assert f"L {want[0]:.1f}" in run.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--inlet", "#00a0e0", "--inlet", "#e0007a", "--ratio", "50"], "one each"),
        (["--inlet", "blue", "--ratio", "1"], "not a hex colour"),
        (["--inlet", "#00a0e0", "--ratio", "-2"], ">= 0"),
        (["--inlet", "#00a0e0", "--ratio", "0"], "all zero"),
        (
            ["--inlet", "#00a0e0", "--inlet", "#e0007a", "--ratio", "1e308", "--ratio", "1e308"],
            "scale them down",
        ),  # fmt: skip
        ([], "at least one --inlet"),
        (["missing.jsonl", "-o", "out.jsonl"], "no such file"),
    ],
)
def test_bad_command_lines(tmp_path, args, message):
    run = _cli("predict", *args, cwd=tmp_path)
    assert run.returncode == 2
    assert run.stderr.startswith("error: ") and message in run.stderr
    assert "Traceback" not in run.stderr
    assert os.listdir(tmp_path) == []


def test_the_data_set_itself_is_a_valid_recipes_file(tmp_path):
    out = tmp_path / "out.jsonl"
    src = os.path.join(DATA, "fitting-set.jsonl")
    run = _cli("predict", src, "-o", str(out))
    assert run.returncode == 0, run.stderr
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(rows) == 145
    de = [
        float(
            color.delta_e00(
                np.array([r["predicted"][k] for k in "Lab"]), np.array([r["lab"][k] for k in "Lab"])
            )
        )
        for r in rows
        if len(r["combinations"]) > 1
    ]
    # In sample (the model's few constants were fitted to these): the target
    # holds out of sample in benchmarks/bench_mixing.py; here it must hold at least.
    assert np.median(de) < 5.5
