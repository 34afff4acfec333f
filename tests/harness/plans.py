"""Colour plans made by hand for the toolpath tests: a grid of mix indices and its mixes.

:func:`plan_from_cells` builds the :class:`~octoprint_impression.core.colorplan.model.ColorPlan`
that the colour-plan stage would hand on, with cells of :data:`PITCH` mm; the mixes
below carry plausible CIELAB colours (the toolpath stage does not read them).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from octoprint_impression.core.colorplan.model import ColorPlan, PlanMix
from octoprint_impression.core.config import Mix

__all__ = ["C", "CM", "CM_MEASURED", "M", "PITCH", "Y", "plan_from_cells"]

#: Cell pitch: half the default 0.4 mm line.
PITCH = 0.2

C = PlanMix(Mix("C", (1, 0, 0)), (55.0, -30.0, -40.0), "#00a0e0")
M = PlanMix(Mix("M", (0, 1, 0)), (50.0, 75.0, 0.0), "#e0007a")
Y = PlanMix(Mix("Y", (0, 0, 1)), (90.0, -5.0, 85.0), "#ffe000")
CM = PlanMix(Mix("C+M", (1, 1, 0)), (40.0, 30.0, -40.0), "#7050a0")
#: The blend with a measured colour (as after calibration).
CM_MEASURED = PlanMix(Mix("C+M", (1, 1, 0)), (40.0, 30.0, -40.0), "#7050a0", measured=True)


def plan_from_cells(
    cells: np.ndarray,
    mixes: Sequence[PlanMix],
    order: Sequence[int] | None = None,
    excluded: np.ndarray | None = None,
) -> ColorPlan:
    """A colour plan of ``cells`` (mix index per cell, row 0 at the top).

    ``order`` is the print order of the mixes (default: as listed);
    ``excluded`` marks cells left bare (default: none).
    """
    rows, cols = cells.shape
    return ColorPlan(
        cells=cells.astype(np.int16),
        excluded=np.zeros(cells.shape, bool) if excluded is None else excluded,
        mixes=tuple(mixes),
        order=tuple(range(len(mixes))) if order is None else tuple(order),
        cell_pitch_mm=PITCH,
        width_mm=cols * PITCH,
        height_mm=rows * PITCH,
    )
