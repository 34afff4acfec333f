"""Each swatch card makes the predictions of mixes that were never measured better.

Real measurements (tests/data/filament-mixes, the data set the mixing model was
fitted to): five filaments of one series (cyan, magenta, yellow, white, black)
and their mixes.  The user typed nominal colours from the spool labels, not
what the filaments print.  Card 1 measures the five pure filaments, card 2
adds the 50/50 mixes; the 25/75 and three-filament mixes are never measured
and are predicted after each refit.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from octoprint_impression.core import color
from octoprint_impression.core.calibration.refit import refit_palette
from octoprint_impression.core.calibration.typed import apply_measurements
from octoprint_impression.core.config import Inlet, Mix, PaletteParams
from octoprint_impression.core.palette import palette_colors, plan_mixes

DATA = os.path.join(os.path.dirname(__file__), "..", "data", "filament-mixes", "fitting-set.jsonl")
#: Series 1 of the data: the filaments' measured hexes and what a user types.
FILAMENTS = {
    "#009bc3": ("Cyan", "#00a0e0"),
    "#c9378c": ("Magenta", "#e0007a"),
    "#f6b921": ("Yellow", "#ffe000"),
    "#e4e4e5": ("White", "#ffffff"),
    "#252e2e": ("Black", "#000000"),
}


@pytest.fixture(scope="module")
def series():
    with open(DATA, encoding="utf-8") as fh:
        rows = [json.loads(line) for line in fh if line.strip()]
    order = list(FILAMENTS)
    out = []
    for r in rows:
        hexes = [c["hex"] for c in r["combinations"]]
        if not all(h in FILAMENTS for h in hexes):
            continue
        ratios = [0.0] * len(order)
        for c in r["combinations"]:
            ratios[order.index(c["hex"])] += c["ratio"]
        name = "+".join(
            f"{FILAMENTS[h][0]}{round(100 * c['ratio'])}" for h, c in zip(hexes, r["combinations"])
        )
        out.append((Mix(name, tuple(ratios)), tuple(r["lab"][k] for k in "Lab")))
    return out


def _typed() -> PaletteParams:
    inlets = tuple(Inlet(name, typed) for name, typed in FILAMENTS.values())
    return PaletteParams(inlets=inlets, mixes=(Mix("Cyan", (1, 0, 0, 0, 0)),))


def _error(palette: PaletteParams, held) -> np.ndarray:
    predicted = np.array([p.lab for p in plan_mixes(palette, [m for m, _ in held])])
    return color.delta_e00(predicted, np.array([lab for _, lab in held]))


def test_each_card_improves_the_unmeasured_mixes(series):
    pure = [(m, lab) for m, lab in series if max(m.ratios) == 1]
    halves = [(m, lab) for m, lab in series if sorted(m.ratios)[-2:] == [0.5, 0.5]]
    held = [(m, lab) for m, lab in series if (m, lab) not in pure and (m, lab) not in halves]
    assert len(pure) == 5 and len(halves) >= 5 and len(held) >= 10
    palette = _typed()
    errors = [_error(palette, held)]
    card: dict[str, tuple[float, ...]] = {}
    for new in (pure, halves):
        card.update({m.name: lab for m, lab in new})
        extra = [m for m, _ in pure + halves if m.name in card]
        result = refit_palette(palette, card, extra_mixes=extra)
        assert result.mean_after < result.mean_before  # closer on the card itself
        errors.append(_error(result.palette, held))
    means = [float(e.mean()) for e in errors]
    print("held-out ΔE00 mean: typed {:.2f}, card 1 {:.2f}, card 2 {:.2f}".format(*means))
    assert means[1] < 0.8 * means[0]
    assert means[2] < means[1]
    assert np.median(errors[2]) < np.median(errors[0])


def test_measured_colours_still_win_after_a_refit(series):
    pure = [(m, lab) for m, lab in series if max(m.ratios) == 1]
    palette = _typed()
    cyan = next(lab for m, lab in pure if m.ratios[0] == 1)
    result = refit_palette(palette, {"Cyan": cyan})
    stored = apply_measurements(result.palette, {"Cyan": cyan})
    (c,) = palette_colors(stored)
    assert c.measured and np.allclose(c.lab, cyan, atol=0.01)
