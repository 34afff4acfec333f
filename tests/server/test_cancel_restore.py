"""A cancelled painting gets its mixing tools back through OctoPrint's cancel script.

On OctoPrint's virtual printer, through its serial layer: cancelling an Impression job sends
the job's restore lines after the ``afterPrintCancelled`` script (the plugin's
``octoprint.comm.protocol.scripts`` hook); cancelling another slicer's file sends none.
What the firmware then does is checked on real Marlin in ``tests/firmware``.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest

from harness import OctoPrintServer
from harness.server_helpers import slicing_outcome

#: A line OctoPrint wrote to the port (1.11 logs ``Send:``, 2.0 ``>>>``).
_SEND = re.compile(r"^.*?(?:Send:|>>>)\s+(?:N\d+\s+)?([^*\r\n]+?)(?:\*\d+)?\s*$", re.MULTILINE)
#: What the end of a default (marlin-inplace, 3 inlets) job, or its cancel, sends.
RESTORE_T0 = ["M163 S0 P1", "M163 S1 P0", "M163 S2 P0", "M164 S0", "T0"]
MIX = re.compile(r"^(T\d+|M16[345]\b.*)$")
SMALL = {"profile.placement.width_mm": 20}


def _log(server: OctoPrintServer) -> str:
    path = server.basedir / "logs" / "serial.log"
    text = path.read_text(encoding="utf-8", errors="replace") if path.exists() else ""
    return text[: text.rfind("\n") + 1]  # not a line OctoPrint is still writing


def _sent(text: str) -> list[str]:
    return [m.group(1).strip() for m in _SEND.finditer(text)]


@pytest.fixture
def serial_logged(octoprint_server: OctoPrintServer) -> Iterator[OctoPrintServer]:
    server = octoprint_server
    server.connect_printer()
    assert server.api("POST", "/api/settings", json={"serial": {"log": True}}).status_code == 200
    try:
        yield server
    finally:
        server.cancel_job()
        server.api("POST", "/api/settings", json={"serial": {"log": False}})


def _cancel_when(server: OctoPrintServer, start: int, ready) -> tuple[list[str], list[str]]:
    """Cancel once ``ready(sent)`` holds; (what was sent before, what was sent after)."""
    before = server.wait_for(lambda: ready(s := _sent(_log(server)[start:])) and s, timeout=120)
    assert before, server.job_state()
    cut = len(_log(server))
    r = server.api("POST", "/api/job", json={"command": "cancel"})
    assert r.status_code == 204, r.text
    done = server.wait_for(lambda: server.printer_state() == "Operational", timeout=60)
    assert done, server.job_state()
    # Commands go out in order: once a command queued now is sent, so is the cancel script.
    r = server.api("POST", "/api/printer/command", json={"commands": ["M117 after cancel"]})
    assert r.status_code == 204, r.text
    sent = server.wait_for(
        lambda: "M117 after cancel" in (s := _sent(_log(server)[cut:])) and s, timeout=30
    )
    assert sent, _log(server)[cut:]
    return before, sent[: sent.index("M117 after cancel")]


def test_a_cancelled_impression_job_gets_its_mixing_tools_back(
    serial_logged: OctoPrintServer, photo_png: Path
) -> None:
    server = serial_logged
    server.upload(photo_png, name="cancel/astronaut.png")
    start = len(_log(server))
    r = server.slice("cancel/astronaut.png", gcode="astronaut.gcode", print=True, **SMALL)
    assert r.status_code == 202, r.text
    assert slicing_outcome(server, "cancel/astronaut.gcode")["status"] == "done"
    in_file = server.download("cancel/astronaut.gcode").decode().count("\nM164 S0")

    before, after = _cancel_when(server, start, lambda s: s.count("M164 S0") >= 3)
    assert before.count("M164 S0") < in_file - 1, "the painting was not cancelled mid-way"
    assert [c for c in after if MIX.match(c)] == RESTORE_T0
    assert "restoring the mixing tools" in server.log_tail(200)


def test_a_cancelled_foreign_file_gets_nothing_added(
    serial_logged: OctoPrintServer, tmp_path: Path
) -> None:
    server = serial_logged
    other = tmp_path / "other.gcode"
    # another slicer's file, slow enough on the virtual printer to be cancelled mid-way
    other.write_text("G28\nM83\n" + "G4 P400\nG1 X10 Y10 E0.5 F600\n" * 40, encoding="utf-8")
    server.upload(other, name="cancel/other.gcode")
    start = len(_log(server))
    r = server.api(
        "POST", "/api/files/local/cancel/other.gcode", json={"command": "select", "print": True}
    )
    assert r.status_code == 204, r.text
    before, after = _cancel_when(server, start, lambda s: s.count("G4 P400") >= 2)
    assert before.count("G4 P400") < 40
    assert not [c for c in after if MIX.match(c)], after
