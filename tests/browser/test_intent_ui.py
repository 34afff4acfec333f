"""The Impression tab's rendering intent in a real Chromium against the real server.

The user picks an intent beside the palette mode; the preview shows both intents' colour
plans (perceptual | colorimetric) with each one's mean ΔE00 and lightness correlation, the
chosen one marked; "Use" switches to the other; Slice makes the job of the chosen intent.
"""

from __future__ import annotations

import re
import uuid
from pathlib import Path
from typing import Any

import pytest

from harness.browser import choose_image, open_tab, wait_for_ui
from harness.ui_helpers import docs_screenshot, save_plugin_settings

PREVIEW_TIMEOUT_MS = 120_000
SLICE_TIMEOUT_MS = 120_000

# Distinct colours of an <img> (after it has loaded).
IMAGE_COLOURS_JS = """
(img) => {
    const c = document.createElement("canvas");
    c.width = img.naturalWidth;
    c.height = img.naturalHeight;
    const ctx = c.getContext("2d");
    ctx.drawImage(img, 0, 0);
    const data = ctx.getImageData(0, 0, c.width, c.height).data;
    const colours = new Set();
    for (let i = 0; i < data.length; i += 4) {
        if (data[i + 3] > 0) colours.add(data[i] + "," + data[i + 1] + "," + data[i + 2]);
    }
    return colours.size;
}
"""

PLANS_LOADED_JS = """
(chosen) => {
    const plans = document.querySelectorAll('.impression-intent-plan');
    if (plans.length !== 2) return false;
    const marked = document.querySelector('.impression-intent-plan.chosen');
    if (!marked || marked.dataset.intent !== chosen) return false;
    return Array.from(plans).every((p) => {
        const i = p.querySelector('img');
        return i && i.complete && i.naturalWidth > 0;
    });
}
"""


@pytest.fixture
def photo(octoprint_server: Any, tmp_path: Path) -> Any:
    """A small photograph (scikit-image's chelsea) in OctoPrint's file list."""
    import skimage.data
    from PIL import Image

    path = tmp_path / "chelsea.jpg"
    Image.fromarray(skimage.data.chelsea()).resize((150, 100)).save(path, quality=92)
    name = f"intent-{uuid.uuid4().hex[:8]}.jpg"
    octoprint_server.upload(path, name=name)
    yield name
    octoprint_server.delete_file(name)
    octoprint_server.delete_file(name[:-4] + ".gcode")


def _preview(page: Any, image: str, intent: str) -> None:
    choose_image(page, image)
    page.fill("#impression_job_width", "50")
    page.dispatch_event("#impression_job_width", "change")
    page.select_option("#impression_job_intent", intent)
    page.click(".impression-preview-button")
    page.wait_for_function(PLANS_LOADED_JS, arg=intent, timeout=PREVIEW_TIMEOUT_MS)
    # the plans show first (a progressive preview); the rest once the bar is gone
    page.locator(".impression-progress").first.wait_for(state="hidden", timeout=PREVIEW_TIMEOUT_MS)


def _plans(page: Any) -> dict[str, dict[str, Any]]:
    """Each shown plan by intent: caption, figures, image colours and source, chosen or not."""
    out = {}
    for plan in page.locator(".impression-intent-plan").all():
        img = plan.locator("img")
        out[plan.get_attribute("data-intent")] = {
            "caption": plan.locator(".impression-intent-caption").inner_text(),
            "figures": plan.locator(".impression-intent-figures").inner_text(),
            "colours": img.evaluate(IMAGE_COLOURS_JS),
            "src": img.get_attribute("src"),
            "chosen": "chosen" in (plan.get_attribute("class") or ""),
        }
    return out


FIGURES = re.compile(
    r"Mean ΔE00 (\d+(?:\.\d)?) · lightness r (-?\d(?:\.\d+)?) · (\d+) (mix(?:es)?)$"
)


