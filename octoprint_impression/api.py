"""The plugin's SimpleApi at ``/api/plugin/impression``.

Every request is checked against a permission here (the core only refuses
anonymous callers because ``is_api_protected`` is True):

==================================  ==========================================
``GET``                             PREVIEW: dialects, defaults, keys, schema
``GET ?job=<id>[&have=plan,…]``     PREVIEW: a preview job's state and result (running:
                                    its ready ``parts`` but those in ``have``, ``stage``)
``GET ?slicing=<gcode path>``       SLICE: the last slicing event for a target
``GET ?mix_sections=<gcode path>``  FILES_DOWNLOAD: where each ``;MIX:`` section starts
``GET ?delivery[&file=][&profile=]`` PREVIEW: would OctoPrint send every mix command
``POST colors``                     PREVIEW: predicted/measured mix colours
``POST preview``                    PREVIEW: start (or fetch cached) preview; with
                                    ``compare_intents: true`` also the other rendering
                                    intent's colour plan (result ``intents``)
``POST cancel_preview``             PREVIEW
``POST keep_warm``                  PREVIEW: the tab is open, keep the worker warm
``POST cancel_slice``               SLICE: cancel slicing into a G-code path
``POST suggest``                    PREVIEW: start "which spools to load?" for an image
``GET ?suggestion=<id>``            PREVIEW: a suggestion job's state and result
``POST fix_delivery``               SETTINGS (+ PRINT to resume): see :mod:`.delivery`
``POST calibration_*``              see :mod:`.calibration_api`
==================================  ==========================================

Errors are ``{"error": message}`` with 400 (bad input), 403 or 404 (500 when
a worker job fails on its own account).  Whatever computes colours runs in the
worker process (:mod:`.jobs`), never in OctoPrint's.
"""

from __future__ import annotations

import dataclasses
import os
import posixpath
import threading
from collections import OrderedDict
from typing import Any
from urllib.parse import quote

import flask
import octoprint.filemanager
from flask_babel import gettext
from octoprint.access.permissions import Permissions

from . import settings as plugin_settings
from .api_errors import api_error, worker_error
from .calibration_api import CALIBRATION_COMMANDS
from .core.config import (
    DIALECTS,
    MARLIN_INPLACE,
    MARLIN_VTOOLS,
    field_schema,
    settings_from_dict,
    settings_to_dict,
)
from .core.errors import ConfigError
from .slicer import PROFILE_KEYS, SLICER_TYPE, build_settings, slicer_properties
from .worker import WorkerCancelled, WorkerError

__all__ = [
    "COMMANDS",
    "ImpressionApi",
    "SlicingEvents",
    "refuse_non_object_commands",
    "refuse_unusable_slice_targets",
]

COMMANDS: dict[str, list[str]] = {
    "colors": ["palette"],
    "preview": ["path"],
    "cancel_preview": ["job"],
    "keep_warm": [],
    "cancel_slice": ["gcode"],
    "suggest": ["path"],
    "fix_delivery": ["fix"],
    **CALIBRATION_COMMANDS,  # calibration_api.py
}

_SLICING_EVENTS = {
    "SlicingStarted": "started",
    "SlicingDone": "done",
    "SlicingFailed": "failed",
    "SlicingCancelled": "cancelled",
}


def dialects() -> list[dict[str, str]]:
    """The firmware dialects with a one-line hint of the set-up each needs."""
    info = {
        MARLIN_INPLACE: (
            gettext("Marlin, one tool redefined per mix (M163/M164)"),
            gettext(
                "Marlin with MIXING_EXTRUDER (Geeetech, ZONESTAR): T0 stays selected and each "
                "mix redefines it, so OctoPrint's default printer profile sends every mix."
            ),
        ),
        MARLIN_VTOOLS: (
            gettext("Marlin virtual tools (M163/M164, T)"),
            gettext(
                "Marlin with MIXING_EXTRUDER and MIXING_VIRTUAL_TOOLS, one tool per mix; "
                "OctoPrint's printer profile needs that many extruders (shared nozzle)."
            ),
        ),
        "marlin-direct": (
            gettext("Marlin direct mixing (M165)"),
            gettext("Marlin with MIXING_EXTRUDER and DIRECT_MIXING_IN_G1, which enables M165."),
        ),
        "reprapfirmware": (
            gettext("RepRapFirmware (M567)"),
            gettext("Define one tool over all mixing drives in config.g, e.g. M563 P0 D0:1:2 H1."),
        ),
        "kalico": (
            gettext("Kalico (SET_MIXING_EXTRUDER)"),
            gettext("Kalico with a [mixing_extruder] section listing the hotend's steppers."),
        ),
    }
    return [
        {"id": d, "name": info.get(d, (d, ""))[0], "hint": info.get(d, (d, ""))[1]}
        for d in DIALECTS
    ]


