"""Preview jobs: run in the worker, polled by id, cached per file and settings.

A preview is the whole pipeline up to the toolpath (no G-code file); it runs
in a child process like slicing (:mod:`.worker`), never on the request thread.
Results are cached by the file's identity (path, inode, size, times) and the job's
complete settings, least recently used first out, under a byte cap.

A preview is progressive: the worker hands over each part of the result as
soon as it exists (the colour plan first, then the toolpaths, the figures,
the compared intents and the predicted print; :data:`PARTS`), and a running
job's status carries the parts that are ready (``parts``) and names the stage
being computed (``stage``).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Any

from .job_manager import JOB_TIME_LIMIT_S, BackgroundJob, JobManager, new_job_id
from .recent_jobs import RecentItems, job_key
from .worker import WarmWorker, WorkerJob

__all__ = ["PreviewCache", "PreviewJob", "PreviewManager"]

#: Bytes of cached preview results kept in memory (JSON size).
CACHE_CAP_BYTES = 64 * 1024 * 1024
#: Finished jobs kept for polling.
_KEEP_FINISHED = 64
#: Previews computed at the same time (each one is a full pipeline run).
_MAX_CONCURRENT = 1
#: A preview running longer than this is stopped and fails.
PREVIEW_TIME_LIMIT_S = JOB_TIME_LIMIT_S
#: The parts of a preview in the order they become ready (``core.preview_payload.PARTS``).
PARTS = ("plan", "toolpath", "stats", "intents", "predicted")


def cache_key(
    abs_path: str, settings_tree: dict[str, Any], options: dict[str, Any] | None = None
) -> str:
    """Key of a preview: the file's identity, the complete settings and the job's options."""
    return job_key(abs_path, settings_tree, {"options": options or {}})


class PreviewCache(RecentItems[dict[str, Any]]):
    """Preview results, least recently used out under a total byte cap (their JSON size)."""

    def __init__(self, cap_bytes: int = CACHE_CAP_BYTES) -> None:
        super().__init__(cap_bytes, lambda value: len(json.dumps(value, separators=(",", ":"))))

    def put(self, key: str, value: dict[str, Any]) -> None:
        """Keep ``value`` under ``key`` (nothing if it is bigger than the cap)."""
        self.keep(key, value)

    @property
    def size_bytes(self) -> int:
        return self.used


@dataclass
class PreviewJob(BackgroundJob):
    key: str = ""
    source_path: str | None = None
    #: The parts of the result that are ready, by name (see :data:`PARTS`).
    parts: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: The parts this job makes (no ``intents`` without ``compare_intents``).
    expected: tuple[str, ...] = PARTS

    def as_dict(self, have: Collection[str] = ()) -> dict[str, Any]:
        """The job's state; while running, the ready parts except those in ``have``."""
        body = super().as_dict()
        if body["status"] == "running":
            parts = dict(self.parts)  # a snapshot: the worker thread adds to it
            body["ready"] = [name for name in self.expected if name in parts]
            body["parts"] = {k: v for k, v in parts.items() if k not in have}
            body["stage"] = next((n for n in self.expected if n not in parts), "predicted")
        return body


class PreviewManager(JobManager[PreviewJob]):
    """Starts, tracks and caches preview jobs.

    Parameters
    ----------
    on_done
        Called with the finished job (from its worker thread).
    logger
        The plugin logger.
    time_limit_s
        Longest run of one preview (:data:`PREVIEW_TIME_LIMIT_S`).
    warm
        The warm worker previews run in (the plugin shares one between previews,
        the settings swatches and calibration); by default one of its own.
    on_part
        Called with the job and the part's name when a part is ready (from
        the job's thread).
    """

    noun = "preview"
    slots = _MAX_CONCURRENT
    keep_finished = _KEEP_FINISHED

    def __init__(
        self,
        on_done: Callable[[PreviewJob], None],
        logger: logging.Logger,
        time_limit_s: float = PREVIEW_TIME_LIMIT_S,
        warm: WarmWorker | None = None,
        on_part: Callable[[PreviewJob, str], None] | None = None,
    ) -> None:
        super().__init__(logger, on_done, time_limit_s)
        self._on_part = on_part
        self.cache = PreviewCache()
        # Previews come in bursts (a slider moved); keep their child warm.
        self.warm = warm if warm is not None else WarmWorker()

    def submit(
        self,
        abs_path: str,
        settings_tree: dict[str, Any],
        source: dict[str, Any],
        options: dict[str, Any] | None = None,
    ) -> PreviewJob:
        """Start a preview, or answer it from the cache (status ``done`` at once).

        ``options`` are the preview job's own arguments beside the settings
        (``compare_intents``: also plan the other rendering intent).
        """
        options = dict(options or {})
        key = cache_key(abs_path, settings_tree, options)
        job = PreviewJob(id=new_job_id(), key=key, source_path=source.get("path"))
        if not options.get("compare_intents"):
            job.expected = tuple(p for p in PARTS if p != "intents")
        # The newest preview of a file replaces those still waiting for it: when a
        # slider moves repeatedly only its last position matters.
        with self._lock:
            for older in self._jobs.values():
                if older.status == "queued" and older.source_path == job.source_path:
                    older.cancel_requested = True
        cached = self.cache.get(key)
        if cached is not None:
            job.status, job.progress = "done", 1.0
            job.result = dict(cached, source=source)
            job.finished_at = time.monotonic()
            self._remember(job)
            return job
        request = {**options, "image": abs_path, "settings": settings_tree}
        return self._start(job, {"worker": request, "source": source})

    def keep_warm(self) -> None:
        """The Impression tab is open: keep the worker warm (started and loaded) for its previews."""
        self.warm.keep_warm()

    def shutdown(self) -> None:
        super().shutdown()
        self.warm.close()

    # ------------------------------------------------------------------ internals

    def _worker_job(self, job: PreviewJob, request: dict[str, Any]) -> WorkerJob:
        def on_part(name: str, data: dict[str, Any]) -> None:
            job.parts[name] = data
            if self._on_part is not None:
                try:
                    self._on_part(job, name)
                except Exception:
                    self._logger.exception("Preview part callback failed")

        return WorkerJob(
            "preview",
            request["worker"],
            on_progress=self._progress(job),
            warm=self.warm,
            on_part=on_part,
        )

    def _finished(self, job: PreviewJob, result: dict[str, Any], request: dict[str, Any]) -> None:
        self.cache.put(job.key, result)
        job.result = dict(result, source=request["source"])
        job.parts = {}  # the result holds them all

    def _describe(self, job: PreviewJob) -> str:
        return f"Preview of {job.source_path}"
