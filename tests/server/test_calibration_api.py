"""Calibration through the real server: test prints into the file list, picked rows and
measured colours stored in the settings, a photo of the card read back."""

from __future__ import annotations

import datetime as _dt
import importlib.util
import io
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import requests
from PIL import Image

from harness import OctoPrintServer
from octoprint_impression.core import color
from octoprint_impression.core.calibration import layout_from_dict

API = "/api/plugin/impression"


def _photo_helpers() -> Any:
    """The synthetic-photo renderer of the core tests (one renderer for both suites)."""
    path = Path(__file__).parents[1] / "core" / "test_measure_photo.py"
    spec = importlib.util.spec_from_file_location("_impression_measure_photo_helpers", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def command(server: OctoPrintServer, key: Any = None, **body: Any) -> Any:
    return server.api("POST", API, key=server.admin_key if key is None else key, json=body)


def plugin_settings(server: OctoPrintServer) -> dict[str, Any]:
    r = server.api("GET", "/api/settings")
    assert r.status_code == 200, r.text
    return r.json()["plugins"]["impression"]


@pytest.fixture(scope="module", autouse=True)
def restore_settings(octoprint_server: OctoPrintServer) -> Any:
    """Leave the palette and ladders as they were for the other modules."""
    before = plugin_settings(octoprint_server)
    yield
    keep = {k: before[k] for k in ("palette", "retraction", "switch_ahead")}
    r = octoprint_server.api("POST", "/api/settings", json={"plugins": {"impression": keep}})
    assert r.status_code == 200, r.text


@pytest.mark.parametrize(
    "kind, rows",
    [("swatches", "squares"), ("gamut", "squares"), ("retraction", "rows"),
     ("switch_single", "rows"), ("switch_blend", "rows")],
)  # fmt: skip
def test_each_job_lands_in_the_file_list_with_its_analysis(
    octoprint_server: OctoPrintServer, kind: str, rows: str
) -> None:
    r = command(octoprint_server, command="calibration_job", kind=kind)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["path"] == f"impression-calibration/{kind}.gcode"
    key = body["key"]["key"]
    assert len(key) == body["key"]["summary"][rows] if rows == "rows" else len(key) > 0
    if rows == "rows":
        assert all(k["apply"] for k in key)
    # OctoPrint files the analysis we hand over through its (quick) analysis queue.
    info = octoprint_server.wait_for(
        lambda: (i := octoprint_server.file_info(body["path"])) and "gcodeAnalysis" in i and i
    )
    assert info and info["type"] == "machinecode"
    analysis = info["gcodeAnalysis"]
    assert analysis["estimatedPrintTime"] > 0
    # Inside the bed of the virtual printer's profile (200 x 200 mm).
    area = analysis["printingArea"]
    assert 0 <= area["minX"] < area["maxX"] <= 200 and 0 <= area["minY"] < area["maxY"] <= 200
    gcode = octoprint_server.download(body["path"]).decode()
    assert "G1" in gcode and ("SWATCH" in gcode or kind not in ("swatches", "gamut"))


def test_the_gamut_card_of_four_inlets_prints_on_marlin_virtual_tools(
    octoprint_server: OctoPrintServer,
) -> None:
    """35 squares, more than Marlin's 16 virtual tools: the recommended first print is
    written with each mix set into T0 rather than refused."""
    server = octoprint_server
    stored = plugin_settings(server)
    before = {"palette": stored["palette"], "machine": {"dialect": stored["machine"]["dialect"]}}
    inlets = [{"name": n, "color": c} for n, c in
              (("Navy", "#112233"), ("Magenta", "#e0007a"), ("Yellow", "#ffe000"),
               ("White", "#fafafa"))]  # fmt: skip
    palette = {"inlets": inlets, "mixes": [{"name": "W", "ratios": [0, 0, 0, 1]}]}
    r = server.api("POST", "/api/settings", json={"plugins": {"impression": {
        "palette": palette, "machine": {"dialect": "marlin-vtools"}}}})  # fmt: skip
    assert r.status_code == 200, r.text
    try:
        r = command(server, command="calibration_job", kind="gamut")
        assert r.status_code == 200, r.text
        summary = r.json()["key"]["summary"]
        assert summary["squares"] == 35 and summary["dialect"] == "marlin-inplace"
        gcode = server.download(r.json()["path"]).decode()
        tools = {ln.split(";")[0].strip() for ln in gcode.splitlines() if ln.startswith("T")}
        assert tools <= {"T0"} and gcode.count("M164 S0") >= 35
    finally:
        r = server.api("POST", "/api/settings", json={"plugins": {"impression": before}})
        assert r.status_code == 200, r.text


def test_the_swatch_card_key_names_every_palette_mix(octoprint_server: OctoPrintServer) -> None:
    names = [m["name"] for m in plugin_settings(octoprint_server)["palette"]["mixes"]]
    body = command(octoprint_server, command="calibration_job", kind="swatches").json()
    assert sorted(k["name"] for k in body["key"]["key"]) == sorted(names)
    state = command(octoprint_server, command="calibration_state").json()
    assert state["card"] == "swatches"
    assert state["jobs"]["swatches"]["key"] == body["key"]


def test_an_unknown_kind_is_refused(octoprint_server: OctoPrintServer) -> None:
    r = command(octoprint_server, command="calibration_job", kind="cube")
    assert r.status_code == 400 and "kind" in r.json()["error"]


def test_make_and_print_on_the_virtual_printer(octoprint_server: OctoPrintServer) -> None:
    octoprint_server.connect_printer()
    r = command(octoprint_server, command="calibration_job", kind="retraction", print=True)
    assert r.status_code == 200, r.text
    assert r.json()["printing"] is True
    job = octoprint_server.wait_for(
        lambda: (s := octoprint_server.job_state())["state"].startswith("Printing") and s
    )
    assert job, octoprint_server.job_state()
    assert job["job"]["file"]["path"] == "impression-calibration/retraction.gcode"
    # Busy: a second print is refused with a message, nothing is replaced.
    again = command(octoprint_server, command="calibration_job", kind="swatches", print=True)
    assert again.status_code == 409 and again.json()["error"]
    octoprint_server.api("POST", "/api/job", json={"command": "cancel"})
    assert octoprint_server.wait_for(
        lambda: octoprint_server.printer_state() == "Operational", timeout=60
    )


def test_a_ladder_row_is_stored(octoprint_server: OctoPrintServer) -> None:
    key = command(octoprint_server, command="calibration_job", kind="retraction").json()["key"]
    row = key["key"][2]
    r = command(octoprint_server, command="calibration_apply", settings=row["apply"])
    assert r.status_code == 200, r.text
    stored = plugin_settings(octoprint_server)["retraction"]
    for name, value in row["apply"].items():
        assert stored[name.split(".", 1)[1]] == value
    assert r.json()["retraction"] == stored


def test_a_refused_row_keeps_the_settings(octoprint_server: OctoPrintServer) -> None:
    before = plugin_settings(octoprint_server)
    r = command(
        octoprint_server, command="calibration_apply", settings={"retraction.length_mm": -4}
    )
    assert r.status_code == 400
    assert r.json()["error"].startswith("retraction.length_mm")
    r = command(octoprint_server, command="calibration_apply", settings={"machine.dialect": "x"})
    assert r.status_code == 400 and "machine.dialect" in r.json()["error"]
    assert plugin_settings(octoprint_server) == before


def test_typed_colours_are_stored_with_the_date_and_compared(
    octoprint_server: OctoPrintServer,
) -> None:
    mixes = plugin_settings(octoprint_server)["palette"]["mixes"]
    a, b = mixes[0]["name"], mixes[1]["name"]
    r = command(
        octoprint_server,
        command="calibration_measure",
        colors={a: "#1090d0", b: "lab(35,25,-45)"},
    )
    assert r.status_code == 200, r.text
    rows = {row["name"]: row for row in r.json()["compare"]}
    assert rows[a]["measured_hex"] == "#1090d0"
    de = color.delta_e00(np.array(rows[b]["predicted_lab"]), np.array([35.0, 25.0, -45.0]))
    assert rows[b]["delta_e00"] == pytest.approx(float(de), abs=0.02)
    stored = {m["name"]: m for m in plugin_settings(octoprint_server)["palette"]["mixes"]}
    today = _dt.date.today().isoformat()
    assert stored[a]["measured_color"] == "#1090d0" and stored[a]["measured_date"] == today
    assert stored[b]["measured_color"] == "lab(35,25,-45)"
    state = command(octoprint_server, command="calibration_state").json()
    assert {row["name"]: row["delta_e00"] for row in state["measured"]}[b] == rows[b]["delta_e00"]


@pytest.mark.parametrize("ratios", [[0.25, 0.75], [1, 1, 0, 0, 0], [1e308, 1e308, 0]])
def test_a_card_square_for_other_filaments_is_refused_readably(
    octoprint_server: OctoPrintServer, ratios: list[float]
) -> None:
    # A gamut card printed for another palette (other inlets), measured afterwards.
    before = plugin_settings(octoprint_server)
    r = command(
        octoprint_server,
        command="calibration_measure",
        colors={"C25+M75": "#123456"},
        mixes=[{"name": "C25+M75", "ratios": ratios}],
    )
    assert r.status_code == 400, r.text
    assert "C25+M75" in r.json()["error"] or "ratios" in r.json()["error"]
    assert plugin_settings(octoprint_server) == before


def test_refit_stores_new_inlet_colours(octoprint_server: OctoPrintServer) -> None:
    settings = plugin_settings(octoprint_server)
    first = settings["palette"]["mixes"][0]["name"]
    r = command(
        octoprint_server,
        command="calibration_measure",
        colors={first: "#2080c0"},
        refit=True,
    )
    assert r.status_code == 200, r.text
    refit = r.json()["refit"]
    assert refit["mean_after"] <= refit["mean_before"]
    inlets = [i["color"] for i in plugin_settings(octoprint_server)["palette"]["inlets"]]
    assert inlets == [i["after_hex"] for i in refit["inlets"]]


def test_bad_measurements_are_refused_and_nothing_stored(
    octoprint_server: OctoPrintServer,
) -> None:
    before = plugin_settings(octoprint_server)
    name = before["palette"]["mixes"][0]["name"]
    for colors in ({name: "#12"}, {"no such mix": "#102030"}, {name: [1, 2]}):
        r = command(octoprint_server, command="calibration_measure", colors=colors)
        assert r.status_code == 400 and r.json()["error"], colors
    assert plugin_settings(octoprint_server) == before


def _post_photo(server: OctoPrintServer, png: bytes, key: Any = None, **form: str) -> Any:
    return server.api(
        "POST",
        "/plugin/impression/calibration/photo",
        key=server.admin_key if key is None else key,
        files={"photo": ("card.png", png, "image/png")},
        data=form,
    )


def test_a_photo_of_the_printed_card_is_read_back(octoprint_server: OctoPrintServer) -> None:
    helpers = _photo_helpers()
    key = command(octoprint_server, command="calibration_job", kind="swatches").json()["key"]
    layout = layout_from_dict(key["summary"]["layout"])
    lab = helpers.true_colours(layout)
    photo, corners = helpers.render_photo(layout, lab, quad=helpers.TILT)
    buf = io.BytesIO()
    Image.fromarray(photo).save(buf, format="PNG")
    before = plugin_settings(octoprint_server)
    given = ";".join(f"{x},{y}" for x, y in corners)
    for form in ({}, {"corners": given}):
        # The card lies on off-white paper, whose colour the user gives.
        r = _post_photo(octoprint_server, buf.getvalue(), reference_color=helpers.PAPER_HEX, **form)
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["found"] is (not form)
        measured = np.array([s["lab"] for s in body["squares"]])
        assert [s["name"] for s in body["squares"]] == [s.name for s in layout.squares]
        assert float(np.max(color.delta_e00(measured, lab))) < 3.0
        assert np.allclose(body["corners_px"], corners, atol=6)
        assert body["preview"].startswith("data:image/png;base64,")
    assert plugin_settings(octoprint_server) == before  # the route stores nothing


def test_a_photo_without_a_card_is_a_clear_error(octoprint_server: OctoPrintServer) -> None:
    buf = io.BytesIO()
    Image.new("RGB", (300, 200), (120, 130, 140)).save(buf, format="PNG")
    r = _post_photo(octoprint_server, buf.getvalue())
    assert r.status_code == 400 and r.json()["error"]
    r = _post_photo(octoprint_server, b"not an image")
    assert r.status_code == 400 and r.json()["error"]
    r = _post_photo(octoprint_server, buf.getvalue(), corners="1,2;3")
    assert r.status_code == 400 and "corners" in r.json()["error"]


@pytest.mark.parametrize("caller", ["anonymous", "nobody", "user"])
def test_the_photo_route_needs_the_preview_permission(
    octoprint_server: OctoPrintServer, caller: str
) -> None:
    buf = io.BytesIO()
    Image.new("RGB", (30, 20), (120, 130, 140)).save(buf, format="PNG")
    files = {"photo": ("card.png", buf.getvalue(), "image/png")}
    url = "/plugin/impression/calibration/photo"
    if caller == "anonymous":
        # A logged-out browser: it passes the CSRF check, so the refusal is the permission's.
        session = requests.Session()
        session.get(octoprint_server.base_url + "/", timeout=30)
        token = next(c.value for c in session.cookies if c.name.startswith("csrf_token"))
        r = session.post(
            octoprint_server.base_url + url,
            files=files,
            headers={"X-CSRF-Token": token},
            timeout=30,
        )
    else:
        r = octoprint_server.api("POST", url, key=octoprint_server.keys[caller], files=files)
    if caller == "user":
        assert r.status_code == 400  # allowed: refused only for what it holds
    else:
        assert r.status_code in (401, 403), r.text


def test_a_photo_that_is_no_picture_is_named_by_its_own_name(
    octoprint_server: OctoPrintServer,
) -> None:
    files = {"photo": ("my card.png", b"these are notes, not a photograph", "image/png")}
    r = octoprint_server.api("POST", "/plugin/impression/calibration/photo", files=files)
    assert r.status_code == 400, r.text
    error = r.json()["error"]
    assert "my card.png" in error and ".tmp" not in error


def _preview_mix_rgb(server: OctoPrintServer, photo_png: Path, width_mm: int) -> dict[str, str]:
    """The colours the Impression tab's preview gives the paper's six mixes."""
    server.upload(photo_png, name="calibration/preview.png")
    request = {
        "command": "preview",
        "path": "calibration/preview.png",
        # Another width each time: the preview cache must not answer.
        "overrides": {"placement.width_mm": width_mm, "image.palette_mode": "nearest"},
    }
    r = server.api("POST", API, key=server.user_key, json=request)
    assert r.status_code in (200, 202), r.text
    body = r.json()
    if body["status"] == "running":

        def ended() -> Any:
            got = server.api("GET", API, key=server.user_key, params={"job": body["job"]}).json()
            return got if got["status"] != "running" else None

        body = server.wait_for(ended, timeout=180, interval=0.5)
        assert body and body["status"] == "done", server.log_tail(30)
    return {m["name"]: m["rgb"] for m in body["result"]["toolpath"]["mixes"]}


def test_stored_card_measurements_change_the_previews_colours(
    octoprint_server: OctoPrintServer, photo_png: Path
) -> None:
    server = octoprint_server
    palette = plugin_settings(server)["palette"]
    # Start uncalibrated (earlier tests stored measured colours).
    uncal = {
        "inlets": palette["inlets"],
        "mixes": [dict(m, measured_color=None, measured_date=None) for m in palette["mixes"]],
        "measurements": [],
    }
    r = server.api("POST", "/api/settings", json={"plugins": {"impression": {"palette": uncal}}})
    assert r.status_code == 200, r.text
    before = _preview_mix_rgb(server, photo_png, 31)
    # Gamut-card squares next to the 50/50 blends (not palette mixes): darker than predicted.
    squares = [("C75+M25", [0.75, 0.25, 0]), ("C25+M75", [0.25, 0.75, 0]),
               ("M75+Y25", [0, 0.75, 0.25]), ("M25+Y75", [0, 0.25, 0.75]),
               ("C75+Y25", [0.75, 0, 0.25]), ("C25+Y75", [0.25, 0, 0.75])]  # fmt: skip
    colors = {name: "lab(30, 0, 0)" for name, _ in squares}
    mixes = [{"name": n, "ratios": r} for n, r in squares]
    r = command(server, command="calibration_measure", colors=colors, mixes=mixes)
    assert r.status_code == 200, r.text
    calibration = r.json()["calibration"]
    assert calibration["measured"] == 6 and calibration["leave_one_out"]["count"] == 6
    stored = plugin_settings(server)["palette"]["measurements"]
    assert sorted(m["name"] for m in stored) == sorted(colors)
    state = command(server, command="calibration_state").json()
    assert state["calibration"]["measured"] == 6
    after = _preview_mix_rgb(server, photo_png, 32)
    # The blends between those squares are now predicted darker.  (The toolpath
    # lists the mixes the plan paints: compare those in both.)
    blends = [n for n in ("C+M", "M+Y", "C+Y") if n in before and n in after]
    assert blends, (before, after)
    for name in blends:
        l_before = color.srgb_to_lab(np.array(color.hex_to_rgb(before[name])))[0]
        l_after = color.srgb_to_lab(np.array(color.hex_to_rgb(after[name])))[0]
        assert l_after < l_before - 3, (name, before[name], after[name])
