"""Exact Euclidean distance transforms on the print grid."""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

__all__ = ["exact_edt"]


def exact_edt(pad: np.ndarray) -> np.ndarray:
    """:func:`scipy.ndimage.distance_transform_edt` of ``pad`` to the bit, in a quarter of its time.

    OpenCV's exact transform (``DIST_MASK_PRECISE``) finds the same nearest
    outside cell but answers in float32.  A distance is the root of a whole
    number of squared cells, which the float32 value gives back (its error in
    the square is a small fraction of one at any grid size a bed allows), so
    the float64 root of that number is scipy's value.  Should a square not be
    that close to a whole number, scipy answers instead.  ``pad``'s border
    must be outside (OpenCV does not count beyond the array as outside).
    """
    square = cv2.distanceTransform(pad.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE).astype(
        np.float64
    )
    # In place, two grids at a time: this runs beside the toolpath's largest arrays.
    np.multiply(square, square, out=square)
    whole = np.rint(square)
    np.subtract(square, whole, out=square)
    np.abs(square, out=square)
    if square.max(initial=0.0) > 0.25:
        return ndimage.distance_transform_edt(pad)
    del square
    return np.sqrt(whole, out=whole)
