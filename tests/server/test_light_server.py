"""OctoPrint's own process stays light: the numeric stack only ever loads in the worker.

A server of its own runs with ``PYTHONPROFILEIMPORTTIME=1``, so the Python interpreter itself
writes one line per module it imports to the server's stderr (its console log): a complete
record of what OctoPrint's process imported, kept by Python, not by the plugin.  The worker
children write theirs into their own stderr pipe, which the plugin reads, so they do not mix
in.  After every plugin endpoint has been called, neither that record nor the shared objects
mapped into the process (``/proc/<pid>/maps``) may name numpy, scikit-image, OpenCV,
colour-science or SciPy.
"""

from __future__ import annotations

import io
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import psutil
import pytest
import requests
from PIL import Image

from harness import OctoPrintServer
from harness.server import prepare_basedir
from harness.server_helpers import photograph, slicing_outcome, worker_processes

API = "/api/plugin/impression"
HEAVY = ("numpy", "skimage", "cv2", "colour", "scipy")


@pytest.fixture(scope="module")
def traced_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[OctoPrintServer]:
    server = OctoPrintServer(tmp_path_factory.mktemp("light-basedir"))
    # As `make serve` does: an application key made before OctoPrint starts.
    server.app_key = prepare_basedir.ensure_app_key(server.basedir, "admin")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PYTHONPROFILEIMPORTTIME", "1")
        server.start()
    try:
        yield server
    finally:
        server.stop()


def _imported_modules(server: OctoPrintServer) -> set[str]:
    """Top-level names of every module the server's interpreter imported so far."""
    text = server.console_log_path.read_text(encoding="utf-8", errors="replace")
    names = re.findall(r"^import time:\s+\d+ \|\s+\d+ \|\s*(\S+)", text, re.MULTILINE)
    assert len(names) > 500, "PYTHONPROFILEIMPORTTIME wrote no import record"
    return {n.split(".")[0] for n in names}


def _mapped_heavy_libraries(pid: int) -> set[str]:
    maps = Path(f"/proc/{pid}/maps").read_text()
    return {m for m in HEAVY if re.search(rf"/site-packages/{m}(/|\.)", maps)}


def _command(server: OctoPrintServer, **body: Any) -> Any:
    return server.api("POST", API, json=body)


def _card_photo() -> bytes:
    img = Image.new("RGB", (300, 200), (240, 240, 240))
    buf = io.BytesIO()
    img.save(buf, format="JPEG")
    return buf.getvalue()


def _logged_in_page(server: OctoPrintServer) -> requests.Response:
    with requests.Session() as browser:
        browser.get(server.base_url + "/login/", timeout=30)
        token = next(c.value for c in browser.cookies if c.name.startswith("csrf_token"))
        r = browser.post(
            server.base_url + "/api/login",
            json={"user": "admin", "pass": server.passwords["admin"], "remember": False},
            headers={"X-CSRF-Token": token},
            timeout=30,
        )
        assert r.status_code == 200, r.text
        return browser.get(server.base_url + "/", timeout=60)


def test_the_default_profile_is_there_when_the_api_first_answers(
    traced_server: OctoPrintServer,
) -> None:
    # The first request after start-up (start() returned on the first /api/version 200).
    r = traced_server.api("GET", "/api/slicing")
    assert r.status_code == 200, r.text
    profiles = r.json()["impression"]["profiles"]
    assert "default" in profiles and profiles["default"]["default"] is True


def test_the_application_key_make_serve_prints_works(traced_server: OctoPrintServer) -> None:
    server = traced_server
    assert prepare_basedir.ensure_app_key(server.basedir, "admin") == server.app_key  # kept
    me = server.api("GET", "/api/currentuser", key=server.app_key)
    assert me.status_code == 200 and me.json()["name"] == "admin"
    # Listed in Settings > Application Keys like a key made there.
    keys = server.api("GET", "/api/plugin/appkeys", key=server.app_key).json()["keys"]
    assert [k["app_id"] for k in keys] == [prepare_basedir.DEV_APP_ID]


