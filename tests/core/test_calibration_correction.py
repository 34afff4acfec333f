"""The calibrated colour model: one card corrects every mix of a hotend it never saw.

Synthetic hotends (``tests/harness/hotends.py``: per-filament tinting
strengths, layered darkening, off-colour filaments and another mixing law)
print a 0.25 gamut card; the card is photographed at an angle under warm,
uneven light (``tests/harness/card_photos.py``), read back by
``measure_photo``, stored in the palette, and the mixes of the 10 % grid that
are not on the card are compared with what the hotend prints.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from harness.card_calibration import held_out_mixes, photographed_card
from harness.hotends import TEST_HOTENDS, Hotend
from octoprint_impression.core import color
from octoprint_impression.core.calibration.report import calibration_summary
from octoprint_impression.core.calibration.typed import apply_measurements, uncalibrated
from octoprint_impression.core.colorplan.planner import auto_candidates
from octoprint_impression.core.config import (
    Mix,
    Settings,
    settings_from_dict,
    settings_to_dict,
)
from octoprint_impression.core.palette import colour_model, gamut_mixes, palette_colors


def _photographed_card(hotend: Hotend, step: float = 0.25):
    """Settings calibrated from a photo of the hotend's gamut card, the read error, the card."""
    calibrated, read, _, grid = photographed_card(hotend, step)
    return calibrated, read, grid


@pytest.mark.parametrize("hotend", TEST_HOTENDS, ids=lambda h: h.name)
def test_one_photographed_card_corrects_the_mixes_between_its_squares(hotend):
    calibrated, read, grid = _photographed_card(hotend)
    held = held_out_mixes(calibrated, grid)
    assert len(held) == 60  # 66 mixes of the 10 % grid, 6 on the card (shares 0, 50, 100 %)
    truth = hotend.prints(held)
    after = color.delta_e00(colour_model(calibrated.palette).predict_lab(held), truth)
    before = color.delta_e00(
        colour_model(uncalibrated(calibrated.palette)).predict_lab(held), truth
    )
    print(f"{hotend.name}: read {np.median(read):.2f}; held-out median/p95 "
          f"{np.median(before):.1f}/{np.percentile(before, 95):.1f} -> "
          f"{np.median(after):.2f}/{np.percentile(after, 95):.2f}")  # fmt: skip
    assert np.median(read) <= 2.0
    assert np.median(after) <= 2.5 and np.percentile(after, 95) <= 6.0
    assert np.median(after) < 0.5 * np.median(before)


def test_the_calibration_is_exact_at_measured_mixes_and_the_prior_far_from_them():
    settings = Settings()
    prior = colour_model(settings.palette)
    near_cyan = [(1.0, 0.0, 0.0), (0.9, 0.1, 0.0), (0.9, 0.0, 0.1)]
    shifted = prior.predict_lab(near_cyan) + np.array([5.0, -8.0, 6.0])
    measured = {f"m{i}": tuple(lab) for i, lab in enumerate(shifted)}
    extra = [Mix(f"m{i}", r) for i, r in enumerate(near_cyan)]
    palette = apply_measurements(settings.palette, measured, extra_mixes=extra)
    model = colour_model(palette)
    assert color.delta_e00(model.predict_lab(near_cyan), shifted).max() < 0.05
    # Yellow and its neighbours are far from every measurement: the prior holds.
    far = [(0.0, 0.0, 1.0), (0.0, 0.2, 0.8), (0.1, 0.1, 0.8)]
    assert color.delta_e00(model.predict_lab(far), prior.predict_lab(far)).max() < 0.1
    # From the measurements to far away it moves smoothly: a 2.5 % ramp from
    # cyan to yellow steps hardly more than the prior's own ramp does.
    ramp = np.linspace(0, 1, 41)[:, None] * np.array([[-1.0, 0.0, 1.0]]) + np.array([[1.0, 0, 0]])
    lab, lab0 = model.predict_lab(ramp), prior.predict_lab(ramp)
    step, step0 = color.delta_e00(lab[1:], lab[:-1]), color.delta_e00(lab0[1:], lab0[:-1])
    assert step.max() < step0.max() + 1.5, (step.max(), step0.max())


