"""The preview answer of the plugin API, shaped from a :class:`~.pipeline.PreviewResult`.

:mod:`.toolpath_json` turns the Toolpath into drawable JSON; this module puts that
beside the colour plan's picture, the job's figures and the predicted print,
as the settings and preview tabs read them (``POST /api/plugin/impression``
``preview``).  Everything returned is plain JSON (:func:`~.jsonsafe.json_safe`).
"""

from __future__ import annotations

import base64
from typing import Any

from .jsonsafe import json_safe
from .simulate.purge import PURGE_VOLUME_PER_SWITCH_MM3

__all__ = [
    "PARTS",
    "PURGE_VOLUME_PER_SWITCH_MM3",
    "intents_part",
    "plan_part",
    "predicted_payload",
    "preview_payload",
    "stats_part",
    "toolpath_part",
]


def data_url(png: bytes) -> str:
    """A PNG as a ``data:`` URL (the browser shows it without a second request)."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def preview_payload(result: Any) -> dict[str, Any]:
    """The preview result of the API contract.

    Parameters
    ----------
    result
        A :class:`~.pipeline.PreviewResult`.

    Returns
    -------
    dict
        The parts of :data:`PARTS` merged: ``plan_png`` (data URL) and ``plan``
        (:func:`plan_part`), ``toolpath`` (:func:`~.toolpath_json.toolpath_to_preview`),
        ``stats`` (the job's figures) and, for a predicting preview, ``predicted``
        (:func:`predicted_payload`) and, for a preview comparing the rendering
        intents, ``intents``: the chosen intent's plan and the other's, each
        ``{"intent", "plan_png", "mean_delta_e00", "lightness_r", "mixes"}``.
    """
    payload = plan_part(result.plan)
    payload.update(toolpath_part(result.toolpath))
    payload.update(stats_part(result.plan, result.toolpath, result.gcode))
    if result.predicted is not None:
        payload["predicted"] = predicted_payload(result.predicted)
    # Whether the filaments can make the picture (the tab's warning).
    payload["filament_fit"] = getattr(result, "fit", None)
    intents = getattr(result, "intents", ())
    if intents:
        payload.update(intents_part(intents, payload["plan_png"]))
    return json_safe(payload)


#: The parts of a preview in the order a progressive preview sends them.
PARTS = ("plan", "toolpath", "stats", "intents", "predicted")


def plan_part(plan: Any) -> dict[str, Any]:
    """The colour plan's picture (``plan_png``) and summary (``plan``: grid, size, mixes)."""
    from .colorplan.picture import plan_to_png

    return {
        "plan_png": data_url(plan_to_png(plan)),
        "plan": {
            "grid": list(plan.grid),
            "width_mm": float(plan.width_mm),
            "height_mm": float(plan.height_mm),
            "mix_order": [plan.mixes[i].name for i in plan.order],
            "mixes": [{"name": m.name, "rgb": m.rgb_hex} for m in plan.mixes],
        },
    }


def toolpath_part(toolpath: Any) -> dict[str, Any]:
    """The drawable toolpath (:func:`~.toolpath_json.toolpath_to_preview`)."""
    from .toolpath_json import toolpath_to_preview

    return {"toolpath": toolpath_to_preview(toolpath)}


def stats_part(plan: Any, toolpath: Any, gcode: Any) -> dict[str, Any]:
    """The job's figures (``stats``), from the G-code the job would write."""
    return {"stats": _preview_stats(plan, toolpath, gcode)}


def intents_part(intents: Any, plan_png: str | None = None) -> dict[str, Any]:
    """Both rendering intents' plans with their figures, the chosen one first."""
    from .colorplan.picture import plan_to_png

    return {
        "intents": [
            {
                "intent": item.intent,
                # the chosen intent's picture is plan_png already
                "plan_png": plan_png if i == 0 and plan_png else data_url(plan_to_png(item.plan)),
                "mean_delta_e00": item.mean_delta_e00,
                "lightness_r": item.lightness_r,
                "mixes": len(item.plan.mixes),
            }
            for i, item in enumerate(intents)
        ]
    }


def predicted_payload(ev: Any) -> dict[str, Any]:
    """The predicted print of a preview: top layer, ΔE00 heat map and their figures.

    The pictures are the simulator's renders of the G-code (mixing-chamber lag
    included) at its render resolution, bed-up like the colour plan.
    """
    from .simulate.pictures import HEATMAP_MAX_DE, heatmap_rgba, png_bytes, render_rgba

    top = ev.figures.get("top", {})
    return json_safe(
        {
            "top_png": data_url(png_bytes(render_rgba(ev.sim.renders["top"]))),
            "heatmap_png": data_url(png_bytes(heatmap_rgba(ev.maps["delta_e_top"]))),
            "heatmap_max_delta_e": HEATMAP_MAX_DE,
            "delta_e_mean": (top.get("delta_e") or {}).get("mean"),
            "delta_e_p95": (top.get("delta_e") or {}).get("p95"),
            "coverage": top.get("coverage"),
            "wrong_color_mm2": ev.figures.get("wrong_color_mm2"),
            "chamber_mm3": ev.figures.get("chamber_mm3"),
        }
    )


def _preview_stats(plan: Any, toolpath: Any, gcode: Any) -> dict[str, Any]:
    switches = int(gcode.switches)
    points = sum(
        path.n_points
        for layer in toolpath.layers
        for section in layer.sections
        for path in section.paths
    )
    return {
        "mix_order": [plan.mixes[i].name for i in plan.order],
        "switches": switches,
        "points_extruded": int(points),
        "points_excluded": int(len(toolpath.excluded_mm)),
        "breaks": int((toolpath.stats or {}).get("breaks", 0)),
        "travel_mm": float(gcode.travel_length_mm),
        "extrude_mm": float(gcode.extrude_length_mm),
        "estimated_time_s": float(gcode.estimated_print_time_s),
        "filament_mm": {u.name: float(u.length_mm) for u in gcode.inlets},
        "purge_volume_per_switch_mm3": PURGE_VOLUME_PER_SWITCH_MM3,
        "purge_waste_avoided_mm3": switches * PURGE_VOLUME_PER_SWITCH_MM3,
        "grid": list(plan.grid),
        "width_mm": float(plan.width_mm),
        "height_mm": float(plan.height_mm),
    }
