"""The print grid: how many cells, and the image resampled onto them.

The cell pitch is **half the line width**: the contour strategy stores every
other border ring (the paper's FIG. 2), so one extruded line spans two cells.
With the default 0.4 mm line a 50 mm wide painting has 250 columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..config import Settings
from ..errors import PlacementError
from ..gcode.placement import PRIME_KEEP_OUT_MM, check_footprint
from .io import PAINT_ALPHA, LoadedImage

__all__ = ["MAX_GRID_CELLS", "GridSpec", "grid_spec", "resample"]

#: Largest grid accepted (rows × cols); about 2.4 GB of working memory above it.
MAX_GRID_CELLS = 16_000_000


@dataclass(frozen=True)
class GridSpec:
    """Grid size and the painting's size in mm (``cols * cell_pitch_mm`` wide)."""

    rows: int
    cols: int
    cell_pitch_mm: float

    @property
    def width_mm(self) -> float:
        return self.cols * self.cell_pitch_mm

    @property
    def height_mm(self) -> float:
        return self.rows * self.cell_pitch_mm


def grid_spec(source_size: tuple[int, int], settings: Settings) -> GridSpec:
    """Size the grid from the placement settings, keeping the image's aspect.

    ``placement.width_mm`` or ``height_mm`` sets the size; with neither, the
    painting is as large as fits the bed inside ``placement.fit_margin_mm`` (and,
    with a prime line, clear of its strip along the front edge).

    Raises
    ------
    PlacementError
        If the painting does not fit the bed where it is placed
        (:func:`~..gcode.placement.check_footprint`), is smaller than 2×2 cells, or has
        more than :data:`MAX_GRID_CELLS` cells.
    """
    w_px, h_px = source_size
    pitch = settings.print.line_width_mm / 2.0
    place, machine = settings.placement, settings.machine
    if place.width_mm is not None:
        width_mm = place.width_mm
        height_mm = width_mm * h_px / w_px
    elif place.height_mm is not None:
        height_mm = place.height_mm
        width_mm = height_mm * w_px / h_px
    else:
        # Centred on the bed: the prime line's strip takes the front margin, and the
        # back one to match.
        front_mm = max(place.fit_margin_mm, PRIME_KEEP_OUT_MM if settings.print.prime_line else 0)
        avail_w = machine.bed_width_mm - 2 * place.fit_margin_mm
        avail_d = machine.bed_depth_mm - 2 * front_mm
        if avail_w <= 0 or avail_d <= 0:
            raise PlacementError(
                f"placement.fit_margin_mm ({place.fit_margin_mm} mm) leaves no room on the "
                f"{machine.bed_width_mm}×{machine.bed_depth_mm} mm bed"
            )
        scale = min(avail_w / w_px, avail_d / h_px)
        width_mm, height_mm = w_px * scale, h_px * scale
    # Round down when fitting so the margin is kept; otherwise to the nearest cell.
    rnd = np.floor if place.width_mm is None and place.height_mm is None else np.rint
    cols = int(max(rnd(width_mm / pitch + 1e-9), 1))
    rows = int(max(rnd(height_mm / pitch + 1e-9), 1))
    spec = GridSpec(rows, cols, pitch)
    if rows < 2 or cols < 2:
        raise PlacementError(
            f"a {width_mm:.1f}×{height_mm:.1f} mm painting is smaller than two lines "
            f"of {settings.print.line_width_mm} mm"
        )
    if rows * cols > MAX_GRID_CELLS:
        raise PlacementError(
            f"a {spec.width_mm:.0f}×{spec.height_mm:.0f} mm painting at "
            f"{settings.print.line_width_mm} mm lines needs {rows}×{cols} cells, more than "
            f"{MAX_GRID_CELLS:,}; choose a smaller size or a wider line"
        )
    # Where it lands, checked now: a painting the writer would refuse is refused before
    # its colours are planned (a minute on a Raspberry Pi), not after.
    check_footprint(spec.width_mm, spec.height_mm, settings)
    return spec


def resample(image: LoadedImage, spec: GridSpec) -> tuple[np.ndarray, np.ndarray]:
    """Area-resample the image onto the grid.

    Colours are averaged over painted pixels only (transparent pixels carry
    junk colours), and a cell is painted when at least half its area is.

    Returns
    -------
    rgb, paint
        float32 ``(rows, cols, 3)`` sRGB and bool ``(rows, cols)``.
    """
    size = (spec.cols, spec.rows)
    interp = cv2.INTER_AREA
    weight = image.paint.astype(np.float32)
    if image.paint.all():
        rgb = cv2.resize(image.rgb, size, interpolation=interp)
        return np.clip(rgb, 0, 1).astype(np.float32), np.ones((spec.rows, spec.cols), bool)
    premult = image.rgb * weight[..., None]
    rgb_w = cv2.resize(premult, size, interpolation=interp)
    cover = cv2.resize(weight, size, interpolation=interp)
    with np.errstate(invalid="ignore", divide="ignore"):
        rgb = np.where(cover[..., None] > 0, rgb_w / cover[..., None], 0.0)
    paint = cover >= PAINT_ALPHA - 1e-6
    return np.clip(rgb, 0, 1).astype(np.float32), paint
