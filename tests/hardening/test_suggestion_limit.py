"""The suggestion jobs share the preview's job base: over the time limit a suggestion fails
readably (it does not read as cancelled), and a suggestion within it returns its sets."""

from __future__ import annotations

import dataclasses
import logging
import threading
from pathlib import Path

from harness.server_helpers import photograph
from octoprint_impression.core.config import settings_from_dict, settings_to_dict
from octoprint_impression.core.starter_spools import STARTER_SPOOLS
from octoprint_impression.suggestions import SuggestionManager


def _request(image: Path, width_mm: float) -> dict:
    settings = settings_from_dict({"placement": {"width_mm": width_mm}})
    settings = dataclasses.replace(settings, spools=STARTER_SPOOLS)
    return {"image": str(image), "settings": settings_to_dict(settings), "inlets": 3, "top": 2}


def test_a_suggestion_over_the_time_limit_fails_and_one_within_it_ranks_sets(
    tmp_path: Path,
) -> None:
    done = threading.Event()
    manager = SuggestionManager(logging.getLogger("test"), lambda job: done.set(), 0.5)
    try:
        big = photograph(tmp_path / "big.png", size=(1200, 1200))
        job = manager.submit(_request(big, 180))
        assert done.wait(60), job.as_dict()
        body = job.as_dict()
        assert body["status"] == "failed", body
        assert body["error"] == "the suggestion took longer than 0.5 s and was stopped", body
        assert manager.get(job.id) is job  # still there for the client's next poll

        done.clear()
        manager.time_limit_s = 300.0
        small = photograph(tmp_path / "small.png", size=(64, 64))
        job = manager.submit(_request(small, 20))
        assert done.wait(120), job.as_dict()
        body = job.as_dict()
        assert body["status"] == "done" and body["progress"] == 1, body
        assert len(body["result"]["sets"]) == 2, body
    finally:
        manager.shutdown()
