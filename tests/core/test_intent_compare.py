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
from octoprint_impression.core.colorplan.reads import PLAN_FREE_GROUPS, PREPARE_READS
from octoprint_impression.core.config import settings_from_dict
from octoprint_impression.core.intent_compare import (
    lightness_correlation,
    other_intent,
    plan_other,
)
from octoprint_impression.core.pipeline import preview
from octoprint_impression.core.progress import Progress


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
    known = first.known
    assert known is not None and len(known.plans) == 2
    # "Use" the colorimetric plan of the comparison: the same preview as one made afresh
    other = _settings("colorimetric")
    assert known.plan_for(other) is first.intents[1].plan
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
    """Settings that fail the test when anything of them but ``allowed`` is read."""

    def __init__(self, group: str, values: object = None, allowed: tuple[str, ...] = ()) -> None:
        self.group, self.values, self.allowed = group, values, allowed

    def __getattr__(self, name: str) -> object:
        if name in self.allowed:
            return getattr(self.values, name)
        raise AssertionError(f"read {self.group}.{name}")

    def _used(self, *_args: object) -> None:
        raise AssertionError(f"used {self.group} as a whole")

    __bool__ = __eq__ = __hash__ = __iter__ = __len__ = __repr__ = _used  # type: ignore[assignment]


def _reading_only(settings, reads: dict) -> object:
    """``settings`` with every group or field outside ``reads`` (None: a whole group) unreadable."""
    groups = {}
    for f in dataclasses.fields(settings):
        if f.name not in reads:
            groups[f.name] = _Unreadable(f.name)
        elif reads[f.name] is not None:
            groups[f.name] = _Unreadable(f.name, getattr(settings, f.name), reads[f.name])
    return dataclasses.replace(settings, **groups)


@pytest.mark.parametrize("palette_mode", ["auto", "nearest", "distinct"])
@pytest.mark.parametrize("dither", [False, True])
def test_the_picture_and_the_plans_read_only_the_settings_they_are_kept_by(
    photo: str, palette_mode: str, dither: bool
) -> None:
    # The worker keeps a prepared picture for previews whose settings agree on what
    # PREPARE_READS lists, and a picture's plans for those that differ only in the groups no
    # plan reads: were a stage to read more, reusing them would be wrong.
    for intent in ("perceptual", "colorimetric"):
        settings = _settings(intent)
        image = dataclasses.replace(settings.image, palette_mode=palette_mode, dither=dither)
        settings = dataclasses.replace(settings, image=image)
        prepare_picture(photo, _reading_only(settings, PREPARE_READS))
        unread = {group: _Unreadable(group) for group in PLAN_FREE_GROUPS}
        without = dataclasses.replace(settings, **unread)
        prepared = prepare_picture(photo, without)
        make_color_plan(prepared, without)
        plan_other(prepared, without)


def test_another_number_of_colours_starts_from_the_kept_picture(photo: str) -> None:
    first = preview(photo, _settings("perceptual"), compare_intents=True)
    four = dataclasses.replace(
        _settings("perceptual"), image=dataclasses.replace(_settings("perceptual").image, k=4)
    )
    assert first.known.usable_for(four) and first.known.plan_for(four) is None
    again = preview(photo, four, known=first.known)
    afresh = preview(photo, four)
    assert not again.stats["plan_kept"]  # a plan of its own, from the kept picture
    assert "superpixels" in afresh.stats["times_s"] and "superpixels" not in again.stats["times_s"]
    assert np.array_equal(again.plan.cells, afresh.plan.cells)
    assert again.gcode.to_dict() == afresh.gcode.to_dict()
    # another size is another grid: nothing of it is used
    wider = dataclasses.replace(four, placement=dataclasses.replace(four.placement, width_mm=50))
    assert not first.known.usable_for(wider)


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
