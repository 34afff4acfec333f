"""Spool-suggestion jobs: run in the worker process, polled by id.

"Which filaments should I load?" plans one picture for thousands of spool
sets (:mod:`.core.suggest`); like a preview it runs in a child process
(:mod:`.worker`), never in OctoPrint's own, one at a time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .job_manager import BackgroundJob, JobManager, new_job_id
from .worker import WorkerJob

__all__ = ["SuggestionJob", "SuggestionManager"]


@dataclass
class SuggestionJob(BackgroundJob):
    """One spool suggestion; its ``result`` is :func:`~.core.suggest.suggestion_to_dict`'s."""


class SuggestionManager(JobManager[SuggestionJob]):
    """Starts and tracks suggestion jobs (one runs at a time, each in a child of its own)."""

    noun = "suggestion"

    def submit(self, request: dict[str, Any]) -> SuggestionJob:
        """Start a job for ``{"image", "settings", "inlets", "top"}``."""
        return self._start(SuggestionJob(id=new_job_id()), request)

    def _worker_job(self, job: SuggestionJob, request: dict[str, Any]) -> WorkerJob:
        return WorkerJob("suggest", request, on_progress=self._progress(job))

    def _describe(self, job: SuggestionJob) -> str:
        return "Spool suggestion"
