"""The Impression slicer behind OctoPrint's SlicerPlugin methods.

- Profiles are small YAML files of flat dotted overrides (``{"image.k": 6,
  "placement.width_mm": 100}``) applied over the plugin settings; the default
  profile holds none, so it slices with the plugin settings as they are.
- :meth:`ImpressionSlicer.do_slice` never raises anything but
  ``SlicingCancelled``: OctoPrint treats any other exception as success and
  would add the empty temporary file as G-code.  Every failure is returned
  as ``(False, reason)``.
- The pipeline runs in a child process (:mod:`.worker`); jobs are tracked by
  ``machinecode_path`` (all that OctoPrint's ``cancel_slicing`` forwards) and by the
  storage target they write (:meth:`ImpressionSlicer.cancel_target`, for the plugin's own
  cancel command).
- Bed size comes from the OctoPrint printer profile's build volume.
"""

from __future__ import annotations

import contextlib
import logging
import os
import tempfile
import threading
import time
from typing import Any

import octoprint.slicing
import yaml
from flask_babel import gettext
from flask_babel import lazy_gettext as _lazy
from octoprint.filemanager import ContentTypeMapping
from octoprint.util import atomic_write

from . import settings as plugin_settings
from .core.config import apply_overrides, settings_from_dict, settings_to_dict
from .core.errors import ConfigError
from .worker import WarmWorker, WorkerCancelled, WorkerError, WorkerJob

__all__ = ["DEFAULT_PROFILE", "PROFILE_KEYS", "SLICER_TYPE", "ImpressionSlicer"]

SLICER_TYPE = "impression"
DEFAULT_PROFILE = "default"

#: The per-job choices a profile typically holds (the UI offers these).
PROFILE_KEYS = [
    "placement.width_mm",
    "placement.height_mm",
    "image.k",
    "image.palette_mode",
    "image.intent",
    "toolpath.strategy",
]

#: Groups a profile (and a REST ``profile.*`` override) may not touch: the
#: machine's start/end G-code and limits need the SETTINGS permission.
_FORBIDDEN_PROFILE_GROUPS = ("machine",)

#: At most this many slicing workers at a time (each one is a full pipeline).
_MAX_CONCURRENT_SLICES = 1
#: Analyses kept for SlicingDone (one per image; a few are queued at most).
_MAX_KEPT_ANALYSES = 8

EXTENSION_TREE = {
    "image": {
        "png": ContentTypeMapping(["png"], "image/png"),
        "jpeg": ContentTypeMapping(["jpg", "jpeg"], "image/jpeg"),
        "bmp": ContentTypeMapping(["bmp"], "image/bmp"),
        "webp": ContentTypeMapping(["webp"], "image/webp"),
        "tiff": ContentTypeMapping(["tif", "tiff"], "image/tiff"),
        # The core reads GIF too (the first frame of an animated one), as the CLI does.
        "gif": ContentTypeMapping(["gif"], "image/gif"),
    }
}


def slicer_properties() -> dict[str, Any]:
    return {
        "type": SLICER_TYPE,
        "name": str(_lazy("Impression")),
        # The pipeline runs in a niced child process (worker.py) and leaves one core free,
        # so slicing does not starve a running print's serial link (benchmarks/bench_serial.py:
        # the line rate stays above 90 %).  Declaring it "not the same device" keeps OctoPrint
        # from disabling the slice button while printing.
        "same_device": False,
        "progress_report": True,
        "source_file_types": ["image"],
        "destination_extensions": ["gcode", "gco", "g"],
    }


def _typed(value: Any) -> Any:
    """Form values arrive as text; parse them like ``--set key=value`` does."""
    if isinstance(value, str):
        parsed = apply_overrides({}, [f"v={value}"])["v"]
        # Keep colour/text values as given when parsing would change their meaning.
        return parsed if not isinstance(parsed, str) else value
    return value


def normalise_profile_data(data: Any) -> dict[str, Any]:
    """Flat dotted ``{key: value}`` from profile data (nested mappings are flattened)."""
    out: dict[str, Any] = {}

    def walk(prefix: str, node: Any) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        else:
            out[prefix] = _typed(node)

    if isinstance(data, dict):
        walk("", data)
    return out


