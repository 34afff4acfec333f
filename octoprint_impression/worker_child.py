"""The child side of the worker protocol (:mod:`.worker`): serve JSON requests from stdin.

``python -m octoprint_impression.worker`` runs :func:`child_main`.  Like the parent
side, this module imports nothing of the numeric stack itself: the jobs
(:mod:`.jobs`) do, when they run.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import sys
import threading
import time
from typing import Any

from .worker import _PROGRESS_INTERVAL_S, CANCEL_GRACE_S

__all__ = ["child_main"]


def _child_lower_priority() -> None:
    with contextlib.suppress(OSError, AttributeError):
        os.nice(10)


def _child_return_free_memory() -> None:
    """Hand the memory a finished job freed back to the system while the child waits.

    glibc keeps freed heap for reuse, so an idle warm child would stay as large as
    its biggest job was; ``malloc_trim`` returns it.  Elsewhere (no glibc) nothing happens.

    What survives the collection (the numeric stack's modules, about 90,000
    objects) is then frozen out of the collector's sight until the next idle
    moment: a full collection of it in the middle of a preview cost 60 ms.
    """
    import gc

    from .core.memory import return_free_memory

    gc.unfreeze()
    gc.collect()
    gc.freeze()
    return_free_memory()


def _child_serve(request: dict[str, Any], cancelled: threading.Event, send: Any) -> dict[str, Any]:
    """Run one request; the outcome message (result, error or cancelled)."""
    from .core.errors import Cancelled, ImpressionError
    from .core.jsonsafe import json_safe
    from .core.progress import Progress
    from .jobs import JOBS

    last = {"t": 0.0, "pct": -1}

    def on_progress(fraction: float) -> None:
        pct = int(fraction * 100)
        now = time.monotonic()
        if pct != last["pct"] or now - last["t"] >= _PROGRESS_INTERVAL_S:
            last["t"], last["pct"] = now, pct
            send({"progress": round(float(fraction), 4)})

    def on_part(name: str, data: dict[str, Any]) -> None:
        send({"part": name, "data": json_safe(data)})

    progress = Progress(on_progress=on_progress, is_cancelled=cancelled.is_set, on_part=on_part)
    try:
        job = JOBS.get(request.get("kind"))
        if job is None:
            raise ValueError(f"unknown job kind {request.get('kind')!r}")
        result = json_safe(job(request, progress))
    except Cancelled:
        return {"cancelled": True}
    except ImpressionError as exc:
        if cancelled.is_set():
            return {"cancelled": True}
        return {"error": str(exc), "input": True}
    except MemoryError:
        return {"error": "not enough memory for this image at this size"}
    except Exception as exc:
        import traceback

        return {
            "error": f"internal error ({type(exc).__name__}: {exc})",
            "traceback": traceback.format_exc(),
        }
    return {"cancelled": True} if cancelled.is_set() else {"result": result}


def child_main() -> int:
    """Serve requests from stdin until it closes (``python -m octoprint_impression.worker``)."""
    import queue

    # Keep a private copy of stdout for the protocol; anything a library prints
    # goes to stderr instead of corrupting it.
    proto = os.fdopen(os.dup(1), "w", buffering=1, encoding="utf-8")
    os.dup2(2, 1)
    _child_lower_priority()
    requests: queue.Queue[dict[str, Any] | None] = queue.Queue()
    # The job being served: its cancel flag, and its work directory while busy.
    current: dict[str, Any] = {"cancel": threading.Event(), "workdir": None}

    def orphaned() -> None:
        # The parent went away mid-job, so nobody else will remove our files.
        workdir = current["workdir"]
        if workdir:
            shutil.rmtree(workdir, ignore_errors=True)

    def read_stdin() -> None:
        # Request lines and "cancel"; EOF means the parent is done or gone.
        for line in sys.stdin:
            line = line.strip()
            if line == "cancel":
                current["cancel"].set()
            elif line:
                requests.put(json.loads(line))
        current["cancel"].set()
        requests.put(None)
        # A stage that never checks progress must not keep us alive for long.
        time.sleep(CANCEL_GRACE_S * 2)
        orphaned()
        os._exit(3)

    threading.Thread(target=read_stdin, daemon=True).start()
    # SIGTERM from the parent: unwind through finally blocks.
    signal.signal(signal.SIGTERM, lambda *_: current["cancel"].set())

    write_lock = threading.Lock()

    def send(msg: dict[str, Any]) -> None:
        # allow_nan=False: json_safe removed every NaN; one left would be a bug to hear of.
        line = json.dumps(msg, allow_nan=False) + "\n"
        with write_lock:
            proto.write(line)
            proto.flush()

    while True:
        request = requests.get()
        if request is None:
            return 0
        current["cancel"] = threading.Event()
        current["workdir"] = request.get("workdir")
        outcome = _child_serve(request, current["cancel"], send)
        if "result" not in outcome and request.get("workdir"):
            # Nothing in it is wanted after a cancel or an error; remove it here, since
            # a parent that is shutting down may exit before its own clean-up runs.
            shutil.rmtree(request["workdir"], ignore_errors=True)
        # Not busy any more once the outcome is on its way: the parent takes over.
        current["workdir"] = None
        try:
            try:
                send(outcome)
            except (TypeError, ValueError) as exc:  # not JSON: a job's bug, said as such
                send({"error": f"internal error (result is not JSON: {exc})"})
        except OSError:
            current["workdir"] = request.get("workdir")
            orphaned()
            return 3
        if not request.get("keep_alive"):
            return 0
        _child_return_free_memory()