def test_no_endpoint_loads_the_numeric_stack_into_octoprint(
    traced_server: OctoPrintServer, tmp_path: Path
) -> None:
    server = traced_server
    pid = server.pid
    assert pid is not None
    photo = photograph(tmp_path / "light.png")
    server.upload(photo, name="light/light.png")

    # The plugin's SimpleApi: GET forms and every command.
    assert server.api("GET", API).status_code == 200
    info = server.api("GET", API).json()
    assert server.api("GET", API, params={"slicing": "light/none.gcode"}).status_code == 404
    server.api("GET", API, params={"delivery": "1"})  # whatever it answers, it ran
    colors = _command(server, command="colors", palette=info["defaults"]["palette"])
    assert colors.status_code == 200, colors.text
    assert colors.json()["mixes"][0]["rgb"].startswith("#")

    small = {"placement.width_mm": 20}
    preview = _command(server, command="preview", path="light/light.png", overrides=small)
    assert preview.status_code in (200, 202), preview.text
    job = preview.json()["job"]
    done = server.wait_for(
        lambda: server.api("GET", API, params={"job": job}).json()["status"] != "running",
        timeout=300,
    )
    assert done
    assert server.api("GET", API, params={"job": job}).json()["status"] == "done"
    assert _command(server, command="cancel_preview", job=job).status_code == 200
    assert _command(server, command="cancel_slice", gcode="light/none.gcode").status_code == 404

    # Slicing through OctoPrint's own files API.
    r = server.slice("light/light.png", gcode="light.gcode", **{"profile.placement.width_mm": 20})
    assert r.status_code == 202, r.text
    assert slicing_outcome(server, "light/light.gcode", timeout=300)["status"] == "done"

    # Calibration: make, state, apply, measure (refit), photo.
    made = _command(server, command="calibration_job", kind="swatches")
    assert made.status_code == 200, made.text
    assert _command(server, command="calibration_state").status_code == 200
    applied = _command(server, command="calibration_apply", settings={"retraction.points": 12})
    assert applied.status_code == 200, applied.text
    name = info["defaults"]["palette"]["mixes"][0]["name"]
    measured = _command(server, command="calibration_measure", colors={name: "#20a0d0"}, refit=True)
    assert measured.status_code == 200, measured.text
    r = server.api(
        "POST",
        "/plugin/impression/calibration/photo",
        files={"photo": ("card.jpg", _card_photo(), "image/jpeg")},
        data={"corners": "20,20;280,20;280,180;20,180"},
    )
    assert r.status_code in (200, 400), r.text  # a blank card reads as nothing; it was read

    # Settings: read, and a save through the plugin's validation.
    assert server.api("GET", "/api/settings").status_code == 200
    r = server.api("POST", "/api/settings", json={"plugins": {"impression": {"image": {"k": 5}}}})
    assert r.status_code == 200, r.text
    # The web UI's page, rendered with the plugin's templates (a browser's login).
    assert _logged_in_page(server).status_code == 200

    imported = _imported_modules(server)
    assert "octoprint_impression" in imported  # the record covers the plugin's imports
    assert not imported & set(HEAVY), sorted(imported & set(HEAVY))
    assert not _mapped_heavy_libraries(pid)


def test_the_warm_worker_is_released_after_its_quiet_period(
    traced_server: OctoPrintServer,
) -> None:
    server = traced_server
    r = server.api(
        "POST",
        "/api/settings",
        json={"plugins": {"impression": {"worker": {"release_after_s": 2}}}},
    )
    assert r.status_code == 200, r.text
    stored = server.api("GET", "/api/settings").json()["plugins"]["impression"]["worker"]
    assert stored == {"release_after_s": 2}
    palette = server.api("GET", API).json()["defaults"]["palette"]
    # A warm worker from the tests before counts down again with the new period.
    for proc in worker_processes(server):
        proc.wait(timeout=30)
    assert _command(server, command="colors", palette=palette).status_code == 200
    (warm,) = worker_processes(server)  # kept alive after its job
    started = time.monotonic()
    warm.wait(timeout=30)  # psutil.TimeoutExpired if it stays
    assert time.monotonic() - started < 20
    assert not worker_processes(server)
    assert re.search(r"Releasing the idle worker \d+ after 2 s", server.log_path.read_text())
    # The next job starts a new one.
    assert _command(server, command="colors", palette=palette).status_code == 200


def test_an_invalid_release_period_is_refused(traced_server: OctoPrintServer) -> None:
    r = traced_server.api(
        "POST",
        "/api/settings",
        json={"plugins": {"impression": {"worker": {"release_after_s": -1}}}},
    )
    assert r.status_code == 400
    assert "worker.release_after_s" in r.text
    assert psutil.pid_exists(traced_server.pid or 0)
