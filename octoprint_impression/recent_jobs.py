"""What the worker child's last previews made, kept for the next job of the same picture.

Two steps of the Impression tab repeat work a preview has just done:

- **Slice**, with the same image and settings: the preview wrote the whole G-code (its
  figures and its predicted print are of that text), and the slice would run the whole
  pipeline again (seconds here, most of half a minute on a Raspberry Pi 4).  A slice whose
  :func:`slice_key` matches writes the kept text instead.  It is the G-code
  :func:`~.core.pipeline.convert` writes, byte for byte: the preview makes it with the same
  plan, toolpath and writer from the same settings.
- **Use** the other rendering intent of the comparison, or another toolpath strategy,
  number of colours or palette mode: the preview prepared (resampled and segmented) the
  picture and made both intents' plans, so the next preview of the file starts from the
  picture and from any plan it can use (:class:`~.core.intent_compare.KnownPlans`, under
  :func:`picture_key`; :mod:`~.core.colorplan.reads` says which settings each depends on).

The server tests compare a slice answered from a preview with one computed afresh, and a
preview started from kept plans with one started afresh.  This module must not import
OctoPrint or the numeric stack: the parent's preview cache uses :func:`job_key`.
"""

from __future__ import annotations

import hashlib
import json
import os
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

__all__ = ["RecentItems", "RecentSlice", "job_key", "picture_key", "slice_key"]

T = TypeVar("T")

#: Characters of G-code text kept at most (ASCII: bytes).  The default painting's G-code
#: is about 5 MB, a 200 × 200 mm painting's about 8.
GCODE_MAX_CHARS = 24 * 1024 * 1024
#: Bytes of a prepared picture and its plans kept at most: the default painting's is 12 MB
#: and 1.6 MB a plan (a 3:2 picture; a square one half as much again); a picture over it
#: (a large painting) is not kept.
PLANS_MAX_BYTES = 40 * 1024 * 1024


def job_key(abs_path: str, settings_tree: dict[str, Any], extra: dict[str, Any]) -> str:
    """A job's key: the file's identity, the complete settings, ``extra``.

    The identity is the path, the inode, the size and both the modification and the status
    change times: a file replaced by one of the same size with its modification time kept
    (``cp -p``, a restore) still gets a new status change time, which no program can set.

    Raises
    ------
    OSError
        If the file cannot be read.
    """
    st = os.stat(abs_path)
    ident = {
        "path": os.path.realpath(abs_path),
        "inode": st.st_ino,
        "size": st.st_size,
        "mtime_ns": st.st_mtime_ns,
        "ctime_ns": st.st_ctime_ns,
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


def picture_key(abs_path: str) -> str | None:
    """The key of what a preview prepared and planned of a file; None if the file is gone.

    The file's identity alone: the plans it keeps say which settings they are for
    (:class:`~.core.intent_compare.KnownPlans`).
    """
    try:
        return job_key(abs_path, {}, {"picture": True})
    except OSError:
        return None


@dataclass(frozen=True)
class RecentSlice:
    """What a slice of the job returns, but the file: the G-code text and its figures."""

    text: str
    analysis: dict[str, Any]
    stats: dict[str, Any]


class RecentItems(Generic[T]):
    """Items by key, least recently used out while their sizes sum to over ``budget``.

    ``size`` is an item's share of the budget (1 each by default: ``budget`` items).
    """

    def __init__(self, budget: int, size: Callable[[T], int] = lambda _item: 1) -> None:
        self.budget = budget
        self._size = size
        self._items: OrderedDict[str, tuple[T, int]] = OrderedDict()
        self._used = 0
        self._lock = threading.Lock()

    def keep(self, key: str | None, item: T) -> None:
        """Keep ``item`` under ``key``, in place of what was kept under it.

        Nothing is kept for a None key, nor an item over the budget (what ``key`` held is
        dropped all the same: it is out of date).
        """
        if key is None:
            return
        size = self._size(item)
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self._used -= old[1]
            if size > self.budget:
                return
            self._items[key] = (item, size)
            self._used += size
            while self._used > self.budget:
                _, (_, dropped) = self._items.popitem(last=False)
                self._used -= dropped

    def get(self, key: str | None) -> T | None:
        """The item kept under ``key``, or None."""
        if key is None:
            return None
        with self._lock:
            entry = self._items.get(key)
            if entry is None:
                return None
            self._items.move_to_end(key)
            return entry[0]

    def clear(self) -> None:
        """Drop every item."""
        with self._lock:
            self._items.clear()
            self._used = 0

    @property
    def used(self) -> int:
        """The items' sizes summed."""
        return self._used

    def __len__(self) -> int:
        return len(self._items)
