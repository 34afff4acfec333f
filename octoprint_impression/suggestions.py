"""Spool-suggestion jobs: run in the worker process, polled by id.

"Which filaments should I load?" plans one picture for thousands of spool
sets (:mod:`.core.suggest`); like a preview it runs in a child process
(:mod:`.worker`), never in OctoPrint's own, one at a time.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .job_manager import JOB_TIME_LIMIT_S, BackgroundJob, JobManager, new_job_id
from .worker import WarmWorker, WorkerJob

__all__ = ["SuggestionJob", "SuggestionManager"]


@dataclass
class SuggestionJob(BackgroundJob):
    """One spool suggestion; its ``result`` is :func:`~.core.suggest.suggestion_to_dict`'s."""


class SuggestionManager(JobManager[SuggestionJob]):
    """Starts and tracks suggestion jobs, one at a time.

    A job runs in the warm worker child when it is free (no Python and numeric stack to
    start, and the picture a preview of the file prepared is there), else in a child of
    its own; nothing waits behind it, as behind a slice.
    """

    noun = "suggestion"

    def __init__(
        self,
        logger: logging.Logger,
        on_done: Callable[[SuggestionJob], None] | None = None,
        time_limit_s: float = JOB_TIME_LIMIT_S,
        warm: WarmWorker | None = None,
    ) -> None:
        super().__init__(logger, on_done, time_limit_s)
        self.warm = warm

    def submit(self, request: dict[str, Any]) -> SuggestionJob:
        """Start a job for ``{"image", "settings", "inlets", "top"}``."""
        return self._start(SuggestionJob(id=new_job_id()), request)

    def _worker_job(self, job: SuggestionJob, request: dict[str, Any]) -> WorkerJob:
        return WorkerJob(
            "suggest", request, on_progress=self._progress(job), warm=self.warm, wait_for_warm=False
        )

    def _describe(self, job: SuggestionJob) -> str:
        return "Spool suggestion"
