"""Swatch colours read back from photos: synthetic photos with known colours.

Each photo is rendered from the card's own layout: squares of known CIELAB on
white paper, seen at a perspective tilt (``cv2.warpPerspective``), under a
per-channel colour cast and exposure error, light 4 % uneven across the photo,
with blur and noise.  The
measurement must recover every square within ΔE00 3, from given corners and
from corners it finds itself, in every orientation of the card.
"""

from __future__ import annotations

import numpy as np
import pytest

from harness.card_photos import PAPER_HEX, TILT, render_photo, true_colours
from octoprint_impression.core import color
from octoprint_impression.core.calibration.measure import (
    find_card,
    layout_from_dict,
    measure_photo,
    parse_corners,
)
from octoprint_impression.core.calibration.swatches import card_layout
from octoprint_impression.core.calibration.typed import (
    apply_measurements,
    compare,
    lab_text,
    parse_measured,
)
from octoprint_impression.core.config import Settings
from octoprint_impression.core.errors import ConfigError, ImageError


@pytest.fixture(scope="module")
def layout():
    return card_layout(Settings())


def _check(result, layout, lab):
    measured = np.array([s["lab"] for s in result.squares])
    de = color.delta_e00(measured, lab)
    assert [s["name"] for s in result.squares] == [s.name for s in layout.squares]
    assert de.max() < 3.0, f"ΔE00 per swatch: {np.round(de, 2)}"
    return de


def test_given_corners_recover_every_colour_through_tilt_and_cast(layout):
    lab = true_colours(layout)
    photo, corners = render_photo(layout, lab, quad=TILT)
    result = measure_photo(photo, layout, corners=corners, reference_color=PAPER_HEX, orient=False)
    de = _check(result, layout, lab)
    assert not result.found and result.orientation == 0
    assert result.rectified.shape == (round((21 + 8) * 10), round((32 + 8) * 10), 3)
    print("given corners, ΔE00 per swatch:", np.round(de, 2).tolist())


def test_the_gains_undo_the_cast_and_without_them_the_colours_are_off(layout):
    lab = true_colours(layout)
    photo, corners = render_photo(layout, lab, quad=TILT)
    result = measure_photo(photo, layout, corners=corners, reference_color=PAPER_HEX, orient=False)
    gains = np.array(result.reference["gains"])
    assert np.allclose(gains * np.array([0.92, 0.8, 0.62]), 1.0, rtol=0.03)
    # Only the lightness of the reference kept (no known colour): the cast's
    # hue is removed but not the exposure, and the colours are off by more.
    grey = measure_photo(photo, layout, corners=corners, reference_color=None, orient=False)
    assert color.delta_e00(np.array([s["lab"] for s in grey.squares]), lab).max() > 3.0


@pytest.mark.parametrize("turn", [0, 1, 2, 3])
def test_found_corners_and_orientation_recover_every_colour(layout, turn):
    lab = true_colours(layout, seed=3 + turn)
    photo, _ = render_photo(layout, lab, quad=TILT, turn=turn, seed=10 + turn)
    result = measure_photo(photo, layout, reference_color=PAPER_HEX)
    assert result.found
    de = _check(result, layout, lab)
    assert result.orientation_margin > 3.0  # the right layout stands out
    print(f"found corners, turn {turn}, ΔE00 per swatch:", np.round(de, 2).tolist())


def test_a_gamut_card_is_found_and_read():
    from octoprint_impression.core.palette import gamut_mixes

    layout = card_layout(Settings(), mixes=gamut_mixes(Settings().palette, 0.25), square_mm=6)
    assert (layout.columns, layout.rows) == (5, 3)
    lab = true_colours(layout, seed=9)
    photo, _ = render_photo(layout, lab, quad=TILT, turn=2)
    result = measure_photo(photo, layout, reference_color=PAPER_HEX)
    de = _check(result, layout, lab)
    print("gamut card (15 squares), found corners, ΔE00 max:", round(float(de.max()), 2))


def test_the_gaps_between_squares_can_be_the_reference():
    # A card photographed on the bed: the bed shows in the gaps.
    layout = card_layout(Settings(), gap_mm=2.0)
    lab = true_colours(layout, seed=7)
    photo, corners = render_photo(layout, lab, quad=TILT)
    result = measure_photo(
        photo, layout, corners=corners, reference="gaps", reference_color=PAPER_HEX
    )
    _check(result, layout, lab)


def test_find_card_returns_the_card_corners(layout):
    lab = true_colours(layout)
    photo, corners = render_photo(layout, lab, quad=TILT)
    found = find_card(photo)
    assert np.abs(found - corners).max() < 8  # pixels, on a 960 x 720 photo


def test_a_photo_without_a_card_is_a_clear_error(layout):
    blank = np.full((300, 400, 3), 200, np.uint8)
    with pytest.raises(ImageError, match="no card found"):
        measure_photo(blank, layout)
    with pytest.raises(ImageError, match="do not enclose"):
        measure_photo(blank, layout, corners=[[1, 1], [1, 1], [1, 1], [1, 1]])
    lab = true_colours(layout)
    photo, corners = render_photo(layout, lab, quad=TILT)
    with pytest.raises(ImageError, match="too little of the reference"):
        measure_photo(photo[:, :400], layout, corners=[[0, 0], [399, 0], [399, 719], [0, 719]])
    with pytest.raises(ConfigError, match="reference"):
        measure_photo(photo, layout, corners=corners, reference="floor")
    with pytest.raises(ConfigError, match="corners"):
        parse_corners("1,2;3,4")
    assert parse_corners("1,2; 3,4;5,6;7,8").shape == (4, 2)


def test_layout_round_trips_through_its_json(layout):
    assert layout_from_dict(layout.to_dict()) == layout


def test_typed_measurements_are_stored_with_the_date_and_compared():
    palette = Settings().palette
    measured = {"C": "#1090d0", "C+M": "lab(35, 25, -45)"}
    out = apply_measurements(palette, measured, date="2026-12-13")
    by_name = {m.name: m for m in out.mixes}
    assert by_name["C"].measured_color == "#1090d0" and by_name["C"].measured_date == "2026-12-13"
    assert by_name["C+M"].measured_color == "lab(35, 25, -45)"
    assert by_name["M"].measured_color is None
    rows = {r["name"]: r for r in compare(palette, measured)}
    assert rows["C+M"]["measured_lab"] == [35.0, 25.0, -45.0]
    assert rows["C"]["delta_e00"] > 0
    assert parse_measured(lab_text((50.123, -3.0, 7.5))) == pytest.approx((50.12, -3.0, 7.5))
    with pytest.raises(ConfigError, match="neither"):
        apply_measurements(palette, {"C": "blue-ish"})
    with pytest.raises(ConfigError, match="no mix named"):
        apply_measurements(palette, {"Z": "#000000"})
