"""Fixtures of the firmware-in-the-loop tests: real Marlin, built once and cached.

``marlin_binary`` (session) builds ``../shared/firmware/marlin`` with its ``build.sh`` into
``~/.cache/impression/marlin-<hash of source + build.sh>/`` (``IMPRESSION_MARLIN_CACHE``
overrides the parent directory) or reuses that build; where the firmware source is absent
(a user's own checkout) every test here skips with a one-line reason.  ``marlin`` (session)
is one running Marlin shared by every test here (on pipes for the streaming tests, on a pty
for OctoPrint's: ``harness.marlin.PtyBridge``): it boots with quick heater
gains (:data:`harness.marlin.SIM_HOTEND_PID`) and starts heating to the jobs' temperature at
once, each test keeps the nozzle hot after its job (so the next job's ``M109`` waits only
Marlin's residency time), and reads the stepper counts before and after its job.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from firmware_jobs import NOZZLE_TEMP_C

from harness.marlin import Marlin, MarlinUnavailable
from harness.marlin import marlin_binary as build_marlin

#: Simulated time runs this much faster than wall time (../shared/firmware/marlin/README.md:
#: step counts exact up to 3).  Not more: at 5 the steppers' counts were as close to the
#: writer's as at 3 (within 7 steps at 3, 5, 6 and 10), but in one run of three at 5 the
#: firmware hung mid-print (no ``ok``, no SIM_POS) under a loaded machine.
SIM_SPEED = 3.0


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "firmware: runs real Marlin firmware (built from ../shared/firmware/marlin)"
    )


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    here = Path(__file__).parent
    for item in items:
        if here in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.firmware)


@pytest.fixture(scope="session")
def marlin_binary() -> Path:
    try:
        return build_marlin()
    except MarlinUnavailable as exc:
        pytest.skip(f"firmware tests need Marlin's source: {exc}")


@pytest.fixture(scope="session")
def marlin(marlin_binary: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Marlin]:
    with Marlin(marlin_binary, tmp_path_factory.mktemp("marlin"), speed=SIM_SPEED) as fw:
        fw.boot()
        # Heating from cold takes ~30 s of wall time; it overlaps whatever runs first.
        fw.send(f"M104 S{NOZZLE_TEMP_C}")
        yield fw
