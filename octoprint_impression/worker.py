"""The child-process protocol: jobs run in a low-priority worker process.

OctoPrint slices in a thread of its own process; CPU-bound Python there
holds the GIL and can starve the serial link of a running print, and the
numeric stack (numpy, scikit-image, OpenCV, colour-science) would stay in
its memory for good.  So every job that needs it (slicing, previews, the
settings swatches, calibration) runs in ``python -m octoprint_impression.worker``;
what each job does is in :mod:`.jobs`, this module only carries them:

- the parent writes one JSON request line to the child's stdin; the child
  answers with JSON lines on a private copy of stdout: ``{"progress": f}``
  and ``{"part": name, "data": {…}}`` (a part of the result that is ready
  early, such as a preview's colour plan) …, then one of ``{"result": …}``,
  ``{"error": msg}`` or ``{"cancelled": true}``; the result is the parts
  merged with the result line's keys (so a part crosses the pipe once);
- the child lowers its priority (``os.nice(10)``) and leaves a core free for
  OctoPrint when it sizes its numeric thread pools;
- cancel: the parent writes ``cancel`` to stdin, the child's progress checks
  raise :class:`~octoprint_impression.core.errors.Cancelled` and it unwinds;
  if it does not exit within a grace period the parent terminates it.  A
  closed stdin (the parent died) cancels too, so no child outlives OctoPrint;
- the child writes its output into a private work directory that the parent
  removes whatever happens, so no temporary file is left behind;
- errors the core raises on purpose come back as their message text
  (:attr:`WorkerError.internal` False); anything else as a short message, with
  the child's traceback in the parent's log;
- every message is plain JSON (:func:`~.core.jsonsafe.json_safe`, NaN and inf
  as ``null``), so nothing that crosses the pipe can break a browser's
  ``JSON.parse`` later;
- a :class:`WarmWorker` keeps one child between jobs and lets it go after a
  quiet period, handing its memory back to the Raspberry Pi.

This module must not import OctoPrint or the numeric stack: the parent side
runs inside OctoPrint's process.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["WarmWorker", "WorkerCancelled", "WorkerError", "WorkerJob"]

_logger = logging.getLogger("octoprint.plugins.impression.worker")

#: Set to "1" in OctoPrint's environment to run jobs in its own process instead of
#: a child: a diagnostic for the serial benchmark's comparison, never for real use.
IN_PROCESS_ENV = "IMPRESSION_WORKER_IN_PROCESS"

#: Seconds a cancelled child gets to unwind before it is terminated.
CANCEL_GRACE_S = 5.0
#: Progress is sent at most this often (seconds) and on every whole percent.
_PROGRESS_INTERVAL_S = 0.2


class WorkerError(Exception):
    """The job failed; ``str()`` is the message for the user.

    ``internal`` is False when the input was at fault (the message says what to
    correct), True for anything else (a bug, the child dying, memory).
    """

    def __init__(self, message: str, internal: bool = True) -> None:
        super().__init__(message)
        self.internal = internal


class WorkerCancelled(Exception):
    """The job was cancelled."""


def _package_root() -> str:
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _spawn(cwd: str | None = None) -> subprocess.Popen[bytes]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (_package_root(), env.get("PYTHONPATH", "")) if p
    )
    env.setdefault("PYTHONUNBUFFERED", "1")
    # Leave one core to OctoPrint's own threads (the serial link).
    threads = str(max(1, (os.cpu_count() or 2) - 1))
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, threads)
    return subprocess.Popen(
        [sys.executable, "-m", "octoprint_impression.worker"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        cwd=cwd,
        close_fds=True,
    )


class _StderrTail:
    """Collects the last lines a child writes to stderr (for the log on failure)."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        self.lines: list[str] = []
        self.thread = threading.Thread(target=self._drain, args=(proc,), daemon=True)
        self.thread.start()

    def _drain(self, proc: subprocess.Popen[bytes]) -> None:
        assert proc.stderr is not None
        for raw in proc.stderr:
            self.lines.append(raw.decode("utf-8", "replace"))
            if len(self.lines) > 200:
                del self.lines[:100]

    def text(self) -> str:
        return "".join(self.lines)[-2000:]


