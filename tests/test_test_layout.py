"""Test helpers live in ``tests/harness``: no test imports a test module or a conftest, none edits ``sys.path``.

pytest puts ``tests/`` on ``sys.path`` (rootdir conftest), so ``harness`` imports
as a package; a helper that two test modules need belongs there.  Checked by
parsing every file under ``tests/`` (imports inside functions included).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
FILES = sorted(p for p in TESTS.rglob("*.py") if "__pycache__" not in p.parts)


def problems(source: str) -> list[str]:
    """What breaks the rule in one file's source."""
    found = []
    for node in ast.walk(ast.parse(source)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        for name in names:
            top = name.split(".")[0]
            if top == "conftest" or top.startswith("test_"):
                found.append(f"line {node.lineno}: imports {name}")
        if (
            isinstance(node, ast.Attribute)
            and node.attr == "path"
            and isinstance(node.value, ast.Name)
            and node.value.id == "sys"
        ):
            found.append(f"line {node.lineno}: uses sys.path")
    return found


def test_there_are_test_files() -> None:
    assert TESTS / "core" / "test_gcode_writer.py" in FILES


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(TESTS)))
def test_no_test_imports_a_test_module_or_conftest_or_edits_sys_path(path: Path) -> None:
    assert problems(path.read_text(encoding="utf-8")) == []


@pytest.mark.parametrize(
    "source, bad",
    [
        ("from conftest import corpus", True),
        ("from test_gcode_writer import read_gcode", True),
        ("def f():\n    import test_x", True),
        ("import sys\nsys.path.insert(0, 'x')", True),
        ("from harness.gcode import read_gcode", False),
        ("import pytest\nfrom octoprint_impression.core import color", False),
    ],
)
def test_the_rule_tells_a_bad_import(source: str, bad: bool) -> None:
    assert bool(problems(source)) is bad
