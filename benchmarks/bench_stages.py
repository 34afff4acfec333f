"""Where a preview's time goes, per stage, against one SLIC pass (issue "Seconds, not a minute").

Usage::

    .venv/bin/python benchmarks/bench_stages.py [--repeat N] [--photos astronaut,coffee]

For each benchmark photograph at the default size (the painting fit to the bed;
the grid that gives), the preview runs in a warm worker child exactly as the
plugin runs it (``WorkerJob("preview", …)`` with ``compare_intents`` as the tab
asks): the seconds from the request to each part of the progressive preview
(colour plan, toolpaths, G-code figures, the other intent's plan, predicted
print, done) and the pipeline's own stage times (``times_s`` of the result).
The baseline, measured in the same run on the same grid (one pass before each
preview, so the two take turns on the machine), is one SLIC pass
(:func:`core.image.segment.superpixels` on the resampled picture, in one SLIC
call on one core: the plan's own SLIC runs in bands on every core) in this
process, at the worker's priority (``nice`` 10) so that both share the machine
alike.  Medians of ``--repeat`` runs; each run is a new image file for the
worker, so its first preview starts from nothing kept.

After each preview the bench does what the tab does next, in the same warm worker: it
slices the same job (``WorkerJob("slice", …)``) and previews the picture with the other
intent ("Use" of the comparison's other plan); then both again with the picture touched,
new jobs that run the whole pipeline: the seconds from each request to its file, plan and
whole preview.

Targets: the colour plan within 2× one SLIC pass after the request, the whole
preview within 4×.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from typing import Any

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from common import PHOTOS, markdown_table, median, save_test_image

PARTS = ("plan", "toolpath", "stats", "intents", "predicted")
TARGETS = {"plan": 2.0, "done": 4.0}
#: The intent a run "uses" after its preview (the comparison's other plan).
OTHER = "colorimetric"
#: What the tab does after a preview, timed: Slice, and "Use" of the other intent (its plan
#: and its whole preview), each from what the preview kept and afresh.
AFTER = ("slice", "slice_afresh", "use_plan", "use_afresh_plan", "use_done", "use_afresh_done")
#: Stage times of the result shown in the second table (colour plan stages, then the pipeline's).
STAGES = ("resample", "superpixels", "cluster", "map", "cleanup", "order", "stats",
          "load_plan", "toolpath", "gcode", "other_intent_plan", "simulate")  # fmt: skip


def slic_pass_s(path: str, repeat: int) -> tuple[float, float, tuple[int, int]]:
    """Median wall and CPU seconds of one SLIC pass over the default grid of ``path``, the grid."""
    from octoprint_impression.core import color
    from octoprint_impression.core.colorplan.planner import load_for_settings
    from octoprint_impression.core.config import Settings
    from octoprint_impression.core.image.grid import grid_spec, resample
    from octoprint_impression.core.image.segment import superpixels

    settings = Settings()
    image = load_for_settings(path, settings)
    spec = grid_spec(image.source_size, settings)
    rgb, paint = resample(image, spec)
    lab = color.srgb_to_lab(rgb)
    times, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        superpixels(
            lab,
            paint,
            size_px=settings.image.superpixel_size_px,
            compactness=settings.image.compactness,
            bands=False,  # one SLIC call on one core: the plan's own runs in bands
        )
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return median(times), median(cpu), (paint.shape[1], paint.shape[0])


def _cpu_s(pid: int | None) -> float:
    """User + system CPU seconds of a process so far (0 when it is gone)."""
    import psutil

    try:
        t = psutil.Process(pid).cpu_times()
    except (psutil.Error, ValueError):
        return 0.0
    return t.user + t.system


def _tree(intent: str = "perceptual") -> dict[str, Any]:
    from octoprint_impression.core.config import settings_from_dict, settings_to_dict

    return settings_to_dict(settings_from_dict({"image": {"intent": intent}}))


def preview_run(path: str, warm: Any, intent: str = "perceptual") -> dict[str, float]:
    """Seconds from the request to each part and to the end, the worker's CPU seconds
    (robust on a busy machine: what an idle one would take on one core) and the stage times."""
    from octoprint_impression.worker import WorkerJob

    arrived: dict[str, float] = {}
    cpu0 = _cpu_s(warm.pid)
    t0 = time.perf_counter()
    job = WorkerJob(
        "preview",
        {"image": path, "settings": _tree(intent), "compare_intents": True},
        warm=warm,
        on_part=lambda name, _data: arrived.update(
            {name: time.perf_counter() - t0, f"cpu_{name}": _cpu_s(warm.pid) - cpu0}
        ),
    )
    result = job.run()
    arrived["done"] = time.perf_counter() - t0
    arrived["cpu_done"] = _cpu_s(warm.pid) - cpu0
    arrived["plan_kept"] = float(bool(result.get("plan_kept")))
    return {**arrived, **{f"t_{k}": v for k, v in result.get("times_s", {}).items()}}


def slice_run(path: str, warm: Any, output: str) -> tuple[float, bool]:
    """Seconds from a slice request (as the slicer makes it) to its G-code file, and whether
    the worker wrote the G-code of a preview of the same job."""
    from octoprint_impression.worker import WorkerJob

    request = {
        "image": path,
        "settings": _tree(),
        "source_name": os.path.basename(path),
        "output": output,
    }
    t0 = time.perf_counter()
    result = WorkerJob("slice", request, warm=warm, wait_for_warm=False).run()
    return time.perf_counter() - t0, bool(result.get("from_preview"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per photograph (median)")
    parser.add_argument("--photos", default=",".join(PHOTOS), help="comma-separated names")
    opts = parser.parse_args()
    repeat = max(1, opts.repeat)
    from octoprint_impression.worker import WarmWorker, WorkerJob

    warm = WarmWorker()
    rows, stage_rows, verdicts = [], [], []
    try:
        WorkerJob("warm", {}, warm=warm).run()  # a warm worker, as with the tab open
        # Then the worker's priority here (not before: the worker would add its own to it),
        # so the baseline and the preview share the machine alike.
        os.nice(10)
        with tempfile.TemporaryDirectory() as tmp:
            for photo in opts.photos.split(","):
                runs, slic_runs = [], []
                image = save_test_image(photo, f"{tmp}/{photo}.png")
                for i in range(repeat):
                    # The baseline taking turns with the previews, so that a noisy
                    # minute of the machine slows both alike.
                    slic_runs.append(slic_pass_s(image, 1))
                    # a new file each time: the same picture, never a cached one
                    path = save_test_image(photo, os.path.join(tmp, f"{photo}-{i}.png"))
                    run = preview_run(path, warm)
                    # Then the tab's next steps: Slice (the same job), "Use" of the other
                    # intent; then both again with the picture touched (new jobs, the
                    # whole pipeline).
                    run["slice"], reused = slice_run(path, warm, f"{path}.gcode")
                    use = preview_run(path, warm, OTHER)
                    os.utime(path)
                    run["slice_afresh"], afresh_reused = slice_run(path, warm, f"{path}.2.gcode")
                    use_afresh = preview_run(path, warm, OTHER)
                    assert reused and not afresh_reused, (reused, afresh_reused)
                    assert use["plan_kept"] and not use_afresh["plan_kept"]
                    for key in ("plan", "done"):
                        run[f"use_{key}"] = use[key]
                        run[f"use_afresh_{key}"] = use_afresh[key]
                    runs.append(run)
                slic_s = median([r[0] for r in slic_runs])
                slic_cpu = median([r[1] for r in slic_runs])
                grid = slic_runs[0][2]
                med = {k: median([r[k] for r in runs if k in r]) for k in runs[0]}
                row = {"photo": photo, "grid": f"{grid[0]}×{grid[1]}", "slic": slic_s}
                row["slic_cpu"] = slic_cpu
                for key in (*PARTS, "done", *AFTER):
                    row[key] = med.get(key, float("nan"))
                    row[f"x_{key}"] = row[key] / slic_s
                    row[f"cpu_{key}"] = med.get(f"cpu_{key}", float("nan"))
                    row[f"c_{key}"] = row[f"cpu_{key}"] / slic_cpu
                rows.append(row)
                stage_rows.append([photo, *(med.get(f"t_{k}", float("nan")) for k in STAGES)])
                for key, limit in TARGETS.items():
                    for kind, ratio in (("wall", row[f"x_{key}"]), ("CPU", row[f"c_{key}"])):
                        verdicts.append(
                            f"- {photo}: {key} at {ratio:.2f}× one SLIC pass in {kind} seconds "
                            f"(target ≤ {limit:g}×): {'met' if ratio <= limit else 'NOT met'}"
                        )
    finally:
        warm.close()

    print(f"## Preview stages (warm worker; median of {repeat}; CPUs: {os.cpu_count()})\n")
    headers = ["photo", "grid", "SLIC s", *(f"{p} s" for p in (*PARTS, "done"))]
    headers += [f"{p} × SLIC" for p in ("plan", "toolpath", "predicted", "done")]
    keys = ["photo", "grid", "slic", *PARTS, "done"]
    keys += [f"x_{p}" for p in ("plan", "toolpath", "predicted", "done")]
    print(markdown_table(headers, [[r[k] for k in keys] for r in rows]))
    print("\nWall seconds from the request to each part of the progressive preview.\n")
    print("### The same in CPU seconds (the worker's, and the SLIC pass's)\n")
    headers = ["photo", "SLIC CPU s", *(f"{p} CPU s" for p in (*PARTS, "done"))]
    headers += [f"{p} × SLIC" for p in ("plan", "toolpath", "predicted", "done")]
    keys = ["photo", "slic_cpu", *(f"cpu_{p}" for p in (*PARTS, "done"))]
    keys += [f"c_{p}" for p in ("plan", "toolpath", "predicted", "done")]
    print(markdown_table(headers, [[r[k] for k in keys] for r in rows]))
    print("\nCPU seconds do not count the time the machine gave to other processes.\n")
    print("### Stage times inside the worker (s)\n")
    print(markdown_table(["photo", *STAGES], stage_rows))
    print("\n### After the preview: Slice, and Use of the other intent (wall s)\n")
    headers = ["photo", "SLIC s", "slice s", "afresh s", "× SLIC", "afresh × SLIC"]
    headers += [f"Use {OTHER}: plan s", "afresh s", "done s", "afresh s", "done × SLIC"]
    headers += ["afresh × SLIC"]
    keys = ["photo", "slic", "slice", "slice_afresh", "x_slice", "x_slice_afresh"]
    keys += ["use_plan", "use_afresh_plan", "use_done", "use_afresh_done"]
    keys += ["x_use_done", "x_use_afresh_done"]
    print(markdown_table(headers, [[r[k] for k in keys] for r in rows]))
    print(
        "\nSlice after its preview: the worker writes the preview's G-code (the same job: "
        f"file, settings, name). Use {OTHER}: its preview from the plan the comparison made. "
        "Afresh: the same with the picture touched (new jobs, the whole pipeline)."
    )
    print("\nTargets:\n")
    print("\n".join(verdicts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
