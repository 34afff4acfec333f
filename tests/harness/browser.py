"""Playwright (sync API) on Debian's Chromium, logged in to the test server."""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .server import REPO_ROOT, OctoPrintServer

if TYPE_CHECKING:  # playwright is imported lazily so that core tests never need it
    from playwright.sync_api import Browser, Page

ARTIFACTS_DIR = REPO_ROOT / "test-artifacts"

CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]

# Generous: the first page load compiles all of OctoPrint's (unbundled, debug-free) assets.
UI_TIMEOUT_MS = 60_000
#: Every other page action's limit (the context's default timeout).
ACTION_TIMEOUT_MS = 60_000


def chromium_path() -> str:
    """Debian's Chromium (``make test`` apt-installs it when missing)."""
    for candidate in (
        "/usr/bin/chromium",
        shutil.which("chromium"),
        shutil.which("chromium-browser"),
    ):
        if candidate and Path(candidate).exists():
            return candidate
    raise RuntimeError("Chromium not found: `apt-get install -y chromium` (make test does it)")


def launch_options() -> dict[str, Any]:
    return {"executable_path": chromium_path(), "headless": True, "args": list(CHROMIUM_FLAGS)}


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "screenshot"


def screenshot(page: Page, name: str, full_page: bool = True) -> Path:
    """Save a screenshot of ``page`` as ``test-artifacts/<name>.png`` and return its path."""
    ARTIFACTS_DIR.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS_DIR / (_safe_name(name) + ".png")
    page.screenshot(path=str(path), full_page=full_page)
    return path


def login(page: Page, server: OctoPrintServer, user: str = "admin") -> None:
    """Log in through OctoPrint's own login form and wait until the main UI is up."""
    page.goto(server.base_url + "/login/?redirect=%2F", wait_until="domcontentloaded")
    page.fill("#login-user", user)
    page.fill("#login-password", server.passwords[user])
    page.click("#login-button")
    wait_for_ui(page, server)


def wait_for_ui(page: Page, server: OctoPrintServer) -> None:
    """Wait until OctoPrint's UI has started (view models bound, loading overlay gone)."""
    page.wait_for_url(
        re.compile(re.escape(server.base_url) + r"/(\?.*)?(#.*)?$"), timeout=UI_TIMEOUT_MS
    )
    page.wait_for_selector("#page-container-main", state="visible", timeout=UI_TIMEOUT_MS)
    page.wait_for_selector("#page-container-loading", state="hidden", timeout=UI_TIMEOUT_MS)


def new_logged_in_page(
    browser: Browser,
    server: OctoPrintServer,
    *,
    user: str = "admin",
    language: str | None = None,
    sessions: dict[str, Any] | None = None,
) -> Page:
    """A fresh context (own cookies) with one page, logged in as ``user``.

    ``language="de"`` gives a German UI: the context sends ``Accept-Language: de`` (and the
    browser locale is German).  OctoPrint 1.11.8 picks the locale from, in order, a ``?l10n=``
    query parameter, an ``X-Locale`` header, the user's ``interface.language`` setting, the
    instance default, then ``Accept-Language`` (``octoprint/server/__init__.py`` ``_get_locale``);
    the test users have no language setting, so the browser's language decides, as for a real
    German visitor.

    ``sessions`` (user -> Playwright storage state) lets later pages reuse the first login's
    cookies instead of filling in the login form again; a stale session (a test logged out)
    falls back to the form.
    """
    options: dict[str, Any] = {"viewport": {"width": 1400, "height": 1000}}
    if language:
        options["locale"] = language
        options["extra_http_headers"] = {"Accept-Language": language}
    state = sessions.get(user) if sessions is not None else None
    context = browser.new_context(storage_state=state, **options)
    # A click or a wait gives up after a minute: a page whose main thread a loaded machine
    # starves missed 20 s (a click on the settings button, two Chromiums at load 20); a
    # longer limit costs nothing when the page answers, only a real failure waits longer.
    context.set_default_timeout(ACTION_TIMEOUT_MS)
    page = context.new_page()
    if state is not None:
        page.goto(server.base_url + "/", wait_until="domcontentloaded")
        if "/login" not in page.url:
            wait_for_ui(page, server)
            return page
    login(page, server, user)
    if sessions is not None:
        sessions[user] = context.storage_state()
    return page


def open_tab(page: Page, tab_id: str) -> None:
    """Show the main tab ``#<tab_id>`` (e.g. ``tab_plugin_impression``).

    OctoPrint folds tabs that do not fit into a "tabdrop" menu, so the link may first have to
    be found in that menu.
    """
    link = page.locator(f'#tabs a[href="#{tab_id}"]')
    if not link.is_visible():
        page.click("#tabs .tabdrop > a.dropdown-toggle")
    link.click()
    page.wait_for_selector(f"#{tab_id}", state="visible")


def choose_image(page: Page, name: str) -> None:
    """Open the Impression tab and select the uploaded image ``name`` once its list has it."""
    open_tab(page, "tab_plugin_impression")
    page.wait_for_function(
        "(name) => Array.from(document.querySelectorAll('#impression_image_select option'))"
        ".some((o) => o.value === name)",
        arg=name,
    )
    page.select_option("#impression_image_select", name)


def open_settings(page: Page, section_id: str) -> None:
    """Open the settings dialog on section ``#<section_id>`` (e.g. ``settings_plugin_impression``)."""
    page.click("#navbar_show_settings")
    page.wait_for_selector("#settings_dialog", state="visible")
    page.click(f'#settings_dialog_menu a[href="#{section_id}"]')
    page.wait_for_selector(f"#{section_id}", state="visible")
