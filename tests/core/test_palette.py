"""The mixing model, measured colours and the mixing gamut."""

from __future__ import annotations

import numpy as np
import pytest

from octoprint_impression.core import color
from octoprint_impression.core.config import Inlet, Mix, PaletteParams
from octoprint_impression.core.palette import gamut_mixes, palette_colors, predict_lab

CMYKW = tuple(
    Inlet(n, c)
    for n, c in zip(
        ("Cyan", "Magenta", "Yellow", "Black", "White"),
        ("#00a0e0", "#e0007a", "#ffe000", "#202020", "#f4f4f4"),
    )
)


def _hue_deg(lab) -> float:
    return float(np.degrees(np.arctan2(lab[2], lab[1])) % 360)


def test_pure_inlet_prints_its_filament_colour():
    palette = PaletteParams()
    for i, inlet in enumerate(palette.inlets):
        ratios = [0.0] * 3
        ratios[i] = 1.0
        lab = predict_lab(palette, ratios)
        assert color.lab_to_hex(lab) == inlet.color


def test_mixing_is_subtractive_not_an_average_of_light():
    palette = PaletteParams()
    cy = predict_lab(palette, (0.5, 0.0, 0.5))
    cyan, yellow = (color.hex_to_rgb(i.color) for i in (palette.inlets[0], palette.inlets[2]))
    # Averaging light (linear RGB) is what a fine dither would show.
    light = color.linear_to_srgb(
        (color.srgb_to_linear(np.array(cyan)) + color.srgb_to_linear(np.array(yellow))) / 2
    )
    average = color.srgb_to_lab(light)
    assert 100 < _hue_deg(cy) < 160  # cyan + yellow is green
    assert cy[0] < average[0] - 5  # and clearly darker than averaged light
    assert np.hypot(cy[1], cy[2]) > np.hypot(average[1], average[2])  # and more saturated
    my = predict_lab(palette, (0.0, 0.5, 0.5))
    assert _hue_deg(my) < 60 or _hue_deg(my) > 340  # magenta + yellow is red


def test_scale_of_ratios_does_not_matter():
    palette = PaletteParams()
    assert np.allclose(predict_lab(palette, (1, 3, 0)), predict_lab(palette, (25, 75, 0)))
    with pytest.raises(ValueError):
        predict_lab(palette, (0, 0, 0))
    with pytest.raises(ValueError):
        predict_lab(palette, (1, 0))


def test_measured_colour_wins_hex_and_lab():
    palette = PaletteParams(
        mixes=(
            Mix("C", (1, 0, 0), measured_color="#123456"),
            Mix("C+M", (1, 1, 0), measured_color="lab(40, 20, -30)"),
            Mix("Y", (0, 0, 1)),
        )
    )
    c, cm, y = palette_colors(palette)
    assert c.measured and c.rgb_hex == "#123456"
    assert cm.measured and cm.lab == (40.0, 20.0, -30.0)
    assert not y.measured and y.rgb_hex == "#ffe000"


def test_default_six_colours_are_distinct():
    mixes = palette_colors(PaletteParams())
    assert [m.name for m in mixes] == ["C", "M", "Y", "C+M", "M+Y", "C+Y"]
    labs = np.array([m.lab for m in mixes])
    d = color.delta_e00(labs[:, None], labs[None])
    assert d[~np.eye(6, dtype=bool)].min() > 15


@pytest.mark.parametrize(
    ("inlets", "step", "count"), [(3, 0.1, 66), (2, 0.1, 11), (5, 0.1, 1001), (3, 0.5, 6)]
)
def test_gamut_grid_counts_and_never_all_zero(inlets, step, count):
    palette = PaletteParams(
        inlets=CMYKW[:inlets],
        mixes=(Mix("first", (1,) + (0,) * (inlets - 1)),),
    )
    mixes = gamut_mixes(palette, step)
    assert len(mixes) == count
    ratios = np.array([m.normalised() for m in mixes])
    assert np.allclose(ratios.sum(axis=1), 1)
    assert (ratios.max(axis=1) > 0).all()
    assert len({tuple(np.round(r, 6)) for r in ratios}) == count  # no duplicates
    assert len({m.name for m in mixes}) == count


def test_gamut_reuses_the_palettes_own_mixes():
    palette = PaletteParams()
    mixes = gamut_mixes(palette, 0.5)
    assert sorted(m.name for m in mixes) == sorted(m.name for m in palette.mixes)


def test_mixes_of_spools_whose_initials_collide_have_short_readable_names():
    # The starter list's Black and Beige: the mix names the tab shows stay short
    # ("Bl90+Re10"), not the spools' whole names joined with their ratios.
    from octoprint_impression.core.starter_spools import STARTER_SPOOLS
    from octoprint_impression.core.suggest import palette_for_spools

    by_name = {s.name.split()[0]: s for s in STARTER_SPOOLS}
    palette = palette_for_spools([by_name["Black"], by_name["Red"], by_name["Beige"]])
    names = [m.name for m in gamut_mixes(palette, 0.1)]
    assert "Bl90+Re10" in names and "Re20+Be80" in names
    assert max(len(n) for n in names) <= len("Bl10+Re10+Be80")
    assert len(set(names)) == 66
