"""Benchmark of the calibration: one photographed card against the hotend.

Usage::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_calibration.py [--choose] [--quick]

Synthetic hotends (``tests/harness/hotends.py``: per-filament tinting
strengths, layered darkening, off-colour filaments, another mixing law) print
the 0.25 gamut card (15 squares); the card is photographed at an angle under
warm, uneven light (``tests/harness/card_photos.py``), read back by
``measure_photo`` and stored in the palette; then, per hotend:

1. **Photo read**: ΔE00 of the card's squares as read against their true colours.
2. **Held-out mixes**: the 60 mixes of the 10 % grid that are not on the card,
   predicted by the prior, by the old ``--refit`` (inlet colours refitted) and
   by the calibrated model (:mod:`octoprint_impression.core.calibration.correction`),
   against what the hotend prints (median / p95 ΔE00); and the card's own
   leave-one-square-out error (the figure the CLI and the settings tab show).
3. **Planned photographs**: a photograph planned with the uncalibrated and the
   calibrated settings (palette mode auto, k 6, 100 mm), judged against what
   the hotend prints (every cell the true colour of its mix; mean ΔE00 against
   the picture), as a multiple of the best-6 per-pixel floor of that hotend's
   gamut (every cell its nearest mix among the best 6 of its true 66-mix
   gamut, chosen as ``bench_plan.py``'s floor is).

With ``--choose``: the kernel's length scale and the strengths' ridge by
leave-one-square-out error on random *training* hotends
(:func:`harness.hotends.training_hotends`, never the test hotends), the
figure the defaults were chosen by.

Targets (issue 20): held-out median ≤ 2.5 and p95 ≤ 6 ΔE00; photo read
median ≤ 2; planned photograph ≤ 1.25 × the floor.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests"))

from bench_plan import _photo, resampled_lab  # noqa: E402
from common import markdown_table  # noqa: E402

from harness.card_calibration import (  # noqa: E402
    held_out_mixes,
    hotend_settings,
    photographed_card,
)
from harness.hotends import TEST_HOTENDS, Hotend, training_hotends  # noqa: E402
from octoprint_impression.core import color  # noqa: E402
from octoprint_impression.core.calibration.correction import (  # noqa: E402
    DEFAULT_CALIBRATION,
    ColourModel,
)
from octoprint_impression.core.calibration.refit import refit_palette  # noqa: E402
from octoprint_impression.core.calibration.typed import (  # noqa: E402
    uncalibrated,
)
from octoprint_impression.core.colorplan.planner import make_color_plan  # noqa: E402
from octoprint_impression.core.config import Settings  # noqa: E402
from octoprint_impression.core.image.mapping import choose_mixes  # noqa: E402
from octoprint_impression.core.palette import colour_model, gamut_mixes  # noqa: E402

CARD_STEP = 0.25
#: (label, file in skimage's data): a portrait and a close-up, as in the issue.
PHOTOS = [("astronaut", "astronaut.png"), ("chelsea", "chelsea.png"), ("coffee", "coffee.png")]
WIDTH_MM = 100.0


def _stats(d: np.ndarray) -> str:
    return f"{np.median(d):.2f} / {np.percentile(d, 95):.2f}"


def bench_cards(hotends) -> list[tuple[Hotend, Settings]]:
    rows, out = [], []
    for h in hotends:
        calibrated, read, measured, grid = photographed_card(h)
        held = held_out_mixes(calibrated, grid)
        truth = h.prints(held)
        prior = colour_model(uncalibrated(calibrated.palette)).predict_lab(held)
        refit = refit_palette(uncalibrated(calibrated.palette), measured, extra_mixes=grid)
        refit_lab = colour_model(refit.palette).predict_lab(held)
        model = colour_model(calibrated.palette)
        loo = model.leave_one_out()
        rows.append([
            h.name, f"{np.median(read):.2f}", len(held),
            _stats(color.delta_e00(prior, truth)), _stats(color.delta_e00(refit_lab, truth)),
            _stats(color.delta_e00(model.predict_lab(held), truth)),
            _stats(np.array(loo.delta_e00)),
            ", ".join(f"{s:.2f}" for s in model.strengths()),
        ])  # fmt: skip
        out.append((h, calibrated))
    print("\n### One photographed 0.25 gamut card: the mixes between its squares\n")
    print(
        "Median / p95 ΔE00 against what the synthetic hotend prints; 'refit' is the old "
        "`--refit` (inlet colours refitted to the card); LOO: each square predicted from "
        "the other 14.  Targets: held-out calibrated median ≤ 2.5, p95 ≤ 6; photo read "
        "median ≤ 2.\n"
    )
    print(markdown_table(
        ["hotend", "photo read", "held-out mixes", "prior", "refit", "calibrated",
         "card LOO", "tinting strengths"], rows))  # fmt: skip
    return out


def printed_score(image, settings: Settings, hotend: Hotend) -> tuple[float, int]:
    """Mean ΔE00 of what the hotend prints of the plan, against the picture."""
    plan = make_color_plan(image, settings)
    lab, paint = resampled_lab(image, settings)
    true_mix = hotend.prints([m.mix.normalised() for m in plan.mixes])
    painted = (plan.cells >= 0) & paint
    printed = true_mix[plan.cells[painted]]
    return float(color.delta_e00(lab[painted], printed).mean()), len(plan.mixes)


def floor(image, settings: Settings, hotend: Hotend) -> float:
    """Every cell its nearest mix among the best 6 of the hotend's true 66-mix gamut."""
    lab, paint = resampled_lab(image, settings)
    gamut = gamut_mixes(settings.palette, 0.1)
    cand = hotend.prints([m.normalised() for m in gamut])
    cells = lab[paint]
    chosen, _ = choose_mixes(cells, np.ones(len(cells)), cand, settings.image.k)
    pix = cells
    uniq, inverse = np.unique(np.round(pix, 3), axis=0, return_inverse=True)
    d = color.delta_e00(uniq[:, None, :], cand[chosen][None, :, :]).min(axis=1)
    return float(d[inverse.ravel()].mean())


