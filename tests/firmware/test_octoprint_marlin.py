"""OctoPrint's own serial layer driving real Marlin through a pseudo-terminal.

A dedicated OctoPrint (fresh basedir, default printer profile: one extruder, tool sanity
check on; its build volume made :data:`harness.marlin.SMALL_BED`) connects to Marlin on a pty (``serial.additionalPorts``) and prints small paintings
sliced by the plugin.  What counts is what the firmware got and did: every mix command of
the file in OctoPrint's serial log and in the bytes Marlin received, none suppressed, and
each mixing stepper's steps equal to the per-inlet figure of OctoPrint's analysis.  After a
painting, and after a cancelled one, the user's next ordinary print (``T0``, ``G1 E10``)
moves filament 1 only, by 10 mm, as on a printer that never printed a painting.
"""

from __future__ import annotations

import re
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from firmware_jobs import (
    MIX_LINE,
    assert_inlet_1_only,
    net_e_mm,
    photograph,
    ratios_of_last_extrusion,
)

from harness import OctoPrintServer
from harness.marlin import (
    E_STEPS_PER_MM,
    NOZZLE_TEMP_C,
    SIM_HOTEND_PID,
    SMALL_BED,
    STEPPER_ABS_TOLERANCE_MM,
    STEPPER_REL_TOLERANCE,
    PtyBridge,
)
from harness.server_helpers import slicing_outcome

#: A tiny one-layer painting with a quick heat-up (see firmware_jobs.SMALL).
SMALL_PROFILE = {
    "profile.placement.width_mm": 10,
    "profile.print.layers": 1,
    "profile.print.nozzle_temp_c": NOZZLE_TEMP_C,
    "profile.print.bed_temp_c": 0,
    "profile.print.prime_line": False,
}
# OctoPrint 1.11 logs a sent line as "Send: N12 M163 S0 P0*20", 2.0 as ">>> N12 M163 S0 P0*20".
_SEND = re.compile(r"(?:Send: |>>> )(?:N\d+ )?([^*\r\n]+?)(?:\*\d+)?\s*$")
_SUPPRESSED = re.compile(r"Suppressed command|Not (?:queuing|sending) T\d+")


