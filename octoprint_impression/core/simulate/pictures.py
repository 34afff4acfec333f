"""Pictures of a simulation: the predicted print and the ΔE00 heat map, as RGBA or PNG.

These are what a preview shows: :func:`render_rgba` is the predicted layer
(bare bed transparent), :func:`heatmap_rgba` colours ΔE00 from green (0)
through yellow to red (``vmax`` and above), transparent where nothing is
compared.
"""

from __future__ import annotations

import io

import numpy as np

from .model import LayerRender

__all__ = ["HEATMAP_MAX_DE", "heatmap_rgba", "png_bytes", "render_rgba"]

#: ΔE00 shown full red: beyond about 20 two colours are plainly different.
HEATMAP_MAX_DE = 20.0


def render_rgba(render: LayerRender) -> np.ndarray:
    """A rendered layer as ``uint8`` RGBA (h, w, 4), bare bed transparent."""
    alpha = np.where(render.covered, 255, 0).astype(np.uint8)
    return np.dstack([render.rgb, alpha])


def heatmap_rgba(de_map: np.ndarray, vmax: float = HEATMAP_MAX_DE) -> np.ndarray:
    """A ΔE00 map (NaN where not compared) as ``uint8`` RGBA (h, w, 4)."""
    v = np.clip(np.nan_to_num(de_map, nan=0.0) / vmax, 0.0, 1.0)
    r = np.clip(2 * v, 0, 1)
    g = np.clip(2 * (1 - v), 0, 1)
    rgb = (np.dstack([r, g, np.zeros_like(v)]) * 255).round().astype(np.uint8)
    alpha = np.where(np.isnan(de_map), 0, 255).astype(np.uint8)
    return np.dstack([rgb, alpha])


def png_bytes(rgba: np.ndarray) -> bytes:
    """Encode an RGBA (or RGB) ``uint8`` array as PNG.

    zlib's fastest level: the renders and heat maps are noisy, and the default
    level took 0.19 s for a 900 × 600 heat map against 0.05 s, for files a
    fifth smaller (the same pixels either way).
    """
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgba)).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()
