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
__plugin_license__ = "AGPLv3"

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


def __plugin_load__() -> None:
    from .plugin import ImpressionPlugin, plugin_hooks

    global __plugin_implementation__, __plugin_hooks__
    __plugin_implementation__ = ImpressionPlugin()
    __plugin_hooks__ = plugin_hooks(__plugin_implementation__)
