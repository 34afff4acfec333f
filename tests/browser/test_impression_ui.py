"""The Impression UI in a real Chromium against the real server.

Dropping an image on OctoPrint's file area opens the slicing dialog with Impression chosen
and slicing from there adds the G-code; the settings tab's palette editor saves, survives a
reload and reports refused values; the preview tab draws its canvases; both tabs speak German.
"""

from __future__ import annotations

import base64
import re
import uuid
from pathlib import Path
from typing import Any

import pytest

from harness import screenshot
from harness.browser import choose_image, login, open_settings, open_tab, wait_for_ui
from harness.ui_helpers import docs_screenshot, plugin_settings, save_plugin_settings

SLICE_TIMEOUT_MS = 120_000
PREVIEW_TIMEOUT_MS = 120_000

# Drop a file on an element the way a browser does: dragenter on the page (OctoPrint shows
# its drop overlay), then dragenter/dragover/drop on the drop zone. Chromium gives a
# DataTransfer built in the page no file-system entries (items[i].webkitGetAsEntry() is null),
# which jQuery-File-Upload prefers over .files; so the events carry a DataTransfer-like object
# with the real File list and types, as OctoPrint's handlers read them.
DROP_JS = """
([selector, name, b64]) => {
    const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const file = new File([bytes], name, {type: "image/png"});
    const dt = new DataTransfer();
    dt.items.add(file);
    const transfer = {files: dt.files, types: ["Files"], dropEffect: "copy",
                      items: [{kind: "file", type: "image/png"}]};
    const fire = (el, type) => {
        const event = new Event(type, {bubbles: true, cancelable: true});
        Object.defineProperty(event, "dataTransfer", {value: transfer});
        el.dispatchEvent(event);
    };
    fire(document.body, "dragenter");
    const zone = document.querySelector(selector);
    fire(zone, "dragenter");
    fire(zone, "dragover");
    fire(zone, "drop");
}
"""


def drop_file(page: Any, selector: str, path: Path, name: str) -> None:
    page.evaluate(DROP_JS, [selector, name, base64.b64encode(path.read_bytes()).decode()])


def file_list_titles(page: Any) -> list[str]:
    return [t.strip() for t in page.locator("#files .gcode_files .entry .title").all_inner_texts()]


# --------------------------------------------------------------------------- drop and slice


def test_dropped_image_opens_slicing_dialog_with_impression_slices_and_prints(
    page: Any, octoprint_server: Any, quadrant_png: Path, small_paintings: None
) -> None:
    name = f"drop-{uuid.uuid4().hex[:8]}.png"
    gcode = name[:-4] + ".gcode"
    octoprint_server.connect_printer()
    try:
        # 1.11 splits the overlay into local and SD zones where SD is supported; 2.0 has one
        zone = page.evaluate(
            "CONFIG_SD_SUPPORT && document.querySelector('#drop_locally')"
            " ? '#drop_locally' : '#drop'"
        )
        drop_file(page, zone, quadrant_png, name)

        dialog = page.locator("#slicing_configuration_dialog")
        dialog.wait_for(state="visible", timeout=30_000)
        assert name in dialog.locator(".modal-header h3").inner_text()
        slicer = dialog.locator("select").nth(0)
        profile = dialog.locator("select").nth(1)
        # chosen by the plugin's JavaScript once the dialog has loaded the slicers
        page.wait_for_function(
            "() => { const s = document.querySelectorAll('#slicing_configuration_dialog select');"
            " return s[0].value === 'impression' && s[1].value !== ''; }"
        )
        assert slicer.evaluate("s => s.options[s.selectedIndex].text").startswith("Impression")
        assert profile.input_value() == "default"
        docs_screenshot(page, "slicing-dialog")

        # the image lies in the root folder, which the dialog sends as "" unless the plugin
        # makes it "/" (OctoPrint 2.0 slices the folder otherwise: docs/octoprint-2.md)
        dialog.locator("select").nth(-1).select_option("print")
        dialog.locator(".modal-footer .btn-primary").click()
        dialog.wait_for(state="hidden")
        # the G-code appears in OctoPrint's file list (pushed by the server, no reload)
        page.wait_for_function(
            "(name) => Array.from(document.querySelectorAll('#files .gcode_files .entry .title'))"
            ".some((e) => e.textContent.trim() === name)",
            arg=gcode,
            timeout=SLICE_TIMEOUT_MS,
        )
        assert name in file_list_titles(page)  # the image is listed too (its own entry type)
        # "Start printing": the painting prints on the virtual printer
        job = octoprint_server.wait_for(
            lambda: (j := octoprint_server.job_state())["state"].startswith("Printing") and j,
            timeout=60,
        )
        assert job and job["job"]["file"]["path"] == gcode, octoprint_server.job_state()
        info = octoprint_server.wait_for(
            lambda: (i := octoprint_server.file_info(gcode)) and "gcodeAnalysis" in i and i,
            timeout=30,
        )
        assert info and info["type"] == "machinecode", octoprint_server.file_info(gcode)
        assert info["gcodeAnalysis"]["estimatedPrintTime"] > 0
    finally:
        octoprint_server.cancel_job()
        octoprint_server.api("POST", "/api/connection", json={"command": "disconnect"})
        octoprint_server.delete_file(gcode)
        octoprint_server.delete_file(name)


