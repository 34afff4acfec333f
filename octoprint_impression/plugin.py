"""The plugin shell: OctoPrint mixins over the pure core.

Keep this a thin layer: each method delegates in a line or two to
``settings``, ``slicer``, ``preview_jobs``, ``api`` or the core.
"""

from __future__ import annotations

import threading
from typing import Any

import octoprint.access
import octoprint.events
import octoprint.plugin
from flask_babel import lazy_gettext as _lazy

from . import settings as plugin_settings
from .after_print import CancelRestore
from .api import (
    COMMANDS,
    ImpressionApi,
    SlicingEvents,
    refuse_non_object_commands,
    refuse_unusable_slice_targets,
)
from .calibration_api import PHOTO_MAX_BYTES, CalibrationApi
from .core.config import settings_to_dict
from .core.errors import ConfigError
from .delivery import DeliveryGuard
from .octoprint_compat import keep_slice_analysis_until_it_holds
from .preview_jobs import PreviewJob, PreviewManager
from .slicer import EXTENSION_TREE, SLICER_TYPE, ImpressionSlicer, slicer_properties
from .suggestions import SuggestionManager
from .worker import WarmWorker, WorkerJob

__all__ = ["ImpressionPlugin", "plugin_hooks"]

#: Where releases are published (``__plugin_url__``): the Software Update plugin checks
#: its GitHub releases and installs the release's source archive with pip.
GITHUB_USER = "impression-painting"
GITHUB_REPO = "OctoPrint-Impression"


