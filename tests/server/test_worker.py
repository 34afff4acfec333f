"""The child-process worker with real pipeline jobs: results, progress, errors, cancel, reuse."""

from __future__ import annotations

import base64
import glob
import os
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import psutil
import pytest

from harness.server_helpers import photograph
from octoprint_impression.core.config import Settings, settings_to_dict
from octoprint_impression.worker import WarmWorker, WorkerCancelled, WorkerError, WorkerJob


def _settings(**placement: float) -> dict:
    tree = settings_to_dict(Settings())
    tree["placement"].update(placement)
    return tree


def _my_job_dirs() -> set[str]:
    return set(glob.glob(os.path.join(tempfile.gettempdir(), f"impression-job-{os.getpid()}-*")))


def _wait_until(predicate: Any, timeout: float) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError("timed out")


def _children() -> list[psutil.Process]:
    return [
        c
        for c in psutil.Process().children()  # not the test server's own workers
        if "octoprint_impression.worker" in " ".join(c.cmdline())
    ]


def _in_background(job: WorkerJob) -> tuple[threading.Thread, list[BaseException]]:
    """Run ``job`` in a thread; the thread and the list its exception (if any) goes to."""
    outcome: list[BaseException] = []

    def run() -> None:
        try:
            job.run()
        except BaseException as exc:  # WorkerCancelled, as the tests expect
            outcome.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, outcome


def test_preview_job_returns_the_api_result(photo_png: Path) -> None:
    seen: list[float] = []
    result = WorkerJob(
        "preview", {"image": str(photo_png), "settings": _settings(width_mm=30)}, seen.append
    ).run()
    png = base64.b64decode(result["plan_png"].split(",", 1)[1])
    assert png.startswith(b"\x89PNG")
    stats = result["stats"]
    assert stats["width_mm"] == pytest.approx(30)
    assert stats["points_extruded"] > 1000 and stats["switches"] >= len(stats["mix_order"]) - 1
    assert (
        stats["purge_waste_avoided_mm3"] == stats["switches"] * stats["purge_volume_per_switch_mm3"]
    )
    assert set(stats["filament_mm"]) == {"Cyan", "Magenta", "Yellow"}
    assert result["toolpath"]["layers"]
    assert seen and seen == sorted(seen) and seen[-1] > 0.5
    assert not _children() and not _my_job_dirs()


