"""Fixtures of the firmware-in-the-loop tests: real Marlin, built once and cached.

``marlin_binary`` (session) builds ``../shared/firmware/marlin`` with its ``build.sh`` into
``~/.cache/impression/marlin-<hash of source + build.sh>/`` (``IMPRESSION_MARLIN_CACHE``
overrides the parent directory) or reuses that build; where the firmware source is absent
(a user's own checkout) every test here skips with a one-line reason.  ``marlin`` (session)
(module) is one running Marlin on pipes shared by a module's streaming tests: it boots and
heats once, and each test reads the stepper counts before and after its job (counts are
exact at MARLIN_SIM_SPEED 3).  Module scope, not session: an idle simulator still takes a
fifth of a core, which the OctoPrint + Marlin module's own firmware needs.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from harness.marlin import SIM_SPEED, Marlin, MarlinUnavailable
from harness.marlin import marlin_binary as build_marlin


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


@pytest.fixture(scope="module")
def marlin(marlin_binary: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Marlin]:
    with Marlin(marlin_binary, tmp_path_factory.mktemp("marlin"), speed=SIM_SPEED) as fw:
        fw.boot()
        yield fw
