"""Limits and concurrency through a real OctoPrint: a 50 MP upload, jobs at the same time,
and OctoPrint stopped in the middle of slicing.

Afterwards there is no corrupt or half-written G-code, no orphaned work directory and no
orphaned worker process.
"""

from __future__ import annotations

import glob
import os
import signal
import threading
import time
from pathlib import Path

import psutil
import pytest

from harness import OctoPrintServer
from harness.corpus import corpus
from harness.gcode import read_gcode
from harness.server_helpers import (
    job_dirs,
    photograph,
    preview_outcome,
    server_pid,
    slicing_outcome,
    slicing_state,
)

# Alone (scripts/test_suite.sh runs these by themselves): a 50-megapixel picture, slices at
# once and a server stopped mid-slice load the machine, and the workers' memory is measured.
pytestmark = pytest.mark.serial

#: A 1 GB Raspberry Pi, less what OctoPrint itself needs.
PI_BUDGET_MB = 800


def _worker_pids(server: OctoPrintServer) -> set[int]:
    """This server's worker processes (other tests' servers run theirs beside it)."""
    out = set()
    try:
        children = psutil.Process(server_pid(server)).children(recursive=True)
    except psutil.Error:
        return out
    for proc in children:
        try:
            if "octoprint_impression.worker" in " ".join(proc.cmdline()):
                out.add(proc.pid)
        except psutil.Error:
            continue
    return out


def _complete_gcode(server: OctoPrintServer, path: str) -> None:
    """The G-code is whole: it parses, extrudes, and ends with the end template."""
    text = server.download(path).decode("utf-8")
    job = read_gcode(text)
    assert job.extrusions, path
    codes = [line.split(";", 1)[0].strip() for line in text.splitlines()]
    assert [c for c in codes if c][-1] == "M84", f"{path} does not end with the end template"


class PeakRss:
    """Polls the resident memory of the server's Impression workers until stopped."""

    def __init__(self, server: OctoPrintServer) -> None:
        self.server = server
        self.peak_mb = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)

    def _poll(self) -> None:
        while not self._stop.is_set():
            for pid in _worker_pids(self.server):
                try:
                    rss = psutil.Process(pid).memory_info().rss / 2**20
                except psutil.Error:
                    continue
                self.peak_mb = max(self.peak_mb, rss)
            time.sleep(0.02)

    def __enter__(self) -> PeakRss:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5)


