"""The whole core pipeline: image → ColorPlan → Toolpath → G-code.

This is what the OctoPrint slicer, the preview API and the ``convert`` CLI
call.  :func:`convert` writes the G-code file atomically (streamed to a
temporary file beside the target and renamed at the end, so a failure or a
cancel leaves no file); :func:`preview` runs the same stages and writes the
G-code to a sink that only counts, so the preview's figures are those of the
real job.

Progress is split across the stages: colour plan 0-60 %, toolpath 60-85 %,
G-code 85-100 %; each stage checks for cancel.
"""

from __future__ import annotations

import io
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

from .colorplan.model import ColorPlan
from .colorplan.planner import load_for_settings, make_color_plan, prepare_picture
from .colorplan.reads import prepare_key
from .config import Settings
from .filament_fit import filament_fit
from .fileio import atomic_output
from .gcode.estimate import GcodeStats
from .gcode.format import NullSink
from .gcode.writer import check_settings, write_gcode
from .image.io import LoadedImage
from .intent_compare import IntentPlan, KnownPlans, intent_plan, plan_other
from .jsonsafe import json_safe
from .progress import Progress
from .simulate.evaluate import Evaluation, evaluate
from .toolpath.model import Toolpath
from .toolpath.planner import plan_toolpath

__all__ = ["STAGES", "ConvertResult", "PreviewResult", "convert", "preview"]

#: Share of the progress bar per stage (measured: the colour plan dominates).
STAGES = {"plan": (0.0, 0.60), "toolpath": (0.60, 0.85), "gcode": (0.85, 1.0)}
#: Share of a predicting preview's progress bar given to the job itself; the
#: simulation takes the rest.
PREDICT_SHARE = 0.8

#: Write buffer of the G-code file (fewer system calls for a few MB of text).
_BUFFER_BYTES = 1 << 20

T = TypeVar("T")


@dataclass(frozen=True)
class ConvertResult:
    """What :func:`convert` produced.

    Attributes
    ----------
    plan, toolpath
        The intermediate results (the preview reads the same toolpath).
    gcode
        Statistics of the written file.
    analysis
        OctoPrint's analysis shape (:meth:`GcodeStats.to_analysis`).
    stats
        JSON-serialisable summary: ``grid`` ``[rows, cols]``, painting size,
        mixes and order, ``estimates`` (the G-code figures), ``times_s`` per
        stage (``load_plan``, ``toolpath``, ``gcode``, ``total``), and the plan's
        and toolpath's own stats.
    """

    plan: ColorPlan
    toolpath: Toolpath
    gcode: GcodeStats
    analysis: dict[str, Any]
    stats: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class PreviewResult:
    """What :func:`preview` produced: as :class:`ConvertResult`, without a file."""

    plan: ColorPlan
    toolpath: Toolpath
    gcode: GcodeStats
    analysis: dict[str, Any]
    stats: dict[str, Any] = field(default_factory=dict)
    #: The predicted print (``preview(..., predict=True)``): the simulation of
    #: the very G-code :func:`convert` would write, against the source image.
    predicted: Evaluation | None = None
    #: With ``preview(..., compare_intents=True)``: the chosen intent's plan
    #: (``plan``) and the other intent's, each with its comparison figures.
    intents: tuple[IntentPlan, ...] = ()
    #: Whether the filaments can make the picture (:func:`.filament_fit.filament_fit`).
    fit: dict[str, Any] | None = None
    #: With ``preview(..., predict=True)``: the G-code text the simulation read, the
    #: very text :func:`convert` writes for the same image, settings and source name.
    gcode_text: str | None = None
    #: The prepared picture and the plans made of it, for the next preview's ``known``.
    known: KnownPlans | None = None


def _timed(fn: Callable[[], T]) -> tuple[T, float]:
    start = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - start


def _source_name(image: Any, source_name: str | None) -> str | None:
    if source_name:
        return source_name
    if isinstance(image, (str, os.PathLike)):
        return os.path.basename(os.fspath(image))
    return None


