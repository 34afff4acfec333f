""" "Which filaments should I load?" over the plugin API of a real OctoPrint.

The spool list is stored through OctoPrint's settings API, the suggestion runs
as a worker job (never in OctoPrint's process), and loading a set is the
settings write the Impression tab makes.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from harness import OctoPrintServer

API = "/api/plugin/impression"
SPOOLS = [
    {"name": "Cyan", "color": "#00a0e0"},
    {"name": "Magenta", "color": "#e0007a"},
    {"name": "Yellow", "color": "#ffe000"},
    {"name": "Black", "color": "#202020"},
    {"name": "White", "color": "#f4f4f4", "measured_color": None},
    {"name": "Green", "color": "#20a040"},
    {"name": "Orange", "color": "#f07818"},
    {"name": "Navy", "color": "#1a2350"},
]
PLANTED = ("Green", "Orange", "Navy")


def _settings(server: OctoPrintServer) -> dict[str, Any]:
    r = server.api("GET", "/api/settings")
    assert r.status_code == 200, r.text
    return r.json()["plugins"]["impression"]


@pytest.fixture(scope="module", autouse=True)
def restore_settings(octoprint_server: OctoPrintServer) -> Any:
    before = _settings(octoprint_server)
    yield
    keep = {"palette": before["palette"], "spools": before.get("spools", [])}
    r = octoprint_server.api("POST", "/api/settings", json={"plugins": {"impression": keep}})
    assert r.status_code == 200, r.text


def _planted_png(path: Path) -> Path:
    hexes = {s["name"]: s["color"] for s in SPOOLS}
    img = np.zeros((40, 120, 3), np.uint8)
    for i, name in enumerate(PLANTED):
        h = hexes[name]
        img[:, i * 40 : (i + 1) * 40] = [int(h[j : j + 2], 16) for j in (1, 3, 5)]
    Image.fromarray(img).save(path)
    return path


def _wait(server: OctoPrintServer, job: str) -> dict[str, Any]:
    def ended() -> dict[str, Any] | None:
        r = server.api("GET", API, key=server.user_key, params={"suggestion": job})
        assert r.status_code == 200, r.text
        return r.json() if r.json()["status"] != "running" else None

    body = server.wait_for(ended, timeout=180, interval=0.5)
    assert body, "suggestion did not end\n" + server.log_tail(30)
    return body


def test_spools_are_stored_ranked_and_a_set_loads_into_the_palette(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    server = octoprint_server
    server.upload(_planted_png(tmp_path / "three.png"), name="suggest/three.png")
    # Fewer spools than inlets: the starter list is ranked, and the result says so.
    r = server.api("POST", "/api/settings", json={"plugins": {"impression": {"spools": []}}})
    assert r.status_code == 200, r.text
    body = {"command": "suggest", "path": "suggest/three.png", "inlets": 3}
    r = server.api("POST", API, key=server.user_key, json={**body, "top": 1})
    assert r.status_code == 202, r.text
    starter = _wait(server, r.json()["job"])
    assert starter["status"] == "done", starter
    assert starter["result"]["stats"]["starter"] is True
    assert all(n.endswith("(starter)") for n in starter["result"]["sets"][0]["spools"])
    # A bad spool colour is refused by the settings guard and nothing is stored.
    bad = [{"name": "Bad", "color": "red-ish"}]
    r = server.api("POST", "/api/settings", json={"plugins": {"impression": {"spools": bad}}})
    assert r.status_code == 400 and "spools[0].color" in r.text
    assert _settings(server).get("spools") == []

    r = server.api("POST", "/api/settings", json={"plugins": {"impression": {"spools": SPOOLS}}})
    assert r.status_code == 200, r.text
    assert [s["name"] for s in _settings(server)["spools"]] == [s["name"] for s in SPOOLS]

    r = server.api("POST", API, key=server.user_key, json={**body, "top": 3})
    assert r.status_code == 202, r.text
    done = _wait(server, r.json()["job"])
    assert done["status"] == "done", done
    sets = done["result"]["sets"]
    assert len(sets) == 3 and set(sets[0]["spools"]) == set(PLANTED)
    assert sets[0]["mean_delta_e00"] < 1.5 < sets[1]["mean_delta_e00"]
    assert sets[0]["thumbnail_png"].startswith("data:image/png;base64,")
    assert done["result"]["stats"]["sets_total"] == 56
    assert done["result"]["stats"]["starter"] is False

    # The user may suggest but not store settings; the admin loads the set.
    palette = sets[0]["palette"]
    r = server.api(
        "POST",
        "/api/settings",
        key=server.user_key,
        json={"plugins": {"impression": {"palette": palette}}},
    )
    assert r.status_code == 403
    r = server.api("POST", "/api/settings", json={"plugins": {"impression": {"palette": palette}}})
    assert r.status_code == 200, r.text
    stored = _settings(server)["palette"]
    assert [i["name"] for i in stored["inlets"]] == sets[0]["spools"]
    assert len(stored["mixes"]) == 6

    # Unknown jobs and bad inlet counts are refused.
    r = server.api("GET", API, key=server.user_key, params={"suggestion": "nope"})
    assert r.status_code == 404
    r = server.api("POST", API, key=server.user_key, json={**body, "inlets": 7})
    assert r.status_code == 400


def test_a_suggestion_after_a_preview_starts_from_the_picture_it_prepared(
    octoprint_server: OctoPrintServer, tmp_path: Path
) -> None:
    server = octoprint_server
    r = server.api("POST", "/api/settings", json={"plugins": {"impression": {"spools": SPOOLS}}})
    assert r.status_code == 200, r.text
    server.upload(_planted_png(tmp_path / "again.png"), name="suggest/again.png")
    preview = {"command": "preview", "path": "suggest/again.png", "overrides": {}}
    r = server.api("POST", API, key=server.user_key, json=preview)
    assert r.status_code == 202, r.text
    assert server.wait_for(
        lambda: (
            server.api("GET", API, key=server.user_key, params={"job": r.json()["job"]}).json()[
                "status"
            ]
            == "done"
        ),
        timeout=120,
    )

    def suggest() -> dict[str, Any]:
        body = {"command": "suggest", "path": "suggest/again.png", "inlets": 3, "top": 3}
        started = server.api("POST", API, key=server.user_key, json=body)
        assert started.status_code == 202, started.text
        done = _wait(server, started.json()["job"])
        assert done["status"] == "done", done
        return done["result"]

    after_preview = suggest()
    assert "superpixels" not in after_preview["stats"]["times_s"]  # no second SLIC pass
    upload = server.basedir / "uploads" / "suggest" / "again.png"
    os.utime(upload, ns=(time.time_ns(), time.time_ns()))
    afresh = suggest()
    assert "superpixels" in afresh["stats"]["times_s"]
    assert after_preview["sets"] == afresh["sets"]
    assert set(afresh["sets"][0]["spools"]) == set(PLANTED)
