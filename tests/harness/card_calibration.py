"""A synthetic hotend's gamut card, photographed and read back into calibrated settings.

The path a user takes (print the card, photograph it, measure the photo, store the
measurements), on a :class:`~harness.hotends.Hotend` instead of a printer and
:func:`~harness.card_photos.render_photo` instead of a camera.  The tests and
``benchmarks/bench_calibration.py`` share it, so both judge the same card.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from harness.card_photos import PAPER_HEX, TILT, render_photo
from harness.hotends import Hotend
from octoprint_impression.core import color
from octoprint_impression.core.calibration.measure import measure_photo
from octoprint_impression.core.calibration.swatches import card_layout
from octoprint_impression.core.calibration.typed import apply_measurements
from octoprint_impression.core.config import Inlet, Mix, Settings
from octoprint_impression.core.palette import gamut_mixes

__all__ = ["held_out_mixes", "hotend_settings", "photographed_card"]


def hotend_settings(hotend: Hotend) -> Settings:
    """Default settings with the hotend's filaments loaded in the inlets."""
    s = Settings()
    inlets = tuple(Inlet(i.name, h) for i, h in zip(s.palette.inlets, hotend.inlets))
    return dataclasses.replace(s, palette=dataclasses.replace(s.palette, inlets=inlets))


def photographed_card(
    hotend: Hotend, step: float = 0.25
) -> tuple[Settings, np.ndarray, dict, tuple[Mix, ...]]:
    """Settings calibrated from a photo of the hotend's gamut card.

    Returns the calibrated settings, the ΔE00 of each square as read from the photo
    against what the hotend printed, the measurements stored, and the card's mixes.
    """
    settings = hotend_settings(hotend)
    grid = gamut_mixes(settings.palette, step)
    layout = card_layout(settings, mixes=grid, square_mm=6)
    truth = hotend.prints([sq.ratios for sq in layout.squares])
    photo, _ = render_photo(layout, truth, quad=TILT)
    result = measure_photo(photo, layout, reference_color=PAPER_HEX)
    read = color.delta_e00(np.array([sq["lab"] for sq in result.squares]), truth)
    palette = apply_measurements(settings.palette, result.measured, extra_mixes=grid)
    return dataclasses.replace(settings, palette=palette), read, result.measured, grid


def _key(ratios) -> tuple[float, ...]:
    r = np.asarray(ratios, float)
    return tuple(np.round(r / r.sum(), 6))


def held_out_mixes(settings: Settings, card: tuple[Mix, ...], step: float = 0.1) -> np.ndarray:
    """Normalised ratios ``(n, inlets)`` of the ``step`` grid's mixes that are not on the card."""
    on_card = {_key(m.ratios) for m in card}
    return np.array(
        [
            m.normalised()
            for m in gamut_mixes(settings.palette, step)
            if _key(m.ratios) not in on_card
        ]
    )
