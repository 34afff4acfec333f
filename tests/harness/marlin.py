"""Real Marlin firmware as a Linux program, for the firmware-in-the-loop tests.

``../shared/firmware/marlin`` (beside the repository; ``IMPRESSION_MARLIN_DIR`` overrides it)
holds Marlin's source and ``build.sh``, which builds the native Linux target configured as a
3-stepper mixing extruder.  :func:`marlin_binary` builds it once into a cache directory keyed
by a hash of the source tree and ``build.sh`` (``~/.cache/impression/marlin-<hash>/``;
``IMPRESSION_MARLIN_CACHE`` overrides the parent directory), so a developer's machine builds it
once and CI (cold cache) about two minutes.

:class:`Marlin` runs the program with stdin/stdout as its serial port: :meth:`Marlin.send`
writes one line and waits for ``ok``, collecting what the firmware answered;
:meth:`Marlin.steps` sends ``SIGUSR1`` and reads the simulated stepper positions
(``SIM_POS X:… E0:… E1:… E2:…``) from stderr.  :class:`PtyBridge` gives the program a
pseudo-terminal instead, for OctoPrint's serial layer.

Nothing here imports the plugin: the tests compare what the firmware did with what the
writer said it asked for.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
import pty
import queue
import re
import select
import signal
import subprocess
import termios
import threading
import time
import tty
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from .server import REPO_ROOT

__all__ = [
    "E_STEPS_PER_MM",
    "FIRMWARE_COMPLAINTS",
    "NOZZLE_TEMP_C",
    "SIM_HOTEND_PID",
    "SMALL_BED",
    "STEPPER_ABS_TOLERANCE_MM",
    "STEPPER_REL_TOLERANCE",
    "Marlin",
    "SIM_SPEED",
    "MarlinUnavailable",
    "marlin_binary",
    "marlin_source_dir",
    "source_hash",
]

#: ``MARLIN_SIM_SPEED`` of every test: simulated time runs this many times faster than wall
#: time.  Step counts stay exact up to 3; at 5 the firmware hung mid-print under load.
SIM_SPEED = 3.0
#: Marlin's default steps per mm of each mixing stepper (``DEFAULT_AXIS_STEPS_PER_UNIT``).
E_STEPS_PER_MM = 500.0
#: What a mixing stepper moved and the G-code's figure for its inlet agree within this
#: (1 %) ...
STEPPER_REL_TOLERANCE = 0.01
#: ... or within 5 steps, 0.01 mm, for an inlet a job hardly uses.  Marlin's mixer hands
#: each E step to one stepper by accumulators that carry over from move to move and job to
#: job; each change of mix can leave up to a step of a share on another stepper, so a small
#: share comes out 2-4 steps off over a job whose start depends on what the firmware printed
#: before (0.0067 mm of 0.37 mm in one run).  A mix that did not arrive is off by millimetres.
STEPPER_ABS_TOLERANCE_MM = 5 / E_STEPS_PER_MM
#: Answers of a printer that did not do what a line asked.
FIRMWARE_COMPLAINTS = re.compile(
    r"Error:|Unknown command|Invalid extruder|cold extrusion prevented|kill\(\) called"
    r"|Printer halted|Unknown [A-Z]-?code",
    re.IGNORECASE,
)
#: Heater gains (``M301``) for the simulator's hot end.  Marlin's stock gains (tuned for a
#: real heater block) settle slowly on the simulator's first-order thermal model (build.sh's
#: Heater.cpp patch): a job's ``M109`` waited 50-130 s of wall time at SIM_SPEED 3, most of a
#: job.  With these a hot nozzle settles within Marlin's own ``TEMP_RESIDENCY_TIME``.  Only how
#: hard the PID loop pushes changes; the firmware build and the jobs are the same.
SIM_HOTEND_PID = "M301 P100 I8 D200"
#: The tests' nozzle temperature (above Marlin's EXTRUDE_MINTEMP, 170 °C).  Between jobs the
#: tests keep the nozzle at it, as a printer between two prints is, so a job's ``M109`` finds
#: it hot and waits only the residency time instead of a heat-up.
NOZZLE_TEMP_C = 190
#: The printer the firmware tests slice for: Marlin's 200 mm bed, but the painting placed
#: and parked within 40 mm of the origin and at most 3 mm high.  The simulator makes every
#: step in software, a few thousand a second on a busy machine, and a job on the full bed
#: spent most of its time parking at Y 200, Z +10 mm and homing back (about 40 000 steps).
#: The mixes, their commands and the filament each inlet gets are the same.
SMALL_BED = {"bed_width_mm": 40.0, "bed_depth_mm": 40.0, "max_height_mm": 3.0}
_SIM_POS = re.compile(r"SIM_POS X:(-?\d+) Y:(-?\d+) Z:(-?\d+)((?: E\d+:-?\d+)+)")


class MarlinUnavailable(RuntimeError):
    """No Marlin source beside the repository (a user's own checkout): tests skip."""


def marlin_source_dir() -> Path:
    """``../shared/firmware/marlin`` beside the repository, or ``$IMPRESSION_MARLIN_DIR``."""
    given = os.environ.get("IMPRESSION_MARLIN_DIR")
    return Path(given) if given else REPO_ROOT.parent / "shared" / "firmware" / "marlin"


def source_hash(source: Path) -> str:
    """A hash of ``build.sh`` and every file under ``src/`` (names and contents)."""
    digest = hashlib.sha256()
    files = [source / "build.sh"] + sorted(p for p in (source / "src").rglob("*") if p.is_file())
    for path in files:
        digest.update(str(path.relative_to(source)).encode() + b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()[:16]


def _cache_root() -> Path:
    given = os.environ.get("IMPRESSION_MARLIN_CACHE")
    if given:
        return Path(given)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "impression"


def marlin_binary(log: Path | None = None) -> Path:
    """The built Marlin program, building it first when the cache has none for this source.

    Raises
    ------
    MarlinUnavailable
        No ``build.sh`` in :func:`marlin_source_dir`.
    RuntimeError
        The build failed (its log's tail is in the message).
    """
    source = marlin_source_dir()
    if not (source / "build.sh").is_file() or not (source / "src").is_dir():
        raise MarlinUnavailable(f"no Marlin source at {source} (../shared/firmware/marlin)")
    build_dir = _cache_root() / f"marlin-{source_hash(source)}"
    binary = build_dir / "marlin"
    if binary.is_file() and os.access(binary, os.X_OK):
        return binary
    build_dir.parent.mkdir(parents=True, exist_ok=True)
    # One build at a time (pytest-xdist workers, two checkouts): a lock file beside it.
    lock_path = build_dir.parent / f"{build_dir.name}.lock"
    with open(lock_path, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if binary.is_file():
            return binary
        log = log or build_dir.parent / f"{build_dir.name}.log"
        with open(log, "w") as out:
            proc = subprocess.run(
                ["bash", str(source / "build.sh"), str(build_dir)],
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                check=False,
            )
        if proc.returncode != 0 or not binary.is_file():
            tail = "".join(log.read_text(errors="replace").splitlines(True)[-30:])
            raise RuntimeError(f"building Marlin failed (exit {proc.returncode}); {log}:\n{tail}")
    return binary


@dataclass
class Steps:
    """Simulated stepper positions in steps (``SIM_POS``)."""

    x: int
    y: int
    z: int
    e: tuple[int, ...]

    def e_mm(self, steps_per_mm: float = E_STEPS_PER_MM) -> tuple[float, ...]:
        return tuple(v / steps_per_mm for v in self.e)


@dataclass
class Exchange:
    """One line sent and what the firmware answered before its ``ok``."""

    line: str
    answers: list[str] = field(default_factory=list)


class Marlin:
    """A running Marlin program on pipes (stdin/stdout = serial, stderr = SIM_POS).

    Parameters
    ----------
    binary
        From :func:`marlin_binary`.
    workdir
        Its working directory (Marlin writes ``eeprom.dat`` there).
    speed
        ``MARLIN_SIM_SPEED``: simulated time runs this many times faster (step counts stay
        exact up to 3).
    """

    def __init__(self, binary: Path, workdir: Path, speed: float = SIM_SPEED) -> None:
        self.binary = binary
        self.workdir = workdir
        workdir.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, MARLIN_SIM_SPEED=str(speed))
        self.proc = subprocess.Popen(
            [str(binary)],
            cwd=workdir,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            bufsize=0,
        )
        self._out: queue.Queue[str] = queue.Queue()
        self._pos: queue.Queue[Steps] = queue.Queue()
        self.transcript: list[str] = []  # every line the firmware printed
        self.complaints: list[str] = []  # the lines matching FIRMWARE_COMPLAINTS
        self._threads = [
            threading.Thread(target=self._read_stdout, daemon=True),
            threading.Thread(target=self._read_stderr, daemon=True),
        ]
        for t in self._threads:
            t.start()

    # ------------------------------------------------------------------ readers

    def _read_stdout(self) -> None:
        assert self.proc.stdout is not None
        for raw in self.proc.stdout:
            line = raw.decode("utf-8", "replace").rstrip("\r\n")
            self.transcript.append(line)
            if FIRMWARE_COMPLAINTS.search(line):
                self.complaints.append(line)
            self._out.put(line)

    def _read_stderr(self) -> None:
        assert self.proc.stderr is not None
        for raw in self.proc.stderr:
            m = _SIM_POS.search(raw.decode("utf-8", "replace"))
            if m:
                e = tuple(int(v.split(":")[1]) for v in m.group(4).split())
                self._pos.put(Steps(int(m.group(1)), int(m.group(2)), int(m.group(3)), e))

    # ------------------------------------------------------------------ serial

    def wait_for(self, pattern: str, timeout_s: float = 60.0) -> str:
        """Read output until a line matches ``pattern`` (regex); return it."""
        deadline = time.monotonic() + timeout_s
        rx = re.compile(pattern)
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                raise TimeoutError(f"Marlin printed no {pattern!r} within {timeout_s} s")
            try:
                line = self._out.get(timeout=min(left, 0.5))
            except queue.Empty:
                continue
            if rx.search(line):
                return line

    def send(self, line: str, timeout_s: float = 300.0) -> Exchange:
        """Send one line and wait for its ``ok``; the answers before it are returned."""
        assert self.proc.stdin is not None
        ex = Exchange(line)
        self.proc.stdin.write((line + "\n").encode())
        self.proc.stdin.flush()
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or self.proc.poll() is not None:
                raise TimeoutError(f"no ok for {line!r} within {timeout_s} s: {ex.answers[-5:]}")
            try:
                answer = self._out.get(timeout=min(left, 0.5))
            except queue.Empty:
                continue
            if answer == "ok" or answer.startswith("ok "):
                return ex
            if not answer.startswith("echo:busy"):
                ex.answers.append(answer)

    def stream(self, lines: Iterable[str]) -> list[Exchange]:
        """Send G-code lines one by one (comments and blank lines stripped, as a host does)."""
        out = []
        for raw in lines:
            code = raw.split(";", 1)[0].strip()
            if code:
                out.append(self.send(code))
        return out

    def boot(self, timeout_s: float = 60.0, *, preheat: bool = True) -> None:
        """Wait until the firmware answers (it prints ``start`` and its settings at boot).

        With ``preheat`` the hot end gets :data:`SIM_HOTEND_PID` and starts heating to
        :data:`NOZZLE_TEMP_C` (``M104``: no wait), so the first job's ``M109`` finds it hot.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.send("M110 N0", timeout_s=5.0)
                break
            except TimeoutError:
                if time.monotonic() > deadline or self.proc.poll() is not None:
                    raise
        if preheat:
            self.send(SIM_HOTEND_PID)
            self.keep_hot()

    def keep_hot(self) -> None:
        """``M104`` to :data:`NOZZLE_TEMP_C` (no wait): the next job's ``M109`` finds it hot."""
        self.send(f"M104 S{NOZZLE_TEMP_C}")

    def steps(self, timeout_s: float = 10.0) -> Steps:
        """Stepper positions after every queued move has finished (``M400`` then SIGUSR1)."""
        self.send("M400")
        return self.steps_now(timeout_s)

    def steps_now(self, timeout_s: float = 10.0) -> Steps:
        """Stepper positions at this moment (moves may still be running)."""
        while not self._pos.empty():
            self._pos.get_nowait()
        self.proc.send_signal(signal.SIGUSR1)
        return self._pos.get(timeout=timeout_s)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for stream in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            with contextlib.suppress(Exception):
                stream.close()  # type: ignore[union-attr]

    def __enter__(self) -> Marlin:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PtyBridge:
    """Marlin's pipes bridged to a pseudo-terminal that OctoPrint opens as a serial port.

    Attributes
    ----------
    port
        A symlink in the run directory to the pty's slave (``serial.additionalPorts``).
    sent
        Every line the host wrote, as the firmware received it.
    """

    def __init__(self, binary: Path, workdir: Path, speed: float = SIM_SPEED) -> None:
        workdir.mkdir(parents=True, exist_ok=True)
        self.master, slave = pty.openpty()
        tty.setraw(slave)
        attrs = termios.tcgetattr(slave)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        self._slave_name = os.ttyname(slave)
        self._slave = slave  # kept open so the master never sees EIO between host sessions
        self.port = workdir / "ttyMarlin"
        with contextlib.suppress(FileNotFoundError):
            self.port.unlink()
        self.port.symlink_to(self._slave_name)
        env = dict(os.environ, MARLIN_SIM_SPEED=str(speed))
        self.proc = subprocess.Popen(
            [str(binary)],
            cwd=workdir,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            bufsize=0,
        )
        self.sent: list[str] = []
        self.transcript: list[str] = []
        self._pos: queue.Queue[Steps] = queue.Queue()
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._host_to_marlin, daemon=True),
            threading.Thread(target=self._marlin_to_host, daemon=True),
            threading.Thread(target=self._read_stderr, daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _host_to_marlin(self) -> None:
        assert self.proc.stdin is not None
        pending = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.2)
            if not ready:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                time.sleep(0.05)
                continue
            pending += data
            *lines, pending = pending.split(b"\n")
            for line in lines:
                self.sent.append(line.decode("utf-8", "replace").rstrip("\r"))
            try:
                self.proc.stdin.write(data)
                self.proc.stdin.flush()
            except (BrokenPipeError, ValueError):
                return

    def _marlin_to_host(self) -> None:
        assert self.proc.stdout is not None
        for raw in self.proc.stdout:
            self.transcript.append(raw.decode("utf-8", "replace").rstrip("\r\n"))
            with contextlib.suppress(OSError):
                os.write(self.master, raw)

    def _read_stderr(self) -> None:
        assert self.proc.stderr is not None
        for raw in self.proc.stderr:
            m = _SIM_POS.search(raw.decode("utf-8", "replace"))
            if m:
                e = tuple(int(v.split(":")[1]) for v in m.group(4).split())
                self._pos.put(Steps(int(m.group(1)), int(m.group(2)), int(m.group(3)), e))

    @property
    def complaints(self) -> list[str]:
        return [line for line in self.transcript if FIRMWARE_COMPLAINTS.search(line)]

    def steps(self, timeout_s: float = 10.0) -> Steps:
        """Stepper positions now (call when the printer is idle)."""
        while not self._pos.empty():
            self._pos.get_nowait()
        self.proc.send_signal(signal.SIGUSR1)
        return self._pos.get(timeout=timeout_s)

    def close(self) -> None:
        self._stop.set()
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for fd in (self.master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)
        with contextlib.suppress(FileNotFoundError):
            self.port.unlink()