class ImpressionPlugin(
    octoprint.plugin.SettingsPlugin,
    octoprint.plugin.TemplatePlugin,
    octoprint.plugin.AssetPlugin,
    octoprint.plugin.SlicerPlugin,
    octoprint.plugin.SimpleApiPlugin,
    octoprint.plugin.StartupPlugin,
    octoprint.plugin.ShutdownPlugin,
    octoprint.plugin.EventHandlerPlugin,
    octoprint.plugin.ProgressPlugin,
    octoprint.plugin.BlueprintPlugin,
):
    def initialize(self) -> None:
        # One warm worker process for the interactive jobs (previews, swatches,
        # calibration) and for a slice or a spool suggestion that finds it free:
        # OctoPrint's own process never loads the numeric stack.
        self.warm_worker = WarmWorker(self._release_after_s())
        self.slicer = ImpressionSlicer(self.stored_settings, self._logger, warm=self.warm_worker)
        self.previews = PreviewManager(
            self._preview_done, self._logger, warm=self.warm_worker, on_part=self._preview_part
        )
        self.slicing_events = SlicingEvents()
        self.api = ImpressionApi(self)
        self.delivery = DeliveryGuard(self)  # every mix reaches the printer
        self.calibration = CalibrationApi(self)
        self.suggestions = SuggestionManager(self._logger, warm=self.warm_worker)
        self.cancel_restore = CancelRestore(self)  # a cancelled painting's mix is put back

    # ------------------------------------------------------------------ services for the modules

    def stored_settings(self) -> dict[str, Any]:
        """The plugin settings tree as stored (merged over the defaults)."""
        return self._settings.get_all_data(merged=True) or {}

    def _release_after_s(self) -> float:
        return float(
            plugin_settings.plugin_values(self.stored_settings())["worker"]["release_after_s"]
        )

    def run_worker_job(self, kind: str, request: dict[str, Any]) -> dict[str, Any]:
        """Run a short job of :mod:`.jobs` in the warm worker and wait for its result.

        Raises :class:`~.worker.WorkerError` (``internal`` False: the input's fault).
        """
        job = WorkerJob(kind, request, warm=self.warm_worker, quick=True)
        return job.run()

    def current_printer_profile(self) -> dict[str, Any]:
        return self._printer_profile_manager.get_current_or_default()

    def cancel_slicing_of(self, gcode_path: str) -> bool:
        """Cancel the slicing job writing ``gcode_path`` (a local storage path)."""
        target = ("local", gcode_path)
        # Busy: the file manager runs a slice to it, which may not have reached our slicer.
        busy = target in self._file_manager.get_busy_files()
        started = self.slicing_events.get(gcode_path)
        if started is not None and started["status"] == "started":
            busy = busy and started["slicer"] == SLICER_TYPE
        return self.slicer.cancel_target(target, pending=busy)

    def _preview_part(self, job: PreviewJob, part: str) -> None:
        # The tab fetches the part at once instead of at its next poll.
        self._plugin_manager.send_plugin_message(
            self._identifier, {"type": "preview_part", "payload": {"job": job.id, "part": part}}
        )

    def _preview_done(self, job: PreviewJob) -> None:
        self._plugin_manager.send_plugin_message(
            self._identifier,
            {"type": "preview_done", "payload": {"job": job.id, "status": job.status}},
        )

    ##~~ StartupPlugin / ShutdownPlugin

    def on_startup(self, host: str, port: int) -> None:
        # Before OctoPrint serves its first request: a client that sees the API
        # answer finds the default profile (and the slice button) already there.
        try:
            self.slicer.ensure_default_profile(self._slicing_manager)
        except Exception:
            self._logger.exception("Could not create the default slicing profile")
        if self._slicing_manager.default_slicer is None:
            # No (registered) default slicer: make ours the one the slicing dialog picks.
            self._settings.global_set(["slicing", "defaultSlicer"], "impression")
            self._settings.save()

    def on_shutdown(self) -> None:
        self.slicer.shutdown()
        self.previews.shutdown()
        self.suggestions.shutdown()

    ##~~ SettingsPlugin

    def get_settings_defaults(self) -> dict[str, Any]:
        return plugin_settings.defaults()

    def get_settings_version(self) -> int:
        return plugin_settings.VERSION

    def get_settings_restricted_paths(self) -> dict[str, Any]:
        return {"admin": plugin_settings.RESTRICTED_PATHS}

    def on_settings_migrate(self, target: int, current: int | None) -> None:
        stored = self._settings.get_all_data(merged=False) or {}
        tree, problems = plugin_settings.migrate(stored, current)
        for problem in problems:
            self._logger.warning("Settings migration dropped %s", problem)
        if tree != plugin_settings._strip_version(stored):
            self._settings.clean_all_data()
            if tree:
                self._settings.set([], tree)

    def on_settings_save(self, data: dict[str, Any]) -> dict[str, Any]:
        # The HTTP path is refused earlier (see settings.refuse_invalid_settings);
        # this guards every other caller: nothing invalid is ever stored.
        try:
            settings = plugin_settings.validate_update(self.stored_settings(), data)
        except ConfigError as exc:
            self._logger.warning("Not saving invalid settings: %s", exc)
            return {}
        # Store the canonical tree (floats as floats, every mix field present).
        own = plugin_settings.plugin_values(plugin_settings._merge(self.stored_settings(), data))
        saved = octoprint.plugin.SettingsPlugin.on_settings_save(
            self, {**settings_to_dict(settings), **own}
        )
        warm = getattr(self, "warm_worker", None)  # None before initialize()
        if warm is not None:
            warm.release_after_s = self._release_after_s()
        return saved

    ##~~ SlicerPlugin

    def is_slicer_configured(self) -> bool:
        return True

    def get_slicer_properties(self) -> dict[str, Any]:
        return slicer_properties()

    def get_slicer_extension_tree(self) -> dict[str, Any]:
        return EXTENSION_TREE

    def get_slicer_default_profile(self) -> Any:
        return self.slicer.default_profile()

    def get_slicer_profile(self, path: str) -> Any:
        return self.slicer.load_profile(path)

    def save_slicer_profile(
        self, path: str, profile: Any, allow_overwrite: bool = True, overrides: Any = None
    ) -> None:
        self.slicer.save_profile(
            path, profile, allow_overwrite=allow_overwrite, overrides=overrides
        )

    def do_slice(
        self,
        model_path: str,
        printer_profile: dict[str, Any],
        machinecode_path: str | None = None,
        profile_path: str | None = None,
        position: dict[str, Any] | None = None,
        on_progress: Any = None,
        on_progress_args: Any = None,
        on_progress_kwargs: Any = None,
    ) -> tuple[bool, Any]:
        return self.slicer.do_slice(
            model_path,
            printer_profile,
            machinecode_path=machinecode_path,
            profile_path=profile_path,
            position=position,
            on_progress=on_progress,
            on_progress_args=on_progress_args,
            on_progress_kwargs=on_progress_kwargs,
        )

    def cancel_slicing(self, machinecode_path: str) -> None:
        self.slicer.cancel(machinecode_path)

    ##~~ SimpleApiPlugin

    def is_api_protected(self) -> bool:
        return True

    def get_api_commands(self) -> dict[str, list[str]]:
        return COMMANDS

    def on_api_get(self, request: Any) -> Any:
        return self.api.on_get(request)

    def on_api_command(self, command: str, data: dict[str, Any]) -> Any:
        return self.api.on_command(command, data)

    ##~~ EventHandlerPlugin / ProgressPlugin

    def on_event(self, event: str, payload: dict[str, Any]) -> None:
        self.slicing_events.record(event, payload)
        if event == "SlicingDone":
            self._keep_slice_analysis(payload)
        self.delivery.on_event(event, payload)

    def _keep_slice_analysis(self, payload: Any) -> None:
        """Give an Impression slice its analysis where OctoPrint lost it (2.0, see compat).

        The checks that it holds take seconds, so they run beside the event loop.
        """
        if not isinstance(payload, dict) or payload.get("slicer") != "impression":
            return
        if payload.get("gcode_location") != "local" or payload.get("stl_location") != "local":
            return
        try:
            source = self._file_manager.path_on_disk("local", payload["stl"])
        except Exception:
            self._logger.exception("Could not find the image of %s", payload.get("gcode"))
            return
        analysis = self.slicer.take_analysis(source)
        if analysis:
            threading.Thread(
                target=self._store_slice_analysis,
                args=(payload["gcode"], analysis),
                name="impression-slice-analysis",
                daemon=True,
            ).start()

    def _store_slice_analysis(self, gcode: str, analysis: dict[str, Any]) -> None:
        try:
            stored = keep_slice_analysis_until_it_holds(self._file_manager, gcode, analysis)
        except Exception:  # a helper thread's failure is logged, never raised into OctoPrint
            self._logger.exception("Could not store the analysis of %s", gcode)
            return
        if stored:
            self._logger.info(
                "Stored the slicer's analysis of %s (%d time%s)", gcode, stored, "s" * (stored > 1)
            )
            self._event_bus.fire(octoprint.events.Events.UPDATED_FILES, {"type": "printables"})

    def on_slicing_progress(
        self,
        slicer: str,
        source_location: str,
        source_path: str,
        destination_location: str,
        destination_path: str,
        progress: int,
    ) -> None:
        self.slicing_events.progress(destination_path, progress)

    ##~~ TemplatePlugin

    def is_template_autoescaped(self) -> bool:
        # Every value in the templates is a translated text; the view models bind the rest.
        return True

    def get_template_configs(self) -> list[dict[str, Any]]:
        return [
            {"type": "settings", "name": "Impression", "custom_bindings": True},
            {"type": "tab", "name": "Impression", "custom_bindings": True},
            # file-list entries of the "image" type (OctoPrint renders each type
            # with a template "files_template_<type>"; without one the list breaks)
            {"type": "generic", "template": "impression_filetypes.jinja2", "custom_bindings": True},
            # the mix legend under OctoPrint's GCode Viewer (moved there by its view model)
            {
                "type": "generic",
                "template": "impression_gcodeviewer.jinja2",
                "custom_bindings": True,
            },
            # the mix delivery warning, the State panel's per-inlet filament
            {"type": "generic", "template": "impression_delivery.jinja2", "custom_bindings": True},
        ]

    ##~~ AssetPlugin

    def get_assets(self) -> dict[str, list[str]]:
        # impression_common.js first: the view models use its helpers
        return {
            "js": [
                "js/impression_common.js",
                "js/impression.js",
                "js/impression_settings_fields.js",
                "js/impression_settings_palette.js",
                "js/impression_settings.js",
                "js/impression_preview_job.js",
                "js/impression_preview_result.js",
                "js/impression_preview_slicing.js",
                "js/impression_preview_upload.js",
                "js/impression_preview.js",
                "js/impression_calibration.js",
                "js/impression_gcodeviewer.js",
                "js/impression_state.js",
                "js/impression_spools.js",
                "js/impression_fit.js",
            ],
            "clientjs": ["clientjs/impression.js"],
            "css": ["css/impression.css"],
        }

    ##~~ BlueprintPlugin (the calibration photo upload)

    @octoprint.plugin.BlueprintPlugin.route("/calibration/photo", methods=["POST"])
    def calibration_photo(self) -> Any:
        return self.calibration.photo()

    def is_blueprint_csrf_protected(self) -> bool:
        return True

    def get_bodysize(self, current_max_body_sizes: Any, *args: Any, **kwargs: Any) -> list[Any]:
        return [("POST", r"/calibration/photo", PHOTO_MAX_BYTES)]

    ##~~ Hooks

    def get_update_information(self, *args: Any, **kwargs: Any) -> dict[str, Any]:
        """The Software Update plugin's check: GitHub releases, installed from their archive."""
        return {
            self._identifier: {
                "displayName": self._plugin_name,
                "displayVersion": self._plugin_version,
                "type": "github_release",
                "user": GITHUB_USER,
                "repo": GITHUB_REPO,
                "current": self._plugin_version,
                "pip": f"https://github.com/{GITHUB_USER}/{GITHUB_REPO}"
                "/archive/{target_version}.zip",
            }
        }

    def get_gcode_script(
        self, comm: Any, script_type: str, script_name: str, *args: Any, **kwargs: Any
    ) -> Any:
        return self.cancel_restore.script_hook(comm, script_type, script_name, *args, **kwargs)

    def get_permissions(self, *args: Any, **kwargs: Any) -> list[dict[str, Any]]:
        return [
            {
                "key": "PREVIEW",
                "name": str(_lazy("Impression preview")),
                "description": str(
                    _lazy("Preview images as Impression colour plans and toolpaths")
                ),
                "roles": ["preview"],
                "dangerous": False,
                "default_groups": [octoprint.access.USER_GROUP],
            }
        ]

    def get_api_before_request(self, *args: Any, **kwargs: Any) -> list[Any]:
        return [
            plugin_settings.refuse_invalid_settings(self.stored_settings),
            refuse_non_object_commands,
            refuse_unusable_slice_targets,
        ]


def plugin_hooks(plugin: ImpressionPlugin) -> dict[str, Any]:
    """The hooks ``__plugin_load__`` registers."""
    return {
        "octoprint.access.permissions": plugin.get_permissions,
        "octoprint.server.api.before_request": plugin.get_api_before_request,
        "octoprint.server.http.bodysize": plugin.get_bodysize,
        "octoprint.plugin.softwareupdate.check_config": plugin.get_update_information,
        "octoprint.comm.protocol.scripts": plugin.get_gcode_script,
    }
