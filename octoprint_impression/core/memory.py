"""Freed memory handed back to the system, where the C library keeps it."""

from __future__ import annotations

import contextlib
import ctypes

__all__ = ["return_free_memory"]


def return_free_memory() -> None:
    """Return the heap memory freed so far to the system (glibc's ``malloc_trim``).

    glibc keeps freed heap for reuse, and every thread that allocated gets an
    arena of its own: after SLIC ran in bands on several threads, the memory
    their arenas held stayed in the process and raised the later peak of a
    200 mm painting by about 20 MB.  Elsewhere (no glibc) nothing happens.
    """
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").malloc_trim(0)
