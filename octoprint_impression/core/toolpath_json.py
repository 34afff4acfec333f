"""The preview: a compact, JSON-serialisable view of a Toolpath.

It is built from the same :class:`~.toolpath.model.Toolpath` the G-code
writer prints, so what the UI draws is what is printed.

Format (``"version": 1``)::

    {"version": 1, "width_mm": 50.0, "height_mm": 37.4, "line_width_mm": 0.4,
     "point_pitch_mm": 0.2,
     "mixes": [{"index": 0, "name": "C", "rgb": "#00a0e0", "ratios": [1, 0, 0],
                "measured": false, "blend": false}, ...],
     "layers": [
        {"index": 0, "z_mm": 0.3,
         "sections": [{"mix": 0, "paths": [[x0, y0, x1, y1, ...], ...]}, ...],
         "travels": [[x0, y0, x1, y1], ...]},
        {"index": 1, "z_mm": 0.5, "same_as": 0, "section_order": [1, 0],
         "section_rotate": [0, 17], "travels": [...]},
        ...],
     "excluded": [x0, y0, x1, y1, ...],
     "stats": {...}}

Coordinates are painting mm (origin bottom-left, y up), rounded to 0.01 mm,
as flat ``[x, y, x, y, …]`` arrays.  ``paths`` are in print order; a closed
ring's last vertex repeats its first.  ``travels`` are the straight jumps
from the end of one path to the start of the next, in print order and across
sections, exactly as the writer moves.

Layers that print the same paths as an earlier one (a painting's layers
do; only the mix order alternates) are not repeated: such a layer has
``"same_as": j`` (the index of an earlier layer given in full) and
``"section_order"``, the indices into layer ``j``'s ``sections`` in this
layer's print order.  A section may start further into the same cyclic
sequence of paths (so it begins near where the previous mix ended): then
``"section_rotate"`` gives, per section of this layer, the index ``r`` of its
first path in layer ``j``'s section, i.e. its paths are
``paths[r:] + paths[:r]``; absent means all zero.  Its ``travels`` are given
in full.  A reader draws, for each position ``i``,
``sec = layers[j]["sections"][section_order[i]]`` with its paths rotated by
``section_rotate[i]`` (drawing order only matters for animation).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .toolpath.model import Layer, Toolpath

__all__ = ["PREVIEW_VERSION", "toolpath_to_preview"]

PREVIEW_VERSION = 1


def _flat(points: np.ndarray) -> list[float]:
    return np.round(np.asarray(points, float), 2).ravel().tolist()


def _select(toolpath: Toolpath, layers: str) -> list[Layer]:
    if layers == "all":
        return list(toolpath.layers)
    if layers == "first":
        return list(toolpath.layers[:1])
    if layers == "none":
        return []
    try:
        wanted = {int(s) for s in layers.split(",") if s.strip()}
    except ValueError:
        raise ValueError(
            f"layers must be 'all', 'first', 'none' or layer numbers like '0,2'; got {layers!r}"
        ) from None
    return [layer for layer in toolpath.layers if layer.index in wanted]


def toolpath_to_preview(toolpath: Toolpath, *, layers: str = "all") -> dict[str, Any]:
    """The preview of a toolpath, as plain JSON-serialisable data.

    Parameters
    ----------
    toolpath
        What the writer prints.
    layers
        ``"all"`` (default), ``"first"``, ``"none"`` (mixes, excluded points
        and stats only) or comma-separated layer indices such as ``"0,2"``.

    Returns
    -------
    dict
        See the module docstring for the format.

    Raises
    ------
    ValueError
        If ``layers`` is not one of the accepted forms.
    """
    mixes = [
        {
            "index": i,
            "name": pm.name,
            "rgb": pm.rgb_hex,
            "ratios": [round(float(r), 4) for r in pm.ratios],
            "measured": bool(pm.measured),
            "blend": bool(pm.is_blend),
        }
        for i, pm in enumerate(toolpath.mixes)
    ]
    out_layers: list[dict[str, Any]] = []
    full: list[tuple[int, Layer]] = []  # layers emitted with their sections
    for layer in _select(toolpath, layers):
        entry: dict[str, Any] = {"index": layer.index, "z_mm": round(layer.z_mm, 4)}
        ref = _same_paths(layer, full)
        if ref is None:
            entry["sections"] = [
                {"mix": s.mix, "paths": [_flat(p.points) for p in s.paths]} for s in layer.sections
            ]
            full.append((layer.index, layer))
        else:
            j, order, rotate = ref
            entry["same_as"] = j
            entry["section_order"] = order
            if any(rotate):
                entry["section_rotate"] = rotate
        entry["travels"] = _travels(layer)
        out_layers.append(entry)
    return {
        "version": PREVIEW_VERSION,
        "width_mm": round(toolpath.width_mm, 3),
        "height_mm": round(toolpath.height_mm, 3),
        "line_width_mm": toolpath.line_width_mm,
        "point_pitch_mm": toolpath.point_pitch_mm,
        "mixes": mixes,
        "layers": out_layers,
        "excluded": _flat(toolpath.excluded_mm) if len(toolpath.excluded_mm) else [],
        "stats": toolpath.stats,
    }


def _same_paths(
    layer: Layer, full: list[tuple[int, Layer]]
) -> tuple[int, list[int], list[int]] | None:
    """An earlier full layer with the same sections (paths cyclically rotated).

    Returns its index, the order of its sections here and, per section here,
    the position in the earlier section's paths of this section's first path.
    """
    for index, other in full:
        if len(other.sections) != len(layer.sections):
            continue
        by_mix = {s.mix: k for k, s in enumerate(other.sections)}
        order: list[int] = []
        rotate: list[int] = []
        for s in layer.sections:
            k = by_mix.get(s.mix)
            if k is None:
                break
            r = _rotation(other.sections[k].paths, s.paths)
            if r is None:
                break
            order.append(k)
            rotate.append(r)
        else:
            return index, order, rotate
    return None


def _rotation(ref: tuple, paths: tuple) -> int | None:
    """``r`` with ``paths == ref[r:] + ref[:r]`` (by identity), or None."""
    n = len(ref)
    if n != len(paths) or n == 0:
        return None
    ids = [id(p) for p in ref]
    try:
        r = ids.index(id(paths[0]))
    except ValueError:
        return None
    if all(ids[(r + i) % n] == id(p) for i, p in enumerate(paths)):
        return r
    return None


def _travels(layer: Layer) -> list[list[float]]:
    paths = [p for s in layer.sections for p in s.paths]
    out = []
    for a, b in zip(paths, paths[1:]):
        out.append(_flat(np.concatenate((a.points[-1], b.points[0]))))
    return out