def bench_plans(calibrated: list[tuple[Hotend, Settings]], photos) -> None:
    rows = []
    for h, cal in calibrated:
        cal = dataclasses.replace(
            cal, placement=dataclasses.replace(cal.placement, width_mm=WIDTH_MM)
        )
        base = dataclasses.replace(cal, palette=uncalibrated(cal.palette))
        for label, file_name in photos:
            image = _photo(file_name)
            f = floor(image, cal, h)
            before, _ = printed_score(image, base, h)
            after, n = printed_score(image, cal, h)
            rows.append([h.name, label, f"{f:.2f}", f"{before / f:.2f}", f"{after / f:.2f}", n])
    print("\n### Photographs planned with and without the card, judged by what the hotend prints\n")
    print(
        f"Palette mode auto, k 6, {WIDTH_MM:g} mm wide; print ΔE00: every cell the hotend's "
        "true colour of its mix, against the picture; floor: every cell its nearest mix among "
        "the best 6 of the hotend's true 66-mix gamut, no regions.  Target: calibrated ≤ "
        "1.25 × floor.\n"
    )
    print(markdown_table(
        ["hotend", "photo", "floor ΔE00", "uncalibrated / floor", "calibrated / floor", "mixes"],
        rows))  # fmt: skip


def choose(count: int) -> None:
    """Length scale and ridge by leave-one-square-out on training hotends (exact cards)."""
    hotends = training_hotends(count)
    grid = None
    cards = []
    for h in hotends:
        settings = hotend_settings(h)
        grid = grid or gamut_mixes(settings.palette, CARD_STEP)
        ratios = tuple(tuple(m.normalised()) for m in grid)
        cards.append((h, ratios, tuple(map(tuple, h.prints(ratios)))))
    rows = []
    for length in (0.2, 0.25, 0.3, 0.4, 0.5):
        for ridge, fit in ((1.0, False), (0.3, True), (1.0, True), (3.0, True)):
            params = dataclasses.replace(DEFAULT_CALIBRATION, length_scale=length,
                                         strength_ridge=ridge, fit_strength=fit)  # fmt: skip
            loo = np.concatenate([
                ColourModel(h.inlets, r, lab, params=params).leave_one_out().delta_e00
                for h, r, lab in cards
            ])  # fmt: skip
            rows.append([length, ridge if fit else "no strengths", _stats(loo)])
    print(f"\n### Choosing the kernel: leave-one-square-out on {count} training hotends\n")
    print(markdown_table(["length scale", "strength ridge", "LOO median / p95"], rows))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--choose", action="store_true", help="also choose the kernel (slow)")
    ap.add_argument("--quick", action="store_true", help="one photograph per hotend")
    args = ap.parse_args(argv)
    print(f"Calibration in use: {DEFAULT_CALIBRATION}")
    if args.choose:
        choose(12)
    calibrated = bench_cards(TEST_HOTENDS)
    bench_plans(calibrated, PHOTOS[:1] if args.quick else PHOTOS)


if __name__ == "__main__":
    main()