class SlicingEvents:
    """The last slicing events per G-code target, for polling clients and tests."""

    def __init__(self, keep: int = 100) -> None:
        self._keep = keep
        self._items: OrderedDict[str, dict[str, Any]] = OrderedDict()
        self._lock = threading.Lock()

    def record(self, event: str, payload: dict[str, Any]) -> None:
        status = _SLICING_EVENTS.get(event)
        if status is None or not isinstance(payload, dict):
            return
        gcode = payload.get("gcode")
        if not gcode:
            return
        entry = {
            "status": status,
            "reason": payload.get("reason"),
            "slicer": payload.get("slicer"),
            "source": payload.get("stl"),
            "gcode": gcode,
            "progress": 1.0 if status == "done" else 0.0,
        }
        with self._lock:
            self._items.pop(gcode, None)
            self._items[gcode] = entry
            while len(self._items) > self._keep:
                self._items.popitem(last=False)

    def progress(self, gcode: str, percent: int) -> None:
        with self._lock:
            entry = self._items.get(gcode)
            if entry is not None and entry["status"] == "started":
                entry["progress"] = max(entry["progress"], percent / 100.0)

    def get(self, gcode: str) -> dict[str, Any] | None:
        with self._lock:
            entry = self._items.get(gcode)
            return dict(entry) if entry is not None else None