def test_image_in_file_list_has_a_working_slice_button(
    page: Any, octoprint_server: Any, uploaded_image: str
) -> None:
    page.reload()
    wait_for_ui(page, octoprint_server)
    entry = page.locator("#files .gcode_files .entry", has_text=uploaded_image)
    entry.wait_for()
    button = entry.locator(".btn-files-slice")
    page.wait_for_function(
        "(el) => !el.classList.contains('disabled')", arg=button.element_handle()
    )
    button.click()
    page.wait_for_function(
        "() => { const s = document.querySelectorAll('#slicing_configuration_dialog select');"
        " return s.length > 1 && s[0].value === 'impression' && s[1].value === 'default'; }"
    )
    assert page.locator("#slicing_configuration_dialog").is_visible()
    page.locator("#slicing_configuration_dialog .modal-footer .btn").first.click()  # Cancel
    page.locator("#slicing_configuration_dialog").wait_for(state="hidden")

    # the entry's eye button opens the preview tab on this image
    entry.locator(".btn-impression-preview").click()
    page.locator("#tab_plugin_impression").wait_for(state="visible")
    page.locator(".impression-panels").wait_for(state="visible", timeout=PREVIEW_TIMEOUT_MS)
    assert page.locator("#impression_image_select").input_value() == uploaded_image


def test_upload_from_the_preview_tab_file_input(
    page: Any, octoprint_server: Any, quadrant_png: Path
) -> None:
    # phones have no drag and drop: the drop zone is also a file picker
    name = f"picked-{uuid.uuid4().hex[:8]}.png"
    picked = quadrant_png.with_name(name)
    picked.write_bytes(quadrant_png.read_bytes())
    try:
        open_tab(page, "tab_plugin_impression")
        page.set_input_files("#impression_file_input", str(picked))
        page.locator(".impression-panels").wait_for(state="visible", timeout=PREVIEW_TIMEOUT_MS)
        assert page.locator("#impression_image_select").input_value() == name
        assert octoprint_server.file_info(name) is not None
    finally:
        octoprint_server.delete_file(name)


# --------------------------------------------------------------------------- settings tab


def mix_cards(page: Any) -> Any:
    return page.locator("#settings_plugin_impression .impression-mix")


def test_settings_add_mix_change_ratio_save_reload(
    page: Any, octoprint_server: Any, restore_settings: dict[str, Any]
) -> None:
    open_settings(page, "settings_plugin_impression")
    before = mix_cards(page).count()
    assert before == len(restore_settings["palette"]["mixes"])

    page.click("#settings_plugin_impression .impression-add-mix")
    assert mix_cards(page).count() == before + 1
    card = mix_cards(page).nth(before)
    card.locator(".impression-mix-name").fill("Violet test")
    ratios = card.locator(".impression-ratio-input")
    for i, value in enumerate(["30", "70", "0"]):
        ratios.nth(i).fill(value)
        ratios.nth(i).dispatch_event("change")
    assert card.locator(".impression-mix-foot small").first.inner_text().startswith("100")
    # the live swatch comes from the server's colour model
    page.wait_for_function(
        "(el) => getComputedStyle(el).backgroundColor !== 'rgb(204, 204, 204)'",
        arg=card.locator(".impression-swatch-large").element_handle(),
    )
    page.evaluate("() => { document.getElementById('settings_dialog_content').scrollTop = 0; }")
    docs_screenshot(page, "settings-tab")

    page.click('#settings_dialog [data-test-id="settings-save"]')
    page.locator("#settings_dialog").wait_for(state="hidden")

    stored = plugin_settings(octoprint_server)["palette"]["mixes"]
    assert len(stored) == before + 1
    assert stored[-1]["name"] == "Violet test"
    assert stored[-1]["ratios"] == [0.3, 0.7, 0.0]  # numbers, not strings
    assert stored[:before] == restore_settings["palette"]["mixes"]

    page.reload()
    wait_for_ui(page, octoprint_server)
    open_settings(page, "settings_plugin_impression")
    assert mix_cards(page).count() == before + 1
    card = mix_cards(page).nth(before)
    assert card.locator(".impression-mix-name").input_value() == "Violet test"
    values = [card.locator(".impression-ratio-input").nth(i).input_value() for i in range(3)]
    assert [float(v) for v in values] == [30.0, 70.0, 0.0]


