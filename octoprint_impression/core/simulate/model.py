"""The simulator's data: its knobs, a rendered layer, and a whole simulation.

Kept apart from :mod:`.simulator` (which computes them) as
:mod:`..toolpath.model` is kept apart from the planner, so :mod:`.figures`,
:mod:`.purge` and :mod:`.pictures` read a simulation without importing the
code that makes one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..gcode.estimate import ACCEL_MM_S2, JERK_MM_S
from .chamber import Deposit
from .reader import Moves
from .render import Grid

__all__ = ["DEFAULT_PX_PER_MM", "LayerRender", "SimParams", "Simulation"]

#: Render resolution (8 px/mm: a 0.4 mm line is 3.2 px wide).
DEFAULT_PX_PER_MM = 8.0


@dataclass(frozen=True)
class SimParams:
    """Knobs of the simulation (not print settings).

    Attributes
    ----------
    chamber_mm3
        Chamber volume; ``None`` takes it from the settings (module docstring).
    px_per_mm
        Render resolution (8 px/mm: a 0.4 mm line is 3.2 px wide).
    ratio_tolerance
        Largest per-inlet difference of a deposited ratio from the intended
        one that still counts as the right colour.
    retract_fill
        Count the early-retraction points as covered by the residual melt
        (the paper's premise); ``False`` leaves them as gaps.
    accel_mm_s2, jerk_mm_s
        Acceleration and X/Y jerk of the print-time model
        (:func:`..gcode.estimate.planned_times_s`; its defaults, so the
        simulator's time is the writer's estimate).
    long_travel_mm
        A travel longer than this must be retracted.
    """

    chamber_mm3: float | None = None
    px_per_mm: float = DEFAULT_PX_PER_MM
    ratio_tolerance: float = 0.02
    retract_fill: bool = True
    accel_mm_s2: float = ACCEL_MM_S2
    jerk_mm_s: float = JERK_MM_S
    long_travel_mm: float = 2.0


@dataclass
class LayerRender:
    """One rendered layer.

    Attributes
    ----------
    layer
        The ``;LAYER:`` number.
    grid
        Pixel geometry on the bed.
    piece
        ``int32`` (h, w): index into the simulation's deposit pieces, −1 bare.
    mix, intended
        ``int32`` (h, w): the deposited mix and the mix the section meant
        (indices into ``mix_lab``), −1 where bare (or, for ``intended``,
        unknown).
    mix_lab
        CIELAB per mix index.
    rgb
        Predicted sRGB ``uint8`` (h, w, 3), white where bare.
    wrong
        ``bool`` (h, w): printed in a transition colour.
    """

    layer: int
    grid: Grid
    piece: np.ndarray
    mix: np.ndarray
    intended: np.ndarray
    mix_lab: np.ndarray
    rgb: np.ndarray
    wrong: np.ndarray

    @property
    def covered(self) -> np.ndarray:
        return self.piece >= 0

    @property
    def lab(self) -> np.ndarray:
        """Predicted CIELAB (h, w, 3), NaN where bare."""
        out = np.full(self.mix.shape + (3,), np.nan)
        sel = self.mix >= 0
        out[sel] = self.mix_lab[self.mix[sel]]
        return out


@dataclass
class Simulation:
    """Everything :func:`simulate` found; ``figures`` is JSON-serialisable."""

    moves: Moves
    deposit: Deposit
    mix_lab: np.ndarray  # (mixes, 3) CIELAB per entry of moves.mixes
    intended: np.ndarray  # (moves,) intended mix per move, -1 unknown
    width_mm: np.ndarray  # (pieces,) drawn line width
    wrong: np.ndarray  # (pieces,) deposited colour differs from intended
    painting: np.ndarray  # (moves,) bool: part of the painting (not waste)
    box_mm: tuple[float, float, float, float]  # painted extent x0, y0, x1, y1
    layers: list[int]
    renders: dict[str, LayerRender] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    params: SimParams = field(default_factory=SimParams)
