"""The calibration section of the Impression settings in a real Chromium.

Make a swatch card (its key lists every mix, the G-code lands in the file list), type a
measured colour and store it (still there with its ΔE00 after a reload), pick a retraction
ladder row (the setting is stored); a photo of the card fills in every measured colour.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from harness.browser import open_settings
from harness.ui_helpers import docs_screenshot, plugin_settings

SECTION = "#impression_calibration"


def _open(page: Any) -> None:
    open_settings(page, "settings_plugin_impression")
    page.locator(SECTION).scroll_into_view_if_needed()
    page.wait_for_selector(f"{SECTION} .impression-cal-measure tbody tr")


def _make(page: Any, kind: str) -> None:
    page.click(f'{SECTION} tr[data-kind="{kind}"] .impression-cal-make')


def _make_and_wait_for_the_rows(page: Any, kind: str) -> None:
    """Make a card and wait until the rows were rebuilt from the calibration state.

    The rows are rebuilt (and their predictions asked for, a ``colors`` request)
    once when the card is made and again when the calibration state comes back;
    a ``colors`` request sent after the state's is the second rebuild.
    """
    commands: list[str] = []

    def seen(request: Any) -> None:
        body = request.post_data or ""
        for command in ("calibration_state", "colors"):
            if f'"{command}"' in body:
                commands.append(command)

    page.on("request", seen)
    try:
        _make(page, kind)
        for _ in range(200):
            if (
                "calibration_state" in commands
                and "colors" in commands[commands.index("calibration_state") :]
            ):
                return
            page.wait_for_timeout(100)
        raise AssertionError(f"the rows were not rebuilt after making the card: {commands}")
    finally:
        page.remove_listener("request", seen)


def test_swatch_card_measured_colour_and_ladder_row(
    octoprint_server: Any, page: Any, restore_settings: dict[str, Any]
) -> None:
    mixes = [m["name"] for m in restore_settings["palette"]["mixes"]]
    octoprint_server.delete_file("impression-calibration/swatches.gcode")
    _open(page)

    # A swatch card: one key row per mix, and the G-code in OctoPrint's file list.
    _make(page, "swatches")
    rows = page.locator(f"{SECTION} .impression-cal-squares tbody tr")
    rows.nth(len(mixes) - 1).wait_for()
    assert rows.count() == len(mixes)
    assert sorted(rows.nth(i).locator("td").nth(2).inner_text() for i in range(len(mixes))) == (
        sorted(mixes)
    )
    assert octoprint_server.wait_for_file("impression-calibration/swatches.gcode", timeout=20)
    # The file list (behind the dialog) shows the calibration folder.
    page.wait_for_selector(
        '#files .entry:has-text("impression-calibration")', state="attached", timeout=20_000
    )

    # A measured colour for one mix: live swatch, stored with the date, ΔE00 shown.
    # Typed, then the card made again: the rows are rebuilt when the card reports
    # back, and what was typed and not stored yet is still there.
    name = mixes[0]
    row = page.locator(f'{SECTION} .impression-cal-measure tr[data-mix="{name}"]')
    row.locator(".impression-cal-color").fill("lab(50, 10, -20)")
    _make_and_wait_for_the_rows(page, "swatches")
    assert row.locator(".impression-cal-color").input_value() == "lab(50, 10, -20)"
    live = row.locator(".impression-cal-live").evaluate("e => getComputedStyle(e).backgroundColor")
    assert live.startswith("rgb(") and live != "rgba(0, 0, 0, 0)"
    # An entry that is not a colour beside it: nothing is stored, and the notice says which.
    other = page.locator(f'{SECTION} .impression-cal-measure tr[data-mix="{mixes[1]}"]')
    other.locator(".impression-cal-color").fill("#12345")
    row.locator(".impression-cal-color").fill("")  # that entry alone: Store still answers
    page.click(f"{SECTION} .impression-cal-store")
    notice = page.locator(".ui-pnotify", has_text="Measured colours not stored")
    notice.wait_for(timeout=10_000)
    assert f"{mixes[1]} (" in notice.inner_text()
    assert plugin_settings(octoprint_server)["palette"]["mixes"][0]["measured_color"] is None
    other.locator(".impression-cal-color").fill("")
    row.locator(".impression-cal-color").fill("lab(50, 10, -20)")
    page.click(f"{SECTION} .impression-cal-store")
    octoprint_server.wait_for(
        lambda: (
            plugin_settings(octoprint_server)["palette"]["mixes"][0]["measured_color"]
            == "lab(50, 10, -20)"
        ),
        timeout=20,
    )
    stored = plugin_settings(octoprint_server)["palette"]["mixes"][0]
    assert stored["measured_date"]
    de_text = row.locator(".impression-cal-de")
    page.wait_for_function(
        "el => el.textContent.trim() !== ''", arg=de_text.element_handle(), timeout=10_000
    )
    before_reload = de_text.inner_text().strip()

    page.reload()
    _open(page)
    row = page.locator(f'{SECTION} .impression-cal-measure tr[data-mix="{name}"]')
    assert row.locator(".impression-cal-color").input_value() == "lab(50, 10, -20)"
    page.wait_for_function(
        "el => el.textContent.trim() !== ''",
        arg=row.locator(".impression-cal-de").element_handle(),
        timeout=10_000,
    )
    assert row.locator(".impression-cal-de").inner_text().strip() == before_reload
    assert float(before_reload.replace(",", ".")) > 0
    assert row.locator("td").nth(5).inner_text().strip() == stored["measured_date"]

    # A retraction ladder: "Use this row" stores that row's settings.
    _make(page, "retraction")
    ladder = page.locator(f"{SECTION} .impression-cal-rows tbody tr")
    ladder.nth(2).wait_for()
    ladder.nth(2).locator(".impression-cal-use").click()
    ladder.nth(2).locator(".label-success").wait_for(state="visible", timeout=20_000)
    retraction = plugin_settings(octoprint_server)["retraction"]
    text = ladder.nth(2).locator("td").nth(2).inner_text()
    assert f"retraction.points = {retraction['points']}" in text
    page.locator(SECTION).scroll_into_view_if_needed()
    docs_screenshot(page, "calibration")


def test_a_photo_of_the_card_fills_in_the_measured_colours(
    octoprint_server: Any, page: Any, restore_settings: dict[str, Any], tmp_path: Path
) -> None:
    import importlib.util

    from PIL import Image

    from octoprint_impression.core.calibration import layout_from_dict

    path = Path(__file__).parents[1] / "core" / "test_measure_photo.py"
    spec = importlib.util.spec_from_file_location("_impression_measure_photo_ui", path)
    helpers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(helpers)
    r = octoprint_server.api(
        "POST", "/api/plugin/impression", json={"command": "calibration_job", "kind": "swatches"}
    )
    assert r.status_code == 200, r.text
    layout = layout_from_dict(r.json()["key"]["summary"]["layout"])
    photo, _ = helpers.render_photo(layout, helpers.true_colours(layout), quad=helpers.TILT)
    Image.fromarray(photo).save(tmp_path / "card.png")

    _open(page)
    page.fill(f"{SECTION} .impression-cal-reference", helpers.PAPER_HEX)
    page.set_input_files(f"{SECTION} .impression-cal-photo-file", str(tmp_path / "card.png"))
    page.click(f"{SECTION} .impression-cal-measure-photo")
    page.wait_for_selector(f"{SECTION} .impression-cal-rectified[src^='data:image/png']")
    for square in layout.squares:
        row = page.locator(f'{SECTION} .impression-cal-measure tr[data-mix="{square.name}"]')
        assert row.locator(".impression-cal-color").input_value().startswith("lab(")
        assert row.locator(".impression-cal-de").inner_text().strip()
    # Nothing is stored until the user stores it.
    assert plugin_settings(octoprint_server)["palette"] == restore_settings["palette"]


def test_the_gamut_card_walk_from_photo_to_a_calibrated_palette(
    octoprint_server: Any, page: Any, restore_settings: dict[str, Any], tmp_path: Path
) -> None:
    """First print, photo, read, store: every square calibrates, the page says how well."""
    from PIL import Image

    from harness.card_photos import PAPER_HEX, TILT, render_photo
    from harness.hotends import TEST_HOTENDS
    from octoprint_impression.core.calibration import layout_from_dict

    r = octoprint_server.api(
        "POST", "/api/plugin/impression", json={"command": "calibration_job", "kind": "gamut"}
    )
    assert r.status_code == 200, r.text
    layout = layout_from_dict(r.json()["key"]["summary"]["layout"])
    truth = TEST_HOTENDS[1].prints([sq.ratios for sq in layout.squares])
    photo, _ = render_photo(layout, truth, quad=TILT)
    Image.fromarray(photo).save(tmp_path / "gamut.png")

    _open(page)
    # The first print recommended, with what the card made costs.
    first = page.locator(f"{SECTION} .impression-cal-first")
    assert first.is_visible() and "34 × 20 mm" in first.inner_text()
    page.fill(f"{SECTION} .impression-cal-reference", PAPER_HEX)
    page.set_input_files(f"{SECTION} .impression-cal-photo-file", str(tmp_path / "gamut.png"))
    page.click(f"{SECTION} .impression-cal-measure-photo")
    page.wait_for_selector(f"{SECTION} .impression-cal-rectified[src^='data:image/png']")
    # Every square has a row, also those that are not palette mixes.
    for square in layout.squares:
        row = page.locator(f'{SECTION} .impression-cal-measure tr[data-mix="{square.name}"]')
        assert row.locator(".impression-cal-color").input_value().startswith("lab(")
    page.click(f"{SECTION} .impression-cal-store")
    octoprint_server.wait_for(
        lambda: len(plugin_settings(octoprint_server)["palette"].get("measurements") or []) == 9,
        timeout=30,
    )
    summary = page.locator(f"{SECTION} .impression-cal-summary")
    page.wait_for_function(
        "el => el.textContent.indexOf('15') >= 0", arg=summary.element_handle(), timeout=20_000
    )
    assert "ΔE00" in summary.inner_text()
    # The server derives the same figure from what it stored.
    state = octoprint_server.api(
        "POST", "/api/plugin/impression", json={"command": "calibration_state"}
    ).json()
    assert state["calibration"]["measured"] == 15
    median = state["calibration"]["leave_one_out"]["median_delta_e00"]
    assert f"{median:.2f}" in summary.inner_text().replace(",", ".")


def test_using_a_ladder_row_keeps_what_was_typed_in_the_other_panes(
    octoprint_server: Any, page: Any, restore_settings: dict[str, Any]
) -> None:
    """A row stored from the calibration section leaves the dialog's unsaved edits alone.

    The row's setting is stored by the API at once and the settings tab reloaded from the
    server; a line width typed on the Printing pane (not saved yet) is still there, the
    row's setting shows in its field, and Save stores both.
    """
    _open(page)
    width = round(restore_settings["print"]["line_width_mm"] + 0.05, 2)
    page.click('#settings_plugin_impression a[href="#impression_settings_print"]')
    field = page.locator("#impression_setting_print_line_width_mm")
    field.fill(str(width))
    field.dispatch_event("change")

    _make(page, "retraction")
    ladder = page.locator(f"{SECTION} .impression-cal-rows tbody tr")
    ladder.nth(2).wait_for()
    row = page.locator(f"{SECTION} .impression-cal-rows tbody tr:not(.success)").first
    number = row.get_attribute("data-row")
    row.locator(".impression-cal-use").click()
    stored_row = page.locator(f'{SECTION} .impression-cal-rows tr[data-row="{number}"]')
    stored_row.locator(".label-success").wait_for(state="visible", timeout=20_000)
    points = plugin_settings(octoprint_server)["retraction"]["points"]
    assert points != restore_settings["retraction"]["points"]

    assert float(field.input_value()) == width
    assert int(page.locator("#impression_setting_retraction_points").input_value()) == points
    page.click('#settings_dialog [data-test-id="settings-save"]')
    page.locator("#settings_dialog").wait_for(state="hidden")
    stored = plugin_settings(octoprint_server)
    assert stored["print"]["line_width_mm"] == width
    assert stored["retraction"]["points"] == points