def build_settings(
    stored: dict[str, Any] | None,
    profile_data: dict[str, Any] | None = None,
    printer_profile: dict[str, Any] | None = None,
    position: dict[str, Any] | None = None,
) -> Any:
    """The job's validated Settings: plugin settings + profile + printer profile.

    Raises
    ------
    ConfigError
        Naming the offending field (profile keys as they were given).
    """
    tree = plugin_settings.effective_tree(stored)
    flat = normalise_profile_data(profile_data or {})
    for key in flat:
        if key.split(".", 1)[0] in _FORBIDDEN_PROFILE_GROUPS:
            raise ConfigError(key, "machine settings can only be changed in the plugin settings")
    # A job's size given one way replaces the settings' size given the other way
    # (placement takes width_mm or height_mm, never both).
    for given, other in (("width_mm", "height_mm"), ("height_mm", "width_mm")):
        if flat.get(f"placement.{given}") is not None and f"placement.{other}" not in flat:
            flat[f"placement.{other}"] = None
    tree = apply_overrides(tree, flat)
    machine = tree.setdefault("machine", {})
    volume = (printer_profile or {}).get("volume") or {}
    for ours, theirs in (
        ("bed_width_mm", "width"),
        ("bed_depth_mm", "depth"),
        ("max_height_mm", "height"),
    ):
        with contextlib.suppress(TypeError, ValueError):
            if volume.get(theirs) is not None:
                machine[ours] = float(volume[theirs])
    if isinstance(position, dict) and "x" in position and "y" in position:
        placement = tree.setdefault("placement", {})
        placement["center_x_mm"] = position["x"]
        placement["center_y_mm"] = position["y"]
    return settings_from_dict(tree)


