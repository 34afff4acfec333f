"""Plugin settings over OctoPrint's own ``/api/settings``: validated, refused whole, restricted."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from harness import OctoPrintServer


def _stored(server: OctoPrintServer, key: Any = None) -> dict[str, Any]:
    kwargs = {} if key is None else {"key": key}
    r = server.api("GET", "/api/settings", **kwargs)
    assert r.status_code == 200, r.text
    return r.json()["plugins"]["impression"]


def _save(server: OctoPrintServer, tree: dict[str, Any], **extra: Any) -> Any:
    return server.api("POST", "/api/settings", json={"plugins": {"impression": tree}, **extra})


@pytest.mark.parametrize(
    "update, field",
    [
        ({"image": {"k": 99}}, "image.k"),
        ({"image": {"k": "6"}}, "image.k"),
        ({"print": {"nozzle_temp_c": 300}}, "print.nozzle_temp_c"),
        ({"machine": {"dialect": "sailfish"}}, "machine.dialect"),
        ({"palette": {"mixes": []}}, "palette.mixes"),
        (
            {
                "palette": {
                    "mixes": [
                        {"name": "C", "ratios": [1, 0, 0]},
                        {"name": "Z", "ratios": [0, 0, 0]},
                    ]
                }
            },
            "palette.mixes[1].ratios",
        ),
        ({"palette": {"mixes": [{"name": "C", "ratios": [1, -1, 1]}]}}, "palette.mixes[0].ratios"),
        ({"retraction": {"points": -1}}, "retraction.points"),
        ({"toolpath": {"bogus": True}}, "toolpath.bogus"),
        ({"machine": {"after_print_mix": "1:0"}}, "machine.after_print_mix"),
        ({"machine": {"after_print_mix": "cyan"}}, "machine.after_print_mix"),
    ],
)
def test_invalid_settings_are_refused_with_the_field_named(
    octoprint_server: OctoPrintServer, update: dict[str, Any], field: str
) -> None:
    before = _stored(octoprint_server)
    # A valid change to a core setting in the same request must not be applied either.
    r = _save(octoprint_server, update, appearance={"name": "refused-together"})
    assert r.status_code == 400, r.text
    assert f"plugins.impression.{field}:" in r.json()["error"]
    assert _stored(octoprint_server) == before
    appearance = octoprint_server.api("GET", "/api/settings").json()["appearance"]
    assert appearance["name"] != "refused-together"


def test_a_plugin_tree_that_is_no_mapping_is_refused_naming_it_once(
    octoprint_server: OctoPrintServer,
) -> None:
    before = _stored(octoprint_server)
    r = octoprint_server.api("POST", "/api/settings", json={"plugins": {"impression": 5}})
    assert r.status_code == 400, r.text
    assert "plugins.impression: must be a mapping" in r.json()["error"]
    assert "plugins.impression.plugins" not in r.json()["error"]
    assert _stored(octoprint_server) == before


def test_valid_settings_are_saved_and_read_back(octoprint_server: OctoPrintServer) -> None:
    before = _stored(octoprint_server)
    tree = copy.deepcopy(before)
    tree["image"]["k"] = 5
    tree["machine"]["after_print_mix"] = "30:40:30"
    tree["palette"]["mixes"].append(
        {
            "name": "Brown",
            "ratios": [0.2, 0.5, 0.3],
            "measured_color": "lab(40, 20, 30)",
            "measured_date": "2026-12-01",
        }
    )
    try:
        r = _save(octoprint_server, tree)
        assert r.status_code == 200, r.text
        after = _stored(octoprint_server)
        assert after["image"]["k"] == 5
        assert after["machine"]["after_print_mix"] == "30:40:30"
        assert after["palette"]["mixes"][-1]["name"] == "Brown"
        assert after["palette"]["mixes"][-1]["measured_color"] == "lab(40, 20, 30)"
    finally:
        assert _save(octoprint_server, before).status_code == 200
    assert _stored(octoprint_server) == before


def test_start_gcode_only_for_settings_permission(octoprint_server: OctoPrintServer) -> None:
    admin_view = _stored(octoprint_server)
    assert "G28" in admin_view["machine"]["start_gcode"]
    user_view = _stored(octoprint_server, key=octoprint_server.user_key)
    assert user_view["machine"]["start_gcode"] == ""
    assert user_view["machine"]["end_gcode"] == ""
    assert user_view["image"] == admin_view["image"]  # the rest is readable
    r = octoprint_server.api(
        "POST",
        "/api/settings",
        key=octoprint_server.user_key,
        json={"plugins": {"impression": {"machine": {"start_gcode": "M104 S300"}}}},
    )
    assert r.status_code == 403
    assert (
        _stored(octoprint_server)["machine"]["start_gcode"] == admin_view["machine"]["start_gcode"]
    )
