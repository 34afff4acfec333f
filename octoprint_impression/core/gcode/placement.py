"""Where a painting lands on the bed, refused when it does not fit (never clipped).

The painting is centred on the bed (or at ``placement.center_x_mm`` /
``center_y_mm``), mirrored in X when ``placement.mirror``.  A painting (or the
prime line's strip along the front edge) that does not fit the bed, or a Z above
``machine.max_height_mm``, is a :class:`PlacementError`.  A job's height is checked before
anything else (:func:`check_height`) and its print grid as soon as it is sized
(:func:`check_footprint`), so a painting that cannot be printed is refused before its
colours are planned; the writer checks its toolpath again.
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
    "check_footprint",
    "check_height",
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
        As :func:`check_footprint` and :func:`check_height`.

    Returns
    -------
    Placement

    Raises
    ------
    PlacementError
        As :func:`check_footprint` and :func:`check_height`.
    """
    x0, x1, y0 = check_footprint(toolpath.width_mm, toolpath.height_mm, settings)
    top = check_height(settings, max((layer.z_mm for layer in toolpath.layers), default=0.0))
    mirror = settings.placement.mirror
    return Placement(
        off_x=x1 if mirror else x0,
        sign_x=-1.0 if mirror else 1.0,
        off_y=y0,
        mirror=mirror,
        top_z=top,
    )


def check_footprint(
    width_mm: float, height_mm: float, settings: Settings
) -> tuple[float, float, float]:
    """Where a painting of this size lands on the bed, ``(x0, x1, y0)``; refuse what does not fit.

    Parameters
    ----------
    width_mm, height_mm
        The painting's size.
    settings
        Reads ``placement``, ``machine`` (the bed) and ``print.prime_line`` only: the print
        grid is checked with it as soon as it is sized.

    Raises
    ------
    PlacementError
        The painting (with the prime line's strip) does not fit the bed, or the bed is too
        narrow for the prime line.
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
    return x0, x1, y0


def check_height(settings: Settings, top_z_mm: float | None = None) -> float:
    """The highest Z of the print, Z-hop included; refuse one above the machine's.

    Parameters
    ----------
    settings
        ``machine.max_height_mm``, ``retraction.z_hop_mm`` and, without ``top_z_mm``, the
        layers of ``print``.
    top_z_mm
        The top of the last layer; by default that of the layers the settings make.

    Raises
    ------
    PlacementError
        Z would exceed ``machine.max_height_mm``.
    """
    if top_z_mm is None:
        top_z_mm = max((z for z, _ in layer_heights_mm(settings.print)), default=0.0)
    top = top_z_mm + settings.retraction.z_hop_mm
    limit = settings.machine.max_height_mm
    if top > limit + 1e-6:
        raise PlacementError(
            f"the print reaches Z{top:.2f} mm, above machine.max_height_mm ({limit:g} mm)"
        )
    return top
