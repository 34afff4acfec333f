"""Spool-suggestion jobs: run in the worker process, polled by id.

"Which filaments should I load?" plans one picture for thousands of spool
sets (:mod:`.core.suggest`); like a preview it runs in a child process
(:mod:`.worker`), never in OctoPrint's own, one at a time.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Optional

from .worker import WorkerCancelled, WorkerError, WorkerJob

__all__ = ["SuggestionJob", "SuggestionManager"]

#: Finished jobs kept for polling.
_KEEP = 16
#: A suggestion running longer than this is stopped (a Raspberry Pi needs well under a minute).
TIME_LIMIT_S = 300.0


@dataclass
class SuggestionJob:
    id: str
    status: str = "running"  # running → done | failed | cancelled
    progress: float = 0.0
    error: Optional[str] = None
    result: Optional[dict[str, Any]] = None
    worker: Optional[WorkerJob] = field(default=None, repr=False)

    def as_dict(self) -> dict[str, Any]:
        return {
            "job": self.id,
            "status": self.status,
            "progress": round(self.progress, 4),
            "error": self.error,
            "result": self.result,
        }


class SuggestionManager:
    """Starts and tracks suggestion jobs (one runs at a time)."""

    def __init__(self, logger: logging.Logger, on_done: Any = None) -> None:
        self._logger = logger
        self._on_done = on_done
        self._jobs: OrderedDict[str, SuggestionJob] = OrderedDict()
        self._lock = threading.Lock()
        self._slot = threading.Semaphore(1)

    def submit(self, request: dict[str, Any]) -> SuggestionJob:
        """Start a job for ``{"image", "settings", "inlets", "top"}``."""
        job = SuggestionJob(id=uuid.uuid4().hex)
        with self._lock:
            self._jobs[job.id] = job
            while len(self._jobs) > _KEEP and next(iter(self._jobs.values())).status != "running":
                self._jobs.popitem(last=False)
        threading.Thread(
            target=self._run, args=(job, request), name=f"impression-suggest-{job.id[:8]}",
            daemon=True,
        ).start()  # fmt: skip
        return job

    def get(self, job_id: str) -> SuggestionJob | None:
        with self._lock:
            return self._jobs.get(job_id)

    def cancel(self, job_id: str) -> SuggestionJob | None:
        job = self.get(job_id)
        if job is not None and job.worker is not None:
            job.worker.cancel()
        return job

    def shutdown(self) -> None:
        with self._lock:
            jobs = list(self._jobs.values())
        for job in jobs:
            if job.worker is not None:
                job.worker.cancel()

    def _run(self, job: SuggestionJob, request: dict[str, Any]) -> None:
        def on_progress(fraction: float) -> None:
            job.progress = max(job.progress, min(1.0, fraction))

        worker = WorkerJob("suggest", request, on_progress=on_progress)
        job.worker = worker
        limit = threading.Timer(TIME_LIMIT_S, worker.cancel)
        limit.daemon = True
        try:
            with self._slot:
                started = time.monotonic()
                limit.start()
                job.result = worker.run()
            self._logger.info("Spool suggestion took %.1f s", time.monotonic() - started)
            job.progress, job.status = 1.0, "done"
        except WorkerCancelled:
            job.status = "cancelled"
        except WorkerError as exc:
            job.status, job.error = "failed", str(exc)
        except Exception as exc:
            self._logger.exception("Suggestion job %s failed", job.id)
            job.status, job.error = "failed", f"internal error ({type(exc).__name__})"
        finally:
            limit.cancel()
            job.worker = None
            if self._on_done is not None:
                try:
                    self._on_done(job)
                except Exception:
                    self._logger.exception("Suggestion completion callback failed")
