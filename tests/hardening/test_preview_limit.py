"""The preview time limit: a preview running too long is stopped and fails readably."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

from harness.server_helpers import photograph
from octoprint_impression.core.config import settings_from_dict, settings_to_dict
from octoprint_impression.preview_jobs import PREVIEW_TIME_LIMIT_S, PreviewManager


def test_a_preview_over_the_time_limit_fails_and_stops_its_worker(tmp_path: Path) -> None:
    big = photograph(tmp_path / "big.png", size=(1200, 1200))
    done = threading.Event()
    manager = PreviewManager(lambda job: done.set(), logging.getLogger("test"), time_limit_s=1.0)
    try:
        tree = settings_to_dict(settings_from_dict({"placement": {"width_mm": 180}}))
        started = time.monotonic()
        job = manager.submit(str(big), tree, {"path": "big.png"})
        assert done.wait(60), job.as_dict()
        elapsed = time.monotonic() - started
        body = job.as_dict()
        assert body["status"] == "failed", body
        assert "longer than 1 s" in body["error"], body
        assert elapsed < 1.0 + 15, elapsed  # the cancel grace period at most
        # The warm child answered the cancel and is idle again, or was replaced: a small
        # preview right after runs normally.
        done.clear()
        small = photograph(tmp_path / "small.png", size=(64, 64))
        tree = settings_to_dict(settings_from_dict({"placement": {"width_mm": 10}}))
        manager.time_limit_s = PREVIEW_TIME_LIMIT_S
        job = manager.submit(str(small), tree, {"path": "small.png"})
        assert done.wait(60) and job.as_dict()["status"] == "done", job.as_dict()
    finally:
        manager.shutdown()