@pytest.fixture(scope="module")
def rig(
    marlin_binary: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[tuple[OctoPrintServer, PtyBridge]]:
    """Marlin on a pty and an OctoPrint connected to it with the default printer profile."""
    bridge = PtyBridge(marlin_binary, tmp_path_factory.mktemp("marlin-pty"))
    server = OctoPrintServer(tmp_path_factory.mktemp("octoprint-marlin"))
    try:
        server.start()
        r = server.api(
            "POST",
            "/api/settings",
            json={
                "serial": {"additionalPorts": [str(bridge.port)], "log": True},
                # This Marlin has no SD card: OctoPrint's M21 would be its only complaint.
                "feature": {"sdSupport": False},
            },
        )
        assert r.status_code == 200, r.text
        # The build volume the plugin slices for (see SMALL_BED); still one extruder.
        volume = {
            "width": SMALL_BED["bed_width_mm"],
            "depth": SMALL_BED["bed_depth_mm"],
            "height": SMALL_BED["max_height_mm"],
        }
        r = server.api(
            "PATCH", "/api/printerprofiles/_default", json={"profile": {"volume": volume}}
        )
        assert r.status_code == 200, r.text
        r = server.api(
            "POST",
            "/api/connection",
            json={
                "command": "connect",
                "port": str(bridge.port),
                "baudrate": 115200,
                "printerProfile": "_default",
            },
        )
        assert r.status_code == 204, r.text
        state = server.wait_for(
            lambda: server.printer_state() == "Operational" and "Operational", timeout=60
        )
        assert state, f"OctoPrint did not get Marlin Operational: {server.printer_state()}\n" + (
            server.log_tail(30)
        )
        r = server.api("POST", "/api/printer/command", json={"commands": [SIM_HOTEND_PID]})
        assert r.status_code == 204, r.text
        keep_hot(server)
        yield server, bridge
    finally:
        server.api("POST", "/api/connection", json={"command": "disconnect"})
        server.stop()
        bridge.close()


def keep_hot(server: OctoPrintServer) -> None:
    """Heat the nozzle for the next job (``M104``, no wait), as between two prints.

    A job's end (and a cancel) switches the heater off; heating again while the next image
    uploads and slices leaves that job's ``M109`` only Marlin's residency time to wait.
    """
    r = server.api("POST", "/api/printer/command", json={"commands": [f"M104 S{NOZZLE_TEMP_C}"]})
    assert r.status_code == 204, r.text


def serial_log(server: OctoPrintServer) -> str:
    """Every ``serial.log`` of this OctoPrint, oldest first, as one text.

    OctoPrint rolls ``serial.log`` over to ``serial.log.<date>`` (at a connection); reading
    the rolled files too means a job's lines are found wherever the roll-over fell.
    """
    logs = server.basedir / "logs"
    rolled = sorted(logs.glob("serial.log.*"))  # the suffix is a sortable date and time
    return "".join(
        p.read_text(encoding="utf-8", errors="replace")
        for p in [*rolled, logs / "serial.log"]
        if p.is_file()
    )


def mark(server: OctoPrintServer, bridge: PtyBridge, what: str = "mark") -> str:
    """Send a unique echo through OctoPrint; its line in ``serial.log`` marks this moment.

    Returns once Marlin echoed it and OctoPrint's serial log (written by a thread of its
    own, so it may lag the port) holds it.  With :func:`serial_log_between` this replaces
    offsets into a file OctoPrint may roll over, and reads nothing before it is written.
    """
    token = f"{what}-{uuid.uuid4().hex[:8]}"
    r = server.api("POST", "/api/printer/command", json={"commands": [f"M118 E1 {token}"]})
    assert r.status_code == 204, r.text
    wait_marlin_echo(bridge, token)
    logged = server.wait_for(lambda: f"M118 E1 {token}" in serial_log(server), timeout=30)
    assert logged, f"OctoPrint's serial.log never showed {token!r}:\n{serial_log(server)[-2000:]}"
    return token


def serial_log_between(server: OctoPrintServer, start: str, end: str | None = None) -> str:
    """What ``serial.log`` holds after the mark ``start`` (and before ``end``, when given)."""
    text = serial_log(server)
    i = text.find(f"M118 E1 {start}")
    assert i >= 0, f"no mark {start!r} in serial.log ({len(text)} characters)"
    j = text.find(f"M118 E1 {end}", i) if end else len(text)
    assert j >= 0, f"no mark {end!r} after {start!r} in serial.log"
    return text[i:j]


def sent_commands(log: str) -> list[str]:
    """The commands OctoPrint wrote to the port, line numbers and checksums stripped."""
    return [m.group(1).strip() for line in log.splitlines() if (m := _SEND.search(line))]


def received_commands(bridge: PtyBridge) -> list[str]:
    """What Marlin read from the port, line numbers and checksums stripped."""
    out = []
    for line in bridge.sent:
        m = re.match(r"^(?:N\d+ )?([^*]+?)(?:\*\d+)?\s*$", line)
        if m:
            out.append(m.group(1).strip())
    return out


def wait_printed(server: OctoPrintServer, path: str, timeout: float = 240) -> dict[str, Any]:
    def done() -> dict[str, Any] | None:
        job = server.job_state()
        finished = job["state"] == "Operational" and (job["progress"]["completion"] or 0) >= 100
        return job if finished and job["job"]["file"]["path"] == path else None

    job = server.wait_for(done, timeout=timeout, interval=0.5)
    assert job, f"{path} not printed within {timeout} s: {server.job_state()}\n" + (
        server.log_tail(30)
    )
    return job


def analysis_of(server: OctoPrintServer, path: str) -> dict[str, Any]:
    entry = server.wait_for(
        lambda: (e := server.file_info(path)) and "gcodeAnalysis" in e and e, timeout=60
    )
    assert entry, f"no analysis of {path}"
    return entry["gcodeAnalysis"]


def settle(server: OctoPrintServer, bridge: PtyBridge) -> str:
    """Wait until Marlin has made every move it got (``M400``); a :func:`mark` of then."""
    r = server.api("POST", "/api/printer/command", json={"commands": ["M400"]})
    assert r.status_code == 204, r.text
    return mark(server, bridge, "settled")


def assert_steppers_match_analysis(
    bridge: PtyBridge, before: Any, analysis: dict[str, Any], gcode: str, name: str
) -> list[float]:
    """Each stepper moved the analysis's figure for its inlet, less the pending retraction.

    The analysis counts the retraction still pending at the end as used (the next print
    pushes it back); it was pulled in the job's last mix, after which the job's end put
    the mixing tools back, so the next print would push it back in filament 1.
    """
    after = bridge.steps()
    moved = [(a - b) / E_STEPS_PER_MM for a, b in zip(after.e, before.e)]
    inlets = [i["length"] for i in analysis["impression"]["inlets"]]
    lines = gcode.splitlines()
    pending = sum(inlets) - net_e_mm(lines)
    last = ratios_of_last_extrusion(lines)
    expected = [used - pending * r for used, r in zip(inlets, last)]
    for i, (got, want) in enumerate(zip(moved, expected)):
        assert got == pytest.approx(
            want, rel=STEPPER_REL_TOLERANCE, abs=STEPPER_ABS_TOLERANCE_MM
        ), (
            f"{name}: stepper E{i} moved {got:.4f} mm, the analysis says {want:.4f} mm "
            f"less the pending retraction (moved {moved}, expected {expected}, "
            f"analysis {inlets})"
        )
    return moved


def wait_marlin_echo(bridge: PtyBridge, text: str, timeout: float = 60) -> None:
    ok = OctoPrintServer.wait_for(lambda: any(text in t for t in bridge.transcript), timeout)
    assert ok, f"Marlin never echoed {text!r}"


#: The user's next print from another slicer, reduced to its extrusion, ``G92 E0`` as
#: every slicer's start G-code has it.  A cold extrusion is allowed: the mix is the point.
ORDINARY_PRINT = "M83\nM302 P1\nT0\nG92 E0\nG1 E10 F300\nM400\nM302 P0\n"
#: What a painting's end, or its cancel, sends on this printer (3 inlets, T0 redefined).
RESTORE_T0 = ["M163 S0 P1", "M163 S1 P0", "M163 S2 P0", "M164 S0", "T0"]


def ordinary_print_moves(server: OctoPrintServer, bridge: PtyBridge, tmp_path: Path) -> list[float]:
    """Print :data:`ORDINARY_PRINT` through OctoPrint; the mm each mixing stepper moved."""
    local = tmp_path / "ordinary.gcode"
    local.write_text(ORDINARY_PRINT, encoding="utf-8")
    name = f"fw/ordinary-{uuid.uuid4().hex[:6]}.gcode"
    server.upload(local, name=name)
    settle(server, bridge)
    before = bridge.steps()
    r = server.api("POST", f"/api/files/local/{name}", json={"command": "select", "print": True})
    assert r.status_code == 204, r.text
    wait_printed(server, name)
    settle(server, bridge)
    after = bridge.steps()
    return [(a - b) / E_STEPS_PER_MM for a, b in zip(after.e, before.e)]


def last_mix_sent(commands: list[str]) -> list[float]:
    """The P values of the last ``M163`` group before the last ``M164``."""
    commits = [i for i, c in enumerate(commands) if c.startswith("M164")]
    assert commits, "no M164 sent"
    group = commands[commits[-1] - 3 : commits[-1]]
    return [float(c.split(" P")[1]) for c in group]


def test_a_default_job_on_the_default_profile_delivers_every_mix(
    rig: tuple[OctoPrintServer, PtyBridge], tmp_path: Path
) -> None:
    """Slice with the defaults (made small) and print on the default printer profile."""
    server, bridge = rig
    keep_hot(server)
    server.upload(photograph(tmp_path / "astronaut.png"), name="fw/astronaut.png")
    before = bridge.steps()
    start = mark(server, bridge)
    r = server.slice("fw/astronaut.png", gcode="astronaut.gcode", print=True, **SMALL_PROFILE)
    assert r.status_code == 202, r.text
    assert slicing_outcome(server, "fw/astronaut.gcode")["status"] == "done"
    wait_printed(server, "fw/astronaut.gcode")
    keep_hot(server)
    gcode = server.download("fw/astronaut.gcode").decode()
    assert ";dialect: marlin-inplace" in gcode
    analysis = analysis_of(server, "fw/astronaut.gcode")
    end = settle(server, bridge)

    wanted = [c for c in _commands(gcode) if MIX_LINE.match(c)]
    assert len([c for c in wanted if c.startswith("M164")]) >= 3
    log = serial_log_between(server, start, end)
    assert not _SUPPRESSED.search(log), _SUPPRESSED.search(log)
    assert not _SUPPRESSED.search(server.log_tail(400))
    assert [c for c in sent_commands(log) if MIX_LINE.match(c)] == wanted
    assert [c for c in received_commands(bridge) if MIX_LINE.match(c)][-len(wanted) :] == wanted
    assert not bridge.complaints, bridge.complaints
    assert_steppers_match_analysis(bridge, before, analysis, gcode, "marlin-inplace job")
    # The job's end put T0 back: the next ordinary print moves filament 1 only, by 10 mm.
    assert wanted[-len(RESTORE_T0) :] == RESTORE_T0
    assert last_mix_sent(wanted[: -len(RESTORE_T0)]) != [1.0, 0.0, 0.0], "T0 was never changed"
    assert_inlet_1_only(ordinary_print_moves(server, bridge, tmp_path))


def test_a_cancelled_painting_leaves_t0_as_marlin_boots_it(
    rig: tuple[OctoPrintServer, PtyBridge], tmp_path: Path
) -> None:
    """Cancel mid-painting: the plugin's afterPrintCancelled hook sends the restore."""
    server, bridge = rig
    keep_hot(server)
    server.upload(photograph(tmp_path / "astronaut.png"), name="fw/cancelled.png")
    start = mark(server, bridge)
    r = server.slice("fw/cancelled.png", gcode="cancelled.gcode", print=True, **SMALL_PROFILE)
    assert r.status_code == 202, r.text
    assert slicing_outcome(server, "fw/cancelled.gcode")["status"] == "done"
    gcode = server.download("fw/cancelled.gcode").decode()
    in_file = _commands(gcode).count("M164 S0")

    def painting() -> list[str] | None:
        sent = sent_commands(serial_log_between(server, start))
        redefined = [c for c in sent if c == "M164 S0"]
        return sent if len(redefined) >= 3 and last_mix_sent(sent) != [1.0, 0.0, 0.0] else None

    assert server.wait_for(painting, timeout=240, interval=0.5), server.job_state()
    r = server.api("POST", "/api/job", json={"command": "cancel"})
    assert r.status_code == 204, r.text
    done = server.wait_for(lambda: server.printer_state() == "Operational", timeout=120)
    assert done, server.job_state()
    keep_hot(server)
    end = settle(server, bridge)

    sent = sent_commands(serial_log_between(server, start, end))
    assert sent.count("M164 S0") < in_file, "the painting ran to its end: nothing cancelled"
    assert [c for c in sent if MIX_LINE.match(c)][-len(RESTORE_T0) :] == RESTORE_T0
    assert "restoring the mixing tools" in server.log_tail(200)
    assert not bridge.complaints, bridge.complaints
    assert_inlet_1_only(ordinary_print_moves(server, bridge, tmp_path))


def test_a_virtual_tool_job_on_a_one_extruder_profile_is_paused_then_fixed(
    rig: tuple[OctoPrintServer, PtyBridge], tmp_path: Path
) -> None:
    """marlin-vtools on the default profile: warned, paused before a T is lost, fixed."""
    server, bridge = rig
    keep_hot(server)
    r = server.api(
        "POST",
        "/api/settings",
        json={"plugins": {"impression": {"machine": {"dialect": "marlin-vtools"}}}},
    )
    assert r.status_code == 200, r.text
    try:
        # Before slicing: the settings check already says what would be lost.
        r = server.api("GET", "/api/plugin/impression", params={"delivery": ""})
        body = r.json()
        assert r.status_code == 200 and not body["ok"], body
        assert body["dropped_tools"][0] == 1 and body["printer_profile"]["extruders"] == 1
        assert [f["id"] for f in body["fixes"]] == ["printer_profile", "dialect"]

        server.upload(photograph(tmp_path / "astro.png"), name="fw/vtools.png")
        r = server.slice("fw/vtools.png", gcode="vtools.gcode", **SMALL_PROFILE)
        assert r.status_code == 202, r.text
        assert slicing_outcome(server, "fw/vtools.gcode")["status"] == "done"
        gcode = server.download("fw/vtools.gcode").decode()
        tools = sorted({int(c[1:]) for c in _commands(gcode) if re.fullmatch(r"T\d+", c)})
        assert len(tools) >= 3, tools

        r = server.api(
            "GET", "/api/plugin/impression", params={"delivery": "", "file": "fw/vtools.gcode"}
        )
        check = r.json()
        assert r.status_code == 200 and check["source"] == "file", check
        assert check["tools"] == tools and check["dropped_tools"] == tools[1:]
        assert check["dialect"] == "marlin-vtools" and "T1" in check["message"]

        before = bridge.steps()
        start = mark(server, bridge)
        r = server.api(
            "POST", "/api/files/local/fw/vtools.gcode", json={"command": "select", "print": True}
        )
        assert r.status_code == 204, r.text
        paused = server.wait_for(lambda: server.job_state()["state"] == "Paused", timeout=60)
        assert paused, server.job_state()
        assert "T1" not in sent_commands(serial_log_between(server, start))

        r = server.api(
            "POST",
            "/api/plugin/impression",
            json={
                "command": "fix_delivery",
                "fix": "printer_profile",
                "file": "fw/vtools.gcode",
                "resume": True,
            },
        )
        fixed = r.json()
        assert r.status_code == 200 and fixed["resumed"], fixed
        assert fixed["delivery"]["ok"] and fixed["printer_profile"]["shared_nozzle"]
        assert fixed["printer_profile"]["extruders"] >= max(tools) + 1

        wait_printed(server, "fw/vtools.gcode")
        keep_hot(server)
        analysis = analysis_of(server, "fw/vtools.gcode")
        end = settle(server, bridge)
        log = serial_log_between(server, start, end)
        assert not _SUPPRESSED.search(log), _SUPPRESSED.search(log)
        wanted = [c for c in _commands(gcode) if MIX_LINE.match(c)]
        assert [c for c in sent_commands(log) if MIX_LINE.match(c)] == wanted
        assert not bridge.complaints, bridge.complaints
        assert_steppers_match_analysis(bridge, before, analysis, gcode, "marlin-vtools job")
    finally:
        server.api(
            "POST",
            "/api/settings",
            json={"plugins": {"impression": {"machine": {"dialect": "marlin-inplace"}}}},
        )


def _commands(gcode: str) -> list[str]:
    out = []
    for raw in gcode.splitlines():
        code = raw.split(";", 1)[0].strip()
        if code:
            out.append(code)
    return out