def test_the_model_is_derived_from_the_stored_measurements_alone():
    calibrated, _, _ = _photographed_card(TEST_HOTENDS[0])
    ratios = np.array([m.normalised() for m in gamut_mixes(calibrated.palette, 0.1)])
    # Through the settings file and back: the same predictions, bit for bit.
    again = settings_from_dict(json.loads(json.dumps(settings_to_dict(calibrated))))
    assert again.palette.measurements == calibrated.palette.measurements
    a = colour_model(calibrated.palette).predict_lab(ratios)
    b = colour_model(dataclasses.replace(again.palette)).predict_lab(ratios)
    assert np.array_equal(a, b)
    summary = calibration_summary(calibrated.palette)
    assert summary["measured"] == 15 and summary["advice"] == "enough"
    loo = summary["leave_one_out"]
    assert loo["median_delta_e00"] < 0.5 * loo["prior_median_delta_e00"]


def test_every_colour_decision_reads_the_calibrated_model():
    hotend = TEST_HOTENDS[0]
    calibrated, _, _ = _photographed_card(hotend)
    model = colour_model(calibrated.palette)
    settings = dataclasses.replace(
        calibrated, image=dataclasses.replace(calibrated.image, auto_step=0.1)
    )
    # auto's candidates (the gamut it chooses from) and the palette swatches.
    cand = auto_candidates(settings)
    ratios = np.array([c.mix.normalised() for c in cand])
    assert np.allclose([c.lab for c in cand], model.predict_lab(ratios), atol=1e-6)
    truth = hotend.prints(ratios)
    uncal = auto_candidates(dataclasses.replace(settings, palette=uncalibrated(settings.palette)))
    assert np.median(color.delta_e00(np.array([c.lab for c in cand]), truth)) < 0.5 * np.median(
        color.delta_e00(np.array([c.lab for c in uncal]), truth)
    )
    swatches = palette_colors(calibrated.palette)
    six = np.array([m.mix.normalised() for m in swatches])
    assert np.allclose([m.lab for m in swatches], model.predict_lab(six), atol=1e-6)


def _mix_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "octoprint_impression", "mix", *args],
                          capture_output=True, text=True, timeout=120)  # fmt: skip


def test_mix_predict_with_settings_uses_the_printers_calibration(tmp_path):
    calibrated, _, _ = _photographed_card(TEST_HOTENDS[1])
    settings_file = tmp_path / "printer.json"
    settings_file.write_text(json.dumps(settings_to_dict(calibrated)))
    hexes = [i.color for i in calibrated.palette.inlets]
    recipes = [
        {"id": "r", "ratios": [0.3, 0.3, 0.4]},
        {"id": "h", "combinations": [{"hex": hexes[0], "ratio": 3}, {"hex": hexes[2], "ratio": 7}]},
    ]
    src = tmp_path / "recipes.jsonl"
    src.write_text("\n".join(json.dumps(r) for r in recipes) + "\n")
    out = tmp_path / "out.jsonl"
    run = _mix_cli("predict", str(src), "--settings", str(settings_file), "-o", str(out))
    assert run.returncode == 0, run.stderr
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["id"] for r in rows] == ["r", "h"]
    got = np.array([[r["predicted"][k] for k in "Lab"] for r in rows])
    truth = TEST_HOTENDS[1].prints([[0.3, 0.3, 0.4], [0.3, 0.0, 0.7]])
    prior = colour_model(uncalibrated(calibrated.palette)).predict_lab(
        [[0.3, 0.3, 0.4], [0.3, 0.0, 0.7]]
    )
    assert color.delta_e00(got, truth).max() < 2.0 < color.delta_e00(prior, truth).min()
    assert rows[0]["hex"] == color.lab_to_hex(got[0])
    # A bad line: one error line, exit 2, nothing written.
    src.write_text(json.dumps(recipes[0]) + "\n" + json.dumps({"ratios": [1, -1, 0]}) + "\n")
    out.unlink()
    bad = _mix_cli("predict", str(src), "--settings", str(settings_file), "-o", str(out))
    assert bad.returncode == 2 and bad.stderr.startswith("error: line 2")
    assert not out.exists()
    # Ratios need a palette to be ratios of.
    nopal = _mix_cli("predict", str(src), "-o", str(out))
    assert nopal.returncode == 2 and "line 1" in nopal.stderr and not out.exists()


