"""The mixing model's entry points agree with each other and refuse bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from octoprint_impression.core import color, mixing
from octoprint_impression.core.config import Inlet, Mix, PaletteParams
from octoprint_impression.core.palette import gamut_mixes, plan_mixes

SPOOLS = ["#00a0e0", "#e0007a", "#ffe000", "#202020", "#f4f4f4", "#b32326", "#347644"]


def test_many_sets_at_once_equal_one_set_at_a_time():
    ratios = np.array([[1, 0, 0], [1, 1, 0], [1, 2, 3], [0, 0, 5]], float)
    sets = list(itertools.combinations(SPOOLS, 3))
    batch = mixing.predict_lab_sets(sets, ratios, chunk_sets=7)
    assert batch.shape == (len(sets), 4, 3)
    for s, got in zip(sets, batch):
        assert np.abs(got - mixing.predict_lab(s, ratios)).max() < 1e-9
    with pytest.raises(ValueError, match="every set needs 3 inlets"):
        mixing.predict_lab_sets([SPOOLS[:2]], ratios)
    assert mixing.predict_lab_sets([], ratios).shape == (0, 4, 3)


def test_floats_and_hex_give_the_same_prediction():
    lin = color.srgb_to_linear(np.array([color.hex_to_rgb(h) for h in SPOOLS[:4]]))
    ratios = np.random.default_rng(1).random((20, 4))
    a = mixing.predict_lab_linear(lin, ratios)
    b = mixing.predict_lab(SPOOLS[:4], ratios)
    assert np.abs(a - b).max() < 1e-6


def test_the_palette_predicts_a_whole_gamut_in_one_pass():
    palette = PaletteParams(
        inlets=tuple(Inlet(f"i{k}", h) for k, h in enumerate(SPOOLS[:5])),
        mixes=(Mix("first", (1, 0, 0, 0, 0)),),
    )
    mixes = gamut_mixes(palette, 0.1)
    planned = plan_mixes(palette, mixes)
    want = mixing.predict_lab(SPOOLS[:5], np.array([m.ratios for m in mixes]))
    assert len(planned) == 1001
    assert np.abs(np.array([p.lab for p in planned]) - want).max() < 1e-9
    assert all(p.rgb_hex == color.lab_to_hex(p.lab) for p in planned[:50])


def test_unknown_family_or_representation_is_refused():
    with pytest.raises(ValueError, match="family"):
        mixing.MixingModel(family="magic")
    with pytest.raises(ValueError, match="representation"):
        mixing.MixingModel(representation="guess")


@pytest.mark.parametrize("family", mixing.FAMILIES)
@pytest.mark.parametrize("representation", ["linear-rgb", "otsu2018", "mallett2019", "smits1999"])
def test_every_family_keeps_pure_inlets_and_stays_in_range(family, representation):
    model = mixing.MixingModel(family=family, representation=representation, yn_n=2.0)
    t = np.linspace(0, 1, 11)[:, None]
    lab = mixing.predict_lab(SPOOLS[:2], np.hstack([1 - t, t]), model)
    assert np.isfinite(lab).all()
    assert (lab[:, 0] >= 0).all() and (lab[:, 0] <= 100.5).all()
    own = color.srgb_to_lab(np.array([color.hex_to_rgb(h) for h in SPOOLS[:2]]))
    assert color.delta_e00(lab[[0, -1]], own[[0, 1]]).max() < 0.5


#: The candidate terms the nested cross-validation weighs (benchmarks/bench_mixing.py).
CANDIDATES = {
    "tinting strength": dict(strength_chroma=0.8, strength_lightness=-0.5),
    "Yule-Nielsen share": dict(yn_blend=0.3, blend_n=3.0),
}


@pytest.mark.parametrize("extra", CANDIDATES.values(), ids=CANDIDATES.keys())
def test_candidate_terms_keep_pure_inlets_and_every_entry_point_agrees(extra):
    model = mixing.MixingModel(scatter_power=0.43, additive_share=0.17, floor=0.01, **extra)
    ratios = np.array([[1, 0, 0], [0, 1, 0], [1, 1, 0], [1, 2, 3]], float)
    sets = list(itertools.combinations(SPOOLS, 3))[:6]
    batch = mixing.predict_lab_sets(sets, ratios, model, chunk_sets=4)
    for s, got in zip(sets, batch):
        one = mixing.predict_lab(s, ratios, model)
        assert np.abs(got - one).max() < 1e-9
        own = color.srgb_to_lab(np.array([color.hex_to_rgb(h) for h in s[:2]]))
        assert color.delta_e00(one[:2], own).max() < 0.5
        lin = color.srgb_to_linear(np.array([color.hex_to_rgb(h) for h in s]))
        assert np.abs(mixing.predict_lab_linear(lin, ratios, model) - one).max() < 1e-6
    # Each term moves a mix: a term that changed nothing could not be chosen.
    plain = mixing.MixingModel(scatter_power=0.43, additive_share=0.17, floor=0.01)
    moved = color.delta_e00(
        mixing.predict_lab(sets[0], ratios[2:], model),
        mixing.predict_lab(sets[0], ratios[2:], plain),
    )
    assert moved.min() > 0.5


def test_a_stronger_filament_pulls_an_even_mix_towards_itself():
    cyan, yellow = "#00a0e0", "#ffe000"
    own = color.srgb_to_lab(np.array([color.hex_to_rgb(cyan)]))
    base = mixing.MixingModel(scatter_power=0.43, floor=0.01)
    # Cyan's C* is lower than yellow's, so a negative chroma weight makes it the stronger.
    strong = mixing.MixingModel(scatter_power=0.43, floor=0.01, strength_chroma=-2.0)
    even = np.array([[1.0, 1.0]])
    d_base = color.delta_e00(mixing.predict_lab((cyan, yellow), even, base), own)[0]
    d_strong = color.delta_e00(mixing.predict_lab((cyan, yellow), even, strong), own)[0]
    assert d_strong < d_base - 2.0
