"""The G-code of the last previews, kept in the worker child for a slice of the same job.

A preview writes the whole G-code (its figures and its predicted print are of that
text).  The Impression tab's next step is Slice, with the same image and the same
settings, and the slice would run the whole pipeline again: seconds here, most of half
a minute on a Raspberry Pi 4.  The warm worker child keeps the text of its last
previews, and a slice whose job key matches writes that text instead.  It is the
G-code :func:`~.core.pipeline.convert` writes, byte for byte: the preview makes it with
the same plan, toolpath and writer from the same settings (the server tests compare a
slice answered from a preview with one computed afresh).

This module must not import OctoPrint or the numeric stack: the parent's preview cache
uses :func:`job_key`, and the child keeps :class:`RecentGcode`.
"""

from __future__ import annotations

import hashlib
import json
import os
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

__all__ = ["RecentGcode", "RecentSlice", "job_key", "slice_key"]

#: Characters of G-code text kept at most (ASCII: bytes).  The default painting's G-code
#: is about 5 MB, a 200 × 200 mm painting's about 25.
MAX_CHARS = 48 * 1024 * 1024


def job_key(abs_path: str, settings_tree: dict[str, Any], extra: dict[str, Any]) -> str:
    """A job's key: the file's identity (path, size, mtime), the complete settings, ``extra``.

    Raises
    ------
    OSError
        If the file cannot be read.
    """
    st = os.stat(abs_path)
    ident = {
        "path": os.path.realpath(abs_path),
        "size": st.st_size,
        "mtime_ns": st.st_mtime_ns,
        "settings": settings_tree,
        **extra,
    }
    blob = json.dumps(ident, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def slice_key(abs_path: str, settings_tree: dict[str, Any], source_name: str | None) -> str | None:
    """The key under which a slice may find a preview's G-code; None if the file is gone."""
    name = source_name or os.path.basename(abs_path)
    try:
        return job_key(abs_path, settings_tree, {"gcode_source_name": name})
    except OSError:
        return None


@dataclass(frozen=True)
class RecentSlice:
    """What a slice of the job returns, but the file: the G-code text and its figures."""

    text: str
    analysis: dict[str, Any]
    stats: dict[str, Any]


class RecentGcode:
    """The last previews' G-code by job key, least recently used out under ``max_chars``."""

    def __init__(self, max_chars: int = MAX_CHARS) -> None:
        self.max_chars = max_chars
        self._items: OrderedDict[str, RecentSlice] = OrderedDict()
        self._chars = 0
        self._lock = threading.Lock()

    def keep(self, key: str | None, item: RecentSlice) -> None:
        """Keep ``item`` under ``key`` (nothing for a None key or a text over the cap)."""
        if key is None:
            return
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self._chars -= len(old.text)
            if len(item.text) > self.max_chars:
                return
            self._items[key] = item
            self._chars += len(item.text)
            while self._chars > self.max_chars:
                _, dropped = self._items.popitem(last=False)
                self._chars -= len(dropped.text)

    def get(self, key: str | None) -> RecentSlice | None:
        """The item kept under ``key``, or None."""
        if key is None:
            return None
        with self._lock:
            item = self._items.get(key)
            if item is not None:
                self._items.move_to_end(key)
            return item

    def __len__(self) -> int:
        return len(self._items)