def test_slice_job_moves_complete_gcode_to_its_output(photo_png: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.gcode"
    result = WorkerJob(
        "slice",
        {"image": str(photo_png), "settings": _settings(width_mm=20), "output": str(out)},
    ).run()
    text = out.read_text()
    # Complete: the mix definitions at the start, the end G-code and the summary at the end.
    assert "M164 S0" in text and "M84 ; motors off" in text
    assert text.rstrip().splitlines()[-1].startswith(";mix switches:")
    assert result["analysis"]["estimatedPrintTime"] > 0
    assert list(tmp_path.iterdir()) == [out]


def test_an_unreadable_image_comes_back_as_its_message(tmp_path: Path) -> None:
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png at all")
    with pytest.raises(WorkerError, match="bad.png"):
        WorkerJob("preview", {"image": str(bad), "settings": _settings()}).run()


def test_cancel_stops_the_child_and_removes_its_files(tmp_path: Path) -> None:
    big = photograph(tmp_path / "big.png", size=(1000, 1000))
    progress: list[float] = []
    job = WorkerJob(
        "slice",
        {
            "image": str(big),
            "settings": _settings(width_mm=180),
            "output": str(tmp_path / "o.gcode"),
        },
        progress.append,
    )

    def cancel_once_computing() -> None:
        while not progress:
            time.sleep(0.05)
        job.cancel()

    threading.Thread(target=cancel_once_computing, daemon=True).start()
    started = time.monotonic()
    with pytest.raises(WorkerCancelled):
        job.run()
    assert time.monotonic() - started < 60
    assert not (tmp_path / "o.gcode").exists()
    assert not _children() and not _my_job_dirs()


def test_warm_worker_is_reused_and_survives_a_cancel(photo_png: Path) -> None:
    warm = WarmWorker(release_after_s=30)
    try:
        request = {"image": str(photo_png), "settings": _settings(width_mm=15)}
        t0 = time.monotonic()
        WorkerJob("preview", request, warm=warm).run()
        cold = time.monotonic() - t0
        pid = warm.pid
        assert pid is not None and psutil.Process(pid).nice() >= 10
        t0 = time.monotonic()
        WorkerJob("preview", request, warm=warm).run()
        assert warm.pid == pid
        assert time.monotonic() - t0 < cold  # no interpreter start or imports again
        job = WorkerJob("preview", dict(request, settings=_settings(width_mm=60)), warm=warm)
        threading.Timer(0.3, job.cancel).start()
        with pytest.raises(WorkerCancelled):
            job.run()
        WorkerJob("preview", request, warm=warm).run()
    finally:
        warm.close()
    assert warm.pid is None and not _children()


def test_a_child_whose_parent_dies_stops_and_cleans_up(tmp_path: Path) -> None:
    import subprocess
    import sys

    big = photograph(tmp_path / "big.png", size=(1000, 1000))
    script = tmp_path / "parent.py"
    script.write_text(
        "from octoprint_impression.worker import WorkerJob\n"
        "from octoprint_impression.core.config import Settings, settings_to_dict\n"
        "t = settings_to_dict(Settings()); t['placement']['width_mm'] = 180\n"
        f"WorkerJob('slice', {{'image': {str(big)!r}, 'settings': t,"
        f" 'output': {str(tmp_path / 'o.gcode')!r}}}).run()\n"
    )
    parent = subprocess.Popen([sys.executable, str(script)])
    try:

        def child() -> psutil.Process | None:
            kids = psutil.Process(parent.pid).children()
            return kids[0] if kids else None

        worker = _wait_until(child, 30)
        workdirs = glob.glob(os.path.join(tempfile.gettempdir(), f"impression-job-{parent.pid}-*"))
        assert workdirs
    finally:
        parent.kill()  # no chance to clean up: SIGKILL
        parent.wait()
    worker.wait(timeout=20)  # raises psutil.TimeoutExpired if the child lingers
    assert not any(os.path.exists(d) for d in workdirs)
    assert not (tmp_path / "o.gcode").exists()


def test_a_quick_job_waits_behind_quick_ones_but_not_behind_a_preview(tmp_path: Path) -> None:
    big = photograph(tmp_path / "big.png", size=(1000, 1000))
    palette = _settings()["palette"]
    warm = WarmWorker(release_after_s=30)
    try:
        WorkerJob("colors", {"palette": palette}, warm=warm, quick=True).run()
        pid = warm.pid
        # Quick jobs one after the other share the warm child.
        result = WorkerJob("colors", {"palette": palette}, warm=warm, quick=True).run()
        assert warm.pid == pid and result["mixes"][0]["rgb"].startswith("#")

        preview = WorkerJob(
            "preview", {"image": str(big), "settings": _settings(width_mm=180)}, warm=warm
        )
        thread, outcome = _in_background(preview)
        _wait_until(lambda: preview.pid == pid, 30)  # the preview holds the warm child
        quick = WorkerJob("colors", {"palette": palette}, warm=warm, quick=True)
        assert quick.run()["mixes"]
        # The swatches came back from a child of their own while the preview still ran.
        assert preview.pid == pid and thread.is_alive()
        preview.cancel()
        thread.join(60)
        assert outcome and isinstance(outcome[0], WorkerCancelled)
    finally:
        warm.close()
    assert not _children()


def test_a_slice_takes_the_idle_warm_child_and_nobody_waits_behind_it(
    photo_png: Path, tmp_path: Path
) -> None:
    warm = WarmWorker(release_after_s=30)
    try:
        preview = {"image": str(photo_png), "settings": _settings(width_mm=15)}
        WorkerJob("preview", preview, warm=warm).run()  # the tab's preview warmed the child
        pid = warm.pid
        out = tmp_path / "first.gcode"
        request = {"image": str(photo_png), "settings": _settings(width_mm=15), "output": str(out)}
        result = WorkerJob("slice", request, warm=warm, wait_for_warm=False).run()
        # The slice ran in the warm child (no second start-up) and left it warm.
        assert warm.pid == pid and result["analysis"]["estimatedPrintTime"] > 0
        assert out.read_text().rstrip().splitlines()[-1].startswith(";mix switches:")

        # While a slice holds the child (taken here as a slice's job takes it, so that it
        # is held for as long as the test needs), nobody waits for it: a preview and a
        # second slice each run in a child of their own.
        held = warm.acquire(wait=False)
        assert held is not None and held[0].pid == pid
        try:
            for kind, req in (("preview", preview), ("slice", request)):
                ran_in: list[int | None] = []
                holder: list[WorkerJob] = []
                job = WorkerJob(
                    kind,
                    req,
                    on_progress=lambda _f, h=holder, r=ran_in: r.append(h[0].pid),
                    warm=warm,
                    wait_for_warm=kind != "slice",
                )
                holder.append(job)
                assert job.run()
                assert ran_in and None not in ran_in and pid not in ran_in, kind
        finally:
            warm.release(healthy=True)
        assert warm.pid == pid  # still warm for the next job
    finally:
        warm.close()
    assert not _children() and not _my_job_dirs()


def test_keep_warm_loads_a_child_and_holds_it_past_its_release() -> None:
    warm = WarmWorker(release_after_s=5)
    try:
        warm.keep_warm()  # the tab opened: a child is started and loads the pipeline
        deadline = time.monotonic() + 120
        while warm.pid is None and time.monotonic() < deadline:
            time.sleep(0.1)
        pid = warm.pid
        assert pid is not None
        # Kept warm past its quiet period while the tab keeps asking ...
        for _ in range(8):
            time.sleep(1.0)
            warm.keep_warm()
        assert warm.pid == pid
        # ... and released once it stops.
        deadline = time.monotonic() + 30
        while warm.pid is not None and time.monotonic() < deadline:
            time.sleep(0.2)
        assert warm.pid is None
    finally:
        warm.close()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # the released child exits (and is reaped)
        try:
            if not _children():
                break
        except psutil.ZombieProcess:
            pass  # exited, about to be reaped by the release's wait
        time.sleep(0.2)
    assert not _children()
    off = WarmWorker(release_after_s=0)  # released after every job: nothing to keep warm
    off.keep_warm()
    time.sleep(0.5)
    assert off.pid is None and not _children()
