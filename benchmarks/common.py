"""Shared helpers for the benchmark scripts (``benchmarks/bench_*.py``).

Small on purpose; every benchmark measures its baseline in the same run and
prints a markdown table.

* :func:`run_child` — run a command as a child process; wall and CPU time, peak RSS.
* :func:`median` — the median of a list of numbers.
* :func:`timed` — median wall time of calling a function several times.
* :func:`test_image` — an sRGB float32 photograph from ``skimage.data``.
* :func:`save_test_image` — the same, written as a PNG for a CLI run.
* :func:`markdown_table` — rows to a GitHub markdown table.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "ChildRun",
    "markdown_table",
    "median",
    "run_child",
    "save_test_image",
    "test_image",
    "timed",
]

#: Photographs shipped inside scikit-image (no download needed).
PHOTOS = ("astronaut", "coffee", "chelsea")


@dataclass(frozen=True)
class ChildRun:
    """Result of :func:`run_child`."""

    seconds: float
    cpu_seconds: float  # user + system time of the child: robust on a busy machine
    peak_rss_mb: float
    returncode: int
    stdout: str
    stderr: str


def run_child(args: Sequence[str], *, env: dict[str, str] | None = None) -> ChildRun:
    """Run ``args`` as a child process; its wall time and peak resident memory.

    Peak RSS is ``ru_maxrss`` of that one child, from ``os.wait4`` (KiB on
    Linux), so neither the parent nor earlier children count.  A command
    starting with ``"python"`` runs with this interpreter, and may write its
    modules' bytecode as an installed package's is (``PYTHONDONTWRITEBYTECODE``,
    which some machines set, made every child compile a thousand modules
    again: seconds more per child, in the baseline and the measured run alike
    (``bench_convert``'s SLIC-only child 8.1 s against 2.4-3.0), so the ratio
    between them looked smaller than a user meets it).
    """
    argv = list(args)
    child_env = {**os.environ, **(env or {})}
    if argv and argv[0] == "python":
        argv[0] = sys.executable
        child_env.pop("PYTHONDONTWRITEBYTECODE", None)
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=out, stderr=err, env=child_env)
        _pid, status, usage = os.wait4(proc.pid, 0)
        seconds = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        cpu = usage.ru_utime + usage.ru_stime
        return ChildRun(
            seconds, cpu, usage.ru_maxrss / 1024.0, proc.returncode, out.read(), err.read()
        )


def median(values: Sequence[float]) -> float:
    """The median (the mean of the middle two for an even count)."""
    return float(statistics.median(values))


def timed(fn: Callable[[], Any], repeat: int = 3) -> tuple[float, Any]:
    """Median wall time of ``repeat`` calls, and the last call's result."""
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return median(times), result


def test_image(name: str, size: tuple[int, int] | None = None) -> np.ndarray:
    """A photograph from ``skimage.data`` as float32 sRGB ``(h, w, 3)`` in 0..1.

    Parameters
    ----------
    name
        ``"astronaut"``, ``"coffee"``, ``"chelsea"`` or any RGB image in skimage.data.
    size
        ``(width, height)`` to resample to (area interpolation), or None.
    """
    import cv2
    from skimage import data

    img = getattr(data, name)()
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    rgb = img[..., :3].astype(np.float32) / 255.0
    if size is not None:
        rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    return np.clip(rgb, 0, 1)


test_image.__test__ = False  # a helper, not a test, if imported into a test module


def save_test_image(name: str, path: str, size: tuple[int, int] | None = None) -> str:
    """Write :func:`test_image` as an 8-bit PNG and return the path."""
    from PIL import Image

    rgb = np.rint(test_image(name, size) * 255).astype(np.uint8)
    Image.fromarray(rgb).save(path)
    return path


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """Rows (already formatted or plain values) as a markdown table."""

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
        return str(v)

    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)
