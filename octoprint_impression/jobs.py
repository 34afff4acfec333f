"""The jobs the worker process runs: a JSON request in, a JSON result out.

Everything that needs the numeric stack (numpy, scikit-image, OpenCV,
colour-science) runs here, in the worker's child process
(:mod:`.worker`), so OctoPrint's own process never imports it: a
Raspberry Pi keeps that memory for the printer's serial link and the web
UI, and gets it back whenever the warm worker is released.

Each job is ``job(request, progress) -> dict``.  ``request`` holds the
validated settings tree (``"settings"``) and the job's own arguments;
``progress`` is a :class:`~.core.progress.Progress`.  A job raises
:class:`~.core.errors.ImpressionError` for input the user can correct; the
worker sends back its message.

This module must not import OctoPrint, Flask or the plugin shell: the child
loads only this and the core.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from .core.config import parse_color, settings_from_dict, settings_to_dict
from .core.errors import ConfigError
from .recent_jobs import (
    GCODE_MAX_CHARS,
    PLANS_MAX_BYTES,
    RecentItems,
    RecentSlice,
    picture_key,
    slice_key,
)

if TYPE_CHECKING:
    from .core.intent_compare import KnownPlans

__all__ = ["JOBS"]

#: Photos are read at most this large (a phone photo is reduced; plenty for 10 mm squares).
PHOTO_MAX_PIXELS = 16_000_000
#: Longest side of the rectified card picture sent back with a photo measurement.
_PHOTO_PREVIEW_PX = 480


def _settings(request: dict[str, Any]) -> Any:
    return settings_from_dict(request["settings"])


# --------------------------------------------------------------------------- painting


#: What this child's last previews made (:mod:`.recent_jobs`): their G-code, for a slice of
#: the same job, and the last picture prepared with its plans, for its next preview.
RECENT_GCODE: RecentItems[RecentSlice] = RecentItems(GCODE_MAX_CHARS, lambda item: len(item.text))
RECENT_PLANS: RecentItems[KnownPlans] = RecentItems(PLANS_MAX_BYTES, lambda item: item.nbytes)


def slice_job(request: dict[str, Any], progress: Any) -> dict[str, Any]:
    """The G-code of an image, written into the job's work directory.

    A preview of the same file with the same settings in this child left its G-code
    text behind (``RECENT_GCODE``): that text is written instead (``from_preview``).
    """
    from .core.fileio import atomic_output
    from .core.pipeline import convert

    out = os.path.join(request["workdir"], "out.gcode")
    recent = RECENT_GCODE.get(
        slice_key(request["image"], request["settings"], request.get("source_name"))
    )
    if recent is not None:
        with atomic_output(out, "w") as fh:
            fh.write(recent.text)
        progress.report(1.0)
        return {
            "gcode": out,
            "analysis": recent.analysis,
            "stats": recent.stats,
            "from_preview": True,
        }
    result = convert(
        request["image"],
        _settings(request),
        out,
        progress=progress,
        source_name=request.get("source_name"),
    )
    return {"gcode": out, "analysis": result.analysis, "stats": result.stats}


def preview_job(request: dict[str, Any], progress: Any) -> dict[str, Any]:
    """The preview of an image with its predicted print (:mod:`.core.preview_payload`).

    Progressive: each part (the colour plan, the toolpaths, the figures, the
    compared intents, the predicted print) goes to ``progress.part`` as soon
    as it exists; the worker merges them into the result, which adds the
    seconds per stage (``times_s``).  The G-code text stays in ``RECENT_GCODE``
    for a slice of the same job, the prepared picture and its plans in
    ``RECENT_PLANS`` for the next preview of the file.
    """
    from .core import preview_payload as pp
    from .core.pipeline import preview

    sent: dict[str, Any] = {}

    def on_part(name: str, value: Any) -> None:
        sent[name] = value
        if name == "plan":
            part = pp.plan_part(value)
            sent["plan_png"] = part["plan_png"]
        elif name == "toolpath":
            part = pp.toolpath_part(value)
        elif name == "gcode":
            name, part = "stats", pp.stats_part(sent["plan"], sent["toolpath"], value)
        elif name == "fit":
            part = {"filament_fit": value}
        elif name == "intents":
            part = pp.intents_part(value, sent.get("plan_png"))
        else:
            part = {"predicted": pp.predicted_payload(value)}
        progress.part(name, part)

    image, tree, settings = request["image"], request["settings"], _settings(request)
    # Keyed before the preview: a file replaced while it runs must not get its G-code.
    picture = picture_key(image) if isinstance(image, str) else None
    gcode_key = slice_key(image, tree, request.get("source_name")) if picture else None
    known = RECENT_PLANS.get(picture)
    if known is not None and not known.usable_for(settings):
        known = None
    # Nothing else kept stays beside what this preview makes: on a Raspberry Pi the
    # worker should never hold two pictures.
    RECENT_PLANS.clear()
    try:
        result = preview(
            image,
            settings,
            progress=progress,
            source_name=request.get("source_name"),
            predict=True,
            compare_intents=bool(request.get("compare_intents")),
            on_part=on_part,
            known=known,
        )
    except BaseException:
        # A preview cancelled for a newer one (the tab's slider) leaves the picture it
        # started from for that one: it is held in memory for this preview anyway.
        if known is not None and picture_key(image) == picture:
            RECENT_PLANS.keep(picture, known)
        raise
    if picture is not None and picture_key(image) == picture:
        if result.known is not None:
            RECENT_PLANS.keep(picture, result.known)
        if result.gcode_text is not None:
            # The slice's own figures, not the preview's stage times.
            stats = {k: v for k, v in result.stats.items() if k not in ("times_s", "plan_kept")}
            RECENT_GCODE.keep(gcode_key, RecentSlice(result.gcode_text, result.analysis, stats))
    # seconds per stage (the pipeline's and the colour plan's own), for the log and benchmarks
    kept = bool(result.stats.get("plan_kept"))
    plan_times = {} if kept else result.plan.stats.get("times_s", {})
    return {"times_s": {**plan_times, **result.stats["times_s"]}, "plan_kept": kept}


def _hex(text: str) -> str:
    kind, value = parse_color(text)
    if kind != "hex":  # inlet colours are hex; be tolerant anyway
        return text
    return "#" + "".join(f"{round(c * 255):02x}" for c in value)


def colors_job(request: dict[str, Any], progress: Any) -> dict[str, Any]:
    """Each mix's colour (measured, or predicted from its inlets) for the settings swatches."""
    from .core.palette import palette_colors

    palette = settings_from_dict({"palette": request["palette"]}).palette
    return {
        "mixes": [
            {
                "name": m.name,
                "rgb": m.rgb_hex,
                "lab": [round(float(v), 3) for v in m.lab],
                "measured": bool(m.measured),
            }
            for m in palette_colors(palette)
        ],
        "inlets": [{"name": i.name, "rgb": _hex(i.color)} for i in palette.inlets],
    }


