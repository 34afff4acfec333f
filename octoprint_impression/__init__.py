"""Impression: an OctoPrint slicer that turns a picture into diamond-hotend G-code.

This module is only the plugin's identity card.  OctoPrint's classes are
imported in :func:`__plugin_load__`, so ``python -m octoprint_impression`` and
the pure core (:mod:`octoprint_impression.core`) start without loading OctoPrint.
"""

from __future__ import annotations

__plugin_name__ = "Impression"
__plugin_identifier__ = "impression"
__plugin_pythoncompat__ = ">=3.9,<4"
__plugin_description__ = (
    "Turns an image into G-code for a mixing (diamond) hotend: an impression "
    "painting printed in several filament mixes with no purge tower."
)
__plugin_author__ = "Impression developers"
__plugin_license__ = "AGPL-3.0-or-later"
__plugin_url__ = "https://github.com/impression-painting/OctoPrint-Impression"

#: OctoPrint's default tab order with the Impression tab after the GCode Viewer.  The tab bar
#: has room for about 560 px beside the sidebar at every desktop width (OctoPrint's layout is
#: 940 px wide, and bootstrap-tabdrop keeps 56 px for its "more" menu), which the five core
#: tabs nearly fill; a plugin tab is appended last and so lands in the overflow menu.  An
#: overlay only changes the default: an order the user set under Appearance still wins.
__plugin_settings_overlay__ = {
    "appearance": {
        "components": {
            "order": {
                "tab": [
                    "temperature",
                    "control",
                    "plugin_gcodeviewer",
                    "plugin_impression",
                    "terminal",
                    "timelapse",
                ]
            }
        }
    }
}

#: The oldest OctoPrint the plugin runs on: the oldest one CI runs it with.  OctoPrint
#: is not a pip dependency (installing the plugin must never up- or downgrade the
#: user's OctoPrint), so the plugin checks it when OctoPrint loads it.
MIN_OCTOPRINT_VERSION = "1.11.0"


def octoprint_is_supported(version: str | None = None) -> bool:
    """Whether this OctoPrint (or the one of ``version``) is recent enough, logging why not."""
    import logging

    from octoprint.util.version import (
        get_comparable_version,
        get_octoprint_version_string,
        is_octoprint_compatible,
    )

    kwargs = {}
    if version is not None:
        kwargs["octoprint_version"] = get_comparable_version(version, base=True)
    if is_octoprint_compatible(f">={MIN_OCTOPRINT_VERSION}", **kwargs):
        return True
    logging.getLogger("octoprint.plugins.impression").error(
        "Impression needs OctoPrint %s or later, but this is OctoPrint %s: not loading it. "
        "Update OctoPrint (Settings > Software Update), then restart it.",
        MIN_OCTOPRINT_VERSION,
        version or get_octoprint_version_string(),
    )
    return False


def __plugin_check__() -> bool:
    return octoprint_is_supported()


def __plugin_load__() -> None:
    from .plugin import ImpressionPlugin, plugin_hooks

    global __plugin_implementation__, __plugin_hooks__
    __plugin_implementation__ = ImpressionPlugin()
    __plugin_hooks__ = plugin_hooks(__plugin_implementation__)