def test_settings_invalid_value_is_reported_and_not_saved(
    page: Any, octoprint_server: Any, restore_settings: dict[str, Any]
) -> None:
    k_before = restore_settings["image"]["k"]
    open_settings(page, "settings_plugin_impression")
    page.click('#settings_plugin_impression a[href="#impression_settings_image"]')
    field = page.locator("#impression_setting_image_k")
    field.fill("99")
    field.dispatch_event("change")
    page.click('#settings_plugin_impression a[href="#impression_settings_palette"]')
    page.click('#settings_dialog [data-test-id="settings-save"]')

    notice = page.locator(".ui-pnotify", has_text="Impression settings not saved")
    notice.wait_for()
    # the field's label and the reason, not the internal key
    assert "Colours in the plan: must be at most 16" in notice.inner_text()
    assert "image.k" not in notice.inner_text() and "plugins." not in notice.inner_text()
    summary = page.locator("#settings_plugin_impression .impression-save-error")
    assert "Colours in the plan: must be at most 16" in summary.inner_text()
    reason = page.locator('[data-impression-field="image.k"] .impression-field-error')
    assert reason.is_visible() and "must be at most 16" in reason.inner_text()
    assert not_cut_off(page, "#settings_plugin_impression .impression-save-error")
    # the dialog stays open with the user's edit, the field is marked
    assert page.locator("#settings_dialog").is_visible()
    assert field.input_value() == "99"
    assert field.is_visible()  # its sub-tab was brought back to show it
    assert "error" in (
        page.locator('[data-impression-field="image.k"]').get_attribute("class") or ""
    )
    assert plugin_settings(octoprint_server)["image"]["k"] == k_before


def not_cut_off(page: Any, selector: str) -> bool:
    """Whether the element's text fits inside it (nothing clipped or scrolled away)."""
    return page.locator(selector).evaluate(
        "el => el.scrollWidth <= el.clientWidth + 1 && el.scrollHeight <= el.clientHeight + 1"
    )


def test_settings_mix_without_any_ratio_is_refused(
    page: Any, octoprint_server: Any, restore_settings: dict[str, Any]
) -> None:
    open_settings(page, "settings_plugin_impression")
    card = mix_cards(page).nth(1)
    ratios = card.locator(".impression-ratio-input")
    for i in range(ratios.count()):
        ratios.nth(i).fill("0")
        ratios.nth(i).dispatch_event("change")
    page.click('#settings_dialog [data-test-id="settings-save"]')
    notice = page.locator(".ui-pnotify", has_text="Impression settings not saved")
    notice.wait_for()
    name = card.locator(".impression-mix-name").input_value()
    expected = f"Mix 2 ({name}), shares of the inlets: at least one ratio must be above zero"
    assert expected in notice.inner_text()
    assert "palette.mixes" not in notice.inner_text()
    assert "impression-mix-invalid" in (card.get_attribute("class") or "")
    assert "at least one ratio" in card.locator(".impression-mix-error").inner_text()
    assert plugin_settings(octoprint_server)["palette"] == restore_settings["palette"]
    ratios.nth(0).fill("100")
    ratios.nth(0).dispatch_event("input")
    assert "impression-mix-invalid" not in (card.get_attribute("class") or "")


def swatch_rgb(card: Any) -> str:
    return card.locator(".impression-swatch-large").evaluate(
        "el => getComputedStyle(el).backgroundColor"
    )


