"""'The loaded filaments cannot make this picture' in Chromium, with the suggestion one click away.

A real OctoPrint and a real headless Chromium, the palette a new user has
(cyan, magenta and yellow) and no spools listed: the preview of a landscape
says its lightness is squeezed and its sky and mountains print in colour,
with the figures, and one click ranks the starter spool list, marked as a
starting point.
"""

from __future__ import annotations

import re
import uuid
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from harness.browser import choose_image, wait_for_ui
from harness.landscape import landscape_rgb
from harness.ui_helpers import save_plugin_settings
from octoprint_impression.core.config import Settings, settings_to_dict

PREVIEW_TIMEOUT_MS = 180_000


def test_cmy_landscape_warns_and_one_click_suggests_starter_spools(
    page: Any, octoprint_server: Any, restore_settings: dict[str, Any], tmp_path: Path
) -> None:
    # The defaults' palette (cyan, magenta, yellow) and image settings, no spools.
    defaults = settings_to_dict(Settings())
    tree = {"spools": [], "palette": defaults["palette"], "image": defaults["image"]}
    response = save_plugin_settings(octoprint_server, tree)
    assert response.status_code == 200, response.text
    photo = tmp_path / "landscape.jpg"
    Image.fromarray(np.rint(landscape_rgb() * 255).astype(np.uint8)).save(photo, quality=92)
    name = f"landscape-{uuid.uuid4().hex[:8]}.jpg"
    octoprint_server.upload(photo, name=name)
    try:
        page.reload()  # the page's settings: the palette and spools just stored
        wait_for_ui(page, octoprint_server)
        choose_image(page, name)
        page.fill("#impression_job_width", "40")
        page.click(".impression-preview-button")
        warning = page.locator("#impression_fit_warning")
        warning.wait_for(state="visible", timeout=PREVIEW_TIMEOUT_MS)
        text = warning.inner_text()
        assert "cannot make this picture" in text
        # The figures: the picture's range and the plan's, narrower at both ends.
        m = re.search(r"range (\d+)–(\d+) becomes (\d+)–(\d+)", text)
        assert m, text
        lo, hi, plo, phi = (int(v) for v in m.groups())
        assert hi - lo >= 70 and plo > lo + 15 and phi < hi
        assert "print in colour" in text

        warning.locator(".impression-fit-suggest").click()
        rows = page.locator("#impression_spools_tab .impression-suggestion")
        rows.first.wait_for(timeout=PREVIEW_TIMEOUT_MS)
        assert page.locator(".impression-suggest-starter").is_visible()
        first = rows.first.locator(".impression-suggestion-spools").inner_text()
        assert "(starter)" in first
        # A light filament is what the sky needed.
        assert "White" in first or "grey" in first, first
    finally:
        octoprint_server.delete_file(name)