def _resampled_lab(image, settings: Settings):
    from octoprint_impression.core.image.grid import grid_spec, resample

    rgb, paint = resample(image, grid_spec(image.source_size, settings))
    return color.srgb_to_lab(rgb), paint


@pytest.mark.parametrize("hotend", TEST_HOTENDS[:2], ids=lambda h: h.name)
def test_a_photograph_planned_with_the_card_is_near_the_hotends_floor(hotend):
    """The plan judged by what the hotend prints, against the best 6 of its true gamut."""
    import os

    import skimage

    from octoprint_impression.core.colorplan.planner import make_color_plan
    from octoprint_impression.core.image.io import load_image
    from octoprint_impression.core.image.mapping import choose_mixes

    calibrated, _, _ = _photographed_card(hotend)
    settings = dataclasses.replace(
        calibrated, placement=dataclasses.replace(calibrated.placement, width_mm=60.0)
    )
    path = os.path.join(os.path.dirname(skimage.__file__), "data", "astronaut.png")
    image = load_image(path, max_pixels=10**9)
    lab, paint = _resampled_lab(image, settings)

    def printed(s: Settings) -> float:
        plan = make_color_plan(image, s)
        true_mix = hotend.prints([m.mix.normalised() for m in plan.mixes])
        painted = (plan.cells >= 0) & paint
        return float(color.delta_e00(lab[painted], true_mix[plan.cells[painted]]).mean())

    cells = lab[paint]
    gamut = hotend.prints([m.normalised() for m in gamut_mixes(settings.palette, 0.1)])
    chosen, _ = choose_mixes(cells, np.ones(len(cells)), gamut, settings.image.k)
    floor = float(color.delta_e00(cells[:, None, :], gamut[chosen][None]).min(axis=1).mean())
    after = printed(settings)
    before = printed(dataclasses.replace(settings, palette=uncalibrated(settings.palette)))
    print(f"{hotend.name}: {before / floor:.2f} -> {after / floor:.2f} x the floor")
    assert after <= 1.25 * floor


def test_the_loaded_filaments_keep_their_calibration_in_the_spool_suggestion():
    from octoprint_impression.core.config import PaletteParams, Spool
    from octoprint_impression.core.palette import carry_calibration
    from octoprint_impression.core.suggest import palette_for_spools

    calibrated, _, _ = _photographed_card(TEST_HOTENDS[0])
    inlets = calibrated.palette.inlets
    # The same three filaments as spools, in another order, and a set with another filament.
    same = palette_for_spools([Spool(i.name, i.color) for i in (inlets[2], inlets[0], inlets[1])])
    other = palette_for_spools([Spool("W", "#f0f0f0"), Spool(inlets[0].name, inlets[0].color),
                                Spool(inlets[1].name, inlets[1].color)])  # fmt: skip
    carried = carry_calibration(same, calibrated.palette)
    mix = np.array([[0.2, 0.5, 0.3]])  # Y, C, M in the spool order
    expected = colour_model(calibrated.palette).predict_lab(mix[:, [1, 2, 0]])
    assert np.allclose(colour_model(carried).predict_lab(mix), expected, atol=1e-6)
    assert carry_calibration(other, calibrated.palette) == other
    assert isinstance(carried, PaletteParams) and len(carried.measurements) == 15


def test_typed_gamut_card_colours_are_stored_and_a_bad_step_is_one_error_line(tmp_path, capsys):
    from octoprint_impression.cli import main

    out = tmp_path / "printer.json"
    code = main(["calibrate", "measure", "--gamut", "0.25", "--color", "C25+M75=lab(40,50,-20)",
                 "--color", "C=#1090d0", "--settings-out", str(out)])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    palette = settings_from_dict(json.loads(out.read_text())).palette
    assert [(m.name, m.ratios) for m in palette.measurements] == [("C25+M75", (0.25, 0.75, 0.0))]
    assert {m.name: m.measured_color for m in palette.mixes}["C"] == "#1090d0"
    model = colour_model(palette)
    assert (
        color.delta_e00(model.predict_lab([[0.25, 0.75, 0.0]])[0], np.array([40, 50, -20])) < 0.05
    )
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "measure", "--gamut", "0", "--color", "C=#1090d0"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("error: argument --gamut")
