"""Slicing through OctoPrint's REST API with the Impression slicer, and printing the result.

Outcomes are read from ``GET /api/plugin/impression?slicing=<gcode>``, which records
OctoPrint's own SlicingStarted/Done/Failed/Cancelled events per destination file.
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

import pytest

from harness import OctoPrintServer
from harness.gcode import read_gcode
from harness.server_helpers import (
    job_dirs,
    photograph,
    preview_outcome,
    slicing_outcome,
    slicing_state,
    worker_processes,
)

SMALL = {"profile.placement.width_mm": 40}
#: A sent line in serial.log: "Send: " in OctoPrint 1.11, ">>> " in 2.0 (and "Recv:"/"<<<").
SEND = r"(?:Send:|>>>) "
RECV = r"(?:Recv:|<<<) "


def _all_files(server: OctoPrintServer) -> dict[str, dict]:
    r = server.api("GET", "/api/files", params={"recursive": "true"})
    assert r.status_code == 200, r.text
    out: dict[str, dict] = {}

    def walk(entries: list[dict]) -> None:
        for e in entries:
            out[e["path"]] = e
            walk(e.get("children", []))

    walk(r.json()["files"])
    return out


def _mixes_received(serial_log: Path) -> set[str]:
    """The mix selections OctoPrint sent, read from its serial log (line numbers and
    checksums off) by the same reader as the file's."""
    text = serial_log.read_text() if serial_log.exists() else ""
    complete = text[: text.rfind("\n") + 1]  # not a line OctoPrint is still writing
    sent = re.findall(SEND + r"(?:N\d+ )?([^*\n]*)", complete)
    return {sel for _, sel in read_gcode("\n".join(s.strip() for s in sent)).mix_commands()}


def test_slice_a_photograph_and_print_it(
    octoprint_server: OctoPrintServer, photo_png: Path
) -> None:
    server = octoprint_server
    server.upload(photo_png, name="slice/astronaut.png")
    server.connect_printer()
    assert server.api("POST", "/api/settings", json={"serial": {"log": True}}).status_code == 200
    serial_log = server.basedir / "logs" / "serial.log"
    try:
        r = server.slice("slice/astronaut.png", gcode="astronaut.gcode", print=True, **SMALL)
        assert r.status_code == 202, r.text
        assert r.json()["path"] == "slice/astronaut.gcode"
        outcome = slicing_outcome(server, "slice/astronaut.gcode")
        assert outcome["status"] == "done", outcome

        # 40 mm wide as the override asked (the prime line lies outside the painting).
        text = server.download("slice/astronaut.gcode").decode()
        assert text.startswith(";Generated from astronaut.png")
        assert "40.0 x 40.0 mm" in text.splitlines()[5]

        # print: true started the job on the virtual printer through OctoPrint's serial layer.
        job = server.wait_for(
            lambda: (
                (j := server.job_state())["state"].startswith("Printing")
                and (j["progress"]["completion"] or 0) > 0.5
                and j
            ),
            timeout=60,
        )
        assert job, server.job_state()
        assert job["job"]["file"]["path"] == "slice/astronaut.gcode"
        # The mix definitions and tool changes reached the printer.
        sent = server.wait_for(
            lambda: (
                serial_log.exists()
                and len(re.findall(SEND + r"(?:N\d+ )?M164 S\d", serial_log.read_text())) >= 3
                and serial_log.read_text()
            ),
            timeout=60,
        )
        assert sent, "no M164 in serial.log"
        # The default dialect (marlin-inplace) redefines T0 per mix: nothing to suppress.
        assert re.search(SEND + r"(?:N\d+ )?M163 S0 P[\d.]+", sent)
        assert not re.search(SEND + r"(?:N\d+ )?T[1-9]", sent)
        assert re.search(SEND + r"(?:N\d+ )?T0\b", sent)
        assert re.search(RECV + "ok", sent)
        # Every mix the file selects in its first layer reaches the printer, in the
        # dialect's form, factors and all (the first layer takes some 30 s to send).
        layer1 = text.splitlines().index(";LAYER:1")
        wanted = {sel for n, sel in read_gcode(text).mix_commands() if n < layer1}
        assert len(wanted) >= 3, wanted
        received = server.wait_for(
            lambda: wanted <= (got := _mixes_received(serial_log)) and got,
            timeout=120,
            interval=2.0,
        )
        assert received, (wanted, _mixes_received(serial_log))
    finally:
        server.cancel_job(timeout_s=30)
        server.api("POST", "/api/settings", json={"serial": {"log": False}})

    # The G-code is listed with its analysis: time and filament show in the file list.
    # OctoPrint stores the analysis from its analysis queue, a moment after SlicingDone;
    # the queue pauses while a print runs, and this one may have started first.
    entry = server.wait_for(
        lambda: (
            (e := _all_files(server).get("slice/astronaut.gcode")) and "gcodeAnalysis" in e and e
        ),
        timeout=30,
    )
    assert entry, _all_files(server).get("slice/astronaut.gcode")
    analysis = entry["gcodeAnalysis"]
    assert analysis["estimatedPrintTime"] > 60
    assert analysis["filament"]["tool0"]["length"] > 100
    inlets = analysis["impression"]["inlets"]
    assert [i["name"] for i in inlets] == ["Cyan", "Magenta", "Yellow"]
    total = sum(i["length"] for i in inlets)
    assert total == pytest.approx(analysis["filament"]["tool0"]["length"], rel=0.01)