def test_settings_measured_colour_in_cielab_and_hex(
    page: Any, octoprint_server: Any, restore_settings: dict[str, Any]
) -> None:
    open_settings(page, "settings_plugin_impression")
    card = mix_cards(page).nth(0)
    page.wait_for_function(
        "(el) => getComputedStyle(el).backgroundColor !== 'rgb(204, 204, 204)'",
        arg=card.locator(".impression-swatch-large").element_handle(),
    )
    predicted = swatch_rgb(card)
    assert card.locator(".impression-swatch-kind").inner_text() == "predicted"

    field = card.locator(".impression-measured-input")
    field.fill("not a colour")
    assert "CIELAB" in card.locator(".impression-measured .help-block").inner_text()

    # CIELAB: the server converts it for the swatch (a saturated red here)
    field.fill("lab(50, 70, 50)")
    page.wait_for_function(
        "([el, before]) => { const c = getComputedStyle(el).backgroundColor;"
        " return c !== before && c !== 'rgb(204, 204, 204)'; }",
        arg=[card.locator(".impression-swatch-large").element_handle(), predicted],
    )
    r, g, b = (int(v) for v in re.findall(r"\d+", swatch_rgb(card))[:3])
    assert r > 150 and g < 80 and b < 80, (r, g, b)
    assert card.locator(".impression-swatch-kind").inner_text() == "measured"

    field.fill("#123456")
    page.wait_for_function(
        "(el) => getComputedStyle(el).backgroundColor === 'rgb(18, 52, 86)'",
        arg=card.locator(".impression-swatch-large").element_handle(),
    )
    page.click('#settings_dialog [data-test-id="settings-save"]')
    page.locator("#settings_dialog").wait_for(state="hidden")
    stored = plugin_settings(octoprint_server)["palette"]["mixes"][0]
    assert stored["measured_color"] == "#123456"
    assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", stored["measured_date"] or "")


def test_settings_reset_to_defaults(
    page: Any, octoprint_server: Any, restore_settings: dict[str, Any]
) -> None:
    open_settings(page, "settings_plugin_impression")
    page.click("#settings_plugin_impression .impression-add-mix")
    page.click('#settings_plugin_impression a[href="#impression_settings_calibration"]')
    page.fill("#impression_setting_retraction_points", "3")
    page.dispatch_event("#impression_setting_retraction_points", "change")

    page.click("#settings_plugin_impression .impression-reset")
    page.locator(".modal", has_text="Reset Impression settings?").locator(".btn-danger").click()
    # the paper's calibration is back, and the palette is the default one
    assert page.input_value("#impression_setting_retraction_points") == "15"
    assert page.input_value("#impression_setting_switch_ahead_points_single") == "15"
    assert page.input_value("#impression_setting_switch_ahead_points_mixed") == "35"
    assert page.input_value("#impression_setting_print_nozzle_temp_c") == "220"
    assert mix_cards(page).count() == 6
    # nothing is stored until Save
    assert plugin_settings(octoprint_server) == restore_settings


def test_preview_tab_needs_the_preview_permission(
    open_page: Any, octoprint_server: Any, uploaded_image: str
) -> None:
    user = open_page(user="user")  # group "users": may preview and slice
    open_tab(user, "tab_plugin_impression")
    assert user.locator(".impression-preview-button").is_visible()

    nobody = open_page(user="nobody")  # read-only group: no preview permission
    open_tab(nobody, "tab_plugin_impression")
    tab = nobody.locator("#tab_plugin_impression")
    assert "permission" in tab.inner_text()
    assert not nobody.locator(".impression-preview-button").is_visible()
    assert not nobody.locator("#impression_dropzone").is_visible()


# --------------------------------------------------------------------------- preview tab

CANVAS_STATS_JS = """
(canvas) => {
    const ctx = canvas.getContext("2d");
    const data = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
    let painted = 0;
    const colours = new Set();
    for (let i = 0; i < data.length; i += 4) {
        if (data[i] < 250 || data[i + 1] < 250 || data[i + 2] < 250) {
            painted++;
            colours.add((data[i] >> 4) + "," + (data[i + 1] >> 4) + "," + (data[i + 2] >> 4));
        }
    }
    return {painted: painted / (data.length / 4), colours: colours.size, width: canvas.width};
}
"""

