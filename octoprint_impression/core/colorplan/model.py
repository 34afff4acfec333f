"""The ColorPlan: the contract between the colour stage and the toolpath stage.

A ColorPlan is a grid of print cells, each assigned one printable mix (or no
paint), plus the order in which the mixes are printed.  The grid's cell pitch
is half the line width: the contour strategy stores every other border ring
(the paper's FIG. 2), so one extruded line spans two cells.

Cell ``(row, col)`` has its centre at painting coordinates
``x = (col + 0.5) * cell_pitch_mm``, ``y = height_mm - (row + 0.5) * cell_pitch_mm``
(row 0 is the top of the image; the painting's origin is its bottom-left corner).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..config import Mix

__all__ = ["NO_PAINT", "ColorPlan", "PlanMix"]

#: Cell value for "no paint here" (transparent pixels, excluded strands).
NO_PAINT = -1


@dataclass(frozen=True)
class PlanMix:
    """A mix used by a plan, with the colour the plan assumes it prints.

    ``lab`` is CIELAB (D65) and ``rgb_hex`` its sRGB for display; ``measured``
    tells whether the colour was measured or predicted by the mixing model.
    """

    mix: Mix
    lab: tuple[float, float, float]
    rgb_hex: str
    measured: bool = False

    @property
    def name(self) -> str:
        return self.mix.name

    @property
    def ratios(self) -> tuple[float, ...]:
        return self.mix.normalised()

    @property
    def is_blend(self) -> bool:
        """True when two or more inlets feed this mix."""
        return sum(1 for r in self.mix.ratios if r > 0) >= 2


@dataclass(frozen=True)
class ColorPlan:
    """A grid of cells, each a mix index into ``mixes`` or :data:`NO_PAINT`.

    Attributes
    ----------
    cells
        ``int16`` array (rows, cols).
    excluded
        ``bool`` array (rows, cols): cells that wanted paint but were removed
        as unprintable (strands narrower than a line); shown black in previews.
    mixes
        The mixes the plan uses; ``cells`` index into this tuple.
    order
        Print order of layer 0 as indices into ``mixes``; odd layers run it
        backwards, so a layer starts with the mix the previous one ended with.
    cell_pitch_mm, width_mm, height_mm
        Grid pitch and painting size.
    stats
        JSON-serialisable figures (superpixels, clusters, regions merged,
        area per mix, mean ΔE00 against the resampled image, stage times).
    """

    cells: np.ndarray
    excluded: np.ndarray
    mixes: tuple[PlanMix, ...]
    order: tuple[int, ...]
    cell_pitch_mm: float
    width_mm: float
    height_mm: float
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def grid(self) -> tuple[int, int]:
        """``(rows, cols)``."""
        return int(self.cells.shape[0]), int(self.cells.shape[1])

    def order_for_layer(self, layer: int) -> tuple[int, ...]:
        """The mix order of a layer: the plan's order, reversed on odd layers."""
        return self.order if layer % 2 == 0 else tuple(reversed(self.order))

    def cell_center_mm(self, row: np.ndarray | int, col: np.ndarray | int) -> tuple[Any, Any]:
        """Painting coordinates (mm) of cell centres."""
        x = (np.asarray(col) + 0.5) * self.cell_pitch_mm
        y = self.height_mm - (np.asarray(row) + 0.5) * self.cell_pitch_mm
        return x, y
