"""The plugin side of "every mix reaches the printer".

OctoPrint drops ``T<n>`` for a tool its printer profile does not have (its setting
"Sanity check tool commands": ``serial.sanityCheckTools`` in 1.11, the serial connector's
in 2.0); its default profile has one extruder.  The default dialect
(``marlin-inplace``) sends only ``T0``, so it is never affected; a ``marlin-vtools`` job
(one ``T<n>`` per mix) is, unless the printer profile has enough tools.
:class:`DeliveryGuard` makes that visible and fixable wherever the user meets it:

- ``GET ?delivery`` (:meth:`DeliveryGuard.check`): the verdict for the current settings
  (what the next slice sends) or for a G-code file, with the fixes that apply;
- events: after an Impression slice and when a file is selected, a ``delivery_problem``
  plugin message; when such a print starts, the print is PAUSED (before the first dropped
  ``T<n>``: the job heats first) and the message says so;
- ``POST fix_delivery`` (:meth:`DeliveryGuard.fix`): one click to a shared-nozzle printer
  profile with enough tools (OctoPrint's own model of several filaments into one nozzle),
  or to the ``marlin-inplace`` dialect, optionally resuming the paused print.

The verdicts come from the pure :mod:`.core.gcode.delivery`.
"""

from __future__ import annotations

import copy
import logging
import threading
import time
from typing import Any, Optional

from flask_babel import gettext, ngettext

from .core.config import MARLIN_INPLACE
from .core.errors import ConfigError
from .core.gcode.delivery import (
    Delivery,
    check_tools,
    tools_for_settings,
    tools_in_gcode,
)
from .octoprint_compat import sanity_check_tools
from .slicer import build_settings

__all__ = ["FIXES", "MIXING_PROFILE_ID", "DeliveryGuard", "tool_ranges"]

#: The printer profile :meth:`DeliveryGuard.fix` creates (a copy of the current one).
MIXING_PROFILE_ID = "impression_mixing"
#: Its tool count at least: Marlin's default ``MIXING_VIRTUAL_TOOLS``, so one profile fits
#: every job (the writer refuses more than 16 virtual tools).
MIXING_PROFILE_MIN_TOOLS = 16
FIXES = ("printer_profile", "dialect")
#: How long the pause at print start waits for OctoPrint to leave "Starting".
PAUSE_WAIT_S = 10.0


def tool_ranges(tools: tuple[int, ...]) -> str:
    """``T1–T5, T7`` for ``(1, 2, 3, 4, 5, 7)``: runs of consecutive tools."""
    out: list[str] = []
    i = 0
    while i < len(tools):
        j = i
        while j + 1 < len(tools) and tools[j + 1] == tools[j] + 1:
            j += 1
        out.append(f"T{tools[i]}" if i == j else f"T{tools[i]}\u2013T{tools[j]}")
        i = j + 1
    return ", ".join(out)


