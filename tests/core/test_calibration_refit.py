"""The mixing model refitted to a measured swatch card predicts the other mixes better.

The "printer" here is not our model: its filaments print other colours than
the ones typed into the palette, and its mixing law has other constants than
the plugin's (a third of it additive, the stripes of a passive chamber, and
every filament scattering alike), which a refit of the inlet colours cannot
reproduce exactly.  The six squares of the paper's card are "measured" from it
(with noise); the mixes of a 0.25 ratio grid that are not on the card are
held out.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from octoprint_impression.core import color
from octoprint_impression.core.calibration.refit import model_lab, refit_palette
from octoprint_impression.core.calibration.typed import apply_measurements
from octoprint_impression.core.config import Settings
from octoprint_impression.core.errors import ConfigError
from octoprint_impression.core.mixing import DEFAULT_MODEL, predict_lab_linear
from octoprint_impression.core.palette import gamut_mixes, palette_colors, predict_lab

TRUE_INLETS = ["#1a88c0", "#c8206a", "#f2cc30"]
ADDITIVE_SHARE = 0.35


PRINTER = dataclasses.replace(DEFAULT_MODEL, additive_share=ADDITIVE_SHARE, scatter_power=0.0)


def printed_lab(ratios) -> np.ndarray:
    true_lin = np.array([color.srgb_to_linear(np.array(color.hex_to_rgb(h))) for h in TRUE_INLETS])
    return predict_lab_linear(true_lin, np.asarray(ratios, float), PRINTER)


@pytest.fixture(scope="module")
def card():
    palette = Settings().palette
    rng = np.random.default_rng(0)
    lab = printed_lab([m.ratios for m in palette.mixes]) + rng.normal(0, 0.3, (6, 3))
    return palette, {m.name: tuple(v) for m, v in zip(palette.mixes, lab)}


def test_model_lab_is_the_palettes_model():
    palette = Settings().palette
    lin = np.array(
        [color.srgb_to_linear(np.array(color.hex_to_rgb(i.color))) for i in palette.inlets]
    )
    mixes = gamut_mixes(palette, 0.25)
    ours = model_lab(lin, np.array([m.ratios for m in mixes]))
    theirs = np.array([predict_lab(palette, m.ratios) for m in mixes])
    assert np.abs(ours - theirs).max() < 1e-6


def test_refit_lowers_the_error_on_held_out_mixes(card):
    palette, measured = card
    result = refit_palette(palette, measured)
    on_card = {tuple(np.round(m.normalised(), 6)) for m in palette.mixes}
    held = [
        m for m in gamut_mixes(palette, 0.25) if tuple(np.round(m.normalised(), 6)) not in on_card
    ]
    assert len(held) == 9
    truth = printed_lab([m.ratios for m in held])
    before = color.delta_e00(np.array([predict_lab(palette, m.ratios) for m in held]), truth)
    after = color.delta_e00(np.array([predict_lab(result.palette, m.ratios) for m in held]), truth)
    print(f"held-out ΔE00 mean {before.mean():.2f} -> {after.mean():.2f}, "
          f"max {before.max():.2f} -> {after.max():.2f}")  # fmt: skip
    assert after.mean() < 0.5 * before.mean()
    assert after.max() < before.max()
    # And on the card itself.
    assert result.mean_after < 0.5 * result.mean_before
    assert [m["name"] for m in result.mixes] == list(measured)


def test_the_refit_palette_feeds_the_pipeline_and_measurements_still_win(card):
    palette, measured = card
    result = refit_palette(palette, measured)
    stored = apply_measurements(result.palette, {"C": measured["C"]}, date="2026-12-13")
    colours = {m.name: m for m in palette_colors(stored)}
    assert colours["C"].measured and not colours["M"].measured
    assert np.allclose(colours["C"].lab, measured["C"], atol=0.01)
    # An unmeasured mix takes the refitted inlets' prediction (C's measurement,
    # far across the simplex, moves pure M by a negligible 1e-5 of its residual).
    assert colours["M"].lab == pytest.approx(predict_lab(result.palette, (0, 1, 0)), abs=1e-3)


def test_refit_defaults_to_the_stored_measurements_and_needs_one(card):
    palette, measured = card
    stored = apply_measurements(palette, measured)
    assert refit_palette(stored).mean_after == pytest.approx(
        refit_palette(palette, measured).mean_after, abs=0.01
    )
    with pytest.raises(ConfigError, match="no measured colour"):
        refit_palette(palette)
    with pytest.raises(ConfigError, match="no mix named"):
        refit_palette(palette, {"nope": "#123456"})


def test_one_measured_filament_moves_only_its_inlet():
    palette = Settings().palette
    result = refit_palette(palette, {"C": "#2080b0"})
    before = {i["name"]: i["before_hex"] for i in result.inlets}
    after = {i["name"]: i["after_hex"] for i in result.inlets}
    assert after["Cyan"] != before["Cyan"]
    assert after["Magenta"] == before["Magenta"] and after["Yellow"] == before["Yellow"]
    assert result.mixes[0]["after_delta_e00"] < 1.0


def test_grid_mixes_outside_the_palette_feed_the_fit():
    # Only the mixes of a 0.25 gamut card that are NOT in the palette are measured;
    # the refit must still bring the palette's own six closer.
    palette = Settings().palette
    on_card = {tuple(np.round(m.normalised(), 6)) for m in palette.mixes}
    grid = [
        m for m in gamut_mixes(palette, 0.25) if tuple(np.round(m.normalised(), 6)) not in on_card
    ]
    lab = printed_lab([m.ratios for m in grid])
    result = refit_palette(palette, {m.name: tuple(v) for m, v in zip(grid, lab)}, extra_mixes=grid)
    truth = printed_lab([m.ratios for m in palette.mixes])
    before = color.delta_e00(
        np.array([predict_lab(palette, m.ratios) for m in palette.mixes]), truth
    )
    after = color.delta_e00(
        np.array([predict_lab(result.palette, m.ratios) for m in palette.mixes]), truth
    )
    print(f"palette mixes from grid-only measurements: ΔE00 mean {before.mean():.2f} -> "
          f"{after.mean():.2f}")  # fmt: skip
    assert after.mean() < 0.6 * before.mean()
    with pytest.raises(ConfigError, match="no mix named"):
        refit_palette(palette, {grid[0].name: tuple(lab[0])})  # not in the palette, not extra


def test_measurements_read_from_the_wrong_squares_are_refused_not_refitted():
    # A gamut card read one square off (a photo whose first corner was missed): each
    # colour is its neighbour's.  The refit would turn an inlet into another colour, so it
    # is refused with what to check; the same card read right refits.
    palette = dataclasses.replace(Settings().palette, mixes=())
    grid = gamut_mixes(palette, 0.25)
    lab = np.array([predict_lab(palette, m.ratios) for m in grid])  # filaments as typed
    right = {m.name: tuple(v) for m, v in zip(grid, lab)}
    assert refit_palette(palette, right, extra_mixes=grid).mean_after < 3
    shifted = {m.name: tuple(v) for m, v in zip(grid, np.roll(lab, -1, axis=0))}
    with pytest.raises(ConfigError, match=r"would make inlet \w+ .* another colour") as err:
        refit_palette(palette, shifted, extra_mixes=grid)
    assert "corners" in str(err.value) and "nothing was stored" in str(err.value)


@pytest.mark.parametrize("printed", ["#347644", "#1e5a2a"])  # ΔE00 40 and 51 from #00ff00
def test_a_naively_typed_filament_colour_is_still_refitted(printed):
    # Pure green typed for a grass- or forest-green filament is how users type.
    palette = dataclasses.replace(
        Settings().palette,
        inlets=(dataclasses.replace(Settings().palette.inlets[0], color="#00ff00"),)
        + Settings().palette.inlets[1:],
    )
    result = refit_palette(palette, {"C": printed})
    assert result.inlets[0]["after_hex"] != "#00ff00"
    assert result.mixes[0]["after_delta_e00"] < 2.0
