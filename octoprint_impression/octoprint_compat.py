"""The few places where OctoPrint 1.11 and 2.0 differ for the plugin, by feature tests.

One codebase runs on both lines: each helper asks the running OctoPrint whether it has
the newer interface (a method, a bundled plugin's setting) and uses it, else the older
one.  Nothing here compares version strings, so a 2.0.x or a 1.11 backport behaves by
what it offers.  The reasons for each difference are in ``docs/octoprint-2.md``.
"""

from __future__ import annotations

import time
from typing import Any

__all__ = [
    "SERIAL_CONNECTOR_PATH",
    "keep_slice_analysis",
    "keep_slice_analysis_until_it_holds",
    "print_local_file",
    "sanity_check_tools",
]

#: Where OctoPrint 2.0 keeps what 1.11 had under ``serial.*``: its bundled serial connector.
SERIAL_CONNECTOR_PATH = ["plugins", "serial_connector"]


def print_local_file(
    file_manager: Any,
    printer: Any,
    path: str,
    user: str | None,
    analysis_wait_s: float = 0.0,
) -> None:
    """Select the local-storage file ``path`` and start printing it.

    OctoPrint 2.0 prints a job the file manager creates from a storage path
    (``create_job`` and ``printer.set_job``); its ``select_file`` no longer takes a path
    on disk.  1.11 has neither method and selects by the path on disk.

    A file just added has its analysis (the print time a job shows) stored by
    OctoPrint's analysis queue a moment later, and that queue pauses while a print
    runs: a job started first shows no estimate until it ends.  With
    ``analysis_wait_s``, the print waits up to that long for the analysis.
    """
    waited = 0.0
    while waited < analysis_wait_s and not file_manager.has_analysis("local", path):
        time.sleep(0.1)
        waited += 0.1
    create_job = getattr(file_manager, "create_job", None)
    set_job = getattr(printer, "set_job", None)
    if callable(create_job) and callable(set_job):
        job = create_job("local", path, owner=user)
        set_job(job, print_after_select=True)
        return
    on_disk = file_manager.path_on_disk("local", path)
    printer.select_file(on_disk, False, True, user)


def sanity_check_tools(settings: Any) -> bool:
    """Whether OctoPrint drops tool commands beyond the printer profile's extruders.

    ``settings`` is the plugin's settings object (``global_get``).  2.0 reads the switch
    from its serial connector (``plugins.serial_connector.sanityCheckTools``; reading
    ``serial.*`` there only works through a deprecated compatibility overlay); 1.11 from
    ``serial.sanityCheckTools``.  Both default to True.
    """
    value = settings.global_get(SERIAL_CONNECTOR_PATH + ["sanityCheckTools"])
    if value is None:
        value = settings.global_get(["serial", "sanityCheckTools"])
    return True if value is None else bool(value)


def keep_slice_analysis(file_manager: Any, path: str, analysis: dict[str, Any] | None) -> bool:
    """Store the slicer's ``analysis`` of the local G-code ``path`` if OctoPrint lost it.

    OctoPrint 1.11 stores a slicer's analysis when it adds the sliced file.  2.0 (up to
    at least 2.0.0rc7) hands it to its analysis queue instead, whose result is written
    only into an existing metadata entry; a sliced file gets none (its entry is made for
    an owner or a display name, and a slice passes neither), so the file has no
    analysis and no ``estimatedPrintTime``.  Here the entry is made, then the analysis
    is stored through the public call.  True when it stored the analysis.
    """
    if not callable(getattr(file_manager, "create_job", None)):
        # A file manager without jobs (1.11) queues the slicer's analysis itself, and a
        # second writer of the file's metadata would race that queue.
        return False
    if not analysis or file_manager.has_analysis("local", path):
        return False
    if not file_manager.get_metadata("local", path):
        # No public call makes a file's metadata entry; the local storage's own writer
        # does, where it exists (an OctoPrint without it keeps the file as it is).
        storage = getattr(file_manager, "_storage", lambda _location: None)("local")
        make_entry = getattr(storage, "_update_metadata_entry", None)
        if not callable(make_entry) or not file_manager.file_exists("local", path):
            return False
        folder_on_disk, name = storage.sanitize(path)
        make_entry(folder_on_disk, name, {})
    file_manager.set_additional_metadata("local", path, "analysis", analysis, overwrite=True)
    return bool(file_manager.has_analysis("local", path))


def keep_slice_analysis_until_it_holds(
    file_manager: Any,
    path: str,
    analysis: dict[str, Any] | None,
    checks: int = 20,
    interval_s: float = 0.5,
) -> int:
    """:func:`keep_slice_analysis`, then check ``checks`` times that the analysis stayed.

    2.0's local storage lists a folder by reading its metadata, adding what a new file
    lacks, and writing the whole folder's metadata back, without the lock its other
    writers take.  A listing that read the folder before the analysis was stored (the
    file list polled while the slice finished) writes the entry back without it.  The
    listing after that finds the entry complete and writes nothing, so storing again
    makes it hold.  Returns how many times the analysis was stored (0: OctoPrint kept
    its own, or this OctoPrint needs no help).
    """
    if not callable(getattr(file_manager, "create_job", None)) or not analysis:
        return 0
    stored = 0
    for _ in range(checks):
        if not file_manager.has_analysis("local", path):
            if not file_manager.file_exists("local", path):
                break  # removed or moved meanwhile: nothing to keep
            stored += int(keep_slice_analysis(file_manager, path, analysis))
        time.sleep(interval_s)
    return stored