# --------------------------------------------------------------------------- calibration


def _make_calibration(kind: str, settings: Any) -> Any:
    from .core import calibration as cal

    if kind == "swatches":
        return cal.swatch_card(settings)
    if kind == "gamut":
        return cal.gamut_card(settings)
    if kind == "retraction":
        return cal.retraction_ladder(settings)
    if kind in ("switch_single", "switch_blend"):
        return cal.switch_ladder(settings, kind="single" if kind == "switch_single" else "blend")
    raise ConfigError("kind", f"unknown calibration job {kind!r}")


def calibration_make_job(request: dict[str, Any], progress: Any) -> dict[str, Any]:
    """A calibration print's G-code (in the work directory) and its key."""
    from .core.calibration import save_calibration

    job = _make_calibration(request["calibration"], _settings(request))
    out = os.path.join(request["workdir"], "calibration.gcode")
    stats = save_calibration(job, out, source_name=request.get("source_name"))
    return {
        "gcode": out,
        "key": job.to_dict(),
        "analysis": stats.to_analysis(),
        "estimated_print_time_s": round(stats.estimated_print_time_s, 1),
        "lines": stats.lines,
    }


def calibration_compare_job(request: dict[str, Any], progress: Any) -> dict[str, Any]:
    """The stored measured colours against the prediction, one row per mix."""
    from .core.calibration import compare
    from .core.calibration.report import calibration_summary

    palette = _settings(request).palette
    every = (*palette.mixes, *palette.measurements)
    measured = {m.name: m.measured_color for m in every if m.measured_color}
    dates = {m.name: m.measured_date for m in every}
    rows = compare(palette, measured)
    for row in rows:
        row["measured_date"] = dates.get(row["name"])
    return {"measured": rows, "calibration": calibration_summary(palette)}


