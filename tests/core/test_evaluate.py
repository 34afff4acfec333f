"""Fidelity figures against the source image, the whole pipeline, and the simulate CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

from octoprint_impression.cli import main
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.image.io import LoadedImage
from octoprint_impression.core.simulate import SimParams, evaluate

AREA = math.pi * 0.875**2
CYAN, MAGENTA = "#00a0e0", "#e0007a"


def settings(**extra):
    """10 mm painting centred on the default bed: (95, 95)..(105, 105);
    the two mixes carry measured colours equal to the image's pixels."""
    data = {
        "placement": {"width_mm": 10},
        "palette": {
            "mixes": [
                {"name": "C", "ratios": [1, 0, 0], "measured_color": CYAN},
                {"name": "M", "ratios": [0, 1, 0], "measured_color": MAGENTA},
            ]
        },
    }
    for key, value in extra.items():
        data.setdefault(key, {}).update(value)
    return settings_from_dict(data)


def filled(x0: float, x1: float, y0: float = 95.0, y1: float = 105.0) -> list[tuple[float, float]]:
    """Boustrophedon line centres filling [x0, x1] × [y0, y1] with 0.4 mm lines."""
    pts = []
    y = y0 + 0.2
    k = 0
    while y < y1:
        a, b = (x0 + 0.2, x1 - 0.2) if k % 2 == 0 else (x1 - 0.2, x0 + 0.2)
        pts += [(a, y), (b, y)]
        y += 0.4
        k += 1
    return pts


def job(regions: list[tuple[str, int, list[tuple[float, float]]]]) -> str:
    """Marlin v-tools G-code: each region a section with its own path."""
    out = ["G28", "G90", "M83", "M163 S0 P1", "M163 S1 P0", "M163 S2 P0", "M164 S0"]
    out += ["M163 S0 P0", "M163 S1 P1", "M163 S2 P0", "M164 S1", ";LAYER:0", "G1 Z0.2 F600"]
    for name, tool, pts in regions:
        out += [f";MIX:{name}", f"T{tool}", f"G0 X{pts[0][0]:.3f} Y{pts[0][1]:.3f} F9000"]
        for (ax, ay), (bx, by) in zip(pts, pts[1:]):
            e = math.hypot(bx - ax, by - ay) * 0.08 / AREA
            out.append(f"G1 X{bx:.3f} Y{by:.3f} E{e:.6f} F2400")
    return "\n".join(out) + "\n"


