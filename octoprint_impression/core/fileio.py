"""Atomic file output: write beside the target, rename at the end.

A failure (or a cancel) part-way never leaves a half-written file behind.
The core cannot use OctoPrint's ``atomic_write``, so this is its own small one.
The file gets the permissions a plain ``open()`` would give it (``0666``
less the umask), not the ``0600`` of a temporary file: a G-code written for
a watched folder must be readable by OctoPrint's user.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from typing import IO, Any

__all__ = ["atomic_output", "default_file_mode"]


def default_file_mode() -> int:
    """``0o666`` less the process umask: the mode ``open(path, "w")`` creates files with."""
    return 0o666 & ~_umask()


def _umask() -> int:
    # Linux tells the umask in /proc; elsewhere it can only be read by setting it
    # (set straight back, but for that instant it is process-wide: hence /proc first).
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    umask = os.umask(0o022)
    os.umask(umask)
    return umask


@contextlib.contextmanager
def atomic_output(
    path: str | os.PathLike[str], mode: str = "w", **open_kwargs: Any
) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path``; on success rename it onto ``path``.

    Parameters
    ----------
    path
        Final file name.
    mode
        ``"w"`` (text, UTF-8 by default, ``\\n`` newlines) or ``"wb"``.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".impression-", suffix=".part", dir=directory)
    try:
        # mkstemp makes the file 0600 whatever the umask says.
        os.chmod(tmp, default_file_mode())
        if "b" not in mode:
            open_kwargs.setdefault("encoding", "utf-8")
            open_kwargs.setdefault("newline", "\n")
        with os.fdopen(fd, mode, **open_kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
