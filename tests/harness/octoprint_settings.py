"""The plugin on OctoPrint's real settings (``config.yaml`` on disk), started up as OctoPrint does.

For the settings-migration tests: no server, but OctoPrint's own ``Settings`` and
``plugin_settings``, so migration and save guards run on the real storage.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import octoprint.plugin
import yaml
from octoprint.settings import Settings as OctoPrintSettings

from octoprint_impression.plugin import ImpressionPlugin

__all__ = ["on_disk", "plugin_with_settings", "start_up"]


def plugin_with_settings(
    basedir: Path, stored: dict[str, Any] | None
) -> tuple[ImpressionPlugin, OctoPrintSettings]:
    """The plugin on OctoPrint's real settings, ``config.yaml`` in ``basedir`` holding ``stored``."""
    config = {"server": {"firstRun": False}}
    if stored is not None:
        config["plugins"] = {"impression": stored}
    (basedir / "config.yaml").write_text(yaml.safe_dump(config))
    octo = OctoPrintSettings(configfile=str(basedir / "config.yaml"), basedir=str(basedir))
    plugin = ImpressionPlugin()
    plugin._identifier = "impression"
    plugin._logger = logging.getLogger("octoprint.plugins.impression")
    plugin._settings = octoprint.plugin.plugin_settings(
        "impression", defaults=plugin.get_settings_defaults(), settings=octo
    )
    return plugin, octo


def start_up(plugin: ImpressionPlugin, octo: OctoPrintSettings) -> None:
    """What OctoPrint does for a SettingsPlugin at start-up (octoprint/__init__.py)."""
    version = plugin.get_settings_version()
    stored_version = plugin._settings.get_int([octoprint.plugin.SettingsPlugin.config_version_key])
    if stored_version is None or stored_version < version:
        plugin.on_settings_migrate(version, stored_version)
        plugin._settings.set_int(
            [octoprint.plugin.SettingsPlugin.config_version_key], version, force=True
        )
    plugin.on_settings_cleanup()
    octo.save()


def on_disk(basedir: Path) -> dict[str, Any]:
    """The plugin's part of ``config.yaml`` as OctoPrint saved it."""
    return (
        (yaml.safe_load((basedir / "config.yaml").read_text()) or {})
        .get("plugins", {})
        .get("impression", {})
    )
