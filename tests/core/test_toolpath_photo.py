"""Toolpaths of a real photograph's colour plan (skimage's astronaut, 100 mm wide)."""

from __future__ import annotations

import numpy as np
import pytest
import skimage

from octoprint_impression.core.colorplan.planner import make_color_plan
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.image.io import LoadedImage
from octoprint_impression.core.toolpath.planner import plan_toolpath


@pytest.fixture(scope="module")
def plan():
    rgb = skimage.data.astronaut().astype(np.float32) / 255.0
    # The paper's six (the default before issue 13): the travel bound below was set on it;
    # today's default (auto, perceptual) gives more, smaller regions and more travel.
    settings = settings_from_dict(
        {
            "placement": {"width_mm": 100},
            "image": {"palette_mode": "nearest", "intent": "colorimetric"},
        }
    )
    return make_color_plan(LoadedImage.from_array(rgb), settings)


@pytest.fixture(scope="module", params=["contour", "walk"])
def toolpath(request, plan):
    settings = settings_from_dict(
        {"placement": {"width_mm": 100}, "toolpath": {"strategy": request.param}}
    )
    return plan_toolpath(plan, settings)


def test_every_path_stays_inside_the_painting_and_its_mix(plan, toolpath):
    pitch = plan.cell_pitch_mm
    for layer in toolpath.layers:
        for section in layer.sections:
            for p in section.paths:
                x, y = p.points[:, 0], p.points[:, 1]
                assert (x > 0).all() and (x < plan.width_mm).all()
                assert (y > 0).all() and (y < plan.height_mm).all()
                col = np.round(x / pitch - 0.5).astype(int)
                row = np.round((plan.height_mm - y) / pitch - 0.5).astype(int)
                assert (plan.cells[row, col] == section.mix).all()


def test_travel_is_at_most_15_percent_of_extrusion(toolpath):
    st = toolpath.stats
    assert st["travel_length_mm"] <= 0.15 * st["extruded_length_mm"]


def test_nearly_every_painted_cell_is_printed(plan, toolpath):
    painted = int((plan.cells >= 0).sum())
    assert toolpath.stats["points_excluded"] <= 0.01 * painted
    # Lines one width apart: extruded length per layer is close to area / width
    # (the walker's diagonal runs pack lines closer, so it extrudes more).
    area = painted * plan.cell_pitch_mm**2
    per_layer = toolpath.stats["per_layer"][0]["extruded_length_mm"]
    assert 0.85 * area / 0.4 < per_layer < 1.35 * area / 0.4
