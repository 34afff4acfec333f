"""The Toolpath: plain data read by both the G-code writer and the preview.

Coordinates are painting coordinates in mm (origin at the painting's
bottom-left corner, see :mod:`..plan`); the writer adds placement (bed offset,
mirror) and Z.  What the preview draws is what the writer prints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from ..colorplan.model import PlanMix
from ..config import PrintParams

__all__ = [
    "MAX_WIPE_SHARE",
    "SHORT_HOP_MM",
    "Layer",
    "ExtrusionPath",
    "Section",
    "Toolpath",
    "layer_heights_mm",
    "wipe_points",
]

#: Longest travel that may skip retraction, and only where it stays over its
#: own mix's printed area (:attr:`ExtrusionPath.hop_after`).  The paper retracts on
#: "each no extrusion movement"; a hop this short over the mix's own lines
#: drops at most a little of the same colour on them.
SHORT_HOP_MM = 2.0

#: Largest share of a path that its early retraction may wipe over.  The
#: paper's premise: the melt under pressure when extrusion stops keeps
#: flowing while the filament is pulled back, so the wiped points are still
#: printed by it (the writer extrudes their material before the wipe).  The
#: paper calibrated that melt as 15 points on its squares' long rings; on a
#: path shorter than 100 points the same 15 would leave more than 15 % of it
#: to ooze, and a short innermost ring to ooze alone.  So at least 85 % of
#: every path is extruded on purpose: a path too short for its retraction
#: points gets a proportionally shorter (and slower) wipe that still pulls
#: the whole retraction length.
MAX_WIPE_SHARE = 0.15


def wipe_points(steps: float, retract_points: float) -> float:
    """Points a path of ``steps`` cell steps wipes over while retracting.

    >>> wipe_points(200, 15), wipe_points(20, 15)
    (15.0, 3.0)
    """
    return float(min(float(retract_points), MAX_WIPE_SHARE * float(steps)))


@dataclass(frozen=True)
class ExtrusionPath:
    """One extruding polyline.

    Attributes
    ----------
    points
        ``float`` array (n, 2) of simplified vertices in mm, n ≥ 2.
    point_index
        ``int`` array (n,): for each vertex, its index in the path's original
        sequence of cell steps ("points", the paper's unit for early
        retraction and switch-ahead).  ``point_index[0] == 0`` and
        ``point_index[-1] == n_points - 1``.  A vertex dropped by
        simplification lies between two kept ones; the writer interpolates
        linearly in index to place a counted point on a merged segment.
    closed
        True for a ring whose last vertex joins its first.
    flow
        Optional ``float`` array (n - 1,): relative flow of each segment
        (``None``: 1 everywhere).  The walker's diagonal steps are √2 long but
        paint one point's area, so they extrude 1/√2 per mm.
    hop_after
        True when the travel to the next path of the same section is a short
        hop (at most :data:`SHORT_HOP_MM`) that stays over this mix's own
        area: the writer then extrudes this path to its end and does not
        retract.  Every other travel is retracted.
    retract_points, retract_mm
        This path's early retraction when it differs from the settings
        (calibration ladders); ``None``: ``settings.retraction``.
    centre_line
        True for the centre line of a region one or two lines wide
        (:mod:`.centreline`): its ``flow`` makes it as wide as the region.
    """

    points: np.ndarray
    point_index: np.ndarray
    closed: bool = False
    flow: Optional[np.ndarray] = None
    hop_after: bool = False
    retract_points: Optional[int] = None
    retract_mm: Optional[float] = None
    centre_line: bool = False

    @property
    def n_points(self) -> int:
        """Number of cell steps (original points) along the path."""
        return int(self.point_index[-1]) + 1

    @property
    def length_mm(self) -> float:
        d = np.diff(self.points, axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum())


@dataclass(frozen=True)
class Section:
    """All paths of one mix in one layer, in print order.

    ``switch_points``, when not ``None``, replaces the settings' switch-ahead
    for the mix commanded at this section's end (calibration ladders).
    """

    mix: int  # index into Toolpath.mixes
    paths: tuple[ExtrusionPath, ...]
    switch_points: Optional[int] = None


def layer_heights_mm(print_params: PrintParams) -> list[tuple[float, float]]:
    """``(z_mm, height_mm)`` of each layer the print settings make, bottom first.

    The first layer has its own height; ``z_mm`` is the top of the layer.
    """
    layers, z = [], 0.0
    for i in range(print_params.layers):
        h = print_params.first_layer_height_mm if i == 0 else print_params.layer_height_mm
        z += h
        layers.append((round(z, 6), h))
    return layers


@dataclass(frozen=True)
class Layer:
    """One layer: its Z (top of the layer), height, and its sections in print order."""

    index: int
    z_mm: float
    height_mm: float
    sections: tuple[Section, ...]


@dataclass(frozen=True)
class Toolpath:
    """Everything the writer prints and the preview shows.

    Attributes
    ----------
    layers
        In print order.
    mixes
        The plan's mixes; ``Section.mix`` indexes this tuple.
    excluded_mm
        ``float`` array (m, 2): centres of cells that wanted paint but are not
        printed (too small, unreachable): the black spots of the paper's FIG. 4.
    width_mm, height_mm, line_width_mm, point_pitch_mm
        Painting size, extruded line width and the nominal length of one point.
    stats
        JSON-serialisable figures (paths, breaks, excluded cells, lengths).
    """

    layers: tuple[Layer, ...]
    mixes: tuple[PlanMix, ...]
    excluded_mm: np.ndarray
    width_mm: float
    height_mm: float
    line_width_mm: float
    point_pitch_mm: float
    stats: dict[str, Any] = field(default_factory=dict)
