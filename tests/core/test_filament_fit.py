"""Can the loaded filaments make the picture?  The warning's figures, and the starter spools."""

from __future__ import annotations

import numpy as np
import pytest

from harness.landscape import landscape_rgb
from octoprint_impression.core import color
from octoprint_impression.core.colorplan.planner import make_color_plan, prepare_picture
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.filament_fit import filament_fit
from octoprint_impression.core.image.io import LoadedImage
from octoprint_impression.core.pipeline import preview
from octoprint_impression.core.preview_payload import preview_payload
from octoprint_impression.core.starter_spools import STARTER_MARK, STARTER_SPOOLS
from octoprint_impression.core.suggest import palette_for_spools, suggest_spools


def landscape() -> LoadedImage:
    return LoadedImage.from_array(landscape_rgb())


def _palette(spools) -> dict:
    pal = palette_for_spools(spools)
    return {
        "inlets": [{"name": i.name, "color": i.color} for i in pal.inlets],
        "mixes": [{"name": m.name, "ratios": list(m.ratios)} for m in pal.mixes],
    }


def _fit(image: LoadedImage, **groups):
    settings = settings_from_dict({"placement": {"width_mm": 36}, **groups})
    prepared = prepare_picture(image, settings)  # as the preview has it
    return filament_fit(make_color_plan(prepared, settings), prepared.picture_lab())


def test_cyan_magenta_yellow_compress_a_landscape_and_tint_its_sky():
    fit = _fit(landscape())  # the default inlets: cyan, magenta, yellow
    assert fit is not None and fit.warn and fit.compressed
    lo, hi = fit.lightness_picture
    plo, phi = fit.lightness_plan
    assert hi - lo > 60
    # No mix of C, M and Y is near white or black.
    assert (phi - plo) < 0.55 * (hi - lo)
    assert plo > lo + 15 and phi < hi - 5
    # The white and grey of the sky and mountains print in a colour.
    assert fit.neutrals_tinted and fit.neutral_chroma_plan > 20
    assert fit.neutral_mix in {m for m in ("Y", "M", "C")} or "+" in fit.neutral_mix


def test_a_white_black_and_two_hue_set_makes_the_landscape_without_a_warning():
    s = {sp.name.split()[0]: sp for sp in STARTER_SPOOLS}
    fit = _fit(landscape(), palette=_palette([s["White"], s["Black"], s["Green"], s["Blue"]]))
    assert fit is not None and not fit.warn, fit
    assert fit.range_share > 0.7
    assert fit.neutral_chroma_plan < 10


def test_a_flat_picture_is_not_compressed_however_narrow_its_plan():
    flat = LoadedImage.from_array(np.full((60, 90, 3), 0.5, np.float32))
    fit = _fit(flat)
    assert fit is not None and not fit.compressed


def test_other_grids_or_an_empty_plan_give_no_figures():
    image = landscape()
    settings = settings_from_dict({"placement": {"width_mm": 36}})
    plan = make_color_plan(image, settings)
    assert filament_fit(plan, np.zeros((3, 3, 3))) is None


def test_the_preview_payload_carries_the_figures():
    settings = settings_from_dict({"placement": {"width_mm": 30}})
    payload = preview_payload(preview(landscape(), settings))
    fit = payload["filament_fit"]
    assert fit["warn"] is True and fit["compressed"] is True
    assert len(fit["lightness_picture"]) == 2 and len(fit["lightness_plan"]) == 2


def test_the_starter_spools_are_marked_and_common():
    names = [s.name for s in STARTER_SPOOLS]
    assert all(n.endswith(STARTER_MARK) for n in names)
    assert len(set(names)) == len(names) >= 10
    first = " ".join(n.split()[0] for n in names)
    for colour in ("White", "Black", "Red", "Yellow", "Blue", "Green"):
        assert colour in first
    labs = np.array(
        [
            color.srgb_to_lab(np.array([int(s.color[i : i + 2], 16) / 255 for i in (1, 3, 5)]))
            for s in STARTER_SPOOLS
        ]
    )
    assert labs[:, 0].max() > 85 and labs[:, 0].min() < 25  # a light and a dark spool


def test_the_suggestion_from_the_starter_list_says_so_and_brings_a_light_and_a_dark_spool():
    settings = settings_from_dict({"placement": {"width_mm": 30}})
    result = suggest_spools(landscape(), STARTER_SPOOLS, settings, inlets=4, top=2)
    assert result.stats["starter"] is True
    best = result.sets[0].names
    assert any(n.startswith("White") for n in best), best
    own = suggest_spools(landscape(), STARTER_SPOOLS[:6], settings, inlets=4, top=1)
    assert own.stats["starter"] is False


@pytest.mark.parametrize("neutral_share", [0.0, 0.5])
def test_neutrals_tinted_needs_enough_neutral_area(neutral_share):
    rows, cols = 60, 90
    lab = np.zeros((rows, cols, 3))
    lab[..., :] = (60, 40, 40)  # an orange picture
    lab[: int(rows * neutral_share)] = (60, 0, 0)  # and grey above
    image = LoadedImage.from_array(np.clip(color.lab_to_srgb(lab), 0, 1).astype(np.float32))
    fit = _fit(image)
    assert fit.neutrals_tinted is (neutral_share > 0)
