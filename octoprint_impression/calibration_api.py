"""Calibration in OctoPrint: test prints, picked ladder rows and measured colours.

The SimpleApi commands (``POST /api/plugin/impression``) and the photo route
(``POST /plugin/impression/calibration/photo``) over
:mod:`octoprint_impression.core.calibration`:

==============================  ==============================================
``calibration_job``             PREVIEW + FILES_UPLOAD (+ PRINT with ``print``):
                                G-code from the current settings into
                                ``impression-calibration/<kind>.gcode``
``calibration_state``           PREVIEW: the last jobs' keys and the stored
                                measurements against the prediction
``calibration_apply``           SETTINGS: store a ladder row's settings
``calibration_measure``         SETTINGS: store measured colours (and refit)
photo route                     PREVIEW: measure a photo of the card (stores
                                nothing; the UI sends what the user accepts
                                to ``calibration_measure``)
==============================  ==============================================

The key of each job made is kept in the plugin's data folder, so a photo is
read against the card that was actually printed, not one made from settings
edited since.

Everything that computes (making the G-code, predicting and comparing colours,
reading a photo) runs in the worker process (:mod:`.jobs`): OctoPrint's own
process only checks permissions and input, stores, and answers.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import tempfile
from typing import Any, NoReturn

import flask
from flask_babel import gettext
from octoprint.access.permissions import Permissions

from . import settings as plugin_settings
from .api_errors import api_error, worker_error
from .core.config import apply_overrides, settings_from_dict, settings_to_dict
from .core.errors import ConfigError, ImpressionError
from .core.fileio import atomic_output
from .core.ratios import ratios_problem
from .octoprint_compat import print_local_file
from .worker import WorkerCancelled, WorkerError

__all__ = ["CALIBRATION_COMMANDS", "FOLDER", "KINDS", "CalibrationApi", "PHOTO_MAX_BYTES"]

CALIBRATION_COMMANDS: dict[str, list[str]] = {
    "calibration_job": ["kind"],
    "calibration_state": [],
    "calibration_apply": ["settings"],
    "calibration_measure": ["colors"],
}

#: Local storage folder of the calibration G-code.
FOLDER = "impression-calibration"

#: API kind → what it makes (the file is named after the API kind).
KINDS = ("swatches", "gamut", "retraction", "switch_single", "switch_blend")

#: Settings groups a ladder row may set (nothing of the machine).
_APPLY_GROUPS = ("retraction", "switch_ahead")

#: Upload limit of the photo route (``octoprint.server.http.bodysize``).
PHOTO_MAX_BYTES = 30 * 1024 * 1024
#: How long a calibration print waits for OctoPrint to store its print's analysis (the
#: queue takes a second between files, and pauses while a print runs).
ANALYSIS_WAIT_S = 10.0

_STATE_FILE = "calibration.json"


def _grid_mix(value: Any) -> bool:
    """A gamut card square that is not a palette mix: ``{"name", "ratios": [...]}``."""
    if not isinstance(value, dict) or not isinstance(value.get("name"), str):
        return False
    ratios = value.get("ratios")
    return (
        isinstance(ratios, list)
        and 2 <= len(ratios) <= 5
        and all(isinstance(r, (int, float)) and not isinstance(r, bool) for r in ratios)
        # negative, all zero, or adding up beyond any number (1e308 twice) is no mix
        and ratios_problem(ratios, len(ratios)) is None
    )


class CalibrationApi:
    """Calibration handlers; ``plugin`` gives the injected OctoPrint services."""

    def __init__(self, plugin: Any) -> None:
        self._plugin = plugin

    # ------------------------------------------------------------------ helpers

    @staticmethod
    def _allowed(*permissions: Any) -> bool:
        return all(p.can() for p in permissions)

    @staticmethod
    def _denied() -> NoReturn:
        api_error(403, gettext("You do not have the permission for this."))

    @staticmethod
    def _preview_permission() -> Any:
        return Permissions.PLUGIN_IMPRESSION_PREVIEW

    def _state_path(self) -> str:
        return os.path.join(self._plugin.get_plugin_data_folder(), _STATE_FILE)

    def load_state(self) -> dict[str, Any]:
        """``{"jobs": {kind: {...}}, "card": kind of the last card}`` (empty when none)."""
        try:
            with open(self._state_path(), encoding="utf-8") as fh:
                state = json.load(fh)
        except (OSError, ValueError):
            return {"jobs": {}, "card": None}
        if not isinstance(state, dict) or not isinstance(state.get("jobs"), dict):
            return {"jobs": {}, "card": None}
        return state

    def _save_state(self, state: dict[str, Any]) -> None:
        with atomic_output(self._state_path(), "w") as fh:
            json.dump(state, fh)

    def _current(self) -> Any:
        """The validated settings as stored (Settings), or raise ConfigError."""
        return settings_from_dict(plugin_settings.effective_tree(self._plugin.stored_settings()))

    def _store(self, update: dict[str, Any]) -> Any:
        """Validate and store a partial settings tree like a settings save; the Settings."""
        import octoprint.plugin

        settings = plugin_settings.validate_update(self._plugin.stored_settings(), update)
        octoprint.plugin.SettingsPlugin.on_settings_save(self._plugin, settings_to_dict(settings))
        self._plugin._settings.save(trigger_event=True)
        return settings

    # ------------------------------------------------------------------ commands

    def on_command(self, command: str, data: dict[str, Any]) -> Any:
        handler = getattr(self, "_cmd_" + command.removeprefix("calibration_"))
        try:
            return handler(data)
        except ConfigError as exc:
            api_error(400, str(exc))
        except ImpressionError as exc:
            api_error(400, str(exc))
        except (WorkerError, WorkerCancelled) as exc:
            worker_error(exc)

    def _cmd_job(self, data: dict[str, Any]) -> Any:
        want_print = data.get("print") is True
        needed = [self._preview_permission(), Permissions.FILES_UPLOAD]
        if want_print:
            needed.append(Permissions.PRINT)
        if not self._allowed(*needed):
            self._denied()
        kind = data.get("kind")
        if kind not in KINDS:
            api_error(400, gettext("kind: expected one of %(kinds)s", kinds=", ".join(KINDS)))
        path = f"{FOLDER}/{kind}.gcode"
        printer = self._plugin._printer
        if want_print and not (printer.is_operational() and not printer.is_printing()):
            api_error(409, gettext("The printer is not connected or busy: connect it first."))
        job_file = (printer.get_current_job() or {}).get("file") or {}
        if job_file.get("path") == path and (printer.is_printing() or printer.is_paused()):
            api_error(409, gettext("This calibration file is being printed."))

        from .slicer import build_settings

        settings = build_settings(
            self._plugin.stored_settings(), None, self._plugin.current_printer_profile()
        )
        made = self._add_to_storage(kind, settings, path)
        key = made["key"]
        state = self.load_state()
        entry = {
            "kind": kind,
            "path": path,
            "made": _dt.datetime.now().isoformat(sep=" ", timespec="seconds"),
            "key": key,
            # The calibration page tells what the card costs (size, time, filament).
            "estimated_print_time_s": made["estimated_print_time_s"],
            "filament_mm": made["analysis"]["filament"]["tool0"]["length"],
        }
        state["jobs"][kind] = entry
        if kind in ("swatches", "gamut"):
            state["card"] = kind
        self._save_state(state)
        printing = False
        if want_print:
            print_local_file(
                self._plugin._file_manager,
                printer,
                path,
                self._user(),
                analysis_wait_s=ANALYSIS_WAIT_S,
            )
            printing = True
        return flask.jsonify(
            {
                "path": path,
                "key": key,
                "printing": printing,
                "estimated_print_time_s": made["estimated_print_time_s"],
                "filament_mm": entry["filament_mm"],
                "lines": made["lines"],
            }
        )

    @staticmethod
    def _user() -> str | None:
        from flask_login import current_user

        with contextlib.suppress(Exception):
            return current_user.get_name()
        return None

    def _add_to_storage(self, kind: str, settings: Any, path: str) -> dict[str, Any]:
        """Make the job's G-code in the worker and add it to local storage; the job's result."""
        from octoprint.filemanager import FileDestinations
        from octoprint.filemanager.util import DiskFileWrapper

        fm = self._plugin._file_manager
        tmp_dir = tempfile.mkdtemp(prefix="impression-cal-")
        tmp = os.path.join(tmp_dir, os.path.basename(path))
        try:
            made = self._plugin.run_worker_job(
                "calibration_make",
                {
                    "calibration": kind,
                    "settings": settings_to_dict(settings),
                    "source_name": os.path.basename(path),
                    "output": tmp,
                },
            )
            fm.add_folder(FileDestinations.LOCAL, FOLDER, ignore_existing=True)
            fm.add_file(
                FileDestinations.LOCAL,
                path,
                DiskFileWrapper(os.path.basename(path), tmp, move=True),
                allow_overwrite=True,
                analysis=made["analysis"],
                user=self._user(),
            )
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            with contextlib.suppress(OSError):
                os.rmdir(tmp_dir)
        return made

    def _cmd_state(self, data: dict[str, Any]) -> Any:
        if not self._allowed(self._preview_permission()):
            self._denied()
        settings = self._current()
        compared = self._plugin.run_worker_job(
            "calibration_compare", {"settings": settings_to_dict(settings)}
        )
        state = self.load_state()
        return flask.jsonify(
            {
                "jobs": state["jobs"],
                "card": state.get("card"),
                "measured": compared["measured"],
                "calibration": compared.get("calibration"),
            }
        )

    def _cmd_apply(self, data: dict[str, Any]) -> Any:
        if not self._allowed(Permissions.SETTINGS):
            self._denied()
        values = data.get("settings")
        if not isinstance(values, dict) or not values:
            api_error(400, gettext("settings: expected a mapping of setting names"))
        for name in values:
            if not isinstance(name, str) or name.split(".", 1)[0] not in _APPLY_GROUPS:
                api_error(
                    400,
                    gettext(
                        "%(name)s: a calibration row only sets retraction and switch-ahead",
                        name=name,
                    ),
                )
        tree = plugin_settings.effective_tree(self._plugin.stored_settings())
        update = apply_overrides({g: tree.get(g, {}) for g in _APPLY_GROUPS}, values)
        settings = self._store(update)
        stored = settings_to_dict(settings)
        return flask.jsonify({g: stored[g] for g in _APPLY_GROUPS})

    def _cmd_measure(self, data: dict[str, Any]) -> Any:
        if not self._allowed(Permissions.SETTINGS):
            self._denied()
        colors = data.get("colors")
        if not isinstance(colors, dict) or not colors:
            api_error(400, gettext("colors: expected a mapping of mix names to colours"))
        for name, value in colors.items():
            ok = isinstance(value, str) or (
                isinstance(value, list)
                and len(value) == 3
                and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
            )
            if not ok:
                api_error(
                    400, gettext("%(name)s: expected hex, lab(…) text or [L, a, b]", name=name)
                )
        mixes = data.get("mixes") or []
        if not isinstance(mixes, list) or not all(_grid_mix(m) for m in mixes):
            api_error(400, gettext("mixes: expected a list of {name, ratios}"))
        settings = self._current()
        inlets = len(settings.palette.inlets)
        for mix in mixes:
            if len(mix["ratios"]) != inlets:
                api_error(
                    400,
                    gettext(
                        "%(name)s has %(count)d ratios, but the palette has %(inlets)d inlets: "
                        "the card was made for other filaments; make a new card",
                        name=mix["name"],
                        count=len(mix["ratios"]),
                        inlets=inlets,
                    ),
                )
        body = self._plugin.run_worker_job(
            "calibration_measure",
            {
                "settings": settings_to_dict(settings),
                "colors": colors,
                "mixes": mixes,
                "refit": data.get("refit") is True,
            },
        )
        stored = self._store({"palette": body["palette"]})
        body["palette"] = settings_to_dict(stored)["palette"]
        return flask.jsonify(body)

    # ------------------------------------------------------------------ photo route

    def photo(self) -> Any:
        """``POST /plugin/impression/calibration/photo``.

        Multipart ``photo`` (or ``file``); optional ``corners`` (``"x,y;x,y;x,y;x,y"``, photo
        pixels, top left clockwise), ``reference`` (``surround`` / ``gaps``) and
        ``reference_color`` (its true colour, default white; ``none``: grey).
        """
        if not self._allowed(self._preview_permission()):
            self._denied()
        # OctoPrint's server streams multipart files to disk and hands the view
        # "<field>.name" and "<field>.path" form values instead of the file.
        from octoprint.settings import settings as octoprint_settings

        form = flask.request.values
        suffixes = octoprint_settings().get(["server", "uploads"]) or {}
        name = path = None
        for field in ("photo", "file"):  # "file": what OctoPrint's JS client uploads
            name = form.get(field + "." + suffixes.get("nameSuffix", "name"))
            path = form.get(field + "." + suffixes.get("pathSuffix", "path"))
            if name and path:
                break
        if not name or not path or not os.path.isfile(path):
            api_error(400, gettext("photo: no photo uploaded"))

        # OctoPrint keeps the upload under a temporary name: messages name the user's file.
        def named(exc: Exception) -> str:
            return str(exc).replace(os.path.basename(path), os.path.basename(name))

        try:
            return self._measure_photo(path, form)
        except ImpressionError as exc:  # ConfigError too
            api_error(400, named(exc))
        except WorkerError as exc:
            worker_error(WorkerError(named(exc), exc.internal))
        except WorkerCancelled as exc:
            worker_error(exc)

    def _card_layout(self) -> tuple[dict[str, Any] | None, str]:
        """The layout of the last card made (None: the current settings' card) and its kind."""
        state = self.load_state()
        card = state.get("card")
        entry = state["jobs"].get(card) if card else None
        if entry:
            return entry["key"]["summary"]["layout"], card
        return None, "swatches"

    def _measure_photo(self, path: str, form: Any) -> Any:
        settings = self._current()
        layout, card = self._card_layout()
        # The white balance needs the colour of what the card lies on (paper, bed).
        reference_color: str | None = (form.get("reference_color") or "#ffffff").strip()
        if reference_color.lower() == "none":
            reference_color = None  # only its lightness: neutral grey
        body = self._plugin.run_worker_job(
            "calibration_photo",
            {
                "settings": settings_to_dict(settings),
                "photo": path,
                "layout": layout,
                "corners": form.get("corners") or "",
                "reference": (form.get("reference") or "surround").strip(),
                "reference_color": reference_color,
            },
        )
        body["card"] = card
        return flask.jsonify(body)