class DeliveryGuard:
    """Checks, messages, the pause at print start and the fixes.

    Parameters
    ----------
    plugin
        The plugin: its ``_printer_profile_manager``, ``_settings``, ``_file_manager``,
        ``_printer``, ``_plugin_manager``, ``_identifier`` and ``stored_settings()``.
    """

    def __init__(self, plugin: Any) -> None:
        self._plugin = plugin
        self._logger = logging.getLogger(__name__)
        self._lock = threading.Lock()
        self._paused_path: Optional[str] = None

    # ------------------------------------------------------------------ inputs

    @property
    def _profiles(self) -> Any:
        return self._plugin._printer_profile_manager

    def _sanity_check_tools(self) -> bool:
        return sanity_check_tools(self._plugin._settings)

    def _profile(self, profile_id: Optional[str]) -> dict[str, Any]:
        if profile_id:
            profile = self._profiles.get(profile_id)
            if profile is None:
                raise LookupError(profile_id)
            return profile
        return self._profiles.get_current_or_default()

    @staticmethod
    def _extruders(profile: dict[str, Any]) -> int:
        try:
            return max(1, int((profile.get("extruder") or {}).get("count", 1)))
        except (TypeError, ValueError):
            return 1

    @staticmethod
    def _profile_summary(profile: dict[str, Any]) -> dict[str, Any]:
        extruder = profile.get("extruder") or {}
        return {
            "id": profile.get("id"),
            "name": profile.get("name"),
            "extruders": DeliveryGuard._extruders(profile),
            "shared_nozzle": bool(extruder.get("sharedNozzle", False)),
        }

    def _settings_delivery(self, profile: dict[str, Any]) -> tuple[Delivery, str]:
        settings = build_settings(self._plugin.stored_settings(), None, profile)
        return (
            check_tools(
                tools_for_settings(settings),
                self._extruders(profile),
                sanity_check_tools=self._sanity_check_tools(),
            ),
            settings.machine.dialect,
        )

    def _file_on_disk(self, path: str) -> str:
        fm = self._plugin._file_manager
        if not fm.file_exists("local", path):
            raise FileNotFoundError(path)
        return fm.path_on_disk("local", path)

    # ------------------------------------------------------------------ the verdict

    def check(self, file: Optional[str] = None, profile_id: Optional[str] = None) -> dict[str, Any]:
        """The JSON body of ``GET ?delivery`` (``docs/api.md`` lists its keys).

        Raises
        ------
        LookupError
            Unknown printer profile id.
        FileNotFoundError
            No such local file.
        ConfigError
            The stored settings are invalid (for the settings check).
        """
        profile = self._profile(profile_id)
        if file is None:
            settings_verdict, dialect = self._settings_delivery(profile)
            verdict, source = settings_verdict, "settings"
        else:
            try:
                settings_verdict = self._settings_delivery(profile)[0]
            except ConfigError:  # stored settings the next slice refuses: no dialect fix
                settings_verdict = check_tools((), 1)
            scanned = tools_in_gcode(self._file_on_disk(file))
            verdict = check_tools(
                scanned.tools,
                self._extruders(profile),
                sanity_check_tools=self._sanity_check_tools(),
            )
            dialect, source = scanned.dialect, "file"
        fixes: list[dict[str, str]] = []
        if not verdict.ok:
            count = max(MIXING_PROFILE_MIN_TOOLS, verdict.needed_extruders)
            fixes.append(
                {
                    "id": "printer_profile",
                    "label": gettext(
                        "Use a printer profile with %(count)d tools on one shared nozzle",
                        count=count,
                    ),
                }
            )
            if not settings_verdict.ok:
                fixes.append(
                    {
                        "id": "dialect",
                        "label": gettext(
                            "Slice with one tool redefined per mix (M163/M164); "
                            "re-slice the image afterwards"
                        )
                        if source == "file"
                        else gettext("Slice with one tool redefined per mix (M163/M164)"),
                    }
                )
        return {
            "ok": verdict.ok,
            "source": source,
            "file": file,
            "dialect": dialect,
            "tools": list(verdict.tools),
            "dropped_tools": list(verdict.dropped),
            "needed_extruders": verdict.needed_extruders,
            "sanity_check_tools": self._sanity_check_tools(),
            "printer_profile": self._profile_summary(profile),
            "message": "" if verdict.ok else self._message(verdict, profile, source),
            "fixes": fixes,
        }

    def _message(self, verdict: Delivery, profile: dict[str, Any], source: str) -> str:
        values = {
            "tools": tool_ranges(verdict.dropped),
            "profile": profile.get("name") or profile.get("id") or "",
        }
        count = self._extruders(profile)
        if source == "file":
            return ngettext(
                "This G-code file switches mixes with %(tools)s, but OctoPrint will not send "
                'them: the printer profile "%(profile)s" has %(num)d extruder, and '
                "OctoPrint drops every tool change beyond that (Settings > Serial Connection "
                '> Behaviour: "Sanity check tool commands"). The painting would print in one '
                "mix.",
                "This G-code file switches mixes with %(tools)s, but OctoPrint will not send "
                'them: the printer profile "%(profile)s" has %(num)d extruders, and '
                "OctoPrint drops every tool change beyond that (Settings > Serial Connection "
                '> Behaviour: "Sanity check tool commands"). The painting would print in one '
                "mix.",
                count,
                **values,
            )
        return ngettext(
            "A job sliced with the current settings switches mixes with %(tools)s, but "
            'OctoPrint will not send them: the printer profile "%(profile)s" has %(num)d '
            "extruder, and OctoPrint drops every tool change beyond that (Settings > Serial "
            'Connection > Behaviour: "Sanity check tool commands"). The painting would print '
            "in one mix.",
            "A job sliced with the current settings switches mixes with %(tools)s, but "
            'OctoPrint will not send them: the printer profile "%(profile)s" has %(num)d '
            "extruders, and OctoPrint drops every tool change beyond that (Settings > Serial "
            'Connection > Behaviour: "Sanity check tool commands"). The painting would print '
            "in one mix.",
            count,
            **values,
        )

    # ------------------------------------------------------------------ events

    def on_event(self, event: str, payload: Any) -> None:
        """SlicingDone / FileSelected / PrintStarted: check, message, pause."""
        if not isinstance(payload, dict):
            return
        try:
            if event == "SlicingDone" and payload.get("slicer", "impression") == "impression":
                if payload.get("gcode_location", "local") == "local" and payload.get("gcode"):
                    self._report(payload["gcode"], "sliced")
            elif event == "FileSelected" and payload.get("origin") == "local":
                self._report(payload.get("path"), "selected")
            elif event == "PrintStarted" and payload.get("origin") == "local":
                self._report(payload.get("path"), "print_paused", pause=True)
            elif event in ("PrintDone", "PrintFailed", "PrintCancelled"):
                with self._lock:
                    self._paused_path = None
        except Exception:  # an event handler must never break OctoPrint's event loop
            self._logger.exception("Delivery check on %s failed", event)

    def _report(self, path: Any, when: str, pause: bool = False) -> None:
        if not isinstance(path, str) or not path.lower().endswith((".gcode", ".gco", ".g")):
            return
        body = self.check(file=path)
        if body["ok"]:
            return
        if pause:
            # PrintStarted fires while OctoPrint is still "Starting"; a pause then is undone
            # when the job switches to "Printing".  Wait for that (a few ms) in a thread of
            # our own, so OctoPrint's event loop goes on, then pause.
            threading.Thread(
                target=self._pause_then_send,
                args=(path, when, body),
                name="impression-delivery-pause",
                daemon=True,
            ).start()
        else:
            self._send_problem(path, when, body, paused=False)

    def _pause_then_send(self, path: str, when: str, body: dict[str, Any]) -> None:
        printer = self._plugin._printer
        deadline = time.monotonic() + PAUSE_WAIT_S
        while printer.get_state_id() == "STARTING" and time.monotonic() < deadline:
            time.sleep(0.02)
        paused = False
        if printer.is_printing():
            printer.pause_print(tags={"plugin:impression", "trigger:delivery"})
            paused = True
            with self._lock:
                self._paused_path = path
        self._send_problem(path, when, body, paused=paused)

    def _send_problem(self, path: str, when: str, body: dict[str, Any], paused: bool) -> None:
        self._logger.warning(
            "%s: %s%s", path, body["message"], " The print is paused." if paused else ""
        )
        self._plugin._plugin_manager.send_plugin_message(
            self._plugin._identifier,
            {
                "type": "delivery_problem",
                "payload": {"when": when, "file": path, "paused": paused, "delivery": body},
            },
        )

    # ------------------------------------------------------------------ fixes

    def fix(self, fix: str, file: Optional[str] = None, resume: bool = False) -> dict[str, Any]:
        """Apply a fix; returns ``{"fixed", "printer_profile", "delivery", "resumed"}``.

        Raises
        ------
        ValueError
            Unknown fix.
        """
        if fix == "printer_profile":
            before = self.check(file=file)
            self.select_mixing_profile(before["needed_extruders"])
        elif fix == "dialect":
            self._set_dialect(MARLIN_INPLACE)
        else:
            raise ValueError(fix)
        after = self.check(file=file)
        resumed = False
        if resume and after["ok"]:
            with self._lock:
                paused_path, self._paused_path = self._paused_path, None
            if paused_path is not None and self._plugin._printer.is_paused():
                self._plugin._printer.resume_print(tags={"plugin:impression", "trigger:delivery"})
                resumed = True
        self._plugin._plugin_manager.send_plugin_message(
            self._plugin._identifier,
            {"type": "delivery_fixed", "payload": {"fix": fix, "delivery": after}},
        )
        return {
            "fixed": fix,
            "printer_profile": after["printer_profile"],
            "delivery": after,
            "resumed": resumed,
        }

    def select_mixing_profile(self, needed_extruders: int = 1) -> dict[str, Any]:
        """Create or update the shared-nozzle profile, make it the default and select it.

        A copy of the current profile (bed, volume, axes, nozzle) with
        ``extruder.count`` = max(16, ``needed_extruders``) and ``sharedNozzle``: OctoPrint
        then sends every ``T<n>`` and shows one hotend temperature, and a paused print
        resumes with it.
        """
        base = self._profiles.get_current_or_default()
        profile = copy.deepcopy(base)
        count = max(MIXING_PROFILE_MIN_TOOLS, needed_extruders, self._extruders(profile))
        profile["id"] = MIXING_PROFILE_ID
        if base.get("id") != MIXING_PROFILE_ID:
            # Short: OctoPrint 2.0's slicing dialog shows it in a 188 px wide list.
            profile["name"] = gettext(
                "%(name)s (mixing hotend)", name=base.get("name") or gettext("Printer")
            )
        extruder = dict(profile.get("extruder") or {})
        extruder["count"] = count
        extruder["sharedNozzle"] = True
        extruder["offsets"] = [(0.0, 0.0)] * count
        profile["extruder"] = extruder
        saved = self._profiles.save(
            profile, allow_overwrite=True, make_default=True, trigger_event=True
        )
        self._profiles.select(MIXING_PROFILE_ID)
        # OctoPrint 2.0's serial connector keeps the profile object it was given when the
        # printer connected (1.11 asks the profile manager at every tool change), so the
        # selected profile alone would not reach a connected printer: a resumed painting
        # would still lose T1...  That object is the one ``base`` came from; its tools are
        # updated in place.
        if self._profiles.get_current_or_default() is not base:
            base["extruder"] = copy.deepcopy(extruder)
        self._logger.info(
            "Selected printer profile %s (%d tools, shared nozzle) so that every mix is sent",
            MIXING_PROFILE_ID,
            count,
        )
        return saved

    def _set_dialect(self, dialect: str) -> None:
        self._plugin._settings.set(["machine", "dialect"], dialect)
        self._plugin._settings.save()
        self._logger.info("Dialect set to %s so that every mix is sent", dialect)