class ImpressionSlicer:
    """Profile storage, slicing jobs and cancellation for the plugin.

    Parameters
    ----------
    get_stored_settings
        Returns the plugin's stored settings tree.
    logger
        The plugin logger.
    warm
        The plugin's warm worker: a slice runs in it when it is free (after a preview the
        numeric stack is loaded already), else in a child of its own.
    """

    def __init__(
        self, get_stored_settings: Any, logger: logging.Logger, warm: WarmWorker | None = None
    ) -> None:
        self._get_stored = get_stored_settings
        self._logger = logger
        self._warm = warm
        self._lock = threading.Lock()
        self._jobs: dict[str, WorkerJob] = {}
        self._cancelled: set[str] = set()
        # (location, path) in OctoPrint's storage -> machinecode_path, and the targets
        # cancelled before their do_slice began.
        self._targets: dict[tuple[str, str], str] = {}
        self._cancelled_targets: set[tuple[str, str]] = set()
        self._slots = threading.BoundedSemaphore(_MAX_CONCURRENT_SLICES)
        # The analysis of the last successful slice of each image (absolute path), for
        # OctoPrint 2.0 which can drop it (octoprint_compat.keep_slice_analysis).
        self._analyses: dict[str, dict[str, Any]] = {}

    # ------------------------------------------------------------------ profiles

    def default_profile(self) -> octoprint.slicing.SlicingProfile:
        return octoprint.slicing.SlicingProfile(
            SLICER_TYPE,
            DEFAULT_PROFILE,
            {},
            display_name=str(_lazy("Default (plugin settings)")),
            description=str(
                _lazy("Slices with the Impression plugin settings as they are, fitted to the bed.")
            ),
            default=True,
        )

    def ensure_default_profile(self, slicing_manager: Any) -> None:
        """Create the default profile on first start, so the slice button is enabled."""
        path = slicing_manager.get_profile_path(SLICER_TYPE, DEFAULT_PROFILE)
        if os.path.exists(path):
            return
        profile = self.default_profile()
        slicing_manager.save_profile(
            SLICER_TYPE,
            DEFAULT_PROFILE,
            profile,
            allow_overwrite=False,
            display_name=profile.display_name,
            description=profile.description,
        )
        self._logger.info("Created the default Impression slicing profile at %s", path)

    def load_profile(self, path: str) -> octoprint.slicing.SlicingProfile:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.safe_load(fh) or {}
        if not isinstance(doc, dict):
            doc = {}
        name = os.path.splitext(os.path.basename(path))[0]
        return octoprint.slicing.SlicingProfile(
            SLICER_TYPE,
            name,
            normalise_profile_data(doc.get("data") or {}),
            display_name=doc.get("display_name") or name,
            description=doc.get("description") or "",
        )

    def save_profile(
        self,
        path: str,
        profile: octoprint.slicing.SlicingProfile,
        allow_overwrite: bool = True,
        overrides: dict[str, Any] | None = None,
    ) -> None:
        """Write a profile; ``overrides`` (REST ``profile.*`` keys) are merged in.

        Values are not validated here: OctoPrint calls this inside its slicing
        thread for the job's temporary profile, where an exception would count
        as a successful slice.  :meth:`do_slice` validates and fails cleanly.
        """
        if os.path.exists(path) and not allow_overwrite:
            raise octoprint.slicing.ProfileAlreadyExists(SLICER_TYPE, profile.name)
        data = normalise_profile_data(profile.data or {})
        data.update(normalise_profile_data(overrides or {}))
        doc = {
            "display_name": str(profile.display_name or profile.name or ""),
            "description": str(profile.description or ""),
            "data": data,
        }
        with atomic_write(path, mode="wt", max_permissions=0o666) as fh:
            yaml.safe_dump(doc, fh, default_flow_style=False, allow_unicode=True)

    # ------------------------------------------------------------------ slicing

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
        if machinecode_path is None:
            machinecode_path = os.path.splitext(model_path)[0] + ".gcode"
        target = _storage_target(on_progress, on_progress_args)
        if target is not None:
            with self._lock:
                self._targets[target] = machinecode_path
                if target in self._cancelled_targets:
                    self._cancelled_targets.discard(target)
                    self._cancelled.add(machinecode_path)
        started = time.monotonic()
        try:
            return self._slice(
                model_path,
                printer_profile,
                machinecode_path,
                profile_path,
                position,
                _progress_reporter(on_progress, on_progress_args, on_progress_kwargs),
            )
        except octoprint.slicing.SlicingCancelled:
            self._logger.info("Slicing %s cancelled", model_path)
            raise
        except ConfigError as exc:
            return False, gettext("Invalid setting %(error)s", error=str(exc))
        except WorkerError as exc:
            self._logger.info("Slicing %s failed: %s", model_path, exc)
            return False, gettext("Impression could not slice this file: %(error)s", error=str(exc))
        except Exception as exc:  # never let OctoPrint count a failure as success
            self._logger.exception("Slicing %s failed unexpectedly", model_path)
            return False, gettext("Impression failed unexpectedly: %(error)s", error=str(exc))
        finally:
            with self._lock:
                self._jobs.pop(machinecode_path, None)
                self._cancelled.discard(machinecode_path)
                if target is not None and self._targets.get(target) == machinecode_path:
                    del self._targets[target]
            self._logger.debug(
                "Slicing job for %s took %.1f s", model_path, time.monotonic() - started
            )

    def _slice(
        self,
        model_path: str,
        printer_profile: dict[str, Any],
        machinecode_path: str,
        profile_path: str | None,
        position: dict[str, Any] | None,
        report: Any,
    ) -> tuple[bool, Any]:
        profile_data: dict[str, Any] = {}
        if profile_path:
            profile_data = self.load_profile(profile_path).data
        settings = build_settings(self._get_stored(), profile_data, printer_profile, position)

        job = WorkerJob(
            "slice",
            {
                "image": model_path,
                "settings": settings_to_dict(settings),
                "source_name": os.path.basename(model_path),
                "output": machinecode_path,
            },
            on_progress=report,
            warm=self._warm,
            wait_for_warm=False,
        )
        with self._lock:
            self._jobs[machinecode_path] = job
            if machinecode_path in self._cancelled:
                job.cancel()
        self._acquire_slot(job)
        try:
            self._logger.info(
                "Slicing %s to %s (%s)", model_path, machinecode_path, settings.toolpath.strategy
            )
            result = job.run()
        except WorkerCancelled:
            raise octoprint.slicing.SlicingCancelled() from None
        finally:
            self._slots.release()
        report(1.0)
        if result.get("from_preview"):
            self._logger.info("Sliced %s from its preview: the same job's G-code", model_path)
        analysis = result.get("analysis") or {}
        with self._lock:
            self._analyses[model_path] = analysis
            while len(self._analyses) > _MAX_KEPT_ANALYSES:
                self._analyses.pop(next(iter(self._analyses)))
        return True, {"analysis": analysis}

    def take_analysis(self, model_path: str) -> dict[str, Any] | None:
        """The analysis of the last slice of the image ``model_path`` (once), or None."""
        with self._lock:
            return self._analyses.pop(model_path, None)

    def _acquire_slot(self, job: WorkerJob) -> None:
        # Wait for a free worker slot, but let a cancel end the wait.
        while not self._slots.acquire(timeout=0.2):
            if job.cancelled:
                raise octoprint.slicing.SlicingCancelled()
        if job.cancelled:
            self._slots.release()
            raise octoprint.slicing.SlicingCancelled()

    def cancel(self, machinecode_path: str) -> None:
        with self._lock:
            job = self._jobs.get(machinecode_path)
            if job is None:
                # The job may not have reached its worker yet.
                self._cancelled.add(machinecode_path)
        if job is not None:
            self._logger.info("Cancelling slicing job %s", machinecode_path)
            job.cancel()

    def cancel_target(self, target: tuple[str, str], *, pending: bool) -> bool:
        """Cancel the slice writing ``target`` (``(location, path)`` in OctoPrint's storage).

        ``pending``: the file manager lists the target as busy, so a slice whose
        ``do_slice`` has not begun yet is cancelled when it begins.  True if cancelled.
        """
        with self._lock:
            machinecode_path = self._targets.get(target)
            if machinecode_path is None:
                if pending:
                    self._cancelled_targets.add(target)
                return pending
        self.cancel(machinecode_path)
        return True

    def shutdown(self) -> None:
        with self._lock:
            jobs = list(self._jobs.items())
        for _path, job in jobs:
            job.cancel()
        # OctoPrint created each target as an empty temporary file and would have moved
        # it into storage after the job; it never will now, so nobody else removes it.
        tmp = os.path.realpath(tempfile.gettempdir())
        for path, _job in jobs:
            with contextlib.suppress(OSError):
                if os.path.dirname(os.path.realpath(path)) == tmp and os.path.getsize(path) == 0:
                    os.unlink(path)


