"""Settings migration and the save guard, on OctoPrint's real settings (config.yaml on disk)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from harness.octoprint_settings import on_disk, plugin_with_settings, start_up
from octoprint_impression import settings as plugin_settings
from octoprint_impression.core.config import settings_from_dict

GOOD_MIX = {"name": "Teal", "ratios": [0.7, 0.0, 0.3]}


def test_unversioned_settings_are_repaired_keeping_what_is_valid(tmp_path: Path) -> None:
    old = {
        "image": {"k": 40, "colour_count": 5},  # out of range, and a key we never had
        "print": {"nozzle_temp_c": 215.0},  # valid: kept
        "palette": {
            "mixes": [
                GOOD_MIX,
                {"name": "Nothing", "ratios": [0, 0, 0]},
                {"name": "C", "ratios": [1, 0, 0]},
            ]
        },
        "legacy_section": {"x": 1},
    }
    plugin, octo = plugin_with_settings(tmp_path, old)
    start_up(plugin, octo)
    stored = on_disk(tmp_path)
    assert stored["_config_version"] == plugin_settings.VERSION
    assert "legacy_section" not in stored
    assert "k" not in stored.get("image", {}) and "colour_count" not in stored.get("image", {})
    assert stored["print"]["nozzle_temp_c"] == 215.0
    assert [m["name"] for m in stored["palette"]["mixes"]] == ["Teal", "C"]
    # What the plugin now reads validates, with the defaults filling the gaps.
    settings = settings_from_dict(plugin_settings.effective_tree(plugin.stored_settings()))
    assert settings.image.k == 6 and settings.print.nozzle_temp_c == 215.0


def test_a_palette_that_cannot_be_repaired_falls_back_to_the_default(tmp_path: Path) -> None:
    old = {"palette": {"inlets": [{"name": "Only", "color": "#ffffff"}]}}  # one inlet: not a mixer
    plugin, octo = plugin_with_settings(tmp_path, old)
    start_up(plugin, octo)
    assert "palette" not in on_disk(tmp_path)
    assert len(plugin.stored_settings()["palette"]["inlets"]) == 3


def test_fresh_install_stores_only_the_version(tmp_path: Path) -> None:
    plugin, octo = plugin_with_settings(tmp_path, None)
    start_up(plugin, octo)
    assert on_disk(tmp_path) == {"_config_version": plugin_settings.VERSION}


def test_current_settings_are_left_alone(tmp_path: Path) -> None:
    current = {"_config_version": plugin_settings.VERSION, "image": {"k": 9}}
    plugin, octo = plugin_with_settings(tmp_path, current)
    start_up(plugin, octo)
    assert on_disk(tmp_path) == current


@pytest.mark.parametrize(
    "update",
    [{"image": {"k": 1}}, {"palette": {"mixes": [{"name": "x", "ratios": [1, 1]}]}}, {"nope": 1}],
)
def test_on_settings_save_never_stores_invalid_data(tmp_path: Path, update: dict[str, Any]) -> None:
    plugin, octo = plugin_with_settings(
        tmp_path, {"_config_version": plugin_settings.VERSION, "image": {"k": 9}}
    )
    plugin.on_settings_save(update)
    octo.save()
    assert on_disk(tmp_path) == {"_config_version": plugin_settings.VERSION, "image": {"k": 9}}


def test_on_settings_save_stores_the_minimal_diff(tmp_path: Path) -> None:
    plugin, octo = plugin_with_settings(tmp_path, None)
    tree = plugin_settings.defaults()
    tree["palette"]["mixes"].append(GOOD_MIX)
    tree["image"]["k"] = 4
    plugin.on_settings_save(tree)
    octo.save()
    stored = on_disk(tmp_path)
    assert stored["image"] == {"k": 4}
    assert stored["palette"]["mixes"][-1] == {
        **GOOD_MIX,
        "measured_color": None,
        "measured_date": None,
    }
    assert "machine" not in stored