def _summary(
    plan: ColorPlan,
    toolpath: Toolpath,
    gcode: GcodeStats,
    times: dict[str, float],
) -> dict[str, Any]:
    return json_safe(
        {
            "grid": list(plan.grid),
            "painting_mm": [plan.width_mm, plan.height_mm],
            "cell_pitch_mm": plan.cell_pitch_mm,
            "mixes": [
                {"name": m.name, "ratios": list(m.ratios), "rgb_hex": m.rgb_hex} for m in plan.mixes
            ],
            "order": [plan.mixes[i].name for i in plan.order],
            "estimates": gcode.to_dict(),
            "times_s": {**times, "total": sum(times.values())},
            "plan": plan.stats,
            "toolpath": toolpath.stats,
        }
    )


def _plan_and_toolpath(
    image: Any, settings: Settings, progress: Progress
) -> tuple[ColorPlan, Toolpath, dict[str, float]]:
    check_settings(settings)  # a typo in a template fails now, not after the plan
    lo, hi = STAGES["plan"]
    plan, t_plan = _timed(lambda: make_color_plan(image, settings, progress.sub(lo, hi)))
    lo, hi = STAGES["toolpath"]
    toolpath, t_tp = _timed(lambda: plan_toolpath(plan, settings, progress.sub(lo, hi)))
    return plan, toolpath, {"load_plan": t_plan, "toolpath": t_tp}


def convert(
    image: str | os.PathLike[str] | LoadedImage,
    settings: Settings,
    gcode_path: str | os.PathLike[str],
    *,
    progress: Progress = Progress(),
    source_name: str | None = None,
) -> ConvertResult:
    """Convert an image into a G-code file.

    Parameters
    ----------
    image
        An image file name or an already loaded image.
    settings
        The whole settings tree.
    gcode_path
        Target file; written atomically (no file at all on failure or cancel).
    progress
        Overall progress and cancel check.
    source_name
        Name for the G-code header and the ``{name}`` placeholder (default:
        the image's file name).

    Returns
    -------
    ConvertResult

    Raises
    ------
    ImageError, ConfigError, PlacementError, NothingToPrint, Cancelled
        As raised by the stages; the target file is then left untouched.
    """
    plan, toolpath, times = _plan_and_toolpath(image, settings, progress)
    lo, hi = STAGES["gcode"]
    name = _source_name(image, source_name)

    def write() -> GcodeStats:
        with atomic_output(gcode_path, "w", buffering=_BUFFER_BYTES) as fh:
            return write_gcode(
                toolpath, settings, fh, source_name=name, progress=progress.sub(lo, hi)
            )

    gcode, times["gcode"] = _timed(write)
    return ConvertResult(
        plan, toolpath, gcode, gcode.to_analysis(), _summary(plan, toolpath, gcode, times)
    )


def _preview_plan(
    image: LoadedImage,
    settings: Settings,
    known: KnownPlans | None,
    progress: Progress,
    times: dict[str, float],
) -> tuple[KnownPlans, ColorPlan, bool]:
    """The preview's prepared picture (in ``KnownPlans``), its colour plan, whether it was kept."""
    lo, hi = STAGES["plan"]
    if known is None or not known.usable_for(settings):
        prepared = prepare_picture(image, settings, progress.sub(lo, hi), times)
        known = KnownPlans(prepare_key(settings), prepared)
    plan = known.plan_for(settings)
    if plan is not None:
        times["load_plan"] = 0.0
        return known, plan, True
    plan, times["load_plan"] = _timed(
        lambda: make_color_plan(known.prepared, settings, progress.sub(lo, hi))
    )
    return known, plan, False


