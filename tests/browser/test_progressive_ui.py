"""The progressive preview in a real Chromium: the plan shows before the predicted print,
and the Preview button cancels a running preview."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from harness import screenshot
from harness.browser import choose_image, wait_for_ui
from harness.server_helpers import photograph

TIMEOUT_MS = 180_000

# Every 20 ms: the page time at which the plan, the toolpath canvas's layers and the
# predicted print first appeared, and whether the predicted print was there with the plan.
WATCH_JS = """
() => {
    const seen = {};
    window.__impressionSeen = seen;
    const shown = (sel) => { const i = document.querySelector(sel);
        return !!(i && i.getAttribute('src') && $(i).is(':visible')); };
    const timer = setInterval(() => {
        const now = performance.now();
        if (seen.plan === undefined && shown('img.impression-plan')) {
            seen.plan = now;
            seen.predictedWithPlan = shown('img.impression-predicted');
            seen.stageWithPlan = document.querySelector('.impression-progress small').innerText;
            seen.stageNameWithPlan = document.querySelector('.impression-stage').innerText;
        }
        if (seen.layers === undefined && document.querySelectorAll(
            '.impression-layer-select option').length) seen.layers = now;
        if (seen.predicted === undefined && shown('img.impression-predicted')) {
            seen.predicted = now;
            clearInterval(timer);
        }
    }, 20);
}
"""


@pytest.fixture
def photo_name(octoprint_server: Any, tmp_path: Path) -> Iterator[str]:
    """A photograph big enough that its preview takes seconds (coffee, 600 × 400 px)."""
    name = f"progressive-{uuid.uuid4().hex[:8]}.png"
    octoprint_server.upload(photograph(tmp_path / name, size=(600, 400), name="coffee"), name=name)
    yield name
    octoprint_server.delete_file(name)


def _choose(page: Any, name: str, width_mm: str) -> None:
    choose_image(page, name)
    page.fill("#impression_job_width", width_mm)
    page.dispatch_event("#impression_job_width", "change")


def test_the_plan_shows_before_the_predicted_print(
    page: Any, octoprint_server: Any, photo_name: str
) -> None:
    _choose(page, photo_name, "120")
    page.evaluate(WATCH_JS)
    page.click(".impression-preview-button")
    page.wait_for_function(
        "() => window.__impressionSeen.predicted !== undefined", timeout=TIMEOUT_MS
    )
    seen = page.evaluate("() => window.__impressionSeen")
    assert seen["plan"] < seen["layers"] <= seen["predicted"], seen
    assert seen["predictedWithPlan"] is False, seen
    # while the plan was on screen the bar named the stage being computed after it
    assert seen["stageNameWithPlan"] in ("Toolpaths", "G-code file"), seen
    assert "%" in seen["stageWithPlan"], seen
    page.wait_for_function(
        "() => document.querySelector('.impression-preview-button').innerText.trim() === 'Preview'",
        timeout=TIMEOUT_MS,
    )
    assert not page.locator(".impression-progress").first.is_visible()
    assert page.locator(".impression-stats-table").inner_text()
    screenshot(page, "progressive-preview-done")


def test_pressing_preview_again_cancels_it(
    page: Any, octoprint_server: Any, photo_name: str
) -> None:
    _choose(page, photo_name, "170")
    button = page.locator(".impression-preview-button")
    button.click()
    page.wait_for_function(
        "() => document.querySelector('.impression-preview-button').innerText.trim() === 'Cancel'"
        " && document.querySelector('.impression-progress small').innerText.includes('%')"
    )
    assert button.is_enabled()
    button.click()
    error = page.locator(".impression-error")
    error.wait_for(state="visible", timeout=60_000)
    assert "cancelled" in error.inner_text()
    page.wait_for_function(
        "() => document.querySelector('.impression-preview-button').innerText.trim() === 'Preview'"
    )
    assert button.is_enabled()
    assert not page.locator("img.impression-predicted").is_visible()


def test_cancel_pressed_before_the_server_answers_cancels_the_preview(
    page: Any, octoprint_server: Any, photo_name: str
) -> None:
    """The preview's answer (its job id) held back, as a cold worker or a slow network
    does for seconds: Cancel pressed meanwhile still cancels the job once it is known."""
    jobs: list[str] = []

    def hold_answer(route: Any) -> None:
        body = route.request.post_data or ""
        if route.request.method != "POST" or '"command":"preview"' not in body.replace(" ", ""):
            route.continue_()
            return
        response = route.fetch()
        jobs.append(response.json()["job"])
        page.click(".impression-preview-button")  # Cancel, before the tab knows the job
        route.fulfill(response=response)

    _choose(page, photo_name, "170")
    page.route("**/api/plugin/impression", hold_answer)
    try:
        page.click(".impression-preview-button")
        error = page.locator(".impression-error")
        error.wait_for(state="visible", timeout=60_000)
        assert "cancelled" in error.inner_text()
    finally:
        page.unroute("**/api/plugin/impression")
    assert len(jobs) == 1
    status = octoprint_server.api("GET", "/api/plugin/impression", params={"job": jobs[0]})
    assert status.json()["status"] == "cancelled", status.json()


def test_the_file_lists_preview_button_pressed_twice_starts_one_preview(
    page: Any, octoprint_server: Any, photo_name: str
) -> None:
    """A second press while the preview runs follows it: no second job queues behind it."""
    previews: list[str] = []

    def seen(request: Any) -> None:
        if request.method == "POST" and '"command":"preview"' in (
            (request.post_data or "").replace(" ", "")
        ):
            previews.append(request.url)

    page.reload()
    wait_for_ui(page, octoprint_server)
    page.on("request", seen)
    entry = page.locator("#files .gcode_files .entry", has_text=photo_name)
    entry.wait_for()
    entry.locator(".btn-impression-preview").click()
    page.locator("#tab_plugin_impression").wait_for(state="visible")
    page.wait_for_function(
        "() => document.querySelector('.impression-preview-button').innerText.trim() === 'Cancel'"
    )
    entry.locator(".btn-impression-preview").click()
    page.locator(".impression-panels").wait_for(state="visible", timeout=TIMEOUT_MS)
    page.wait_for_function(
        "() => document.querySelector('.impression-preview-button').innerText.trim() === 'Preview'",
        timeout=TIMEOUT_MS,
    )
    assert len(previews) == 1, previews


def test_previewing_another_image_cancels_the_running_preview(
    page: Any, octoprint_server: Any, photo_name: str, uploaded_image: str
) -> None:
    """The file list's preview button on another image while a preview runs: the running
    one is cancelled, not left to hold the worker while the new one waits behind it."""
    page.reload()
    wait_for_ui(page, octoprint_server)
    _choose(page, photo_name, "170")
    with page.expect_response(
        lambda r: (
            r.request.method == "POST"
            and '"command":"preview"' in (r.request.post_data or "").replace(" ", "")
        )
    ) as first:
        page.click(".impression-preview-button")
    job = first.value.json()["job"]
    page.wait_for_function(
        "() => document.querySelector('.impression-progress small').innerText.includes('%')"
    )

    entry = page.locator("#files .gcode_files .entry", has_text=uploaded_image)
    # below the first entry, outside the file list's scroll pane: a script's click
    entry.locator(".btn-impression-preview").dispatch_event("click")
    page.locator(".impression-panels").wait_for(state="visible", timeout=TIMEOUT_MS)
    page.wait_for_function(
        "(name) => document.querySelector('img.impression-original').src.includes(name)",
        arg=uploaded_image,
        timeout=TIMEOUT_MS,
    )
    assert page.locator("#impression_image_select").input_value() == uploaded_image

    # The tab asks for the cancel; the worker may take a moment to stop.
    def ended() -> dict[str, Any] | None:
        r = octoprint_server.api("GET", "/api/plugin/impression", params={"job": job})
        body = r.json()
        return body if body["status"] != "running" else None

    status = octoprint_server.wait_for(ended, timeout=30)
    assert status and status["status"] == "cancelled", status
