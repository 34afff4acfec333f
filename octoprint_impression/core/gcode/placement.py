"""Where a painting lands on the bed, refused when it does not fit (never clipped).

The painting is centred on the bed (or at ``placement.center_x_mm`` /
``center_y_mm``), mirrored in X when ``placement.mirror``.  A painting (or the
prime line's strip along the front edge) that does not fit the bed, or a Z above
``machine.max_height_mm``, is a :class:`PlacementError`.  The print grid is checked
with :func:`fit_on_bed` as soon as it is sized, so a painting that cannot be printed
is refused before its colours are planned; the writer checks its toolpath again.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..config import Settings
from ..errors import PlacementError
from ..toolpath.model import Toolpath, layer_heights_mm

__all__ = [
    "PRIME_KEEP_OUT_MM",
    "PRIME_LENGTH_MM",
    "PRIME_WIDTH_FACTOR",
    "PRIME_X_MM",
    "PRIME_Y_MM",
    "Placement",
    "fit_on_bed",
    "place",
]

#: The prime line runs along the front edge, at this Y, starting at this X.
PRIME_Y_MM = 3.0
PRIME_X_MM = 5.0
PRIME_LENGTH_MM = 80.0
#: The prime line is twice as wide as a painting line, to purge more.
PRIME_WIDTH_FACTOR = 2.0
#: With a prime line, the painting must keep this far from the front edge.
PRIME_KEEP_OUT_MM = 6.0


@dataclass(frozen=True)
class Placement:
    """Painting to bed: bed X = ``off_x + sign_x · x``, bed Y = ``off_y + y``."""

    off_x: float
    sign_x: float
    off_y: float
    mirror: bool
    #: The highest Z of the print, Z-hop included (mm).
    top_z: float


def place(toolpath: Toolpath, settings: Settings) -> Placement:
    """Bed offset and mirror of a toolpath; refuse what does not fit.

    Parameters
    ----------
    toolpath
        Its size (``width_mm``, ``height_mm``) and layer heights are read.
    settings
        As :func:`fit_on_bed`.

    Returns
    -------
    Placement

    Raises
    ------
    PlacementError
        As :func:`fit_on_bed`.
    """
    top_z = max((layer.z_mm for layer in toolpath.layers), default=0.0)
    return fit_on_bed(toolpath.width_mm, toolpath.height_mm, settings, top_z_mm=top_z)


def fit_on_bed(
    width_mm: float, height_mm: float, settings: Settings, top_z_mm: float | None = None
) -> Placement:
    """Bed offset and mirror of a painting of this size; refuse what does not fit.

    Parameters
    ----------
    width_mm, height_mm
        The painting's size.
    settings
        ``placement``, ``machine`` (bed, ``max_height_mm``), ``print`` (``prime_line``,
        and the layers when ``top_z_mm`` is not given) and ``retraction.z_hop_mm``.
    top_z_mm
        The top of the last layer; by default that of the layers the settings make.

    Returns
    -------
    Placement

    Raises
    ------
    PlacementError
        The painting (with the prime line's strip) does not fit the bed, the
        bed is too narrow for the prime line, or Z would exceed
        ``machine.max_height_mm``.
    """
    m, pl = settings.machine, settings.placement
    w, h = width_mm, height_mm
    cx = m.bed_width_mm / 2.0 if pl.center_x_mm is None else pl.center_x_mm
    cy = m.bed_depth_mm / 2.0 if pl.center_y_mm is None else pl.center_y_mm
    x0, x1, y0, y1 = cx - w / 2.0, cx + w / 2.0, cy - h / 2.0, cy + h / 2.0
    front = PRIME_KEEP_OUT_MM if settings.print.prime_line else 0.0
    tol = 1e-6
    if x0 < -tol or y0 < front - tol or x1 > m.bed_width_mm + tol or y1 > m.bed_depth_mm + tol:
        where = "centred" if pl.center_x_mm is None and pl.center_y_mm is None else "placed"
        extra = (
            f" and keep {PRIME_KEEP_OUT_MM:g} mm clear of the front edge for the prime line"
            if front
            else ""
        )
        raise PlacementError(
            f"the painting ({w:.1f} x {h:.1f} mm, {where} at X{cx:.1f} Y{cy:.1f}) does not "
            f"fit the {m.bed_width_mm:g} x {m.bed_depth_mm:g} mm bed{extra}; "
            "make it smaller or move it"
        )
    if settings.print.prime_line and m.bed_width_mm - 2 * PRIME_X_MM <= 0:
        raise PlacementError("the bed is too narrow for the prime line; switch it off")
    if top_z_mm is None:
        top_z_mm = max((z for z, _ in layer_heights_mm(settings.print)), default=0.0)
    top = top_z_mm + settings.retraction.z_hop_mm
    if top > m.max_height_mm + tol:
        raise PlacementError(
            f"the print reaches Z{top:.2f} mm, above machine.max_height_mm ({m.max_height_mm:g} mm)"
        )
    return Placement(
        off_x=x1 if pl.mirror else x0,
        sign_x=-1.0 if pl.mirror else 1.0,
        off_y=y0,
        mirror=pl.mirror,
        top_z=top,
    )