def preview(
    image: str | os.PathLike[str] | LoadedImage,
    settings: Settings,
    *,
    progress: Progress = Progress(),
    source_name: str | None = None,
    predict: bool = False,
    compare_intents: bool = False,
    on_part: Callable[[str, Any], None] | None = None,
    known: KnownPlans | None = None,
) -> PreviewResult:
    """Run the pipeline without writing a file, for the UI preview.

    The G-code is generated into a counting sink, so the figures (time,
    filament, switches, travel) are exactly those :func:`convert` would give.
    With ``predict``, the G-code text is kept in memory instead and read back
    by the print simulator (:func:`.simulate.evaluate.evaluate`): the
    predicted print and its ΔE00 against the source land in
    ``PreviewResult.predicted``, the text in ``PreviewResult.gcode_text``.
    With ``compare_intents``, the other rendering intent's colour plan (only
    the plan: no toolpath, no G-code) is made from the same prepared picture
    (one SLIC pass for both) and both plans with their figures land in
    ``PreviewResult.intents``, the chosen intent first.

    ``on_part(name, value)`` is called as soon as each part exists, so a
    progressive preview can show it: ``"plan"`` (the ColorPlan),
    ``"toolpath"`` (the Toolpath), ``"gcode"`` (its GcodeStats), ``"intents"``
    (the IntentPlans) and ``"predicted"`` (the Evaluation), in that order.

    ``known``: a picture prepared and plans made from it by an earlier preview of
    the same image (its ``PreviewResult.known``): the preview starts from the
    picture when these settings prepare it alike, and from a plan when they make
    it alike (:mod:`.colorplan.reads`), instead of segmenting and planning again.

    Raises
    ------
    ImageError, ConfigError, PlacementError, NothingToPrint, Cancelled
    """
    name = _source_name(image, source_name)
    emit = on_part or (lambda _name, _value: None)
    tail = PREDICT_SHARE if predict else 1.0
    # The other intent's plan costs about a cluster/cleanup stage: a small share.
    job_end = tail * (0.9 if compare_intents else 1.0)
    job = progress.sub(0.0, job_end)
    # Once, for the plans, the comparison and the filament fit.
    image = load_for_settings(image, settings)
    check_settings(settings)  # a typo in a template fails now, not after the plan
    times: dict[str, float] = {}
    kept, plan, plan_kept = _preview_plan(image, settings, known, job, times)
    plan_input = kept.prepared
    emit("plan", plan)
    # The warning that the filaments cannot make the picture needs only the plan (and the
    # picture as the plan saw it): it shows with the plan, before the toolpaths.
    fit = filament_fit(plan, plan_input.picture_lab())
    emit("fit", None if fit is None else fit.as_dict())
    lo, hi = STAGES["toolpath"]
    toolpath, times["toolpath"] = _timed(lambda: plan_toolpath(plan, settings, job.sub(lo, hi)))
    emit("toolpath", toolpath)
    lo, hi = STAGES["gcode"]
    sink: Any = io.StringIO() if predict else NullSink()
    gcode, times["gcode"] = _timed(
        lambda: write_gcode(toolpath, settings, sink, source_name=name, progress=job.sub(lo, hi))
    )
    emit("gcode", gcode)
    intents: tuple[IntentPlan, ...] = ()
    if compare_intents:
        other, times["other_intent_plan"] = _timed(
            lambda: plan_other(plan_input, settings, progress.sub(job_end, tail), kept)
        )
        intents = (intent_plan(plan, plan_input), other)
        emit("intents", intents)
    predicted = None
    text = sink.getvalue() if predict else None
    if text is not None:
        progress.sub(PREDICT_SHARE, 1.0).report(0.0)
        predicted, times["simulate"] = _timed(
            lambda: evaluate(text, settings, image, purge_mm3=(), scope="preview")
        )
        progress.report(1.0)
        emit("predicted", predicted)
    summary = _summary(plan, toolpath, gcode, times)
    summary["plan_kept"] = plan_kept  # then its own stage times are an earlier preview's
    return PreviewResult(
        plan,
        toolpath,
        gcode,
        gcode.to_analysis(),
        summary,
        predicted,
        intents,
        None if fit is None else fit.as_dict(),
        text,
        kept.with_plans(settings, plan, *(item.plan for item in intents)),
    )