def image(left: str, right: str, size: int = 50) -> LoadedImage:
    rgb = np.zeros((size, size, 3), np.uint8)
    for sl, hx in ((slice(0, size // 2), left), (slice(size // 2, size), right)):
        rgb[:, sl] = [int(hx[i : i + 2], 16) for i in (1, 3, 5)]
    return LoadedImage.from_array(rgb)


def test_a_perfect_print_has_zero_delta_e_and_full_coverage():
    gcode = job([("C", 0, filled(95, 105))])
    ev = evaluate(gcode, settings(), image(CYAN, CYAN))
    top = ev.figures["top"]
    assert top["delta_e"]["mean"] == pytest.approx(0, abs=1e-6)
    assert top["delta_e"]["p95"] == pytest.approx(0, abs=1e-6)
    assert top["coverage"] > 0.995
    assert top["overpaint"] < 0.005
    assert ev.figures["ceiling"]["mean"] == pytest.approx(0, abs=1e-6)


def test_two_halves_transition_shows_only_in_the_prediction():
    gcode = job([("C", 0, filled(95, 100)), ("M", 1, filled(100, 105))])
    img = image(CYAN, MAGENTA)
    exact = evaluate(gcode, settings(), img, SimParams(chamber_mm3=0.0))
    # Only the pixels on the boundary differ (the source is sampled bilinearly).
    assert exact.figures["top"]["delta_e"]["p95"] == pytest.approx(0, abs=0.05)
    assert exact.figures["top"]["delta_e"]["mean"] < 1
    assert exact.figures["wrong_color_mm2"] == 0
    lag = evaluate(gcode, settings(), img, SimParams(chamber_mm3=2.0))
    top = lag.figures["top"]
    # 2 mm³ of cyan lands on the magenta half: 25 mm of line, 10 mm².
    assert lag.figures["wrong_color_mm2"] == pytest.approx(10.0, abs=0.01)
    assert top["wrong_share"] == pytest.approx(10.0 / 100.0, abs=0.01)
    assert top["delta_e"]["mean"] > 1.0
    assert top["delta_e_intended"]["mean"] < 1
    # Wrong pixels carry the cyan/magenta ΔE00, right ones zero.
    de = lag.maps["delta_e_top"]
    wrong = lag.sim.renders["top"].wrong
    assert np.nanmin(de[wrong]) > 30
    assert np.nanpercentile(de[~wrong & ~np.isnan(de)], 95) < 0.05


def test_mirrored_painting_is_compared_with_the_mirrored_image():
    gcode = job([("M", 1, filled(95, 100)), ("C", 0, filled(100, 105))])
    img = image(CYAN, MAGENTA)
    mirrored = evaluate(gcode, settings(placement={"mirror": True}), img, SimParams(chamber_mm3=0))
    plain = evaluate(gcode, settings(), img, SimParams(chamber_mm3=0))
    assert mirrored.figures["top"]["delta_e"]["p95"] == pytest.approx(0, abs=0.05)
    assert plain.figures["top"]["delta_e"]["mean"] > 30


def test_pipeline_six_squares_end_to_end(tmp_path):
    """The paper's six squares through convert, then simulated: no long
    unretracted travel, nearly full coverage, switch-ahead never worse."""
    from octoprint_impression.core.palette import palette_colors
    from octoprint_impression.core.pipeline import convert

    base = settings_from_dict({"placement": {"width_mm": 30}})
    colours = [m.rgb_hex for m in palette_colors(base.palette)]
    rgb = np.zeros((40, 60, 3), np.uint8)
    for i, hx in enumerate(colours):
        r, c = divmod(i, 3)
        rgb[r * 20 : (r + 1) * 20, c * 20 : (c + 1) * 20] = [
            int(hx[k : k + 2], 16) for k in (1, 3, 5)
        ]
    img = LoadedImage.from_array(rgb)
    wrong = {}
    for ahead in (True, False):
        s = base if ahead else settings_from_dict(
            {"placement": {"width_mm": 30}, "switch_ahead": {"points_single": 0, "points_mixed": 0}}
        )  # fmt: skip
        out = tmp_path / f"six-{ahead}.gcode"
        convert(img, s, out)
        ev = evaluate(out.read_text(), s, img, SimParams(chamber_mm3=1.0))
        f = ev.figures
        assert f["travels_over_2mm_unretracted"] == 0
        assert f["top"]["coverage"] > 0.9
        assert f["top"]["delta_e_intended"]["mean"] < 3
        wrong[ahead] = f["wrong_color_mm2"]
    assert wrong[True] <= wrong[False]
    assert wrong[False] > 0


# --------------------------------------------------------------------------- CLI


@pytest.fixture()
def files(tmp_path):
    g = tmp_path / "job.gcode"
    g.write_text(job([("C", 0, filled(95, 100)), ("M", 1, filled(100, 105))]))
    src = tmp_path / "src.png"
    Image.fromarray((image(CYAN, MAGENTA).rgb * 255).round().astype(np.uint8)).save(src)
    cfg = tmp_path / "settings.json"
    from octoprint_impression.core.config import settings_to_dict

    cfg.write_text(json.dumps(settings_to_dict(settings())))
    return tmp_path, g, src, cfg


def test_cli_writes_figures_and_renders(files, capsys):
    d, g, src, cfg = files
    code = main(
        [
            "simulate", str(g), "--image", str(src), "--settings", str(cfg),
            "--json", str(d / "f.json"), "--render", str(d / "top.png"),
            "--heatmap", str(d / "de.png"), "--chamber-mm3", "2",
        ]
    )  # fmt: skip
    assert code == 0
    fig = json.loads((d / "f.json").read_text())
    assert fig["wrong_color_mm2"] == pytest.approx(10.0, abs=0.01)
    assert fig["top"]["coverage"] > 0.99
    assert [t["purge_mm3"] for t in fig["purge_tower"]] == [2.0, 60.0, 90.0, 100.0]
    top = Image.open(d / "top.png")
    assert top.mode == "RGBA" and top.size == (80, 80)
    assert Image.open(d / "de.png").size == (80, 80)
    assert "wrong colour 10.0 mm²" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["missing.gcode"], "no such file"),
        (["{g}", "--heatmap", "{d}/h.png"], "--heatmap needs --image"),
        (["{g}", "--json", "{d}/nodir/f.json"], "no such directory"),
        (["{g}", "--chamber-mm3", "-1"], "--chamber-mm3"),
        (["{g}", "--set", "palette.mixes=3"], "palette.mixes"),
        (["{empty}"], "extrudes no painting"),
        # one extruding move edited far off the bed: the render would be millions of px wide
        (["{far}"], "move off the bed"),
    ],
)
def test_cli_bad_input_is_one_error_line_and_no_output(files, capsys, argv, message):
    d, g, _src, _cfg = files
    empty = d / "empty.gcode"
    empty.write_text("G28\nG1 X10\n")
    far = d / "far.gcode"
    lines = g.read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("G1 X") and " E" in line)
    lines[at] = "G1 X900000 Y100 E0.5 F2400"
    far.write_text("\n".join(lines) + "\n")
    args = [a.format(g=g, d=d, empty=empty, far=far) for a in argv]
    code = main(["simulate", *args, "--render", str(d / "r.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error:") and message in err[0]
    assert not (d / "r.png").exists()


@pytest.mark.parametrize("dialect", ["marlin-vtools", "marlin-direct", "reprapfirmware", "kalico"])
def test_block_reader_equals_line_by_line_reading(tmp_path, dialect):
    """Runs of plain moves are parsed with numpy at once; the same file read
    line by line (lower-case commands take that path) gives the same moves."""
    from octoprint_impression.core.pipeline import convert
    from octoprint_impression.core.simulate import read_gcode

    rng = np.random.default_rng(1)
    rgb = np.kron(rng.integers(0, 255, (4, 4, 3)), np.ones((10, 10, 1))).astype(np.uint8)
    s = settings_from_dict({"placement": {"width_mm": 16}, "machine": {"dialect": dialect}})
    out = tmp_path / "job.gcode"
    convert(LoadedImage.from_array(rgb), s, out)
    text = out.read_text()
    fast = read_gcode(text)
    slow = read_gcode(text.replace("G1 ", "g1 ").replace("G0 ", "g0 "))
    assert fast.n > 100 and fast.mixes == slow.mixes
    for key in ("start", "end", "e", "feed_mm_s", "mix", "layer", "section", "kind", "line"):
        np.testing.assert_array_equal(getattr(fast, key), getattr(slow, key), err_msg=key)


def test_cli_takes_the_painting_size_from_the_header(files, tmp_path):
    d, g, src, _cfg = files
    body = g.read_text()
    cfg = tmp_path / "palette.json"
    cfg.write_text(json.dumps({"palette": {"mixes": [
        {"name": "C", "ratios": [1, 0, 0], "measured_color": CYAN},
        {"name": "M", "ratios": [0, 1, 0], "measured_color": MAGENTA},
    ]}}))  # fmt: skip
    header = ";painting: 10.0 x 10.0 mm on a 200 x 200 mm bed, mirror: no, strategy: contour\n"
    for name, text, covered in (("with", header + body, True), ("without", body, False)):
        path = d / f"{name}.gcode"
        path.write_text(text)
        out = d / f"{name}.json"
        code = main(["simulate", str(path), "--image", str(src), "--settings", str(cfg),
                     "--json", str(out), "--chamber-mm3", "0"])  # fmt: skip
        assert code == 0
        top = json.loads(out.read_text())["top"]
        # Without the header the default placement fits the bed: 180 mm wide.
        assert (top["coverage"] > 0.99) is covered
        assert (top["delta_e"]["p95"] < 0.05) is covered
