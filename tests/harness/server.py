"""A real ``octoprint serve`` for the end-to-end tests, plus REST helpers.

One server runs for the whole pytest session (see ``tests/conftest.py``).  Its basedir is built
by ``scripts/prepare_basedir.py``, the same code ``make serve`` uses, so the tests see the
set-up a developer sees.
"""

from __future__ import annotations

import importlib.util
import os
import posixpath
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar
from urllib.parse import quote

import requests

REPO_ROOT = Path(__file__).resolve().parents[2]

T = TypeVar("T")


def _load_prepare_basedir():
    """``scripts/prepare_basedir.py`` as a module (``scripts`` is not a package)."""
    path = REPO_ROOT / "scripts" / "prepare_basedir.py"
    spec = importlib.util.spec_from_file_location("impression_prepare_basedir", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look the module up while building classes
    spec.loader.exec_module(module)
    return module


prepare_basedir = _load_prepare_basedir()


class ApiError(AssertionError):
    """A helper's request got an unexpected HTTP status (the body is in the message)."""

    def __init__(self, response: requests.Response, expected: str) -> None:
        self.response = response
        super().__init__(
            f"{response.request.method} {response.url} -> {response.status_code}, "
            f"expected {expected}: {response.text[:2000]}"
        )


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nobody listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def octoprint_executable() -> str:
    """The ``octoprint`` script of the venv running the tests (the plugin is installed there)."""
    for candidate in (
        Path(sys.executable).parent / "octoprint",
        REPO_ROOT / ".venv" / "bin" / "octoprint",
    ):
        if candidate.exists():
            return str(candidate)
    found = shutil.which("octoprint")
    if found:
        return found
    raise RuntimeError("octoprint is not installed; run `make test` (it sets up .venv)")


_RECORD_START = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d", re.MULTILINE)
_NOISE = re.compile(
    r"octoprint\.org|Name or service not known|Temporary failure in name resolution"
)


def _log_records(text: str) -> list[str]:
    """Split a log into records (a record is a timestamped line plus its traceback)."""
    starts = [m.start() for m in _RECORD_START.finditer(text)]
    if not starts or starts[0] != 0:
        starts.insert(0, 0)
    return [text[a:b].rstrip("\n") for a, b in zip(starts, starts[1:] + [len(text)])]


_ADMIN = object()  # sentinel: "use the admin's API key"
_IMAGE_FOLDER = object()  # sentinel: "slice into the image's folder"


class OctoPrintServer:
    """A running OctoPrint with the plugin, three users and the virtual printer enabled.

    Users (all with an API key):

    * ``admin`` (groups admins, users) -> :attr:`admin_key`
    * ``user`` (group users: may upload/slice/print, may not change settings) -> :attr:`user_key`
    * ``nobody`` (group readonly: may look, may not upload or slice) -> :attr:`nobody_key`

    Passwords are in :attr:`passwords` (user name -> password) for browser logins.
    """

    def __init__(
        self, basedir: Path, port: int | None = None, temp_dir: Path | None = None
    ) -> None:
        self.basedir = Path(basedir)
        #: The server's (and its workers') ``TMPDIR``, when a test watches what is left there.
        self.temp_dir = temp_dir
        self.port = port or free_port()
        self.host = "127.0.0.1"
        self.base_url = f"http://{self.host}:{self.port}"
        self.log_path = self.basedir / "logs" / "octoprint.log"
        self.console_log_path = self.basedir / "serve-console.log"
        self.admin_key = secrets.token_hex(16)
        self.user_key = secrets.token_hex(16)
        self.nobody_key = secrets.token_hex(16)
        self.passwords = {
            "admin": secrets.token_urlsafe(8),
            "user": secrets.token_urlsafe(8),
            "nobody": secrets.token_urlsafe(8),
        }
        self.keys = {"admin": self.admin_key, "user": self.user_key, "nobody": self.nobody_key}
        self._process: subprocess.Popen[bytes] | None = None
        self._console = None
        self._session = requests.Session()

    # ------------------------------------------------------------------ lifecycle

    def prepare(self) -> None:
        """Write the basedir (config.yaml, users.yaml)."""
        spec = prepare_basedir.UserSpec
        prepare_basedir.write_basedir(
            self.basedir,
            [
                spec("admin", self.passwords["admin"], ("admins", "users"), self.admin_key),
                spec("user", self.passwords["user"], ("users",), self.user_key),
                spec("nobody", self.passwords["nobody"], ("readonly",), self.nobody_key),
            ],
            autoconnect=False,
            extra_config={
                # Many browser logins in one run would trip the login rate limit.
                "devel": {"enableRateLimiter": False},
                # A test's printing should not wait for simulated firmware resets.
                "plugins": {"virtual_printer": {"simulateReset": False}},
            },
        )

    def start(self, timeout_s: float = 90.0) -> None:
        """Start ``octoprint serve`` and wait until ``/api/version`` answers."""
        self.prepare()
        cmd = [
            octoprint_executable(),
            "serve",
            "--basedir",
            str(self.basedir),
            "--host",
            self.host,
            "--port",
            str(self.port),
        ]
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            cmd.append("--iknowwhatimdoing")
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        if self.temp_dir is not None:
            self.temp_dir.mkdir(parents=True, exist_ok=True)
            env["TMPDIR"] = str(self.temp_dir)
        self._console = open(self.console_log_path, "wb")  # closed in stop()
        self._process = subprocess.Popen(
            cmd,
            stdout=self._console,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            cwd=str(self.basedir),
            start_new_session=True,  # Ctrl-C on pytest must not hit the server first
        )
        deadline = time.monotonic() + timeout_s
        while True:
            if self._process.poll() is not None:
                raise RuntimeError(
                    f"octoprint serve exited with {self._process.returncode} during start-up:\n"
                    + self.log_tail()
                )
            try:
                r = self._session.get(
                    self.base_url + "/api/version",
                    headers={"X-Api-Key": self.admin_key},
                    timeout=2,
                )
                if r.status_code == 200:
                    return
            except requests.RequestException:
                pass
            if time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(
                    f"OctoPrint did not answer on {self.base_url} within {timeout_s} s:\n"
                    + self.log_tail()
                )
            time.sleep(0.2)

    def stop(self, timeout_s: float = 20.0) -> None:
        """Terminate the server (SIGTERM, then SIGKILL after ``timeout_s``)."""
        process, self._process = self._process, None
        if process is not None and process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(10)
        if self._console is not None:
            self._console.close()
            self._console = None
        self._session.close()

    @property
    def pid(self) -> int | None:
        """The pid of ``octoprint serve`` (None when not running)."""
        return self._process.pid if self._process is not None else None

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def log_tail(self, lines: int = 80) -> str:
        """The last ``lines`` lines of octoprint.log (or of the console output before it exists).

        Log records about failing to reach plugins.octoprint.org (there is no internet in CI)
        are left out: their tracebacks would push the interesting lines out of the tail.
        """
        for path in (self.log_path, self.console_log_path):
            if path.exists():
                text = path.read_text(encoding="utf-8", errors="replace")
                kept = [r for r in _log_records(text) if not _NOISE.search(r)]
                tail = "\n".join(kept).splitlines()[-lines:]
                return f"--- {path} (last {len(tail)} lines) ---\n" + "\n".join(tail)
        return "(no server log written)"

    # ------------------------------------------------------------------ REST helpers

    def api(self, method: str, path: str, key: Any = _ADMIN, **kwargs: Any) -> requests.Response:
        """One HTTP request to the server.

        ``path`` is relative to the server root (``"/api/files"`` or ``"api/files"``).  ``key``
        is an API key; by default the admin's, ``None`` for an anonymous request.  Other
        keyword arguments go to :func:`requests.request` (``json=``, ``files=``, ...).
        """
        headers = dict(kwargs.pop("headers", None) or {})
        if key is _ADMIN:
            key = self.admin_key
        if key is not None:
            headers["X-Api-Key"] = key
        kwargs.setdefault("timeout", 30)
        url = self.base_url + "/" + path.lstrip("/")
        return self._session.request(method, url, headers=headers, **kwargs)

    def upload(
        self,
        local_path: str | os.PathLike[str],
        key: Any = _ADMIN,
        name: str | None = None,
        **fields: Any,
    ) -> dict[str, Any]:
        """Upload a file to local storage; returns the response JSON (raises :class:`ApiError`).

        ``name`` stores it under another name (may include folders, ``"a/b.png"``); extra
        ``fields`` are sent as form fields (``select``, ``print``, ``path``...).
        """
        local_path = Path(local_path)
        with open(local_path, "rb") as f:
            response = self.api(
                "POST",
                "/api/files/local",
                key=key,
                files={"file": (name or local_path.name, f, "application/octet-stream")},
                data={k: str(v).lower() if isinstance(v, bool) else v for k, v in fields.items()},
            )
        if response.status_code != 201:
            raise ApiError(response, "201")
        return response.json()

    def slice(
        self,
        path: str,
        slicer: str = "impression",
        key: Any = _ADMIN,
        folder: Any = _IMAGE_FOLDER,
        **body: Any,
    ) -> requests.Response:
        """``POST /api/files/local/<path>`` with ``{"command": "slice", "slicer": ...}``.

        ``body`` adds fields (``gcode="x.gcode"``, ``profile="default"``, and overrides as
        ``**{"profile.palette": ...}``).  Returns the raw response (202 on acceptance).

        ``folder`` is sent as the request's ``path`` (the target folder); by default the
        image's folder, ``"/"`` for the root, as docs/octoprint-2.md tells REST clients
        (OctoPrint 2.0 slices a folder when it is empty or missing); ``None`` leaves it out.
        """
        if folder is _IMAGE_FOLDER:
            folder = posixpath.dirname(path.strip("/")) or "/"
        if folder is not None:
            body["path"] = folder
        payload = {"command": "slice", "slicer": slicer, **body}
        return self.api("POST", "/api/files/local/" + quote(path), key=key, json=payload)

    def file_info(self, path: str, key: Any = _ADMIN) -> dict[str, Any] | None:
        """``GET /api/files/local/<path>``: the JSON, or None when it does not exist (404)."""
        response = self.api("GET", "/api/files/local/" + quote(path), key=key)
        if response.status_code == 404:
            return None
        if response.status_code != 200:
            raise ApiError(response, "200 or 404")
        return response.json()

    def wait_for_file(
        self, path: str, timeout: float = 60.0, key: Any = _ADMIN
    ) -> dict[str, Any] | None:
        """Poll until ``path`` exists in local storage; its JSON, or None after ``timeout`` s."""
        return self.wait_for(lambda: self.file_info(path, key=key), timeout=timeout, default=None)

    def download(self, path: str, key: Any = _ADMIN) -> bytes:
        """The content of a file in local storage (``/downloads/files/local/<path>``)."""
        response = self.api("GET", "/downloads/files/local/" + quote(path), key=key)
        if response.status_code != 200:
            raise ApiError(response, "200")
        return response.content

    def delete_file(self, path: str, key: Any = _ADMIN) -> None:
        """Delete a file from local storage if it exists."""
        response = self.api("DELETE", "/api/files/local/" + quote(path), key=key)
        if response.status_code not in (204, 404):
            raise ApiError(response, "204 or 404")

    def printer_state(self) -> str:
        """The connection state text (``"Operational"``, ``"Printing"``, ``"Closed"``...)."""
        response = self.api("GET", "/api/connection")
        if response.status_code != 200:
            raise ApiError(response, "200")
        return response.json()["current"]["state"]

    def connect_printer(self, timeout: float = 30.0) -> None:
        """Connect to the virtual printer and wait until it is Operational (no-op if it is)."""
        if self.printer_state() in ("Operational", "Printing", "Paused"):
            return
        response = self.api(
            "POST",
            "/api/connection",
            json={
                "command": "connect",
                "port": "VIRTUAL",
                "baudrate": 115200,
                "printerProfile": "_default",
                "autoconnect": False,
            },
        )
        if response.status_code != 204:
            raise ApiError(response, "204")
        if not self.wait_for(lambda: self.printer_state() == "Operational", timeout=timeout):
            raise AssertionError(
                f"virtual printer not Operational after {timeout} s "
                f"(state {self.printer_state()!r})\n" + self.log_tail(30)
            )

    def job_state(self) -> dict[str, Any]:
        """``GET /api/job`` JSON: ``state`` (text), ``job.file``, ``progress.completion``..."""
        response = self.api("GET", "/api/job")
        if response.status_code != 200:
            raise ApiError(response, "200")
        return response.json()

    def cancel_job(self, timeout_s: float = 60.0) -> None:
        """Cancel the job (if any) and wait until the printer is neither printing nor cancelling."""
        self.api("POST", "/api/job", json={"command": "cancel"})
        self.wait_for(
            lambda: not self.job_state()["state"].startswith(("Printing", "Cancelling")),
            timeout=timeout_s,
        )

    @staticmethod
    def wait_for(
        predicate: Callable[[], T],
        timeout: float = 30.0,
        interval: float = 0.2,
        default: Any = None,
    ) -> T | Any:
        """Call ``predicate`` until it returns something truthy; that value, else ``default``."""
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() > deadline:
                return default
            time.sleep(interval)