IMAGE_STATS_JS = """
(img) => {
    const c = document.createElement("canvas");
    c.width = img.naturalWidth;
    c.height = img.naturalHeight;
    const ctx = c.getContext("2d");
    ctx.drawImage(img, 0, 0);
    const data = ctx.getImageData(0, 0, c.width, c.height).data;
    const colours = new Set();
    for (let i = 0; i < data.length; i += 4) colours.add(data[i] + "," + data[i + 1] + "," + data[i + 2]);
    return {width: c.width, height: c.height, colours: colours.size};
}
"""


def run_preview(page: Any, image: str, width_mm: str = "40", k: str = "4") -> None:
    choose_image(page, image)
    page.fill("#impression_job_width", width_mm)
    page.fill("#impression_job_k", k)
    page.dispatch_event("#impression_job_k", "change")
    page.click(".impression-preview-button")
    page.locator(".impression-panels").wait_for(state="visible", timeout=PREVIEW_TIMEOUT_MS)
    page.wait_for_function(
        "() => { const i = document.querySelector('img.impression-plan');"
        " return i && i.complete && i.naturalWidth > 0; }"
    )
    # the plan shows first (a progressive preview); the rest once the bar is gone
    page.locator(".impression-progress").first.wait_for(state="hidden", timeout=PREVIEW_TIMEOUT_MS)


def test_preview_tab_draws_plan_and_toolpaths(
    page: Any, octoprint_server: Any, uploaded_image: str
) -> None:
    run_preview(page, uploaded_image)
    canvas = page.locator("#impression_toolpath_canvas")
    drawn = canvas.evaluate(CANVAS_STATS_JS)
    assert drawn["painted"] > 0.3, drawn  # the painting covers the canvas
    assert drawn["colours"] >= 3, drawn  # several mixes

    plan = page.locator("img.impression-plan").evaluate(IMAGE_STATS_JS)
    assert plan["width"] > 0 and plan["colours"] >= 3, plan
    assert page.locator("img.impression-original").evaluate("i => i.naturalWidth") == 48

    # one toggle per mix; hiding a mix takes its colour off the canvas
    toggles = page.locator(".impression-mix-toggle")
    assert toggles.count() >= 3
    toggles.first.click()
    assert "off" in (toggles.first.get_attribute("class") or "")
    page.wait_for_function(
        "([el, before]) => { const c = el.getContext('2d');"
        " const d = c.getImageData(0, 0, el.width, el.height).data; let n = 0;"
        " for (let i = 0; i < d.length; i += 4) if (d[i] < 250 || d[i+1] < 250 || d[i+2] < 250) n++;"
        " return n / (d.length / 4) < before - 0.05; }",
        arg=[canvas.element_handle(), drawn["painted"]],
    )
    toggles.first.click()

    # zoomed in, the canvas grows and its panel scrolls
    width_1x = canvas.bounding_box()["width"]
    page.select_option(".impression-zoom-select", "4")
    page.wait_for_function(
        "([el, w]) => el.getBoundingClientRect().width > 3.5 * w",
        arg=[canvas.element_handle(), width_1x],
    )
    body = page.locator(".impression-panel-toolpath .impression-panel-body")
    assert body.evaluate("el => el.scrollWidth > el.clientWidth")
    assert canvas.evaluate(CANVAS_STATS_JS)["painted"] > 0.3
    page.select_option(".impression-zoom-select", "1")

    # the predicted print (the simulator reading this job's G-code) and its ΔE00 heat map
    predicted = page.locator("img.impression-predicted")
    page.wait_for_function(
        "() => { const i = document.querySelector('img.impression-predicted');"
        " return i && i.complete && i.naturalWidth > 0; }"
    )
    printed = predicted.evaluate(IMAGE_STATS_JS)
    assert printed["width"] > 0 and printed["colours"] >= 3, printed
    assert "ΔE00" in page.locator(".impression-predicted-figures").inner_text()
    print_src = predicted.get_attribute("src")
    page.check(".impression-predicted-controls input[value='heatmap']")
    page.wait_for_function(
        "(src) => { const i = document.querySelector('img.impression-predicted');"
        " return i.src !== src && i.complete && i.naturalWidth > 0; }",
        arg=print_src,
    )
    assert "heat map" in page.locator(".impression-panel-predicted h5").inner_text().lower()
    page.check(".impression-predicted-controls input[value='print']")

    # the figures of the job
    stats = page.locator(".impression-stats-table").inner_text()
    for label in ("Colour switches", "Points extruded", "Points excluded", "Estimated print time"):
        assert label in stats
    assert page.locator(".impression-order-item").count() >= 3
    assert page.locator(".impression-filament-table tr").count() == 3
    assert "purge tower" in page.locator(".impression-purge").inner_text()
    screenshot(page, "preview-tab-quadrants")


