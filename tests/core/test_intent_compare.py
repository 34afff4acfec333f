"""The preview's comparison of the two rendering intents (core/intent_compare.py).

The comparison must not change the job (the chosen intent's plan and G-code are those of a
preview without it), its other plan must be exactly the plan that intent makes on its own,
and the lightness correlation must tell a plan that keeps the picture's light and dark
structure from one that inverts it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import skimage.data
from PIL import Image

from octoprint_impression.core.colorplan.planner import make_color_plan, prepare_picture
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.intent_compare import (
    lightness_correlation,
    other_intent,
    plan_other,
)
from octoprint_impression.core.pipeline import preview
from octoprint_impression.core.progress import Progress
from octoprint_impression.recent_jobs import PLAN_FREE_GROUPS


@pytest.fixture(scope="module")
def photo(tmp_path_factory: pytest.TempPathFactory) -> str:
    path = tmp_path_factory.mktemp("photo") / "chelsea.png"
    Image.fromarray(skimage.data.chelsea()).resize((120, 80)).save(path)
    return str(path)


def _settings(intent: str):
    return settings_from_dict({"placement": {"width_mm": 40}, "image": {"k": 5, "intent": intent}})


@pytest.mark.parametrize("intent", ["perceptual", "colorimetric"])
def test_comparing_leaves_the_job_as_it_is_and_plans_the_other_intent_exactly(
    photo: str, intent: str
) -> None:
    settings = _settings(intent)
    plain = preview(photo, settings)
    seen: list[float] = []
    compared = preview(photo, settings, progress=Progress(seen.append), compare_intents=True)
    # the job: same plan, same G-code figures
    assert np.array_equal(compared.plan.cells, plain.plan.cells)
    assert compared.gcode.to_dict() == plain.gcode.to_dict()
    assert plain.intents == ()
    chosen, other = compared.intents
    assert chosen.plan is compared.plan and chosen.intent == intent
    assert other.intent == other_intent(intent) != intent
    # the other plan is the one that intent's own job makes from the file
    alone = make_color_plan(photo, _settings(other.intent))
    assert np.array_equal(other.plan.cells, alone.cells)
    assert other.mean_delta_e00 == alone.stats["mean_delta_e00"]
    assert not np.array_equal(other.plan.cells, chosen.plan.cells)
    for item in compared.intents:
        assert 0 < item.mean_delta_e00 < 60 and -1 <= item.lightness_r <= 1
    # progress only grows and ends at 1
    assert seen == sorted(seen) and seen[-1] == pytest.approx(1.0)


def test_using_the_other_intent_starts_from_the_kept_plans_and_makes_the_same_job(
    photo: str,
) -> None:
    first = preview(photo, _settings("perceptual"), predict=True, compare_intents=True)
    known = first.known()
    assert known is not None and set(known.plans) == {"perceptual", "colorimetric"}
    # "Use" the colorimetric plan of the comparison: the same preview as one made afresh
    other = _settings("colorimetric")
    used = preview(photo, other, predict=True, compare_intents=True, known=known)
    afresh = preview(photo, other, predict=True, compare_intents=True)
    assert used.stats["plan_kept"] and not afresh.stats["plan_kept"]
    assert used.plan is first.intents[1].plan
    assert np.array_equal(used.plan.cells, afresh.plan.cells)
    assert used.gcode_text == afresh.gcode_text
    assert used.predicted.figures["top"] == afresh.predicted.figures["top"]
    assert [(i.intent, i.mean_delta_e00, i.lightness_r) for i in used.intents] == [
        (i.intent, i.mean_delta_e00, i.lightness_r) for i in afresh.intents
    ]
    assert used.fit == afresh.fit


class _Unreadable:
    """A settings group that fails the test when anything of it is read."""

    def __init__(self, group: str) -> None:
        self.group = group

    def __getattr__(self, name: str) -> None:
        raise AssertionError(f"the colour plan read {self.group}.{name}")


def test_no_colour_plan_reads_the_groups_its_kept_plans_are_shared_across(photo: str) -> None:
    # The worker keeps a picture's plans for previews whose settings differ in these groups
    # (another toolpath strategy): were a plan to read them, that would be wrong.
    for intent in ("perceptual", "colorimetric"):
        unreadable = {group: _Unreadable(group) for group in PLAN_FREE_GROUPS}
        settings = dataclasses.replace(_settings(intent), **unreadable)
        prepared = prepare_picture(photo, settings)
        make_color_plan(prepared, settings)
        plan_other(prepared, settings)


def test_lightness_correlation_tells_kept_from_inverted_structure(tmp_path) -> None:
    # a grey ramp; its plan keeps the order of lightness, the same plan with the mixes
    # swapped end for end inverts it
    ramp = np.tile(np.linspace(20, 235, 90).astype(np.uint8), (30, 1))
    path = tmp_path / "ramp.png"
    Image.fromarray(np.stack([ramp] * 3, axis=-1)).save(path)
    settings = _settings("perceptual")
    prepared = prepare_picture(str(path), settings)
    plan = make_color_plan(prepared, settings)
    kept = lightness_correlation(plan, prepared)
    assert kept > 0.9

    lightness = np.array([m.lab[0] for m in plan.mixes])
    rank = np.argsort(np.argsort(lightness))
    by_rank = np.argsort(lightness)
    flip = by_rank[len(lightness) - 1 - rank]  # each mix to its mirror in lightness order
    cells = np.where(plan.cells >= 0, flip[np.maximum(plan.cells, 0)], plan.cells)
    inverted = dataclasses.replace(plan, cells=cells.astype(plan.cells.dtype))
    assert lightness_correlation(inverted, prepared) < -0.9

    # one mix everywhere: no structure to correlate
    flat = dataclasses.replace(plan, cells=np.where(plan.cells >= 0, 0, plan.cells))
    assert math.isnan(lightness_correlation(flat, prepared))