def _kill(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        _logger.warning("Worker %s did not stop in time, terminating it", proc.pid)
        proc.terminate()
        try:
            proc.wait(2.0)
        except subprocess.TimeoutExpired:
            proc.kill()


#: Seconds a warm child waits for its next job before it exits (the plugin's
#: ``worker.release_after_s`` setting overrides it).
DEFAULT_RELEASE_AFTER_S = 300.0


class WarmWorker:
    """One child process kept alive between jobs, so previews skip its start-up.

    Importing the numeric stack takes seconds on a Raspberry Pi; a preview
    should not pay that every time a slider moves.  After ``release_after_s``
    without a job the child is released (its stdin is closed and it exits,
    handing its memory back); the next job starts a new one.  ``0`` releases
    it after every job.  One job at a time.
    """

    def __init__(self, release_after_s: float = DEFAULT_RELEASE_AFTER_S) -> None:
        self._release_after_s = float(release_after_s)
        self._lock = threading.Lock()
        self._proc: subprocess.Popen[bytes] | None = None
        self._stderr: _StderrTail | None = None
        self._idle_timer: threading.Timer | None = None
        self._serving_long = False  # the job holding the child is a long one
        self._serving_without_waiters = False  # ... and one nobody waits behind (a slice)

    @property
    def release_after_s(self) -> float:
        return self._release_after_s

    @release_after_s.setter
    def release_after_s(self, seconds: float) -> None:
        """A new quiet period; an idle child's countdown starts again with it."""
        self._release_after_s = float(seconds)
        if not self._lock.acquire(blocking=False):
            return  # busy: the job's release starts the new countdown
        try:
            if self._proc is not None:
                self._start_countdown()
        finally:
            self._lock.release()

    def _start_countdown(self) -> None:
        if self._idle_timer is not None:
            self._idle_timer.cancel()
            self._idle_timer = None
        if self._release_after_s <= 0:
            self._end_child()
            return
        self._idle_timer = threading.Timer(self._release_after_s, self._release_idle)
        self._idle_timer.daemon = True
        self._idle_timer.start()

    def acquire(
        self, quick: bool = False, wait: bool = True
    ) -> tuple[subprocess.Popen[bytes], _StderrTail] | None:
        """The child for one job (started if needed), or None: the job starts one of its own.

        A long job (a preview) waits for the child however long the job before it takes.
        A ``quick`` one (the settings swatches, calibration) waits behind other quick ones,
        which take a fraction of a second each once the child is warm, but gets None while
        the child serves a long job: it is better off starting a child of its own than
        waiting a minute for a preview.  With ``wait`` False (a slice) the job takes the
        child only if it is free now, and no job waits behind it: a slice can run for
        minutes, and several can run at once, each in a child of its own.
        """
        while not self._lock.acquire(timeout=0.05):
            if not wait or self._serving_without_waiters or (quick and self._serving_long):
                return None
        self._serving_long = not quick
        self._serving_without_waiters = not wait
        if self._idle_timer is not None:
            self._idle_timer.cancel()
            self._idle_timer = None
        if self._proc is None or self._proc.poll() is not None:
            self._proc = _spawn()
            self._stderr = _StderrTail(self._proc)
        assert self._stderr is not None
        return self._proc, self._stderr

    def release(self, healthy: bool) -> None:
        self._serving_long = False
        self._serving_without_waiters = False
        try:
            if not healthy and self._proc is not None:
                _kill(self._proc)
                self._proc = None
            if self._proc is not None:
                self._start_countdown()
        finally:
            self._lock.release()

    def _release_idle(self) -> None:
        # A job that got the child meanwhile restarts the timer when it is done.
        if not self._lock.acquire(blocking=False):
            return
        try:
            if self._proc is not None:
                _logger.info(
                    "Releasing the idle worker %s after %g s without a job",
                    self._proc.pid,
                    self.release_after_s,
                )
                self._end_child()
        finally:
            self._lock.release()

    def _end_child(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        with contextlib.suppress(OSError):
            assert proc.stdin is not None
            proc.stdin.close()
        try:
            proc.wait(CANCEL_GRACE_S)
        except subprocess.TimeoutExpired:
            _kill(proc)

    def keep_warm(self) -> None:
        """Keep the child for the jobs to come: its countdown starts again, or a new one loads.

        For a client that will send jobs soon (the Impression tab is open).  Nothing
        while a job runs (its release restarts the countdown) or with ``release_after_s`` 0.
        """
        if self._release_after_s <= 0 or not self._lock.acquire(blocking=False):
            return
        try:
            if self._proc is not None and self._proc.poll() is None:
                self._start_countdown()
                return
        finally:
            self._lock.release()
        job = WorkerJob("warm", {}, warm=self)  # loads the numeric stack and the pipeline
        threading.Thread(target=_quietly, args=(job.run,), daemon=True).start()

    def close(self) -> None:
        """End the child at shutdown (it finishes nothing half-way: it is idle or cancelled)."""
        if self._idle_timer is not None:
            self._idle_timer.cancel()
        self._end_child()

    @property
    def pid(self) -> int | None:
        proc = self._proc
        return proc.pid if proc is not None and proc.poll() is None else None


def _quietly(run: Callable[[], Any]) -> None:
    try:
        run()
    except (WorkerError, WorkerCancelled) as exc:
        _logger.warning("Could not warm the worker up: %s", exc)


class WorkerJob:
    """One job in a child process (its own, or a :class:`WarmWorker`'s).

    Parameters
    ----------
    kind
        A key of :data:`.jobs.JOBS` (``"slice"``, ``"preview"``, ``"colors"``, …).
    request
        JSON-serialisable arguments of the job (see :mod:`.jobs`).
        With ``"output"``, the G-code the child writes is moved there once complete.
    on_progress
        Called in the waiting thread with the fraction 0..1.
    on_part
        Called in the waiting thread with each early part of the result
        (``name``, JSON dict); :meth:`run`'s result holds them all as well.
    warm
        Run in this warm child instead of a fresh one.
    quick
        A short job (the settings swatches, calibration): it runs in a child of its
        own rather than wait for the warm child while that serves a long job (see
        :meth:`WarmWorker.acquire`).
    wait_for_warm
        False (a slice): run in the warm child only if it is free now, else in a child
        of its own, and let no other job wait behind this one.
    """

    def __init__(
        self,
        kind: str,
        request: dict[str, Any],
        on_progress: Callable[[float], None] | None = None,
        warm: WarmWorker | None = None,
        quick: bool = False,
        on_part: Callable[[str, dict[str, Any]], None] | None = None,
        wait_for_warm: bool = True,
    ) -> None:
        self.kind = kind
        self.request = dict(request)
        self.on_progress = on_progress
        self.on_part = on_part
        self.parts: dict[str, dict[str, Any]] = {}
        self.warm = warm
        self.quick = quick
        self.wait_for_warm = wait_for_warm
        self._in_warm = False  # this run's child is the warm worker's
        self.workdir: str | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._lock = threading.Lock()
        self._cancelled = False

    # -- control (any thread)

    @property
    def cancelled(self) -> bool:
        return self._cancelled

    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def cancel(self) -> None:
        """Ask the child to stop; terminate it if it does not within the grace period."""
        with self._lock:
            if self._cancelled:
                return
            self._cancelled = True
            proc = self._proc
        if proc is not None:
            self._send_cancel(proc)

    def _send_cancel(self, proc: subprocess.Popen[bytes]) -> None:
        if proc.poll() is not None:
            return
        with contextlib.suppress(OSError, ValueError):
            assert proc.stdin is not None
            proc.stdin.write(b"cancel\n")
            proc.stdin.flush()
        timer = threading.Timer(CANCEL_GRACE_S, self._kill_if_busy, args=(proc,))
        timer.daemon = True
        timer.start()

    def _kill_if_busy(self, proc: subprocess.Popen[bytes]) -> None:
        # A warm child that answered the cancel is idle again: leave it.
        if not self._in_warm or self._proc is proc:
            _kill(proc)

    # -- running (the waiting thread)

    def run(self) -> dict[str, Any]:
        """Run the job in a child, pass progress on, and return its result.

        Raises
        ------
        WorkerCancelled
            If :meth:`cancel` was called.
        WorkerError
            If the job failed.
        """
        if self._cancelled:
            raise WorkerCancelled()
        self.workdir = tempfile.mkdtemp(prefix=f"impression-job-{os.getpid()}-")
        try:
            if os.environ.get(IN_PROCESS_ENV) == "1":
                result = self._run_in_this_process()
            else:
                result = self._run()
            merged: dict[str, Any] = {}
            for part in self.parts.values():
                merged.update(part)
            result = {**merged, **result}
            output = self.request.get("output")
            if output and result.get("gcode"):
                # Written in the work directory, moved only once complete.
                shutil.move(result["gcode"], output)
                result["gcode"] = output
            return result
        finally:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def _run_in_this_process(self) -> dict[str, Any]:
        """The job in the calling thread: what the child process protects a print from.

        Only for ``benchmarks/bench_serial.py``'s comparison (see :data:`IN_PROCESS_ENV`).
        """
        from .core.errors import Cancelled, ImpressionError
        from .core.jsonsafe import json_safe
        from .core.progress import Progress
        from .jobs import JOBS

        request = dict(self.request, kind=self.kind, workdir=self.workdir)
        progress = Progress(
            on_progress=self.on_progress or (lambda _f: None),
            is_cancelled=lambda: self._cancelled,
            on_part=lambda name, data: self._take_part(name, json_safe(data)),
        )
        try:
            return json_safe(JOBS[self.kind](request, progress))
        except Cancelled:
            raise WorkerCancelled() from None
        except ImpressionError as exc:
            raise WorkerError(str(exc), internal=False) from None

    def _run(self) -> dict[str, Any]:
        request = dict(self.request, kind=self.kind, workdir=self.workdir)
        warm_child = None
        if self.warm is not None:
            warm_child = self.warm.acquire(quick=self.quick, wait=self.wait_for_warm)
        self._in_warm = warm_child is not None
        request["keep_alive"] = self._in_warm
        if warm_child is not None:
            proc, stderr = warm_child
        else:
            proc = _spawn(cwd=self.workdir)
            stderr = _StderrTail(proc)
        outcome: dict[str, Any] | None = None
        try:
            with self._lock:
                self._proc = proc
                cancelled = self._cancelled
            if cancelled:
                raise WorkerCancelled()
            outcome = self._exchange(proc, request)
        finally:
            with self._lock:
                self._proc = None
            if self._in_warm:
                assert self.warm is not None
                self.warm.release(healthy=outcome is not None)
            else:
                with contextlib.suppress(OSError):
                    assert proc.stdin is not None
                    proc.stdin.close()
                proc.wait()
                stderr.thread.join(5.0)
        if self._cancelled or (outcome or {}).get("cancelled"):
            raise WorkerCancelled()
        if outcome is None:
            code = proc.poll()
            _logger.error("Worker exited with code %s without a result:\n%s", code, stderr.text())
            raise WorkerError(f"the worker process stopped unexpectedly (exit code {code})")
        if "error" in outcome:
            if outcome.get("traceback"):
                _logger.error("Worker failed:\n%s", outcome["traceback"])
            raise WorkerError(str(outcome["error"]), internal=not outcome.get("input"))
        return outcome.get("result") or {}

    def _exchange(
        self, proc: subprocess.Popen[bytes], request: dict[str, Any]
    ) -> dict[str, Any] | None:
        """Send the request; relay progress until the outcome line (None if the child died)."""
        assert proc.stdin is not None and proc.stdout is not None
        try:
            proc.stdin.write(json.dumps(request).encode("utf-8") + b"\n")
            proc.stdin.flush()
        except OSError:
            return None  # died before reading its request; the exit code tells more
        while True:
            raw = proc.stdout.readline()
            if not raw:
                return None
            try:
                msg = json.loads(raw)
            except ValueError:
                continue
            if "part" in msg and isinstance(msg.get("data"), dict):
                self._take_part(str(msg["part"]), msg["data"])
            elif "progress" not in msg:
                return msg
            elif self.on_progress is not None and not self._cancelled:
                self.on_progress(float(msg["progress"]))

    def _take_part(self, name: str, data: dict[str, Any]) -> None:
        self.parts[name] = data
        if self.on_part is not None and not self._cancelled:
            self.on_part(name, data)


if __name__ == "__main__":
    from octoprint_impression.worker_child import child_main

    sys.exit(child_main())
