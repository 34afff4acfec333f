"""Shared fixtures: a real OctoPrint server (session) and Playwright pages logged in to it.

Fixtures
--------
octoprint_server (session)
    :class:`harness.OctoPrintServer`: ``base_url``, ``basedir``, ``log_path``, ``admin_key``,
    ``user_key``, ``nobody_key``, ``passwords``; helpers ``api``, ``upload``, ``slice``,
    ``file_info``, ``wait_for_file``, ``download``, ``delete_file``, ``connect_printer``,
    ``printer_state``, ``job_state``, ``wait_for``, ``log_tail``.
browser (session)
    A Playwright ``Browser`` (Debian's /usr/bin/chromium, headless).
open_page (function)
    Factory ``open_page(user="admin", language=None) -> Page``: a fresh context logged in.
page / page_de (function)
    A page logged in as admin, with an English / German UI.
screenshot
    ``screenshot(page, name)`` saving ``test-artifacts/<name>.png``.

Tests that use the server or a browser are marked ``server`` / ``browser`` automatically.
When such a test fails, the report gets the tail of octoprint.log, and every open page is
saved to ``test-artifacts/<test name>-<n>.png``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from harness import OctoPrintServer
from harness import screenshot as _screenshot
from harness.browser import launch_options, new_logged_in_page

_server: OctoPrintServer | None = None

BROWSER_FIXTURES = {"browser", "open_page", "page", "page_de"}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        names = set(getattr(item, "fixturenames", ()))
        if names & BROWSER_FIXTURES:
            item.add_marker(pytest.mark.browser)
        if "octoprint_server" in names or names & BROWSER_FIXTURES:
            item.add_marker(pytest.mark.server)


#: Groups the browser files are dealt into (scripts/test_suite.sh sets it with TEST_JOBS
#: above 2): one Chromium per group renders at a time.
BROWSER_GROUPS_ENV = "IMPRESSION_BROWSER_GROUPS"


def browser_groups(files: list[Path], groups: int) -> dict[str, int]:
    """Browser test files -> group: the largest file first into the lightest group.

    A file's size stands in for its run time (its tests each load OctoPrint's UI), so the
    groups come out about as long as each other; the same files give the same groups.
    """
    load = [0] * max(1, groups)
    out = {}
    for path in sorted(files, key=lambda p: (-p.stat().st_size, p.name)):
        g = load.index(min(load))
        load[g] += path.stat().st_size
        out[f"tests/browser/{path.name}"] = g
    return out


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config: pytest.Config, log: Any) -> Any:
    """``--dist loadfile`` (scripts/test_suite.sh) with the browser tests in few groups.

    A file's tests stay on one worker, in order, with its module fixtures; the browser tests
    share one worker (``IMPRESSION_BROWSER_GROUPS`` > 1: that many), so one Chromium renders
    at a time per group while the other workers run the rest (two at once on two cores made
    a page miss its 20 s click timeout under load).
    """
    if config.getvalue("dist") != "loadfile":
        return None
    from xdist.scheduler import LoadFileScheduling

    files = sorted((Path(__file__).parent / "browser").glob("test_*.py"))
    groups = browser_groups(files, int(os.environ.get(BROWSER_GROUPS_ENV) or 1))

    class BrowserTogether(LoadFileScheduling):
        def _split_scope(self, nodeid: str) -> str:
            path = nodeid.split("::", 1)[0]
            if path.startswith("tests/browser/"):
                return f"tests/browser#{groups.get(path, 0)}"
            return path

    return BrowserTogether(config, log)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[Any]) -> Iterator[None]:
    outcome = yield
    report = outcome.get_result()
    setattr(item, "rep_" + report.when, report)
    if (
        report.failed
        and _server is not None
        and "octoprint_server" in getattr(item, "fixturenames", ())
    ):
        report.sections.append(("OctoPrint log (tail)", _server.log_tail(60)))


@pytest.fixture(scope="session")
def octoprint_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[OctoPrintServer]:
    global _server
    server = OctoPrintServer(tmp_path_factory.mktemp("octoprint-basedir"))
    server.start()
    _server = server
    try:
        yield server
    finally:
        _server = None
        server.stop()


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(**launch_options())
        try:
            yield chromium
        finally:
            chromium.close()


@pytest.fixture(scope="session")
def _browser_sessions() -> dict[str, Any]:
    """Logged-in storage states by user name, shared by all pages of the session."""
    return {}


@pytest.fixture
def open_page(
    request: pytest.FixtureRequest,
    browser: Any,
    octoprint_server: OctoPrintServer,
    _browser_sessions: dict[str, Any],
) -> Iterator[Callable[..., Any]]:
    pages: list[Any] = []

    def _open(user: str = "admin", language: str | None = None) -> Any:
        page = new_logged_in_page(
            browser, octoprint_server, user=user, language=language, sessions=_browser_sessions
        )
        pages.append(page)
        return page

    yield _open

    failed = any(
        getattr(getattr(request.node, "rep_" + when, None), "failed", False)
        for when in ("setup", "call")
    )
    for n, page in enumerate(pages):
        if failed:
            try:
                _screenshot(page, f"{request.node.name}-{n}")
            except Exception:  # a crashed page must not hide the real failure
                pass
        page.context.close()


@pytest.fixture
def page(open_page: Callable[..., Any]) -> Any:
    """A page logged in to the test server as admin (English UI)."""
    return open_page()


@pytest.fixture
def page_de(open_page: Callable[..., Any]) -> Any:
    """A page logged in as admin with a German UI (browser language ``de``)."""
    return open_page(language="de")


@pytest.fixture
def screenshot() -> Callable[..., Any]:
    """``screenshot(page, name) -> Path`` saving ``test-artifacts/<name>.png``."""
    return _screenshot