class ImpressionApi:
    """Request handlers; ``plugin`` gives the injected OctoPrint services."""

    def __init__(self, plugin: Any) -> None:
        self._plugin = plugin

    # ------------------------------------------------------------------ helpers

    @staticmethod
    def _require(permission: Any) -> None:
        if not permission.can():
            api_error(403, gettext("You do not have the permission for this."))

    @staticmethod
    def _preview_permission() -> Any:
        return Permissions.PLUGIN_IMPRESSION_PREVIEW

    def _stored(self) -> dict[str, Any]:
        return self._plugin.stored_settings()

    def resolve_image(self, path: Any) -> tuple[str, str]:
        """``(storage path, absolute path)`` of an uploaded local image, or abort."""
        if not isinstance(path, str) or not path.strip():
            api_error(400, gettext("A file path is required."))
        clean = path.strip().replace("\\", "/").lstrip("/")
        parts = clean.split("/")
        if any(p in ("", ".", "..") for p in parts) or "\x00" in clean:
            api_error(400, gettext("Invalid file path."))
        clean = posixpath.normpath(clean)
        fm = self._plugin._file_manager
        try:
            exists = fm.file_exists("local", clean)
            absolute = fm.path_on_disk("local", clean)
        except Exception:
            api_error(400, gettext("Invalid file path."))
        if not exists:
            api_error(404, gettext("No such file: %(path)s", path=clean))
        if not octoprint.filemanager.valid_file_type(clean, type="image"):
            api_error(400, gettext("Not an image file: %(path)s", path=clean))
        base = os.path.realpath(self._plugin._settings.global_get_basefolder("uploads"))
        if not os.path.realpath(absolute).startswith(base + os.sep):
            api_error(400, gettext("Invalid file path."))
        return clean, absolute

    # ------------------------------------------------------------------ GET

    def on_get(self, request: Any) -> Any:
        if "job" in request.args:
            self._require(self._preview_permission())
            job = self._plugin.previews.get(request.args["job"])
            if job is None:
                api_error(404, gettext("No such preview job."))
            # ``have``: the parts of a running preview the client holds already
            have = {p for p in request.args.get("have", "").split(",") if p}
            return flask.jsonify(job.as_dict(have))
        if "slicing" in request.args:
            self._require(Permissions.SLICE)
            entry = self._plugin.slicing_events.get(request.args["slicing"])
            if entry is None:
                api_error(404, gettext("No slicing job known for this file."))
            return flask.jsonify(entry)
        if "suggestion" in request.args:
            self._require(self._preview_permission())
            job = self._plugin.suggestions.get(request.args["suggestion"])
            if job is None:
                api_error(404, gettext("No such suggestion job."))
            return flask.jsonify(job.as_dict())
        if "delivery" in request.args:
            return self._get_delivery(request.args)
        if "mix_sections" in request.args:
            return self._get_mix_sections(request.args["mix_sections"])
        self._require(self._preview_permission())
        return flask.jsonify(
            {
                "dialects": dialects(),
                "defaults": plugin_settings.defaults(),
                "profile_keys": list(PROFILE_KEYS),
                # types, ranges and choices of the settings tab's fields (core.config owns them)
                "schema": field_schema(),
            }
        )

    # ------------------------------------------------------------------ POST

    def on_command(self, command: str, data: dict[str, Any]) -> Any:
        if command in CALIBRATION_COMMANDS:
            return self._plugin.calibration.on_command(command, data)
        handler = getattr(self, f"_cmd_{command}", None)
        if handler is None:
            api_error(400, gettext("Unknown command."))
        return handler(data)

    def _cmd_colors(self, data: dict[str, Any]) -> Any:
        self._require(self._preview_permission())
        try:
            palette = settings_to_dict(settings_from_dict({"palette": data.get("palette")}))[
                "palette"
            ]
        except ConfigError as exc:
            api_error(400, str(exc))
        try:
            return flask.jsonify(self._plugin.run_worker_job("colors", {"palette": palette}))
        except (WorkerError, WorkerCancelled) as exc:
            worker_error(exc)

    def _cmd_preview(self, data: dict[str, Any]) -> Any:
        self._require(self._preview_permission())
        path, absolute = self.resolve_image(data.get("path"))
        overrides = data.get("overrides") or {}
        if not isinstance(overrides, dict) or not all(isinstance(k, str) for k in overrides):
            api_error(400, gettext("overrides must map setting names to values"))
        compare = data.get("compare_intents", False)
        if not isinstance(compare, bool):
            api_error(400, gettext("compare_intents must be true or false"))
        try:
            settings = build_settings(
                self._stored(), overrides, self._plugin.current_printer_profile()
            )
        except ConfigError as exc:
            api_error(400, str(exc))
        source = {
            "path": path,
            "download_url": flask.url_for("index") + "downloads/files/local/" + quote(path),
        }
        job = self._plugin.previews.submit(
            absolute,
            settings_to_dict(settings),
            source,
            {"compare_intents": True} if compare else None,
        )
        body = job.as_dict()
        if job.status == "done":
            return flask.jsonify(body)
        return flask.make_response(flask.jsonify({"job": job.id, "status": "running"}), 202)

    def _cmd_keep_warm(self, data: dict[str, Any]) -> Any:
        """The Impression tab is open: keep the worker warm for its previews."""
        self._require(self._preview_permission())
        self._plugin.previews.keep_warm()
        return flask.jsonify({"warm": True})

    def _cmd_cancel_preview(self, data: dict[str, Any]) -> Any:
        self._require(self._preview_permission())
        job = self._plugin.previews.cancel(str(data.get("job")))
        if job is None:
            api_error(404, gettext("No such preview job."))
        return flask.jsonify({"job": job.id, "status": job.as_dict()["status"]})

    def _cmd_suggest(self, data: dict[str, Any]) -> Any:
        """Rank sets of the stored spools for an image, in the worker (:mod:`.suggestions`)."""
        from .core.config import settings_to_dict

        self._require(self._preview_permission())
        _path, absolute = self.resolve_image(data.get("path"))
        try:
            settings = build_settings(self._stored(), {}, self._plugin.current_printer_profile())
        except ConfigError as exc:
            api_error(400, str(exc))
        inlets = data.get("inlets") or len(settings.palette.inlets)
        top = data.get("top") or 5
        if not isinstance(inlets, int) or not 2 <= inlets <= 5:
            api_error(400, gettext("The inlet count must be 2 to 5."))
        if not isinstance(top, int) or not 1 <= top <= 10:
            api_error(400, gettext("top must be a whole number from 1 to 10."))
        if len(settings.spools) < inlets:
            # Too few spools of the user's own: rank the starter list (common
            # PLA colours); the result says so (stats.starter).
            from .core.starter_spools import STARTER_SPOOLS

            settings = dataclasses.replace(settings, spools=STARTER_SPOOLS)
        request = {
            "image": absolute,
            "settings": settings_to_dict(settings),
            "inlets": inlets,
            "top": top,
        }
        job = self._plugin.suggestions.submit(request)
        return flask.make_response(flask.jsonify({"job": job.id, "status": "running"}), 202)

    def _cmd_cancel_slice(self, data: dict[str, Any]) -> Any:
        self._require(Permissions.SLICE)
        gcode = data.get("gcode")
        if not isinstance(gcode, str):
            api_error(400, gettext("A G-code path is required."))
        if not self._plugin.cancel_slicing_of(gcode):
            api_error(404, gettext("No slicing job runs for this file."))
        return flask.jsonify({"gcode": gcode, "status": "cancelling"})

    # ------------------------------------------------------------------ delivery

    @staticmethod
    def _clean_gcode_path(path: Any) -> str:
        if not isinstance(path, str) or not path.strip():
            api_error(400, gettext("A file path is required."))
        clean = path.strip().replace("\\", "/").lstrip("/")
        if any(p in ("", ".", "..") for p in clean.split("/")) or "\x00" in clean:
            api_error(400, gettext("Invalid file path."))
        if not octoprint.filemanager.valid_file_type(clean, type="gcode"):
            api_error(400, gettext("Not a G-code file: %(path)s", path=clean))
        return clean

    def _delivery_body(self, call: Any) -> Any:
        try:
            return call()
        except FileNotFoundError as exc:
            api_error(404, gettext("No such file: %(path)s", path=str(exc)))
        except LookupError as exc:
            api_error(400, gettext("No such printer profile: %(id)s", id=str(exc)))
        except ConfigError as exc:
            api_error(400, str(exc))

    def _get_delivery(self, args: Any) -> Any:
        self._require(self._preview_permission())
        file = self._clean_gcode_path(args["file"]) if args.get("file") else None
        profile = args.get("profile") or None
        body = self._delivery_body(lambda: self._plugin.delivery.check(file, profile))
        return body if not isinstance(body, dict) else flask.jsonify(body)

    def _get_mix_sections(self, path: Any) -> Any:
        """``GET ?mix_sections=<gcode>``: where each ``;MIX:`` section of a local file starts.

        For the GCode Viewer's colours (impression_gcodeviewer.js): ``{"size": bytes,
        "sections": [{"mix": name, "end": byte offset past the marker line}]}``.
        """
        from .core.gcode.sections import mix_sections

        self._require(Permissions.FILES_DOWNLOAD)
        clean = self._clean_gcode_path(path)
        fm = self._plugin._file_manager
        if not fm.file_exists("local", clean):
            api_error(404, gettext("No such file: %(path)s", path=clean))
        sections, size = mix_sections(fm.path_on_disk("local", clean))
        return flask.jsonify(
            {
                "path": clean,
                "size": size,
                "sections": [{"mix": s.name, "end": s.end_offset_bytes} for s in sections],
            }
        )

    def _cmd_fix_delivery(self, data: dict[str, Any]) -> Any:
        from .delivery import FIXES

        self._require(Permissions.SETTINGS)
        fix = data.get("fix")
        if fix not in FIXES:
            api_error(400, gettext("Unknown fix; use one of: %(fixes)s", fixes=", ".join(FIXES)))
        resume = bool(data.get("resume"))
        if resume:
            self._require(Permissions.PRINT)
        file = self._clean_gcode_path(data["file"]) if data.get("file") else None
        body = self._delivery_body(lambda: self._plugin.delivery.fix(fix, file, resume))
        return body if not isinstance(body, dict) else flask.jsonify(body)