def test_preview_of_a_photograph_lists_the_mixes_of_its_plan(
    page: Any, octoprint_server: Any, tmp_path: Path
) -> None:
    import skimage.data
    from PIL import Image

    photo = tmp_path / "chelsea.jpg"
    Image.fromarray(skimage.data.chelsea()).resize((150, 100)).save(photo, quality=92)
    name = f"photo-{uuid.uuid4().hex[:8]}.jpg"
    octoprint_server.upload(photo, name=name)
    try:
        open_tab(page, "tab_plugin_impression")
        # The defaults a new user gets (palette "auto", perceptual intent): the README's picture.
        page.select_option("#impression_job_palette", "auto")
        run_preview(page, name, width_mm="60", k="6")
        order = page.locator(".impression-order-item").count()
        toggles = page.locator(".impression-mix-toggle").count()
        assert order == toggles >= 4  # several mixes of the gamut, each listed once
        plan = page.locator("img.impression-plan").evaluate(IMAGE_STATS_JS)
        assert plan["colours"] >= order  # every listed mix is painted in the plan
        docs_screenshot(page, "preview-tab", full_page=True)
    finally:
        octoprint_server.delete_file(name)


def test_preview_of_a_corrupt_image_shows_the_reason(
    page: Any, octoprint_server: Any, tmp_path: Path
) -> None:
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"\x89PNG\r\n\x1a\n this is not really a picture")
    name = f"broken-{uuid.uuid4().hex[:8]}.png"
    octoprint_server.upload(broken, name=name)
    try:
        choose_image(page, name)
        page.click(".impression-preview-button")
        error = page.locator(".impression-error")
        error.wait_for(timeout=PREVIEW_TIMEOUT_MS)
        text = error.inner_text()
        assert name in text and "image" in text, text
        assert "Traceback" not in text
        assert not page.locator(".impression-panels").is_visible()
        assert page.locator(".impression-preview-button").is_enabled()  # ready to try again
    finally:
        octoprint_server.delete_file(name)


def test_preview_tab_on_a_phone(browser: Any, octoprint_server: Any, uploaded_image: str) -> None:
    # A phone: small touch screen, high pixel density, mobile viewport handling.
    context = browser.new_context(
        viewport={"width": 390, "height": 844},
        device_scale_factor=2,
        is_mobile=True,
        has_touch=True,
    )
    try:
        page = context.new_page()
        login(page, octoprint_server)
        run_preview(page, uploaded_image)
        canvas = page.locator("#impression_toolpath_canvas")
        panel = page.locator(".impression-panel-toolpath .impression-panel-body")
        canvas_box, panel_box = canvas.bounding_box(), panel.bounding_box()
        assert canvas_box is not None and panel_box is not None
        assert canvas_box["width"] <= panel_box["width"] + 0.5  # scaled into its panel
        drawn = canvas.evaluate(CANVAS_STATS_JS)
        assert drawn["painted"] > 0.3
        # drawn at the device's pixel density, so lines stay sharp
        assert drawn["width"] == round(canvas_box["width"] * 2)
        overflow = page.evaluate(
            "() => { const t = document.getElementById('impression_tab');"
            " return t.scrollWidth - t.clientWidth; }"
        )
        assert overflow <= 1  # nothing sticks out of the tab sideways
        screenshot(page, "preview-tab-phone", full_page=True)
    finally:
        context.close()


def test_slice_from_preview_tab_adds_gcode(
    page: Any, octoprint_server: Any, uploaded_image: str
) -> None:
    run_preview(page, uploaded_image)
    gcode = uploaded_image[:-4] + ".gcode"
    assert page.locator("#impression_gcode_name").input_value() == gcode
    page.click(".impression-slice-button")
    page.locator(".impression-slice .alert-success").wait_for(timeout=SLICE_TIMEOUT_MS)
    assert gcode in page.locator(".impression-slice .alert-success").inner_text()
    info = octoprint_server.file_info(gcode)
    assert info is not None
    # the tab's choices went along as profile overrides: the sliced job is the previewed one
    previewed_s = page.evaluate(
        "() => ko.dataFor(document.getElementById('impression_tab')).stats().estimated_time_s"
    )
    assert abs(info["gcodeAnalysis"]["estimatedPrintTime"] - previewed_s) < 1.0
    # and the worker wrote the previewed G-code rather than compute it again
    assert f"{uploaded_image} from its preview" in octoprint_server.log_path.read_text()


