"""Memory of the worker process: idle, peak, and what OctoPrint's own process is spared.

Usage::

    .venv/bin/python benchmarks/bench_memory.py

Runs the real :class:`~octoprint_impression.worker.WarmWorker` as the plugin does: a
``colors`` job (the settings tab's swatches), then previews of a photograph at growing
painting widths, reading the child's ``VmRSS`` (resident now) and ``VmHWM`` (the
highest resident set so far) from ``/proc/<pid>/status`` after each job.  Beside it,
the resident memory of a bare interpreter and of one that imported the numeric stack:
the difference is what OctoPrint's process would carry for good if it computed in its
request thread (it never imports it: ``tests/server/test_light_server.py``).  Prints a
Markdown table; nothing is asserted.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)

from common import markdown_table  # noqa: E402

from octoprint_impression.core.config import Settings, settings_to_dict  # noqa: E402
from octoprint_impression.worker import WarmWorker, WorkerJob  # noqa: E402

WIDTHS_MM = (50, 100, 180)


#: Seconds to let the idle child settle (free the job's data) before reading it.
SETTLE_S = 3.0


def _status_mb(pid: int, field: str) -> float:
    with open(f"/proc/{pid}/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024.0
    raise KeyError(field)


def _interpreter_rss_mb(code: str) -> float:
    out = subprocess.run(
        [sys.executable, "-c", code + "\nprint(open('/proc/self/status').read())"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    line = next(x for x in out.splitlines() if x.startswith("VmRSS:"))
    return int(line.split()[1]) / 1024.0


def _photo(path: str) -> str:
    from PIL import Image
    from skimage import data

    Image.fromarray(data.astronaut()).save(path)  # 512 x 512 px
    return path


def main() -> int:
    bare = _interpreter_rss_mb("pass")
    stack = _interpreter_rss_mb("import numpy, scipy, skimage.segmentation, cv2, colour")
    rows = [
        ["bare Python interpreter", f"{bare:.0f}", ""],
        ["interpreter + numpy, SciPy, scikit-image, OpenCV, colour", f"{stack:.0f}", ""],
    ]
    tree = settings_to_dict(Settings())
    warm = WarmWorker(release_after_s=600)
    with tempfile.TemporaryDirectory() as tmp:
        photo = _photo(os.path.join(tmp, "astronaut.png"))
        try:
            WorkerJob("colors", {"palette": tree["palette"]}, warm=warm).run()
            pid = warm.pid
            assert pid is not None
            time.sleep(SETTLE_S)
            rows.append(
                [
                    "worker, idle after the swatch colours",
                    f"{_status_mb(pid, 'VmRSS'):.0f}",
                    f"{_status_mb(pid, 'VmHWM'):.0f}",
                ]
            )
            for width in WIDTHS_MM:
                settings = settings_to_dict(Settings())
                settings["placement"]["width_mm"] = float(width)
                WorkerJob("preview", {"image": photo, "settings": settings}, warm=warm).run()
                time.sleep(SETTLE_S)
                rows.append(
                    [
                        f"worker, idle after a {width} mm preview (astronaut, predicted print)",
                        f"{_status_mb(pid, 'VmRSS'):.0f}",
                        f"{_status_mb(pid, 'VmHWM'):.0f}",
                    ]
                )
        finally:
            warm.close()
    rows.append(["worker, released after its quiet period", "0", ""])
    print(markdown_table(["process", "resident MB", "peak so far MB"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
