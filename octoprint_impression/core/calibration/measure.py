"""Measured colours read from a photo of the swatch card (:func:`measure_photo`).

Colours typed in (hex / CIELAB) are :mod:`.typed`'s; a photo ends in the
same CIELAB per mix (:meth:`PhotoMeasurement.measured`).

Steps
    1. The card's four outer corners: given (the user clicks them: top left,
       top right, bottom right, bottom left of the card as its key shows it)
       or found (:func:`find_card`: the largest blob that differs from the
       photo's border colour, its gaps closed, fitted with a quadrilateral).
    2. The card is rectified with a homography (OpenCV) to a few pixels per
       millimetre, with a margin around it.
    3. Each square is sampled on a ring between its border and its centre
       (30 % to 70 % of its side, the median per channel): the outer rings
       carry the previous mix's transition and the edge's blur, the centre
       the next mix's transition (switch-ahead lands there).
    4. White balance: per-channel gains in linear RGB that bring the
       reference (the surround of the card, e.g. white paper under it, or
       the bed in the gaps between squares) to its known colour
       (``reference_color``; ``None`` keeps its lightness and only removes
       the cast).  This is a von Kries correction in camera RGB: exact for a
       cast that scales the channels, which is what an illuminant does.
    5. With ``orient=True`` the eight ways the four corners can map onto the
       card (turned, or photographed from the bed side) are all tried; the
       one whose colours are closest to the expected colours wins (the
       expected colours are only used to choose among eight layouts).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from .. import color
from ..config import parse_color
from ..errors import ConfigError, ImageError
from .swatches import CardLayout
from .typed import parse_measured

__all__ = [
    "PhotoMeasurement",
    "find_card",
    "layout_from_dict",
    "measure_photo",
    "order_corners",
    "parse_corners",
]

#: Rectified image resolution and the margin kept around the card.
PX_PER_MM = 10.0
MARGIN_MM = 4.0
#: The surround reference: a band this far outside the card's edge.
SURROUND_MM = (1.0, 3.5)
#: The sampled ring of each square, as fractions of its half side from the centre.
RING = (0.3, 0.7)
#: Too few reference pixels to trust.
MIN_REFERENCE_PX = 50
#: Luminance weights of linear sRGB (its Y row).
_Y = np.array([0.2126, 0.7152, 0.0722])


@dataclass(frozen=True)
class PhotoMeasurement:
    """What :func:`measure_photo` read from a photo.

    Attributes
    ----------
    squares
        Per square of the layout: ``index``, ``name``, ``lab``, ``hex``,
        ``expected_lab``, ``delta_e00`` (against the expected colour: the
        mixing model's prediction, or the stored measurement), ``pixels``.
    corners_px
        The card's corners in the photo, ``[[x, y], …]``, in the card's
        order (top left, top right, bottom right, bottom left).
    found
        True when :func:`find_card` found the corners.
    orientation
        Which of the eight corner assignments was used (0: as given).
    orientation_margin
        Mean ΔE00 of the second best assignment minus the best: small means
        the choice was doubtful.
    reference
        ``kind``, ``photo_hex`` (its colour in the photo), ``target_hex`` and
        ``gains`` (linear RGB).
    rectified
        uint8 ``(h, w, 3)`` of the white-balanced, rectified card (for a UI).
    """

    squares: tuple[dict[str, Any], ...]
    corners_px: tuple[tuple[float, float], ...]
    found: bool
    orientation: int
    orientation_margin: float | None
    reference: dict[str, Any]
    rectified: np.ndarray = field(repr=False, compare=False)

    @property
    def measured(self) -> dict[str, tuple[float, float, float]]:
        """Mix name → measured CIELAB (for :func:`apply_measurements`)."""
        return {s["name"]: tuple(s["lab"]) for s in self.squares}  # type: ignore[misc]

    def to_dict(self) -> dict[str, Any]:
        return {
            "squares": [dict(s) for s in self.squares],
            "corners_px": [list(c) for c in self.corners_px],
            "found": self.found,
            "orientation": self.orientation,
            "orientation_margin": self.orientation_margin,
            "reference": dict(self.reference),
        }


def parse_corners(text: str) -> np.ndarray:
    """``"x,y;x,y;x,y;x,y"`` → ``(4, 2)`` float array.

    Raises
    ------
    ConfigError
    """
    try:
        pts = [tuple(float(v) for v in part.split(",")) for part in text.split(";") if part.strip()]
    except ValueError:
        pts = []
    if len(pts) != 4 or any(len(p) != 2 for p in pts):
        raise ConfigError("corners", f"expected four x,y pairs separated by ';', got {text!r}")
    return np.array(pts, float)


def _as_uint8(image: np.ndarray) -> np.ndarray:
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] < 3:
        raise ImageError(f"expected an (h, w, 3) RGB photo, got shape {arr.shape}")
    arr = arr[..., :3]
    if arr.dtype != np.uint8:
        arr = np.clip(np.rint(arr.astype(np.float64) * 255.0), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(arr)


def order_corners(points: np.ndarray) -> np.ndarray:
    """Four points in clockwise order on the photo, starting at the top left."""
    pts = np.asarray(points, float).reshape(4, 2)
    centre = pts.mean(axis=0)
    angle = np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0])  # y down: clockwise
    pts = pts[np.argsort(angle)]
    start = int(np.argmin(pts.sum(axis=1)))
    return np.roll(pts, -start, axis=0)


def find_card(image: np.ndarray) -> np.ndarray:
    """The card's four outer corners in a photo (top left first, clockwise).

    The card is taken to be the largest region whose colour differs from the
    photo's border (the bed or the paper it lies on); the gaps between its
    squares are closed, and the region is fitted with a quadrilateral.

    Raises
    ------
    ImageError
        No card-like region (then give the four corners).
    """
    rgb = _as_uint8(image)
    h, w = rgb.shape[:2]
    scale = min(1.0, 800.0 / max(h, w))
    small = cv2.resize(rgb, (max(1, round(w * scale)), max(1, round(h * scale))),
                       interpolation=cv2.INTER_AREA) if scale < 1 else rgb  # fmt: skip
    lab = cv2.cvtColor(small.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    sh, sw = lab.shape[:2]
    b = max(2, round(0.03 * min(sh, sw)))
    frame = np.concatenate(
        [lab[:b].reshape(-1, 3), lab[-b:].reshape(-1, 3), lab[:, :b].reshape(-1, 3),
         lab[:, -b:].reshape(-1, 3)]
    )  # fmt: skip
    background = np.median(frame, axis=0)
    dist = np.linalg.norm(lab - background, axis=2)
    spread = float(np.percentile(np.linalg.norm(frame - background, axis=1), 99))
    level = np.clip(dist * 4.0, 0, 255).astype(np.uint8)
    otsu, _ = cv2.threshold(level, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    thresh = max(otsu / 4.0, spread * 1.5, 8.0)
    mask = (dist > thresh).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        raise ImageError("no card found in the photo; give its four corners")
    # The squares are separate blobs (the gaps show the background): start at
    # the largest and join every similar blob within about a square's size.
    areas = stats[1:, cv2.CC_STAT_AREA].astype(float)
    biggest = float(areas.max())
    near = 0.75 * np.sqrt(biggest)
    boxes = {
        i + 1: stats[i + 1, :4].astype(float) for i in range(n - 1) if areas[i] >= 0.1 * biggest
    }
    group = {int(np.argmax(areas)) + 1}
    changed = True
    while changed:
        changed = False
        gx0 = min(boxes[i][0] for i in group)
        gy0 = min(boxes[i][1] for i in group)
        gx1 = max(boxes[i][0] + boxes[i][2] for i in group)
        gy1 = max(boxes[i][1] + boxes[i][3] for i in group)
        for i, (x, y, bw, bh) in boxes.items():
            if i in group:
                continue
            gap_x = max(gx0 - (x + bw), x - gx1, 0.0)
            gap_y = max(gy0 - (y + bh), y - gy1, 0.0)
            if max(gap_x, gap_y) <= near:
                group.add(i)
                changed = True
    card = np.isin(labels, sorted(group))
    area = float(card.sum())
    if area < 0.01 * sh * sw or area > 0.95 * sh * sw:
        raise ImageError("no card found in the photo; give its four corners")
    best = cv2.findNonZero(card.astype(np.uint8))
    hull = cv2.convexHull(best)
    perimeter = cv2.arcLength(hull, True)
    quad = None
    for eps in (0.01, 0.02, 0.03, 0.05, 0.08):
        approx = cv2.approxPolyDP(hull, eps * perimeter, True)
        if len(approx) == 4:
            quad = approx.reshape(4, 2).astype(float)
            break
    if quad is None:
        quad = cv2.boxPoints(cv2.minAreaRect(hull)).astype(float)
    # Pixel centres of the small image back to the photo's pixel coordinates.
    return order_corners((quad + 0.5) / scale - 0.5)


def _dihedral(corners: np.ndarray) -> list[np.ndarray]:
    """The eight assignments of four clockwise corners to the card's TL, TR, BR, BL."""
    out = []
    for flip in (False, True):
        base = corners[[1, 0, 3, 2]] if flip else corners
        for k in range(4):
            out.append(np.roll(base, -k, axis=0))
    return out


def _masks(layout: CardLayout, shape: tuple[int, int], reference: str) -> tuple[list, np.ndarray]:
    """Per-square sample masks and the reference mask, on the rectified image."""
    hh, ww = shape
    m = MARGIN_MM * PX_PER_MM
    yy, xx = np.mgrid[0:hh, 0:ww]
    # Rectified pixel centre -> card mm (y up).
    x_mm = (xx + 0.5 - m) / PX_PER_MM
    y_mm = layout.height_mm - (yy + 0.5 - m) / PX_PER_MM
    squares = []
    near_square = np.zeros(shape, bool)
    for sq in layout.squares:
        x0, y0, x1, y1 = sq.box_mm
        cx, cy, half = (x0 + x1) / 2, (y0 + y1) / 2, (x1 - x0) / 2
        cheb = np.maximum(np.abs(x_mm - cx), np.abs(y_mm - cy)) / half
        squares.append((cheb >= RING[0]) & (cheb <= RING[1]))
        pad = 0.25 + 0.5 * layout.cell_pitch_mm
        near_square |= (np.abs(x_mm - cx) <= half + pad) & (np.abs(y_mm - cy) <= half + pad)
    dx = np.maximum(np.maximum(-x_mm, x_mm - layout.width_mm), 0)
    dy = np.maximum(np.maximum(-y_mm, y_mm - layout.height_mm), 0)
    outside = np.maximum(dx, dy)
    if reference == "surround":
        ref = (outside >= SURROUND_MM[0]) & (outside <= SURROUND_MM[1])
    elif reference == "gaps":
        ref = (outside == 0) & ~near_square
    else:
        raise ConfigError("reference", f"must be surround or gaps, got {reference!r}")
    return squares, ref


def _target_linear(reference_color: str | None, photo_linear: np.ndarray) -> np.ndarray:
    if reference_color is None:
        y = float(photo_linear @ _Y)
        return np.full(3, y)
    kind, value = _parse_reference(reference_color)
    if kind == "hex":
        return np.asarray(color.srgb_to_linear(np.asarray(value)))
    return np.asarray(color.srgb_to_linear(color.lab_to_srgb(np.asarray(value))))


def _parse_reference(text: str) -> tuple[str, tuple[float, float, float]]:
    if text.strip().lower() == "white":
        return "hex", (1.0, 1.0, 1.0)
    try:
        return parse_color(text)
    except ValueError as exc:
        raise ConfigError("reference_color", str(exc)) from None


def _given_corners(corners: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    """The user's four corners as a float ``(4, 2)`` array, checked."""
    pts = np.asarray(corners, float)
    if pts.shape != (4, 2) or not np.all(np.isfinite(pts)):
        raise ConfigError("corners", "need four (x, y) points")
    if abs(cv2.contourArea(pts.astype(np.float32))) < 16:
        raise ImageError("the four corners do not enclose an area; click the card's corners")
    return pts


def _square_rows(
    layout: CardLayout,
    labs: np.ndarray,
    pixels: Sequence[int],
    expected: np.ndarray,
) -> list[dict[str, Any]]:
    """One row of the measurement per square: its colour read, expected and their ΔE00."""
    squares = []
    for sq, lab, n_px, exp in zip(layout.squares, labs, pixels, expected):
        squares.append(
            {
                "index": sq.index,
                "name": sq.name,
                "ratios": [float(r) for r in sq.ratios],
                "lab": [round(float(v), 2) for v in lab],
                "hex": color.lab_to_hex(lab),
                "expected_lab": [round(float(v), 2) for v in exp],
                "delta_e00": round(float(color.delta_e00(lab, exp)), 2),
                "pixels": int(n_px),
            }
        )
    return squares


def measure_photo(
    image: np.ndarray,
    layout: CardLayout,
    *,
    corners: np.ndarray | Sequence[Sequence[float]] | None = None,
    reference: str = "surround",
    reference_color: str | None = "#ffffff",
    orient: bool = True,
) -> PhotoMeasurement:
    """Measure every square of a swatch card in a photo.

    Parameters
    ----------
    image
        The photo, ``(h, w, 3)`` sRGB, uint8 or floats in 0..1
        (:attr:`~..image.io.LoadedImage.rgb`).
    layout
        The card's layout (:func:`~.swatches.card_layout` with the options the
        card was made with, or ``job.summary["layout"]`` through
        :func:`layout_from_dict`).
    corners
        ``(4, 2)`` photo pixels (x right, y down) of the card's outer
        corners, top left, top right, bottom right, bottom left; ``None``
        finds them (:func:`find_card`).
    reference
        ``"surround"``: a band 1 to 3.5 mm outside the card (what it lies
        on); ``"gaps"``: the gaps between the squares (the bed, when the card
        is photographed on it).
    reference_color
        The reference's true colour (``#rrggbb``, ``lab(…)`` or ``"white"``);
        ``None``: a neutral grey of unknown lightness (removes the cast only).
    orient
        Try the eight corner assignments and keep the best (see module doc).

    Returns
    -------
    PhotoMeasurement

    Raises
    ------
    ImageError
        Not an RGB photo, no card found, corners that do not make a
        quadrilateral, or too little of the reference visible.
    ConfigError
        Bad ``reference`` / ``reference_color`` / corners.
    """
    rgb = _as_uint8(image)
    found = corners is None
    pts = find_card(rgb) if corners is None else _given_corners(corners)
    m = MARGIN_MM * PX_PER_MM
    ww = int(round(layout.width_mm * PX_PER_MM + 2 * m))
    hh = int(round(layout.height_mm * PX_PER_MM + 2 * m))
    dst = np.array(
        [[m, m], [m + layout.width_mm * PX_PER_MM, m],
         [m + layout.width_mm * PX_PER_MM, m + layout.height_mm * PX_PER_MM],
         [m, m + layout.height_mm * PX_PER_MM]], np.float32,
    )  # fmt: skip
    square_masks, ref_mask = _masks(layout, (hh, ww), reference)
    expected = np.array(
        [parse_measured(s.measured_color) if s.measured_color else s.predicted_lab
         for s in layout.squares]
    )  # fmt: skip
    valid_src = np.full(rgb.shape[:2], 255, np.uint8)

    candidates = _dihedral(pts) if orient else [pts]
    results = []
    for k, cand in enumerate(candidates):
        h_mat = cv2.getPerspectiveTransform(cand.astype(np.float32), dst)
        warped = cv2.warpPerspective(rgb, h_mat, (ww, hh), flags=cv2.INTER_LINEAR)
        valid = cv2.warpPerspective(valid_src, h_mat, (ww, hh), flags=cv2.INTER_NEAREST) > 0
        results.append((k, cand, warped, valid, *_read(warped, valid, square_masks, ref_mask,
                                                         reference_color)))  # fmt: skip
    # The orientation whose squares read closest to what the card should show.
    scores = [float(np.mean(color.delta_e00(res[4], expected))) for res in results]
    best = int(np.argmin(scores))
    ordered = sorted(scores)
    margin = round(ordered[1] - ordered[0], 2) if len(ordered) > 1 else None
    k, cand, warped, valid, labs, pixels, ref_srgb, target, gains = results[best]

    squares = _square_rows(layout, labs, pixels, expected)
    lin = color.srgb_to_linear(warped.astype(np.float64) / 255.0) * gains
    balanced = np.clip(np.rint(color.linear_to_srgb(np.clip(lin, 0, 1)) * 255), 0, 255)
    balanced[~valid] = 0
    return PhotoMeasurement(
        squares=tuple(squares),
        corners_px=tuple((round(float(x), 2), round(float(y), 2)) for x, y in cand),
        found=found,
        orientation=k,
        orientation_margin=margin,
        reference={
            "kind": reference,
            "photo_hex": color.rgb_to_hex(ref_srgb),
            "target_hex": color.rgb_to_hex(color.linear_to_srgb(np.clip(target, 0, 1))),
            "gains": [round(float(g), 4) for g in gains],
        },
        rectified=balanced.astype(np.uint8),
    )


def _read(
    warped: np.ndarray,
    valid: np.ndarray,
    square_masks: list[np.ndarray],
    ref_mask: np.ndarray,
    reference_color: str | None,
) -> tuple[np.ndarray, list[int], np.ndarray, np.ndarray, np.ndarray]:
    """White-balanced CIELAB per square (medians), and the reference figures."""
    ref = ref_mask & valid
    if int(ref.sum()) < MIN_REFERENCE_PX:
        raise ImageError(
            "too little of the reference is visible in the photo; leave a margin around the card"
        )
    # The median commutes with the (monotonic) sRGB curve: take it on the codes.
    ref_srgb = np.median(warped[ref], axis=0) / 255.0
    ref_lin = np.maximum(color.srgb_to_linear(ref_srgb), 1e-4)
    target = _target_linear(reference_color, ref_lin)
    gains = target / ref_lin
    labs, pixels = [], []
    for mask in square_masks:
        sel = mask & valid
        n = int(sel.sum())
        pixels.append(n)
        if n == 0:
            labs.append(np.array([0.0, 0.0, 0.0]))
            continue
        med = np.median(warped[sel], axis=0) / 255.0
        lin = np.clip(color.srgb_to_linear(med) * gains, 0.0, 1.0)
        labs.append(color.srgb_to_lab(color.linear_to_srgb(lin)))
    return np.array(labs), pixels, ref_srgb, target, gains


def layout_from_dict(data: Mapping[str, Any]) -> CardLayout:
    """A :class:`CardLayout` back from :meth:`CardLayout.to_dict` (e.g. a stored key)."""
    from .swatches import SwatchSquare

    try:
        squares = tuple(
            SwatchSquare(
                index=int(s["index"]),
                name=str(s["name"]),
                ratios=tuple(float(v) for v in s["ratios"]),
                row=int(s["row"]),
                col=int(s["col"]),
                box_mm=tuple(float(v) for v in s["box_mm"]),  # type: ignore[arg-type]
                predicted_lab=tuple(float(v) for v in s["predicted_lab"]),  # type: ignore[arg-type]
                plan_lab=tuple(float(v) for v in s.get("plan_lab", s["predicted_lab"])),  # type: ignore[arg-type]
                measured_color=s.get("measured_color"),
            )
            for s in data["squares"]
        )
        return CardLayout(
            width_mm=float(data["width_mm"]),
            height_mm=float(data["height_mm"]),
            square_mm=float(data["square_mm"]),
            gap_mm=float(data["gap_mm"]),
            columns=int(data["columns"]),
            rows=int(data["rows"]),
            cell_pitch_mm=float(data["cell_pitch_mm"]),
            squares=squares,
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError("layout", f"not a swatch card layout: {exc}") from None
