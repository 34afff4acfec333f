"""The core's doc examples are tests: ``>>>`` examples in ``octoprint_impression/core`` run under pytest.

This is ``--doctest-modules`` (OctoPrint's own ``pytest.ini`` uses it) limited to the
core: over ``tests/`` it would also collect the several ``conftest.py`` of that
non-package tree as modules, which pytest refuses.  ``make test`` runs them because
``octoprint_impression/core`` is in ``testpaths`` (pyproject.toml).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _pytest.doctest import DoctestModule

CORE = Path(__file__).resolve().parent / "octoprint_impression" / "core"


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> DoctestModule | None:
    if file_path.suffix != ".py" or CORE not in file_path.resolve().parents:
        return None
    if parent.config.option.doctestmodules:
        return None  # pytest's own doctest plugin collects it already
    return DoctestModule.from_parent(parent, path=file_path)
