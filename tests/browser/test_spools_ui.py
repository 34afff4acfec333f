"""The spool list, the Paper's six preset and "Which filaments should I load?" in Chromium.

A real OctoPrint and a real headless Chromium: spools typed into the settings are
stored, the Impression tab ranks them for an image painted in three of their
colours (the planted set comes first), and one click stores that set as the palette.
"""

from __future__ import annotations

import uuid
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from harness.browser import open_settings, open_tab, wait_for_ui
from harness.ui_helpers import docs_screenshot, plugin_settings

SPOOLS = [
    ("Cyan", "#00a0e0"),
    ("Magenta", "#e0007a"),
    ("Yellow", "#ffe000"),
    ("Green", "#20a040"),
    ("Orange", "#f07818"),
    ("Navy", "#1a2350"),
]
PLANTED = ("Green", "Orange", "Navy")


def _planted_png(path: Path) -> Path:
    hexes = dict(SPOOLS)
    img = np.zeros((40, 120, 3), np.uint8)
    for i, name in enumerate(PLANTED):
        h = hexes[name]
        img[:, i * 40 : (i + 1) * 40] = [int(h[j : j + 2], 16) for j in (1, 3, 5)]
    Image.fromarray(img).save(path)
    return path


def test_spools_suggestion_and_loading_a_set(
    page: Any, octoprint_server: Any, restore_settings: dict[str, Any], tmp_path: Path
) -> None:
    name = f"spools-{uuid.uuid4().hex[:8]}.png"
    octoprint_server.upload(_planted_png(tmp_path / "planted.png"), name=name)
    try:
        open_settings(page, "settings_plugin_impression")
        for spool_name, hex_colour in SPOOLS:
            page.click("#impression_spools_settings .impression-add-spool")
            row = page.locator("#impression_spools_settings .impression-spool").last
            row.locator(".impression-spool-name").fill(spool_name)
            row.locator(".impression-spool-color").fill(hex_colour)
        page.select_option("#impression_setting_image_intent", "colorimetric")
        page.click('#settings_dialog [data-test-id="settings-save"]')
        page.locator("#settings_dialog").wait_for(state="hidden")
        stored = plugin_settings(octoprint_server)
        assert [(s["name"], s["color"]) for s in stored["spools"]] == SPOOLS
        assert stored["image"]["intent"] == "colorimetric"

        page.reload()
        wait_for_ui(page, octoprint_server)
        open_tab(page, "tab_plugin_impression")
        page.select_option("#impression_image_select", name)
        page.select_option("#impression_suggest_inlets", "3")
        page.click("#impression_spools_tab .impression-suggest-button")
        rows = page.locator("#impression_spools_tab .impression-suggestion")
        rows.first.wait_for(timeout=120_000)
        assert rows.count() == 5
        first = rows.first.locator(".impression-suggestion-spools").inner_text()
        assert all(n in first for n in PLANTED), first
        assert float(rows.first.locator(".impression-suggestion-de").inner_text()) < 1.5
        assert rows.first.locator("img").get_attribute("src").startswith("data:image/png")
        docs_screenshot(page, "suggest-spools")

        rows.first.locator(".impression-load-set").click()
        page.locator(".ui-pnotify", has_text="Palette loaded").wait_for()
        palette = plugin_settings(octoprint_server)["palette"]
        assert sorted(i["name"] for i in palette["inlets"]) == sorted(PLANTED)

        # The Paper's six preset: mode nearest, every inlet and every 50/50 pair.
        page.reload()
        wait_for_ui(page, octoprint_server)
        open_settings(page, "settings_plugin_impression")
        page.click("#impression_spools_settings .impression-papers-six")
        page.click('#settings_dialog [data-test-id="settings-save"]')
        page.locator("#settings_dialog").wait_for(state="hidden")
        stored = plugin_settings(octoprint_server)
        assert stored["image"]["palette_mode"] == "nearest"
        assert len(stored["palette"]["mixes"]) == 6
        assert sorted(sum(m["ratios"]) for m in stored["palette"]["mixes"]) == [1.0] * 6
    finally:
        octoprint_server.delete_file(name)