@pytest.mark.slow
def test_a_50_megapixel_upload_slices_and_previews_within_a_pi_s_memory(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    server = octoprint_server
    big = corpus.photo_50mp(tmp_path / "fifty.jpg")
    server.upload(big, name="limits/fifty.jpg")
    with PeakRss(server) as rss:
        r = server.slice(
            "limits/fifty.jpg", gcode="fifty.gcode", **{"profile.placement.width_mm": 40}
        )
        assert r.status_code == 202, r.text
        outcome = slicing_outcome(server, "limits/fifty.gcode", timeout=180)
        status, body = preview_outcome(server, "limits/fifty.jpg", {"placement.width_mm": 40})
    assert outcome["status"] == "done", outcome
    _complete_gcode(server, "limits/fifty.gcode")
    assert status == 200 and body["status"] == "done", body
    # benchmarks/bench_limits.py measures the exact peak (ru_maxrss); polling sees less.
    assert 0 < rss.peak_mb < PI_BUDGET_MB, rss.peak_mb


def test_more_pixels_than_the_limit_are_refused_before_decoding(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    server = octoprint_server
    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(corpus._bomb_png(10_000, 6_000))  # 60 MP: past ours, not Pillow's limit
    server.upload(bomb, name="limits/bomb.png")
    started = time.monotonic()
    assert server.slice("limits/bomb.png", gcode="bomb.gcode").status_code == 202
    outcome = slicing_outcome(server, "limits/bomb.gcode")
    assert outcome["status"] == "failed" and "image.max_pixels" in outcome["reason"], outcome
    assert time.monotonic() - started < 30
    assert server.file_info("limits/bomb.gcode") is None


def test_two_slices_and_a_preview_while_printing(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    server = octoprint_server
    workers_before = _worker_pids(server)
    dirs_before = job_dirs(server)
    photo = photograph(tmp_path / "astro.png", size=(160, 160))
    server.upload(photo, name="conc/astro.png")
    # Something to print first.
    r = server.slice("conc/astro.png", gcode="print.gcode", **{"profile.placement.width_mm": 30})
    assert slicing_outcome(server, "conc/print.gcode")["status"] == "done"
    server.connect_printer()
    try:
        r = server.api(
            "POST", "/api/files/local/conc/print.gcode", json={"command": "select", "print": True}
        )
        assert r.status_code == 204, r.text
        assert server.wait_for(
            lambda: server.job_state()["state"].startswith("Printing"), timeout=30
        )
        # Two slices at once (different sizes, so they are different jobs) and a preview.
        for name, width in (("a.gcode", 24), ("b.gcode", 28)):
            r = server.slice("conc/astro.png", gcode=name, **{"profile.placement.width_mm": width})
            assert r.status_code == 202, r.text
        status, body = preview_outcome(server, "conc/astro.png", {"placement.width_mm": 26})
        assert status == 200 and body["status"] == "done", body
        for name in ("a.gcode", "b.gcode"):
            assert slicing_outcome(server, f"conc/{name}", timeout=180)["status"] == "done"
            _complete_gcode(server, f"conc/{name}")
        # The print went on meanwhile.
        assert server.job_state()["state"].startswith(("Printing", "Operational", "Finishing"))
    finally:
        server.cancel_job(timeout_s=30)
    assert job_dirs(server) <= dirs_before
    # At most the warm preview child stays (idle, kept for the next preview).
    extra = server.wait_for(
        lambda: len(_worker_pids(server) - workers_before) <= 1 and True, timeout=15
    )
    assert extra, _worker_pids(server) - workers_before


def test_cancel_one_of_two_slices(octoprint_server: OctoPrintServer, tmp_path: Path) -> None:
    server = octoprint_server
    workers_before = _worker_pids(server)
    big = photograph(tmp_path / "big.png", size=(1000, 1000))
    server.upload(big, name="conc2/big.png")
    for name in ("keep.gcode", "drop.gcode"):
        r = server.slice("conc2/big.png", gcode=name, **{"profile.placement.width_mm": 60})
        assert r.status_code == 202, r.text
    r = server.api(
        "POST",
        "/api/plugin/impression",
        json={"command": "cancel_slice", "gcode": "conc2/drop.gcode"},
    )
    assert r.status_code == 200, r.text
    assert slicing_outcome(server, "conc2/drop.gcode", timeout=60)["status"] == "cancelled"
    assert slicing_outcome(server, "conc2/keep.gcode", timeout=180)["status"] == "done"
    _complete_gcode(server, "conc2/keep.gcode")
    assert server.file_info("conc2/drop.gcode") is None
    assert server.wait_for(lambda: _worker_pids(server) <= workers_before, timeout=15), (
        _worker_pids(server) - workers_before
    )


@pytest.mark.slow
@pytest.mark.parametrize("how", ["terminate", "kill"])
def test_octoprint_stopped_while_slicing_leaves_nothing_behind(tmp_path: Path, how: str) -> None:
    """A second, separate server: stopped (SIGTERM) or killed mid-slice, then started again."""
    # A temporary directory of its own: other tests' slices leave theirs in the shared one.
    temp_dir = tmp_path / "tmp"
    server = OctoPrintServer(tmp_path / "basedir", temp_dir=temp_dir)
    server.start()
    temp_gcode = str(temp_dir / "*.gco")
    try:
        big = photograph(tmp_path / "big.png", size=(1200, 1200))
        server.upload(big, name="restart/big.png")
        r = server.slice(
            "restart/big.png", gcode="big.gcode", **{"profile.placement.width_mm": 180}
        )
        assert r.status_code == 202, r.text
        running = server.wait_for(
            lambda: (
                (s := slicing_state(server, "restart/big.gcode"))
                and s["status"] == "started"
                and s["progress"] > 0
            ),
            timeout=90,
            interval=0.1,
        )
        assert running, server.log_tail(20)
        pid = server.pid
        assert pid is not None
        workers = [p for p in psutil.Process(pid).children(recursive=True)
                   if "octoprint_impression.worker" in " ".join(p.cmdline())]  # fmt: skip
        assert workers, "no worker process while slicing"
        pattern = str(temp_dir / f"impression-job-{pid}-*")
        assert glob.glob(pattern)
        if how == "kill":
            os.kill(pid, signal.SIGKILL)
        server.stop()
        # No worker outlives its server, and each one removes its work directory.
        gone, alive = psutil.wait_procs(workers, timeout=30)
        assert not alive, alive
        assert server.wait_for(lambda: not glob.glob(pattern), timeout=10), glob.glob(pattern)
        if how == "terminate":  # (OctoPrint's own empty temporary target; a kill leaves it)
            assert not glob.glob(temp_gcode), "a temporary G-code file is left"
        uploads = server.basedir / "uploads" / "restart"
        assert sorted(p.name for p in uploads.iterdir() if not p.name.startswith(".")) == [
            "big.png"
        ]

        # Started again: the image is still there, no G-code appeared, slicing works.
        server.start()
        assert server.file_info("restart/big.png") is not None
        assert server.file_info("restart/big.gcode") is None
        r = server.slice(
            "restart/big.png", gcode="small.gcode", **{"profile.placement.width_mm": 20}
        )
        assert slicing_outcome(server, "restart/small.gcode")["status"] == "done"
        _complete_gcode(server, "restart/small.gcode")
    finally:
        server.stop()