@pytest.mark.parametrize("answer_late", [False, True], ids=["answer_first", "events_first"])
def test_a_gcode_name_octoprint_sanitises_still_ends_the_slice(
    page: Any, octoprint_server: Any, uploaded_image: str, answer_late: bool
) -> None:
    # OctoPrint stores "odd?name.gcode" as "oddname.gcode": its events carry that name.
    typed = "late?name" if answer_late else "odd?name"
    stored = typed.replace("?", "") + ".gcode"
    choose_image(page, uploaded_image)
    held: list[str] = []
    if answer_late:
        # The slice's answer held back until its end event has reached the page, as on a
        # slow network beside a slice answered from its preview.
        page.evaluate(
            "() => { window.slicingDone = []; OctoPrint.socket.onMessage('event', (m) => {"
            " if (m.data.type === 'SlicingDone') window.slicingDone.push(m.data.payload.gcode);"
            " }); }"
        )

        def hold_answer(route: Any) -> None:
            if route.request.method != "POST":
                route.continue_()
                return
            response = route.fetch()
            try:
                page.wait_for_function(
                    "(name) => window.slicingDone.includes(name)", arg=stored, timeout=60_000
                )
                held.append(stored)
            finally:
                route.fulfill(response=response)

        page.route("**/api/files/local/**", hold_answer)
    try:
        page.fill("#impression_job_width", "40")
        page.dispatch_event("#impression_job_width", "change")
        page.fill("#impression_gcode_name", typed)
        page.click(".impression-slice-button")
        done = page.locator(".impression-slice .alert-success")
        done.wait_for(timeout=SLICE_TIMEOUT_MS)
        assert stored in done.inner_text()
        assert octoprint_server.file_info(stored) is not None
        assert held == ([stored] if answer_late else [])
    finally:
        page.unroute("**/api/files/local/**")


def test_slice_and_print_from_preview_tab_prints_on_the_virtual_printer(
    page: Any, octoprint_server: Any, uploaded_image: str
) -> None:
    gcode = uploaded_image[:-4] + ".gcode"
    octoprint_server.connect_printer()
    try:
        run_preview(page, uploaded_image, width_mm="20")
        button = page.locator(".impression-slice-print-button")
        page.wait_for_function("(el) => !el.disabled", arg=button.element_handle())
        button.click()
        page.locator(".impression-slice .alert-success").wait_for(timeout=SLICE_TIMEOUT_MS)
        started = octoprint_server.wait_for(
            lambda: octoprint_server.job_state()["state"].startswith("Printing"), timeout=60
        )
        assert started, octoprint_server.job_state()
        assert octoprint_server.job_state()["job"]["file"]["path"] == gcode
        # printing: "Slice & print" waits for an idle printer and says so; "Slice" stays
        # offered (the slicer is not "same_device", so OctoPrint slices during a print)
        page.wait_for_function("(el) => el.disabled", arg=button.element_handle())
        title = page.locator(".impression-button-wrap", has=button).get_attribute("title")
        assert "print is running" in title and "idle" in title, title
        assert "Connect" not in title
        assert "idle" in page.locator(".impression-slice-hint").inner_text()
        page.fill("#impression_gcode_name", "during-" + gcode)
        slice_button = page.locator(".impression-slice-button")
        assert slice_button.is_enabled()
        slice_button.click()
        page.locator(".impression-slice .alert-success").wait_for(timeout=SLICE_TIMEOUT_MS)
        assert octoprint_server.file_info("during-" + gcode) is not None
        assert octoprint_server.job_state()["state"].startswith("Printing")  # not disturbed
        # the file being printed cannot be sliced into (OctoPrint answers 409): said up front
        page.fill("#impression_gcode_name", gcode)
        assert slice_button.is_disabled()
    finally:
        octoprint_server.cancel_job()
        octoprint_server.api("POST", "/api/connection", json={"command": "disconnect"})
        octoprint_server.delete_file("during-" + gcode)


