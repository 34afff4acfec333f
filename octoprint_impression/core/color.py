"""Colour conversions and CIEDE2000, as thin vectorised wrappers over colour-science.

Every CIELAB value in the project is CIE 1976 L*a*b* relative to the D65 white
point of the CIE 1931 2° observer (the white of sRGB), with L* in 0..100.  sRGB
values are floats in 0..1 unless a name says ``hex``.

colour-science warns on import when Matplotlib is missing (we never plot); that
warning is silenced here so that the CLI's stderr stays a single ``error:`` line.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np

from .delta_e import ciede2000

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import colour

__all__ = [
    "D65",
    "delta_e00",
    "hex_to_rgb",
    "lab_to_hex",
    "lab_to_srgb",
    "linear_to_srgb",
    "rgb_to_hex",
    "srgb8_to_lab",
    "srgb_to_lab",
    "srgb_to_linear",
]

#: CIE xy chromaticity of D65 (CIE 1931 2° observer), the reference white.
D65 = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]

_SRGB = colour.models.RGB_COLOURSPACE_sRGB  # D65 white, like our CIELAB
_RGB_TO_XYZ = np.asarray(_SRGB.matrix_RGB_to_XYZ)
_XYZ_TO_RGB = np.linalg.inv(_RGB_TO_XYZ)  # exact inverse: lossless round trips


def srgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    """Convert sRGB (0..1, any shape ``(..., 3)``) to CIELAB (D65).

    Returns
    -------
    numpy.ndarray
        float64 array of the same shape.
    """
    # eotf -> matrix -> Lab is what colour.sRGB_to_XYZ does, minus its
    # chromatic-adaptation bookkeeping: half the time on a million pixels.
    linear = colour.models.eotf_sRGB(np.asarray(rgb, dtype=np.float64))
    return colour.XYZ_to_Lab(linear @ _RGB_TO_XYZ.T, illuminant=D65)


def srgb8_to_lab(codes: np.ndarray) -> np.ndarray:
    """Convert 8-bit sRGB (integers 0..255, shape ``(..., 3)``) to CIELAB (D65).

    :func:`srgb_to_lab` of ``codes / 255``, to the bit: the transfer function
    is looked up for the 256 code values instead of computed per channel.
    """
    linear = _eotf_8bit()[np.asarray(codes, dtype=np.intp)]
    return colour.XYZ_to_Lab(linear @ _RGB_TO_XYZ.T, illuminant=D65)


@functools.lru_cache(maxsize=1)
def _eotf_8bit() -> np.ndarray:
    """Linear light of the 256 8-bit sRGB code values (read-only)."""
    table = colour.models.eotf_sRGB(np.arange(256) / 255.0)
    table.flags.writeable = False
    return table


def lab_to_srgb(lab: np.ndarray) -> np.ndarray:
    """Convert CIELAB (D65) to sRGB, clipped to 0..1 (out-of-gamut colours clip)."""
    xyz = colour.Lab_to_XYZ(np.asarray(lab, dtype=np.float64), illuminant=D65)
    linear = np.clip(xyz @ _XYZ_TO_RGB.T, 0.0, 1.0)
    return np.clip(colour.models.eotf_inverse_sRGB(linear), 0.0, 1.0)


def srgb_to_linear(rgb: np.ndarray) -> np.ndarray:
    """Undo the sRGB transfer function (0..1 in, linear-light 0..1 out)."""
    return colour.models.eotf_sRGB(np.asarray(rgb, dtype=np.float64))


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """Apply the sRGB transfer function (linear-light 0..1 in, sRGB 0..1 out)."""
    return np.clip(colour.models.eotf_inverse_sRGB(np.asarray(linear, dtype=np.float64)), 0, 1)


def delta_e00(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """CIEDE2000 colour difference between CIELAB arrays (broadcasting).

    colour-science's formula, computed by :func:`.delta_e.ciede2000` (the
    same to about 1e-12, a tenth to a half of the time: the colour plan
    evaluates millions of pairs).

    Parameters
    ----------
    a, b
        CIELAB arrays ``(..., 3)``; they broadcast against each other, so
        ``delta_e00(pixels[:, None], mixes[None])`` is a pixels × mixes matrix.

    Returns
    -------
    numpy.ndarray
        ΔE00, float64, the broadcast shape without the last axis.
    """
    return ciede2000(a, b)


def hex_to_rgb(text: str) -> tuple[float, float, float]:
    """``"#rrggbb"`` (or ``"rrggbb"``) to sRGB floats 0..1."""
    h = text.strip().lstrip("#")
    if len(h) != 6:
        raise ValueError(f"{text!r} is not an sRGB hex colour (#rrggbb)")
    r, g, b = (int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4))
    return r, g, b


def rgb_to_hex(rgb: np.ndarray | tuple[float, float, float]) -> str:
    """sRGB floats 0..1 to ``"#rrggbb"`` (rounded, clipped)."""
    v = np.clip(np.rint(np.asarray(rgb, dtype=np.float64) * 255.0), 0, 255).astype(int)
    return "#{:02x}{:02x}{:02x}".format(*v.tolist())


def lab_to_hex(lab: np.ndarray | tuple[float, float, float]) -> str:
    """CIELAB (D65) to ``"#rrggbb"`` (out-of-gamut colours clip)."""
    return rgb_to_hex(lab_to_srgb(np.asarray(lab, dtype=np.float64)))
