"""The rendering intents and the spool suggestion, on pictures with known answers."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from octoprint_impression.core import color
from octoprint_impression.core.colorplan.planner import auto_candidates, make_color_plan
from octoprint_impression.core.config import Spool, settings_from_dict
from octoprint_impression.core.errors import ConfigError
from octoprint_impression.core.image.io import LoadedImage
from octoprint_impression.core.image.mapping import fit_perceptual
from octoprint_impression.core.suggest import palette_for_spools, suggest_spools


def _blocks(colors_lab: list, size: int = 20) -> LoadedImage:
    img = np.zeros((size, size * len(colors_lab), 3), np.float32)
    for i, lab in enumerate(colors_lab):
        img[:, i * size : (i + 1) * size] = color.lab_to_srgb(np.asarray(lab, float))
    return LoadedImage.from_array(img)


@pytest.mark.parametrize("intent", ["perceptual", "colorimetric"])
def test_an_in_gamut_picture_comes_out_within_a_small_delta_e(intent):
    settings = settings_from_dict({"placement": {"width_mm": 24}, "image": {"intent": intent}})
    gamut = {m.name: m.lab for m in auto_candidates(settings)}
    # Six colours the default inlets can mix, light to dark, several hues.
    names = ["Y", "C", "M", "C30+Y70", "M60+Y40", "C40+M30+Y30"]
    plan = make_color_plan(_blocks([gamut[n] for n in names]), settings)
    assert sorted(m.name for m in plan.mixes) == sorted(names)
    assert plan.stats["mean_delta_e00"] < 1.0


def test_perceptual_keeps_the_lightness_order_of_a_grey_ramp():
    # 24 mm square: each step of the plan is a region of 60 mm² or more, not one the
    # cleanup may merge into a look-alike neighbour (image.merge_area_mm2); on a strip
    # 2.4 mm tall every step is under that bound and the lightest and darkest merge.
    ramp = np.repeat(np.linspace(0.0, 1.0, 120, dtype=np.float32)[None, :, None], 120, axis=0)
    image = LoadedImage.from_array(np.repeat(ramp, 3, axis=2))
    # The smoothing off: this is about the intents, not the cleanup of their plans.
    base = {"placement": {"width_mm": 24}, "image": {"superpixel_size_px": 8, "border_cost": 0}}
    perceptual = make_color_plan(image, settings_from_dict(base))
    colorimetric = make_color_plan(
        image, settings_from_dict({**base, "image": {**base["image"], "intent": "colorimetric"}})
    )

    def lightness_by_column(plan):
        mix_l = np.array([m.lab[0] for m in plan.mixes])
        return mix_l[plan.cells].mean(axis=0)

    lp = lightness_by_column(perceptual)
    # Left to right the plan never gets darker, and it uses several steps of lightness.
    assert (np.diff(lp) >= -1e-6).all()
    assert len(perceptual.mixes) >= 4
    lc = lightness_by_column(colorimetric)
    # The colorimetric plan piles the darks (and lights) beyond the gamut onto its ends;
    # the perceptual one spreads the ramp over more of the printable range, more linearly.
    assert np.ptp(lp) >= np.ptp(lc) - 1e-9
    position = np.arange(lp.size)
    assert np.corrcoef(lp, position)[0, 1] > np.corrcoef(lc, position)[0, 1] + 0.05


def test_the_perceptual_map_compresses_lightness_into_the_gamut_and_keeps_hue():
    gamut = np.array([m.lab for m in auto_candidates(settings_from_dict({}))])
    samples = np.array([[2.0, 0, 0], [50, 60, 10], [98, 0, 0], [60, -20, -30]])
    pmap = fit_perceptual(samples, np.ones(4), gamut)
    out = pmap(samples)
    lo, hi = gamut[:, 0].min(), gamut[:, 0].max()
    assert (out[:, 0] >= lo - 1e-6).all() and (out[:, 0] <= hi + 1e-6).all()
    assert np.all(np.diff(out[[0, 1, 2], 0]) > 0)  # order of lightness kept
    hue_in = np.arctan2(samples[1:, 2], samples[1:, 1])
    hue_out = np.arctan2(out[1:, 2], out[1:, 1])
    chroma_in = np.hypot(samples[1:, 1], samples[1:, 2])
    keep = chroma_in > 1
    assert np.allclose(hue_in[keep], hue_out[keep], atol=1e-9)


SPOOL_COLOURS = [
    ("Cyan", "#00a0e0"),
    ("Magenta", "#e0007a"),
    ("Yellow", "#ffe000"),
    ("Black", "#202020"),
    ("White", "#f4f4f4"),
    ("Red", "#d0202a"),
    ("Green", "#20a040"),
    ("Blue", "#1840b0"),
    ("Brown", "#6a4020"),
    ("Pink", "#f090b8"),
    ("Grey", "#808080"),
    ("Orange", "#f07818"),
]


def test_the_suggestion_finds_the_planted_set_among_decoys():
    spools = [Spool(n, h) for n, h in SPOOL_COLOURS]
    planted = ("Blue", "Pink", "Brown")
    hexes = dict(SPOOL_COLOURS)
    image = _blocks([color.srgb_to_lab(np.array(color.hex_to_rgb(hexes[n]))) for n in planted])
    settings = settings_from_dict({"placement": {"width_mm": 30}})
    result = suggest_spools(image, spools, settings, inlets=3, top=3)
    best = result.sets[0]
    assert set(best.names) == set(planted)
    assert best.mean_delta_e00 < 1.0
    assert result.sets[1].mean_delta_e00 > best.mean_delta_e00
    assert result.stats["sets_total"] == 220 == result.stats["sets_screened"]
    assert [i.name for i in best.palette.inlets] == list(best.names)
    assert best.thumbnail.dtype == np.uint8 and best.thumbnail.shape[2] == 4
    # Four inlets: the planted three plus any fourth come first.
    four = suggest_spools(image, spools, settings, inlets=4, top=2)
    assert set(planted) <= set(four.sets[0].names)


def test_a_measured_spool_colour_wins_and_bad_requests_are_refused():
    spools = [Spool("A", "#ff0000", measured_color="#00ff00"), Spool("B", "#0000ff")]
    palette = palette_for_spools(spools)
    assert palette.inlets[0].color == "#00ff00"
    assert [m.name for m in palette.mixes] == ["A", "B", "A+B"]
    image = _blocks([[50, 0, 0]])
    settings = settings_from_dict({"placement": {"width_mm": 10}})
    with pytest.raises(ConfigError, match="at least 3 spools"):
        suggest_spools(image, spools, settings, inlets=3)
    with pytest.raises(ConfigError, match="2 to 5 inlets"):
        suggest_spools(image, spools, settings, inlets=6)


def test_cli_suggest_prints_a_table_and_writes_json(tmp_path):
    hexes = dict(SPOOL_COLOURS)
    planted = ("Green", "White", "Red")
    img = _blocks([color.srgb_to_lab(np.array(color.hex_to_rgb(hexes[n]))) for n in planted])
    from PIL import Image

    path = tmp_path / "three.png"
    Image.fromarray(np.rint(img.rgb * 255).astype(np.uint8)).save(path)
    spools = tmp_path / "spools.json"
    spools.write_text(json.dumps([{"name": n, "color": h} for n, h in SPOOL_COLOURS]))
    out = tmp_path / "out.json"
    cmd = [sys.executable, "-m", "octoprint_impression", "suggest", str(path)]
    run = subprocess.run(
        [*cmd, "--spools", str(spools), "--top", "2", "--json", str(out), "--width-mm", "30"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert "220 sets of 3 from 12 spools" in run.stdout
    data = json.loads(out.read_text())
    assert set(data["sets"][0]["spools"]) == set(planted)
    assert len(data["sets"]) == 2 and data["sets"][0]["palette"]["inlets"]
    bad = tmp_path / "bad.json"
    bad.write_text('{"spools": [{"name": "x", "color": "nope"}]}')
    run = subprocess.run(
        [*cmd, "--spools", str(bad), "--json", str(tmp_path / "no.json")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2 and run.stderr.startswith("error: ")
    assert "Traceback" not in run.stderr and not (tmp_path / "no.json").exists()