def _storage_target(on_progress: Any, args: Any) -> tuple[str, str] | None:
    """The storage ``(location, path)`` a slice started by OctoPrint's file manager writes.

    ``FileManager.slice`` asks for progress through its public ``on_slicing_progress(slicer,
    source_location, source_path, destination_location, destination_path)`` (the values a
    ProgressPlugin receives too), so its arguments name the target; the temporary
    ``machinecode_path`` does not.  None for any other caller.
    """
    if getattr(on_progress, "__name__", "") != "on_slicing_progress":
        return None
    if not isinstance(args, (tuple, list)) or len(args) != 5:
        return None
    return str(args[3]), str(args[4])


def _progress_reporter(on_progress: Any, args: Any, kwargs: Any) -> Any:
    """A ``f(fraction)`` calling OctoPrint's progress callback on each whole percent."""
    last = {"pct": -1}

    def report(fraction: float) -> None:
        if on_progress is None:
            return
        pct = int(max(0.0, min(1.0, fraction)) * 100)
        if pct == last["pct"]:
            return
        last["pct"] = pct
        kw = dict(kwargs or {})
        kw["_progress"] = pct / 100.0
        try:
            on_progress(*(args or ()), **kw)
        except Exception:
            logging.getLogger(__name__).exception("Progress callback failed")

    return report
