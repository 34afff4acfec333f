"""Background jobs the web UI starts and polls by id: one base for previews and suggestions.

A :class:`JobManager` keeps the registry of jobs (the newest finished ones
stay for polling), runs each in a thread of its own that waits for a free
slot, then runs the job in the worker (:mod:`.worker`) under a time limit,
and answers the job's state as a dict.  A kind of job (:mod:`.preview_jobs`,
:mod:`.suggestions`) says only what differs: the worker job it runs and what
it does with the result.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from .worker import WorkerCancelled, WorkerError, WorkerJob

__all__ = ["JOB_TIME_LIMIT_S", "BackgroundJob", "JobManager", "new_job_id"]

#: A job running longer than this is stopped and fails (a Raspberry Pi runs a
#: 200 mm painting's preview in about a minute and a spool suggestion in well
#: under one; anything far beyond it only blocks the queue).
JOB_TIME_LIMIT_S = 300.0
#: How often a job waiting for its slot looks for a cancel.
_SLOT_POLL_S = 0.2


def new_job_id() -> str:
    return uuid.uuid4().hex


@dataclass
class BackgroundJob:
    """A job's state as the API reports it."""

    id: str
    status: str = "queued"  # queued → running → done | failed | cancelled
    progress: float = 0.0
    error: str | None = None
    result: dict[str, Any] | None = None
    finished_at: float | None = None
    worker: WorkerJob | None = field(default=None, repr=False)
    cancel_requested: bool = False

    def as_dict(self) -> dict[str, Any]:
        """The job's state; a queued job reads as running (the client need not tell them apart)."""
        return {
            "job": self.id,
            "status": "running" if self.status == "queued" else self.status,
            "progress": round(self.progress, 4),
            "error": self.error,
            "result": self.result,
        }


J = TypeVar("J", bound=BackgroundJob)


class JobManager(Generic[J]):
    """Starts, tracks and cancels jobs of one kind; at most ``slots`` run at a time.

    Parameters
    ----------
    logger
        The plugin logger.
    on_done
        Called with the finished job (from its thread); its exceptions are logged.
    time_limit_s
        Longest run of one job (:data:`JOB_TIME_LIMIT_S`).
    """

    #: What the log lines and the time-limit error call a job of this kind.
    noun = "job"
    #: Jobs running at the same time.
    slots = 1
    #: Finished jobs kept for polling.
    keep_finished = 16

    def __init__(
        self,
        logger: logging.Logger,
        on_done: Callable[[J], None] | None = None,
        time_limit_s: float = JOB_TIME_LIMIT_S,
    ) -> None:
        self._logger = logger
        self._on_done = on_done
        self.time_limit_s = time_limit_s
        self._jobs: OrderedDict[str, J] = OrderedDict()
        self._lock = threading.Lock()
        self._slots = threading.BoundedSemaphore(self.slots)

    # ------------------------------------------------------------------ what a kind says

    def _worker_job(self, job: J, request: dict[str, Any]) -> WorkerJob:
        """The worker job that computes ``job`` (progress goes to :meth:`_progress`)."""
        raise NotImplementedError

    def _finished(self, job: J, result: dict[str, Any], request: dict[str, Any]) -> None:
        """Store a successful run's result in ``job`` (by default, as it is)."""
        job.result = result

    # ------------------------------------------------------------------ the registry

    def get(self, job_id: str) -> J | None:
        with self._lock:
            return self._jobs.get(job_id)

    def cancel(self, job_id: str) -> J | None:
        """Cancel a job (queued or running); ``None`` for an unknown id."""
        with self._lock:
            job = self._jobs.get(job_id)
            if job is None:
                return None
            job.cancel_requested = True
            worker = job.worker
        if worker is not None:
            worker.cancel()
        return job

    def shutdown(self) -> None:
        """Cancel every job (OctoPrint is stopping)."""
        with self._lock:
            jobs = list(self._jobs.values())
        for job in jobs:
            job.cancel_requested = True
            if job.worker is not None:
                job.worker.cancel()

    def _remember(self, job: J) -> None:
        with self._lock:
            self._jobs[job.id] = job
            finished = [j for j in self._jobs.values() if j.finished_at is not None]
            for old in finished[: max(0, len(finished) - self.keep_finished)]:
                self._jobs.pop(old.id, None)

    def _start(self, job: J, request: dict[str, Any]) -> J:
        """Register ``job`` and run it in a thread of its own."""
        self._remember(job)
        threading.Thread(
            target=self._run,
            args=(job, request),
            name=f"impression-{self.noun}-{job.id[:8]}",
            daemon=True,
        ).start()
        return job

    # ------------------------------------------------------------------ one run

    @staticmethod
    def _progress(job: J) -> Callable[[float], None]:
        def on_progress(fraction: float) -> None:
            job.progress = max(job.progress, min(1.0, fraction))

        return on_progress

    def _run(self, job: J, request: dict[str, Any]) -> None:
        worker = self._worker_job(job, request)
        with self._lock:
            job.worker = worker
        # Set by the time limit's timer; the cancel it causes then fails the job.
        expired = _CancellingEvent(worker)
        try:
            result = self._run_in_slot(job, worker, expired)
            self._finished(job, result, request)
            job.progress = 1.0
            job.status = "done"
        except WorkerCancelled:
            if expired.is_set() and not job.cancel_requested:
                job.status = "failed"
                job.error = (
                    f"the {self.noun} took longer than {self.time_limit_s:g} s and was stopped"
                )
            else:
                job.status = "cancelled"
        except WorkerError as exc:
            job.status, job.error = "failed", str(exc)
        except Exception as exc:
            self._logger.exception("%s job %s failed", self.noun.capitalize(), job.id)
            job.status, job.error = "failed", f"internal error ({type(exc).__name__})"
        finally:
            job.finished_at = time.monotonic()
            job.worker = None
            if self._on_done is not None:
                try:
                    self._on_done(job)
                except Exception:
                    self._logger.exception("%s completion callback failed", self.noun.capitalize())

    def _run_in_slot(self, job: J, worker: WorkerJob, expired: _CancellingEvent) -> dict[str, Any]:
        """Wait for a slot (or a cancel), then run ``worker`` under the time limit."""
        while not self._slots.acquire(timeout=_SLOT_POLL_S):
            if job.cancel_requested:
                raise WorkerCancelled()
        try:
            if job.cancel_requested:
                raise WorkerCancelled()
            job.status = "running"
            started = time.monotonic()
            limit = threading.Timer(self.time_limit_s, expired.set)
            limit.daemon = True
            limit.start()
            try:
                result = worker.run()
            finally:
                limit.cancel()
            self._logger.info("%s took %.1f s", self._describe(job), time.monotonic() - started)
            return result
        finally:
            self._slots.release()

    def _describe(self, job: J) -> str:
        """How the log line of a finished run names the job."""
        return self.noun.capitalize()


class _CancellingEvent(threading.Event):
    """An event that cancels a worker job when set (the time limit)."""

    def __init__(self, worker: WorkerJob) -> None:
        super().__init__()
        self._worker = worker

    def set(self) -> None:
        super().set()
        self._worker.cancel()