def refuse_non_object_commands() -> Any:
    """A ``before_request`` handler: a command body that is JSON but not an object gets 400.

    OctoPrint's ``get_json_command_from_request`` assumes an object and answers a body
    such as ``0`` or ``[]`` with a 500 and a traceback in the log.
    """
    request = flask.request
    if (
        request.method != "POST"
        or request.endpoint != "api.pluginCommand"
        or (request.view_args or {}).get("name") != "impression"
    ):
        return None
    if not request.is_json:
        return None  # OctoPrint refuses other content types itself
    try:
        data = request.get_json()
    except Exception:  # not JSON at all: OctoPrint answers 400 itself
        return None
    if not isinstance(data, dict) or not isinstance(data.get("command", ""), str):
        api_error(400, gettext("Expected a JSON object with a command."))
    return None


def refuse_unusable_slice_targets() -> Any:
    """A ``before_request`` handler: a slice by Impression into a name that is no G-code file gets 400.

    OctoPrint's files API stores the slicer's output under the ``gcode`` (or
    ``destination``) name it is given without looking at it: ``"good.png"``
    would replace the uploaded picture by G-code, and a name or ``path`` in a
    parent folder stops OctoPrint's slicing thread with the job left "started"
    for ever.  The folder is the request's ``path``.
    """
    request = flask.request
    if request.method != "POST" or request.endpoint != "api.gcodeFileCommand":
        return None
    data = request.get_json(silent=True)
    if not isinstance(data, dict) or data.get("command") != "slice":
        return None
    if data.get("slicer") != SLICER_TYPE:
        return None
    key = "destination" if data.get("destination") else "gcode"
    name = data.get(key)
    folder = data.get("path")
    if name in (None, "") and not folder:
        return None  # OctoPrint names it after the picture, in the picture's folder
    if name in (None, ""):
        name = os.path.splitext(
            posixpath.basename(
                request.view_args.get("filename") or request.view_args.get("path") or ""
            )
        )[0]
        name += "." + slicer_properties()["destination_extensions"][0]
    storage = request.view_args.get("target") or request.view_args.get("storage") or "local"
    problem = _slice_target_problem(storage, name, folder)
    if problem:
        api_error(400, problem)
    return None


