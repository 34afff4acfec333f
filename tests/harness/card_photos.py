"""Synthetic photos of a swatch card: known colours on paper, tilted, with a colour cast.

``render_photo`` draws the card as a camera would see it (homography, the
illuminant's cast, uneven light, blur and noise); ``true_colours`` gives the
"printed" colours, a few ΔE from the predictions, as a real print is.
"""

from __future__ import annotations

import cv2
import numpy as np

from octoprint_impression.core import color

__all__ = ["PAPER_HEX", "PAPER_SRGB", "TILT", "render_photo", "true_colours"]

PAPER_SRGB = 0.95  # the paper's grey level (its hex is the reference colour)
PAPER_HEX = color.rgb_to_hex((PAPER_SRGB,) * 3)
RENDER_PX_PER_MM = 12.0
PAPER_MARGIN_MM = 30.0


def true_colours(layout, seed=1):
    """Known colours: the predictions, moved by a few ΔE (what a real print does)."""
    rng = np.random.default_rng(seed)
    lab = np.array([s.predicted_lab for s in layout.squares])
    lab = lab + rng.normal(0, 4, lab.shape)
    # Keep them inside sRGB, so the rendered photo can show them.
    return color.srgb_to_lab(color.lab_to_srgb(lab))


def render_photo(layout, lab, *, quad, size=(960, 720), cast=(0.92, 0.8, 0.62), noise=0.01,
                 seed=2, turn=0):  # fmt: skip
    """A photo of the card on paper; returns (uint8 photo, card corners in the photo).

    ``quad``: where the card's TL, TR, BR, BL land in the photo (a tilt);
    ``turn``: the card is lying turned by ``turn`` quarter turns.
    """
    s, m = RENDER_PX_PER_MM, PAPER_MARGIN_MM
    w_px = int(round((layout.width_mm + 2 * m) * s))
    h_px = int(round((layout.height_mm + 2 * m) * s))
    canvas = np.full((h_px, w_px, 3), color.srgb_to_linear(PAPER_SRGB), np.float64)
    linear = color.srgb_to_linear(color.lab_to_srgb(lab))
    for sq, lin in zip(layout.squares, linear):
        x0, y0, x1, y1 = sq.box_mm
        c0, c1 = round((x0 + m) * s), round((x1 + m) * s)
        r0, r1 = round((layout.height_mm - y1 + m) * s), round((layout.height_mm - y0 + m) * s)
        canvas[r0:r1, c0:c1] = lin
    card = np.array(
        [[m * s, m * s], [(m + layout.width_mm) * s, m * s],
         [(m + layout.width_mm) * s, (m + layout.height_mm) * s], [m * s, (m + layout.height_mm) * s]]
    )  # fmt: skip
    quad = np.asarray(quad, float)
    # The paper (and card) corners map through the homography card -> quad.
    h_mat = cv2.getPerspectiveTransform(
        np.roll(card, turn, axis=0).astype(np.float32), quad.astype(np.float32)
    )
    photo_lin = cv2.warpPerspective(
        canvas.astype(np.float32), h_mat, size, flags=cv2.INTER_AREA,
        borderMode=cv2.BORDER_REPLICATE,
    ).astype(np.float64)  # fmt: skip
    photo_lin = photo_lin * np.asarray(cast)  # the illuminant's cast and exposure
    # Uneven light: 4 % brighter on one side of the photo than on the other.
    ramp = np.linspace(0.98, 1.02, size[0])[None, :, None]
    photo_lin = photo_lin * ramp
    srgb = color.linear_to_srgb(np.clip(photo_lin, 0, 1))
    srgb = cv2.GaussianBlur(srgb, (0, 0), 0.8)
    srgb = srgb + np.random.default_rng(seed).normal(0, noise, srgb.shape)
    photo = np.clip(np.rint(srgb * 255), 0, 255).astype(np.uint8)
    corners = quad  # the card's TL, TR, BR, BL (before the turn) in the photo
    return photo, np.roll(corners, -turn, axis=0)


#: A tilted view: where the card's TL, TR, BR, BL land in a 960 × 720 photo.
TILT = [[190, 150], [760, 110], [800, 560], [150, 600]]