def test_a_corrupt_png_fails_with_a_reason_and_adds_no_gcode(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    corrupt = tmp_path / "broken.png"
    corrupt.write_bytes(b"\x89PNG\r\n\x1a\n" + b"this is not image data" * 50)
    octoprint_server.upload(corrupt, name="slice/broken.png")
    # (gcode given: OctoPrint 1.11.8 doubles the folder of a default destination name)
    r = octoprint_server.slice("slice/broken.png", gcode="broken.gcode")
    assert r.status_code == 202, r.text
    outcome = slicing_outcome(octoprint_server, "slice/broken.gcode")
    assert outcome["status"] == "failed"
    assert "broken.png" in outcome["reason"] and "Traceback" not in outcome["reason"]
    assert octoprint_server.file_info("slice/broken.gcode") is None


@pytest.mark.parametrize(
    "field, name",
    [
        ("gcode", "target.png"),  # the picture itself would become G-code
        ("gcode", "../escape.gcode"),  # stopped OctoPrint's slicing thread
        ("gcode", ".gcode"),
        ("gcode", 5),
        ("destination", "notes.txt"),
        ("gcode", "?.gcode"),  # OctoPrint's sanitising leaves "gcode": no G-code file
        ("path", ".."),  # outside OctoPrint's storage: its slicing thread stopped
        ("path", "sub/../.."),
    ],
)
def test_a_slice_into_a_name_that_is_no_gcode_file_is_refused_and_the_picture_stays(
    octoprint_server: OctoPrintServer, tmp_path: Path, field: str, name: object
) -> None:
    from PIL import Image

    picture = tmp_path / "target.png"
    Image.new("RGB", (48, 32), (200, 120, 40)).save(picture)
    octoprint_server.upload(picture, name="target/target.png")
    before = octoprint_server.file_info("target/target.png")
    if field == "path":
        r = octoprint_server.slice("target/target.png", folder=name, gcode="t.gcode", **SMALL)
    else:
        r = octoprint_server.slice("target/target.png", **{field: name}, **SMALL)
    assert r.status_code == 400, r.text
    assert "G-code" in r.json()["error"] and "Traceback" not in r.text
    after = octoprint_server.file_info("target/target.png")
    assert after is not None and after["size"] == before["size"]
    # A non-string command is refused the same way, not with a 500.
    r = octoprint_server.api("POST", "/api/plugin/impression", json={"command": ["preview"]})
    assert r.status_code == 400, r.text


def test_a_slice_into_a_new_sub_folder_is_stored_there(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    from PIL import Image

    picture = tmp_path / "deep.png"
    Image.new("RGB", (48, 32), (40, 120, 200)).save(picture)
    octoprint_server.upload(picture, name="deep/deep.png")
    r = octoprint_server.slice("deep/deep.png", folder="deep/new", gcode="deep.gcode", **SMALL)
    assert r.status_code == 202, r.text
    assert slicing_outcome(octoprint_server, "deep/new/deep.gcode")["status"] == "done"
    assert octoprint_server.file_info("deep/new/deep.gcode") is not None


def test_a_slice_after_its_preview_writes_the_previewed_gcode_without_computing_it_again(
    octoprint_server: OctoPrintServer, photo_png: Path
) -> None:
    server = octoprint_server
    server.upload(photo_png, name="again/astronaut.png")
    # The tab's way: a preview, then Slice with the same overrides.
    status, body = preview_outcome(server, "again/astronaut.png", {"placement.width_mm": 40})
    assert status == 200 and body["status"] == "done", body
    r = server.slice("again/astronaut.png", gcode="from-preview.gcode", **SMALL)
    assert r.status_code == 202, r.text
    assert slicing_outcome(server, "again/from-preview.gcode")["status"] == "done"
    reused = re.compile(r"Sliced \S*/again/astronaut\.png from its preview")
    assert len(reused.findall(server.log_path.read_text())) == 1, server.log_tail(30)

    # The picture touched: a new job, computed afresh, writes the very same bytes.
    upload = server.basedir / "uploads" / "again" / "astronaut.png"
    os.utime(upload, ns=(time.time_ns(), time.time_ns()))
    r = server.slice("again/astronaut.png", gcode="afresh.gcode", **SMALL)
    assert r.status_code == 202, r.text
    assert slicing_outcome(server, "again/afresh.gcode")["status"] == "done"
    assert len(reused.findall(server.log_path.read_text())) == 1, server.log_tail(30)
    sliced = server.download("again/from-preview.gcode")
    assert sliced.startswith(b";Generated from astronaut.png")
    assert sliced == server.download("again/afresh.gcode")


@pytest.mark.parametrize(
    "overrides, words",
    [
        ({"profile.image.k": 99}, ["image.k", "16"]),
        ({"profile.toolpath.strategy": "spiral"}, ["toolpath.strategy"]),
        ({"profile.machine.start_gcode": "M104 S300"}, ["machine"]),
        ({"profile.placement.width_mm": 400}, ["bed"]),
    ],
)
def test_bad_overrides_fail_slicing_readably(
    octoprint_server: OctoPrintServer, photo_png: Path, overrides: dict, words: list[str]
) -> None:
    octoprint_server.upload(photo_png, name="bad/astronaut.png")
    gcode = f"bad_{abs(hash(str(overrides)))}.gcode"
    r = octoprint_server.slice("bad/astronaut.png", gcode=gcode, **overrides)
    assert r.status_code == 202, r.text
    outcome = slicing_outcome(octoprint_server, f"bad/{gcode}")
    assert outcome["status"] == "failed", outcome
    for word in words:
        assert word in outcome["reason"], outcome["reason"]
    assert octoprint_server.file_info(f"bad/{gcode}") is None


def test_cancel_during_slicing_leaves_nothing_behind(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    server = octoprint_server
    big = photograph(tmp_path / "big.png", size=(1200, 1200))
    server.upload(big, name="cancel/big.png")
    dirs_before = job_dirs(server)
    # The warm worker of earlier tests idles on purpose (warm for the next preview), and
    # the slice may run in it: then it answers the cancel and stays, idle.  A slicing
    # worker started here has to go.
    workers_before = {w.pid for w in worker_processes(server)}

    def new_workers() -> list:
        return [w for w in worker_processes(server) if w.pid not in workers_before]

    r = server.slice("cancel/big.png", gcode="big.gcode", **{"profile.placement.width_mm": 180})
    assert r.status_code == 202, r.text
    # Wait until the worker runs and OctoPrint has heard of progress.
    running = server.wait_for(
        lambda: (
            worker_processes(server)
            and (s := slicing_state(server, "cancel/big.gcode"))
            and s["status"] == "started"
            and s["progress"] > 0
        ),
        timeout=90,
        interval=0.1,
    )
    assert running, (slicing_state(server, "cancel/big.gcode"), server.log_tail(20))
    workers = worker_processes(server)
    assert all(w.nice() >= 10 for w in workers), [w.nice() for w in workers]
    started = time.monotonic()
    r = server.api(
        "POST",
        "/api/plugin/impression",
        json={"command": "cancel_slice", "gcode": "cancel/big.gcode"},
    )
    assert r.status_code == 200, r.text
    outcome = slicing_outcome(server, "cancel/big.gcode", timeout=30)
    assert outcome["status"] == "cancelled", outcome
    assert time.monotonic() - started < 15
    assert server.file_info("cancel/big.gcode") is None
    assert server.wait_for(lambda: not new_workers(), timeout=10), new_workers()
    assert job_dirs(server) <= dirs_before


def test_the_bed_comes_from_the_printer_profile(
    octoprint_server: OctoPrintServer, photo_png: Path
) -> None:
    server = octoprint_server
    server.upload(photo_png, name="bed/astronaut.png")
    small_bed = {
        "profile": {
            "id": "small_bed",
            "name": "Small bed",
            "volume": {"width": 80, "depth": 80, "height": 50, "formFactor": "rectangular"},
        }
    }
    r = server.api("POST", "/api/printerprofiles", json=small_bed)
    assert r.status_code in (200, 201), r.text
    try:
        # 100 mm fits the default 200 mm bed (machine.bed_width_mm) but not this printer's.
        r = server.slice(
            "bed/astronaut.png",
            gcode="too_big.gcode",
            printerProfile="small_bed",
            **{"profile.placement.width_mm": 100},
        )
        assert r.status_code == 202, r.text
        outcome = slicing_outcome(server, "bed/too_big.gcode")
        assert outcome["status"] == "failed", outcome
        assert re.search(r"80 ?[x×] ?80 mm bed", outcome["reason"]), outcome["reason"]
        r = server.slice(
            "bed/astronaut.png", gcode="fits.gcode", printerProfile="small_bed", **SMALL
        )
        assert slicing_outcome(server, "bed/fits.gcode")["status"] == "done"
        header = server.download("bed/fits.gcode").decode().splitlines()[5]
        assert re.search(r"on a 80 ?[x×] ?80 mm bed", header), header
    finally:
        server.api("DELETE", "/api/printerprofiles/small_bed")