def test_dropped_image_on_preview_tab_is_uploaded_and_previewed(
    page: Any, octoprint_server: Any, quadrant_png: Path
) -> None:
    name = f"tabdrop-{uuid.uuid4().hex[:8]}.png"
    try:
        open_tab(page, "tab_plugin_impression")
        page.fill("#impression_job_width", "30")
        page.evaluate(
            """([name, b64]) => {
                const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
                const dt = new DataTransfer();
                dt.items.add(new File([bytes], name, {type: "image/png"}));
                const zone = document.getElementById("impression_dropzone");
                const r = zone.getBoundingClientRect();
                const opts = {bubbles: true, cancelable: true, dataTransfer: dt,
                              clientX: r.left + 5, clientY: r.top + 5};
                for (const type of ["dragenter", "dragover", "drop"])
                    zone.dispatchEvent(new DragEvent(type, opts));
            }""",
            [name, base64.b64encode(quadrant_png.read_bytes()).decode()],
        )
        page.locator(".impression-panels").wait_for(state="visible", timeout=PREVIEW_TIMEOUT_MS)
        assert page.locator("#impression_image_select").input_value() == name
        # OctoPrint's own upload overlay stayed out of it, and no slicing dialog popped up
        assert not page.locator("#slicing_configuration_dialog").is_visible()
        assert octoprint_server.file_info(name) is not None
    finally:
        octoprint_server.delete_file(name)


# --------------------------------------------------------------------------- German


def test_german_ui_in_both_tabs(page_de: Any, octoprint_server: Any, uploaded_image: str) -> None:
    open_settings(page_de, "settings_plugin_impression")
    settings = page_de.locator("#settings_plugin_impression")
    text = settings.inner_text()
    assert "Mischungen" in text  # Jinja: "Mixes"
    assert "Mischung hinzufügen" in text  # Jinja: "Add mix"
    page_de.click('#settings_plugin_impression a[href="#impression_settings_calibration"]')
    calibration = settings.inner_text()
    assert "Punkte" in calibration  # JavaScript gettext: "points"
    assert "Mixes" not in text and "Add mix" not in text
    screenshot(page_de, "settings-tab-de")
    page_de.click('#settings_dialog [data-test-id="settings-close-button"]')

    run_preview(page_de, uploaded_image)
    # text_content: the panel titles are upper-cased by CSS in inner_text
    tab = page_de.locator("#tab_plugin_impression").text_content() or ""
    assert "Farbplan" in tab  # Jinja: "Colour plan"
    assert "Farbwechsel" in tab  # JavaScript gettext: "Colour switches"
    assert "Colour plan" not in tab and "Colour switches" not in tab
    screenshot(page_de, "preview-tab-de")


def test_job_choices_in_the_tab_survive_settings_stored_elsewhere(
    page: Any, octoprint_server: Any, uploaded_image: str, restore_settings: dict[str, Any]
) -> None:
    """Settings stored meanwhile (another browser, a suggested palette loaded) keep the
    width, colours and strategy chosen in the tab for the next preview."""
    choose_image(page, uploaded_image)
    for selector, value in (("#impression_job_width", "77"), ("#impression_job_k", "5")):
        page.fill(selector, value)
        page.dispatch_event(selector, "change")
    page.select_option("#impression_job_strategy", "walk")

    # SettingsUpdated reaches the page, which fetches the settings again
    with page.expect_response(
        lambda r: r.url.split("?")[0].endswith("/api/settings") and r.request.method == "GET"
    ):
        response = save_plugin_settings(
            octoprint_server, {"print": {"bed_temp_c": restore_settings["print"]["bed_temp_c"] + 1}}
        )
        assert response.status_code == 200, response.text
    page.wait_for_timeout(500)

    assert page.input_value("#impression_job_width") == "77"
    assert page.input_value("#impression_job_k") == "5"
    assert page.input_value("#impression_job_strategy") == "walk"

    # A default the user left alone follows the stored one.
    intent = (
        "colorimetric" if restore_settings["image"]["intent"] != "colorimetric" else "perceptual"
    )
    response = save_plugin_settings(octoprint_server, {"image": {"intent": intent}})
    assert response.status_code == 200, response.text
    page.wait_for_function(
        "(v) => document.querySelector('#impression_job_intent').value === v", arg=intent
    )
    assert page.input_value("#impression_job_k") == "5"
