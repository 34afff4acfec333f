"""Helpers for the server tests: real photographs, slicing outcomes, worker processes."""

from __future__ import annotations

import glob
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import psutil
from PIL import Image

from harness import OctoPrintServer


def photograph(path: Path, size: tuple[int, int] = (96, 96), name: str = "astronaut") -> Path:
    """A real photograph from scikit-image, resized, saved at ``path``."""
    from skimage import data

    img = getattr(data, name)()
    if img.ndim == 2:
        img = np.stack([img] * 3, axis=-1)
    Image.fromarray(img).resize(size, Image.LANCZOS).save(path)
    return path


def slicing_outcome(
    server: OctoPrintServer, gcode: str, timeout: float = 120.0, key: Any = None
) -> dict[str, Any]:
    """Wait until the slicing job writing ``gcode`` ended; its last event record.

    Reads ``GET /api/plugin/impression?slicing=<gcode>``, which records OctoPrint's
    SlicingStarted/Done/Failed/Cancelled events per destination.
    """

    def ended() -> dict[str, Any] | None:
        kwargs = {} if key is None else {"key": key}
        r = server.api("GET", "/api/plugin/impression", params={"slicing": gcode}, **kwargs)
        if r.status_code == 200 and r.json()["status"] != "started":
            return r.json()
        return None

    outcome = server.wait_for(ended, timeout=timeout, interval=0.3)
    assert outcome, f"slicing of {gcode} did not end within {timeout} s\n" + server.log_tail(40)
    return outcome


def slicing_state(server: OctoPrintServer, gcode: str) -> dict[str, Any] | None:
    r = server.api("GET", "/api/plugin/impression", params={"slicing": gcode})
    return r.json() if r.status_code == 200 else None


def server_pid(server: OctoPrintServer) -> int:
    """The pid of ``octoprint serve`` (the process listening on the server's port)."""
    process = getattr(server, "_process", None)
    if process is not None:
        return process.pid
    for conn in psutil.net_connections("tcp"):
        if conn.laddr and conn.laddr.port == server.port and conn.status == "LISTEN":
            return conn.pid
    raise AssertionError("cannot find the server process")


def worker_processes(server: OctoPrintServer) -> list[psutil.Process]:
    """Impression worker processes below the server."""
    out = []
    for child in psutil.Process(server_pid(server)).children(recursive=True):
        try:
            if "octoprint_impression.worker" in " ".join(child.cmdline()):
                out.append(child)
        except psutil.NoSuchProcess:
            continue
    return out


def job_dirs(server: OctoPrintServer) -> set[str]:
    """The server's worker work directories (named after its pid) that exist right now."""
    pattern = f"impression-job-{server_pid(server)}-*"
    return set(glob.glob(os.path.join(tempfile.gettempdir(), pattern)))


#: Overrides for a quick preview (a 24 mm painting).
SMALL_PREVIEW = {"placement.width_mm": 24}


def preview_outcome(
    server: OctoPrintServer, path: str, overrides: dict[str, Any] | None = None, timeout=120.0
) -> tuple[int, dict[str, Any]]:
    """``(HTTP status, body)`` of a preview request; a started job is polled to its end."""
    r = server.api(
        "POST",
        "/api/plugin/impression",
        key=server.user_key,
        json={"command": "preview", "path": path, "overrides": overrides or SMALL_PREVIEW},
    )
    assert "Traceback" not in r.text
    if r.status_code != 202:
        return r.status_code, r.json()
    job = r.json()["job"]

    def ended() -> dict[str, Any] | None:
        body = server.api(
            "GET", "/api/plugin/impression", key=server.user_key, params={"job": job}
        ).json()
        return body if body["status"] != "running" else None

    body = server.wait_for(ended, timeout=timeout, interval=0.2)
    assert body, f"preview of {path} did not end in {timeout} s"
    return 200, body