def test_both_intents_plans_with_their_figures_and_slice_uses_the_chosen(
    page: Any, octoprint_server: Any, photo: str
) -> None:
    _preview(page, photo, "colorimetric")
    shown = _plans(page)
    # perceptual | colorimetric, in that order whichever is chosen
    order = page.locator(".impression-intent-plan").evaluate_all(
        "els => els.map((e) => e.dataset.intent)"
    )
    assert order == ["perceptual", "colorimetric"]
    assert shown["colorimetric"]["chosen"] and not shown["perceptual"]["chosen"]
    assert "Colorimetric" in shown["colorimetric"]["caption"]
    assert "in use" in shown["colorimetric"]["caption"]
    assert "Use" in shown["perceptual"]["caption"]
    figures = {}
    for intent, plan in shown.items():
        m = FIGURES.search(plan["figures"])
        assert m, plan["figures"]
        figures[intent] = (float(m[1]), float(m[2]), int(m[3]))
        assert m[4] == ("mix" if int(m[3]) == 1 else "mixes"), plan["figures"]
        assert plan["colours"] >= 3, plan  # a painted plan, not a placeholder
        assert 0 < figures[intent][0] < 60 and -1 <= figures[intent][1] <= 1
        assert 3 <= figures[intent][2] <= 6
    assert shown["perceptual"]["src"] != shown["colorimetric"]["src"]  # two different plans
    # the chosen plan is the job's plan (the toolpath's mixes are the ones it lists)
    vm = "ko.dataFor(document.getElementById('impression_tab'))"
    assert page.evaluate(f"() => {vm}.planPng()") == shown["colorimetric"]["src"]
    assert page.locator(".impression-mix-toggle").count() == figures["colorimetric"][2]
    # each intent does what it is for on a photograph
    assert figures["colorimetric"][0] <= figures["perceptual"][0]
    assert figures["perceptual"][1] > figures["colorimetric"][1]

    # Slice: the G-code is the previewed colorimetric job (the settings' default intent is
    # perceptual, so slicing without the tab's choice would make another plan)
    previewed_mixes = page.evaluate(f"() => {vm}.toolpath().mixes.map((m) => m.name)")
    previewed_s = page.evaluate(f"() => {vm}.stats().estimated_time_s")
    page.click(".impression-slice-button")
    page.locator(".impression-slice .alert-success").wait_for(timeout=SLICE_TIMEOUT_MS)
    gcode = octoprint_server.download(photo[:-4] + ".gcode").decode("utf-8", "replace")
    header = [ln for ln in gcode.splitlines()[:200] if re.match(r";\s*mix \d+:", ln)]
    assert [re.match(r";\s*mix \d+: (.*) = ", ln)[1] for ln in header] == previewed_mixes
    info = octoprint_server.file_info(photo[:-4] + ".gcode")
    assert abs(info["gcodeAnalysis"]["estimatedPrintTime"] - previewed_s) < 1.0

    # "Use" on the other plan previews with it: the marks swap, the select follows, and the
    # perceptual plan is the same one that was shown for comparison
    page.locator(".impression-intent-plan[data-intent='perceptual'] .impression-use-intent").click()
    page.wait_for_function(PLANS_LOADED_JS, arg="perceptual", timeout=PREVIEW_TIMEOUT_MS)
    assert page.locator("#impression_job_intent").input_value() == "perceptual"
    swapped = _plans(page)
    assert swapped["perceptual"]["chosen"] and not swapped["colorimetric"]["chosen"]
    for intent in ("perceptual", "colorimetric"):
        assert swapped[intent]["src"] == shown[intent]["src"]
        assert swapped[intent]["figures"] == shown[intent]["figures"]
    page.locator(".impression-panel-plan").scroll_into_view_if_needed()
    docs_screenshot(page, "preview-intents")


def test_intent_figures_in_german(page_de: Any, octoprint_server: Any, photo: str) -> None:
    _preview(page_de, photo, "perceptual")
    names = page_de.locator("#impression_job_intent option").all_inner_texts()
    assert names == ["Wahrnehmungsorientiert", "Farbmetrisch"]
    for plan in page_de.locator(".impression-intent-plan").all():
        text = plan.locator(".impression-intent-figures").inner_text()
        # German words and German numbers (decimal comma) from OctoPrint's UI language
        m = re.search(
            r"Mittleres ΔE00 (\d+,\d|\d+) · Helligkeit r (-?\d,\d+|-?\d) · (\d) Mischungen", text
        )
        assert m, text
        assert "," in m[2] or m[2] in ("1", "0", "-1")


def test_spool_suggestion_numbers_in_german(
    page: Any, octoprint_server: Any, restore_settings: dict[str, Any], tmp_path: Path
) -> None:
    # OctoPrint's UI in German (?l10n=de) in an English browser (en-US locale): the numbers
    # must follow the UI's language, as OctoPrint's own view models do, not the browser's.
    import colorsys

    import numpy as np
    from PIL import Image

    # 20 spools round the hue circle: C(20, 3) = 1140 sets, a number German groups ("1.140")
    spools = []
    for i in range(20):
        r, g, b = colorsys.hsv_to_rgb(i / 20, 0.85, 0.35 + 0.6 * (i % 2))
        spools.append(
            {
                "name": f"S{i:02d}",
                "color": f"#{round(r * 255):02x}{round(g * 255):02x}{round(b * 255):02x}",
            }
        )
    picture = np.zeros((30, 90, 3), np.uint8)
    for j, spool in enumerate(spools[:3]):
        h = spool["color"]
        picture[:, j * 30 : (j + 1) * 30] = [int(h[k : k + 2], 16) for k in (1, 3, 5)]
    path = tmp_path / "three.png"
    Image.fromarray(picture).save(path)
    response = save_plugin_settings(octoprint_server, {"spools": spools})
    assert response.status_code == 200, response.text
    name = f"de-spools-{uuid.uuid4().hex[:8]}.png"
    octoprint_server.upload(path, name=name)
    try:
        page_de = page
        page_de.goto(octoprint_server.base_url + "/?l10n=de")
        wait_for_ui(page_de, octoprint_server)
        assert page_de.evaluate("() => window.LOCALE") == "de"
        assert page_de.evaluate("() => (1140).toLocaleString()") == "1,140"  # the browser's
        open_tab(page_de, "tab_plugin_impression")
        page_de.select_option("#impression_image_select", name)
        page_de.select_option("#impression_suggest_inlets", "3")
        page_de.click("#impression_spools_tab .impression-suggest-button")
        rows = page_de.locator("#impression_spools_tab .impression-suggestion")
        rows.first.wait_for(timeout=120_000)
        summary = page_de.locator(".impression-suggest-summary").inner_text()
        assert "1.140" in summary, summary  # OctoPrint's UI language, not the browser's
        delta_e = rows.first.locator(".impression-suggestion-de").inner_text()
        assert re.fullmatch(r"\d+(,\d)?", delta_e), delta_e
    finally:
        octoprint_server.delete_file(name)