def calibration_measure_job(request: dict[str, Any], progress: Any) -> dict[str, Any]:
    """Measured colours into the palette (optionally refitting the mixing model).

    Returns the comparison rows, the new palette tree (the shell stores it
    like a settings save) and, with ``refit``, the refit's figures.
    """
    import dataclasses

    from .core.calibration import apply_measurements, compare, refit_palette
    from .core.calibration.report import calibration_summary
    from .core.config import Mix

    settings = _settings(request)
    colors = request["colors"]
    # A gamut card's squares that are not palette mixes: name and ratios.
    extra = [Mix(str(m["name"]), tuple(float(r) for r in m["ratios"]))
             for m in request.get("mixes") or ()]  # fmt: skip
    palette = apply_measurements(settings.palette, colors, extra_mixes=extra)
    body: dict[str, Any] = {"compare": compare(palette, colors)}
    if request.get("refit"):
        refit = refit_palette(palette)
        body["refit"] = refit.to_dict()
        palette = refit.palette
    body["calibration"] = calibration_summary(palette)
    body["palette"] = settings_to_dict(dataclasses.replace(settings, palette=palette))["palette"]
    return body


def calibration_photo_job(request: dict[str, Any], progress: Any) -> dict[str, Any]:
    """The colours of a photographed card (stores nothing)."""
    import numpy as np

    from .core import color
    from .core.calibration import card_layout, layout_from_dict, measure_photo
    from .core.calibration.measure import parse_corners
    from .core.image.io import load_image

    settings = _settings(request)
    layout_dict = request.get("layout")
    layout = layout_from_dict(layout_dict) if layout_dict else card_layout(settings)
    corners = None
    if (request.get("corners") or "").strip():
        corners = parse_corners(request["corners"])
    image = load_image(request["photo"], max_pixels=PHOTO_MAX_PIXELS)
    scale = image.rgb.shape[1] / image.source_size[0]
    if corners is not None:
        corners = corners * scale  # given in the photo's own pixels
    result = measure_photo(
        image.rgb,
        layout,
        corners=corners,
        reference=(request.get("reference") or "surround").strip(),
        reference_color=request.get("reference_color"),
    )
    body = result.to_dict()
    body["corners_px"] = [[x / scale, y / scale] for x, y in body["corners_px"]]
    body["photo_size"] = list(image.source_size)
    names = {m.name for m in settings.palette.mixes}
    for square in body["squares"]:
        square["in_palette"] = square["name"] in names
        square["predicted_hex"] = color.lab_to_hex(np.array(square["expected_lab"]))
    body["preview"] = _rectified_png(result.rectified)
    return body


def _rectified_png(rgb: Any) -> str:
    """A small PNG of the rectified card as a ``data:`` URL."""
    import io

    from PIL import Image

    from .core.preview_payload import data_url

    img = Image.fromarray(rgb)
    img.thumbnail((_PHOTO_PREVIEW_PX, _PHOTO_PREVIEW_PX))
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return data_url(buf.getvalue())


def suggest_job(request: dict[str, Any], progress: Any) -> dict[str, Any]:
    """The best sets of the settings' spools for an image (:mod:`.core.suggest`).

    After a preview of the file, from the picture it prepared (``RECENT_PLANS``).
    """
    from .core.suggest import suggest_spools, suggestion_to_dict

    settings = _settings(request)
    image = request["image"]
    # The picture a preview of the file prepared alike, when there is one: no second SLIC.
    known = RECENT_PLANS.get(picture_key(image)) if isinstance(image, str) else None
    if known is not None and known.usable_for(settings):
        image = known.prepared
    result = suggest_spools(
        image,
        settings.spools,
        settings,
        inlets=int(request.get("inlets") or len(settings.palette.inlets)),
        top=int(request.get("top") or 5),
        progress=progress,
    )
    return suggestion_to_dict(result)


def warm_job(request: dict[str, Any], progress: Any) -> dict[str, Any]:
    """Nothing but the imports a preview needs, so the next preview starts at once."""
    from .core import pipeline, preview_payload  # noqa: F401

    return {}


#: Job kind → job.  The worker refuses any other kind.
JOBS: dict[str, Callable[[dict[str, Any], Any], dict[str, Any]]] = {
    "warm": warm_job,
    "slice": slice_job,
    "preview": preview_job,
    "colors": colors_job,
    "calibration_make": calibration_make_job,
    "calibration_compare": calibration_compare_job,
    "calibration_measure": calibration_measure_job,
    "calibration_photo": calibration_photo_job,
    "suggest": suggest_job,
}
