"""Layout 1 → 2 (issue 13): palette mode auto and the perceptual intent became the defaults.

On OctoPrint's real settings (config.yaml on disk), as at start-up.
"""

from __future__ import annotations

from pathlib import Path

from harness.octoprint_settings import on_disk, plugin_with_settings, start_up
from octoprint_impression import settings as plugin_settings
from octoprint_impression.core.config import settings_from_dict

OWN_MIXES = [
    {"name": "Teal", "ratios": [0.7, 0.0, 0.3], "measured_color": "#1a8a8a"},
    {"name": "C", "ratios": [1, 0, 0]},
]


def _effective(plugin) -> object:
    return settings_from_dict(
        plugin_settings.effective_tree(plugin._settings.get_all_data(merged=False))
    )


def test_a_user_on_the_old_default_gets_auto_and_perceptual(tmp_path: Path) -> None:
    # Version 1 with a changed k and nozzle, the mixes and mode left at their defaults.
    plugin, octo = plugin_with_settings(
        tmp_path, {"_config_version": 1, "image": {"k": 7}, "print": {"nozzle_temp_c": 215.0}}
    )
    start_up(plugin, octo)
    stored = on_disk(tmp_path)
    assert stored["_config_version"] == plugin_settings.VERSION == 2
    assert stored["image"] == {"k": 7} and stored["print"] == {"nozzle_temp_c": 215.0}
    image = _effective(plugin).image
    assert (image.palette_mode, image.intent, image.k) == ("auto", "perceptual", 7)


def test_a_user_with_an_own_mix_list_keeps_nearest_and_colorimetric(tmp_path: Path) -> None:
    plugin, octo = plugin_with_settings(
        tmp_path, {"_config_version": 1, "palette": {"mixes": OWN_MIXES}}
    )
    start_up(plugin, octo)
    stored = on_disk(tmp_path)
    assert stored["_config_version"] == 2
    assert stored["image"] == {"palette_mode": "nearest", "intent": "colorimetric"}
    settings = _effective(plugin)
    assert [m.name for m in settings.palette.mixes] == ["Teal", "C"]
    assert settings.palette.mixes[0].measured_color == "#1a8a8a"
    assert settings.image.palette_mode == "nearest"


def test_an_explicit_mode_is_kept_and_a_second_start_changes_nothing(tmp_path: Path) -> None:
    plugin, octo = plugin_with_settings(
        tmp_path,
        {
            "_config_version": 1,
            "palette": {"mixes": OWN_MIXES},
            "image": {"palette_mode": "distinct"},
        },
    )
    start_up(plugin, octo)
    first = on_disk(tmp_path)
    assert first["image"] == {"palette_mode": "distinct"}
    # Layout 2 stored: the next start-up migrates nothing.
    plugin, octo = plugin_with_settings(tmp_path, first)
    start_up(plugin, octo)
    assert on_disk(tmp_path) == first


def test_an_unversioned_own_list_is_repaired_and_keeps_nearest(tmp_path: Path) -> None:
    old = {"palette": {"mixes": [*OWN_MIXES, {"name": "Nothing", "ratios": [0, 0, 0]}]}}
    plugin, octo = plugin_with_settings(tmp_path, old)
    start_up(plugin, octo)
    stored = on_disk(tmp_path)
    assert [m["name"] for m in stored["palette"]["mixes"]] == ["Teal", "C"]
    assert stored["image"]["palette_mode"] == "nearest"
