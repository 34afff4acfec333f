"""The bad-input corpus through OctoPrint: REST upload + slicing and the preview API.

Valid files slice and preview; the others fail with a readable reason (SlicingFailed,
a failed preview job or a 4xx), never a traceback, never a G-code file, and the server
keeps answering.
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path
from urllib.parse import quote

import pytest
import requests

from harness import OctoPrintServer
from harness.corpus import ALL_CASES, assert_no_user_text, corpus, expectation
from harness.gcode import read_gcode
from harness.server_helpers import SMALL_PREVIEW, preview_outcome, slicing_outcome

SMALL = SMALL_PREVIEW


def assert_serving(server: OctoPrintServer) -> None:
    r = server.api("GET", "/api/version")
    assert r.status_code == 200, r.text


def _gcode_files(server: OctoPrintServer, folder: str) -> list[str]:
    r = server.api("GET", "/api/files/local/" + folder, params={"recursive": "true"})
    if r.status_code == 404:
        return []
    return [c["path"] for c in r.json().get("children", []) if c["path"].endswith(".gcode")]


@pytest.mark.parametrize("name", ALL_CASES)
def test_corpus_through_rest_slicing_and_preview(
    octoprint_server: OctoPrintServer, bad_corpus: dict[str, Path], name: str
) -> None:
    server = octoprint_server
    want = expectation(name)
    stem = Path(name).stem
    folder = f"corpus/{stem}"
    upload = server.api(
        "POST",
        "/api/files/local",
        files={"file": (name, bad_corpus[name].read_bytes(), "application/octet-stream")},
        data={"path": folder},
    )
    assert "Traceback" not in upload.text
    if upload.status_code != 201:
        # OctoPrint itself refused the upload (an empty file): a readable 4xx, nothing stored.
        assert want != "ok" and 400 <= upload.status_code < 500, upload.text
        assert_serving(server)
        return
    path = f"{folder}/{name}"

    # --- slicing
    r = server.slice(path, gcode=f"{stem}.gcode", **{"profile." + k: v for k, v in SMALL.items()})
    assert r.status_code == 202, r.text
    outcome = slicing_outcome(server, f"{folder}/{stem}.gcode")
    if want == "ok":
        assert outcome["status"] == "done", outcome
        job = read_gcode(server.download(f"{folder}/{stem}.gcode").decode())
        assert job.extrusions
    else:
        assert outcome["status"] == "failed", outcome
        reason = outcome["reason"]
        assert "Traceback" not in reason and "internal error" not in reason, reason
        for word in want:
            assert word in reason.lower(), reason
        assert _gcode_files(server, folder) == []
    assert_serving(server)

    # --- preview
    status, body = preview_outcome(server, path)
    if want == "ok":
        assert status == 200 and body["status"] == "done", body
        assert body["result"]["stats"]["points_extruded"] > 0
    else:
        assert status in (200, 400, 404, 413, 422), (status, body)
        text = body.get("error") or ""
        if status == 200:
            assert body["status"] == "failed", body
        assert text and "Traceback" not in text and "internal error" not in text, body
        for word in want:
            assert word in text.lower(), text
    assert_serving(server)


def upload_named(server: OctoPrintServer, name: str, data: bytes, folder: str) -> requests.Response:
    """Upload with the file name as an RFC 5987 ``filename*`` (how browsers send any name)."""
    boundary = "----impression" + os.urandom(8).hex()
    encoded = quote(name, safe="")
    body = b"".join(
        [
            f'--{boundary}\r\nContent-Disposition: form-data; name="path"\r\n\r\n'
            f"{folder}\r\n".encode(),
            f'--{boundary}\r\nContent-Disposition: form-data; name="file"; '
            f"filename*=UTF-8''{encoded}\r\nContent-Type: image/png\r\n\r\n".encode(),
            data,
            f"\r\n--{boundary}--\r\n".encode(),
        ]
    )
    # A connection of its own: after refusing a part header OctoPrint answers the request
    # twice, which would hand the second answer to the next request on a shared connection.
    return requests.post(
        server.base_url + "/api/files/local",
        data=body,
        headers={
            "Content-Type": f"multipart/form-data; boundary={boundary}",
            "X-Api-Key": server.admin_key,
            "Connection": "close",
        },
        timeout=30,
    )


@pytest.mark.parametrize("name", sorted(corpus.NAMED))
def test_unsafe_file_names_through_rest(
    octoprint_server: OctoPrintServer, bad_corpus: dict[str, Path], name: str
) -> None:
    """Upload under a hostile name, slice into a hostile G-code name: the names are stored
    sanitised and the G-code holds them only as a one-line comment.

    OctoPrint refuses an upload name with a line feed (400, nothing stored); the G-code
    name is then still the hostile one.
    """
    server = octoprint_server
    data = bad_corpus[corpus.NAMED[name]].read_bytes()
    folder = "names"
    upload = upload_named(server, name, data, folder)
    if upload.status_code == 201:
        stored = upload.json()["files"]["local"]["path"]
        assert stored.startswith("names/") and ".." not in stored, stored
    else:
        assert upload.status_code == 400 and "\n" in name, upload.text
        assert_serving(server)
        listed = server.api("GET", "/api/files/local/names").json().get("children", [])
        assert not any("line" in c["name"] for c in listed), listed
        stored = server.upload(bad_corpus["photo.png"], name="names/plain.png")["files"]
        stored = stored["local"]["path"]
    assert not re.search(r"[\x00-\x1f\x7f]", Path(stored).name) or "\n" in name
    gcode = Path(name).stem + ".gcode"
    r = server.slice(stored, gcode=gcode, **{"profile.placement.width_mm": 20})
    assert r.status_code == 202, r.text
    target = r.json()["path"]
    assert ".." not in target and "\n" not in target, target
    outcome = slicing_outcome(server, target)
    assert outcome["status"] == "done", outcome
    assert_no_user_text(server.download(target).decode("utf-8"), stored)
    status, body = preview_outcome(server, stored, {"placement.width_mm": 20})
    assert status == 200 and body["status"] == "done", body
    assert_serving(server)


def test_the_server_still_answers_quickly_after_the_corpus(
    octoprint_server: OctoPrintServer,
) -> None:
    started = time.monotonic()
    assert_serving(octoprint_server)
    assert time.monotonic() - started < 5