def _slice_target_problem(storage: str, name: Any, folder: Any) -> str | None:
    """Why OctoPrint could not store a slice as ``name`` in ``folder``, or None.

    Judged on the name OctoPrint itself would store (its own join, canonical
    form and sanitising: ``"?.gcode"`` would become ``"gcode"``, no G-code file),
    and the folder it would resolve (``".."`` is outside its storage).
    """
    import octoprint.server

    extensions = slicer_properties()["destination_extensions"]
    wanted = gettext(
        "The G-code file's name must be a file name ending in %(extensions)s, not %(name)s.",
        extensions=", ".join("." + e for e in extensions),
        name=repr(name),
    )
    if not isinstance(name, str) or not name.strip() or "/" in name or "\\" in name:
        return wanted
    if folder is not None and not isinstance(folder, str):
        return gettext("path: expected the name of a folder")
    files = octoprint.server.fileManager
    try:
        full = files.join_path(storage, folder, name) if folder else name
        canon_folder, canon_name = files.canonicalize(storage, full)
        stored = files.sanitize_name(storage, canon_name)
        files.sanitize(
            storage, files.join_path(storage, canon_folder, stored) if canon_folder else stored
        )
    except ValueError as exc:  # outside the storage
        return gettext("The G-code file cannot be stored there: %(error)s", error=str(exc))
    except (AttributeError, KeyError, TypeError):  # a file manager unlike 1.11's and 2.0's:
        return None  # OctoPrint judges the name itself, as it did before this check
    stem, ext = os.path.splitext(stored)
    if not stem.strip(".") or ext.lower().lstrip(".") not in extensions:
        return wanted
    return None
