"""The core/shell split: ``octoprint_impression/core`` runs without OctoPrint or a web stack.

Every module under core is parsed (not imported: a forbidden import must be found even where it
sits behind a condition or inside a function) and each import is checked.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "octoprint_impression"
PACKAGE_DIR = Path(__file__).resolve().parents[1] / PACKAGE
CORE_DIR = PACKAGE_DIR / "core"

FORBIDDEN_TOP_LEVEL = {"octoprint", "flask", "flask_babel", "flask_login", "werkzeug", "tornado"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _package_of(path: Path) -> str:
    """The package a relative import in ``path`` is resolved against."""
    name = _module_name(path)
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def imported_modules(path: Path, source: str | None = None) -> list[tuple[int, str]]:
    """(line, absolute module name) for every import in ``path``, relative ones resolved.

    ``source`` replaces the file's text (the module is still placed at ``path``).
    """
    if source is None:
        source = path.read_text(encoding="utf-8")
    tree = ast.parse(source, filename=str(path))
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                base = node.module or ""
            else:
                package_parts = _package_of(path).split(".")
                up = node.level - 1
                if up >= len(package_parts):
                    # Above the top-level package: certainly outside core.
                    found.append((node.lineno, "." * node.level + (node.module or "")))
                    continue
                base_parts = package_parts[: len(package_parts) - up]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            if node.module is None and node.level > 0:
                # `from . import x` imports the submodule x of base.
                found.extend((node.lineno, f"{base}.{alias.name}") for alias in node.names)
            else:
                found.append((node.lineno, base))
    return found


def violations(path: Path, source: str | None = None) -> list[str]:
    problems = []
    for line, module in imported_modules(path, source):
        top = module.split(".")[0]
        if top in FORBIDDEN_TOP_LEVEL:
            problems.append(f"{path}:{line}: imports {module}")
        elif module.startswith("."):
            problems.append(f"{path}:{line}: relative import {module} goes above the package")
        elif top == PACKAGE and not (
            module == f"{PACKAGE}.core" or module.startswith(f"{PACKAGE}.core.")
        ):
            problems.append(f"{path}:{line}: imports {module}, outside core")
    return problems


CORE_MODULES = sorted(CORE_DIR.rglob("*.py"))


def test_core_has_modules() -> None:
    # The check below would pass vacuously if the layout moved.
    assert (CORE_DIR / "config.py") in CORE_MODULES


@pytest.mark.parametrize("path", CORE_MODULES, ids=lambda p: str(p.relative_to(CORE_DIR)))
def test_core_module_imports_nothing_from_octoprint_or_the_shell(path: Path) -> None:
    assert violations(path) == []


@pytest.mark.parametrize(
    "source, bad",
    [
        ("import octoprint.plugin", True),
        ("from flask import request", True),
        ("import werkzeug.exceptions as we", True),
        ("def f():\n    from tornado import web", True),
        ("from ...plugin import ImpressionPlugin", True),
        ("from ... import settings", True),
        ("from ....x import y", True),
        ("from octoprint_impression import plugin", True),
        ("from octoprint_impression.slicer import X", True),
        ("from . import model", False),
        ("from ..errors import ConfigError", False),
        ("from ..plan import ColorPlan", False),
        ("from octoprint_impression.core.colorplan.model import ColorPlan", False),
        ("import numpy as np", False),
    ],
)
def test_checker_tells_forbidden_imports(source: str, bad: bool) -> None:
    # The checker itself, on a module placed where core modules live (core/<sub>/mod.py).
    probe = CORE_DIR / "toolpath" / "_architecture_probe.py"
    assert bool(violations(probe, source)) is bad, imported_modules(probe, source)


def _reached(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for target in graph[todo.pop()]:
            if target not in seen:
                seen.add(target)
                todo.append(target)
    return seen


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import circles of ``graph`` (module -> modules it imports), each sorted."""
    cycles: list[list[str]] = []
    for root in sorted(graph):
        reach = _reached(graph, root)
        if root in reach and not any(root in c for c in cycles):
            cycles.append(sorted(m for m in reach if root in _reached(graph, m)))
    return cycles


def test_core_modules_import_each_other_without_a_circle() -> None:
    # Counted with the imports behind TYPE_CHECKING and inside functions: a
    # circle hidden there still means neither module can be read alone (the
    # simulator's data classes live in simulate/model.py for this reason).
    names = {_module_name(p): p for p in CORE_MODULES}
    graph = {
        name: {m for _, m in imported_modules(path) if m in names and m != name}
        for name, path in names.items()
    }
    assert import_cycles(graph) == []


def test_circle_finder_finds_a_hidden_circle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert import_cycles(graph) == [["a", "b", "c"]]


# --------------------------------------------------------------------------- sizes

#: A function longer than this does several jobs (split it into named steps).
MAX_FUNCTION_LINES = 100
#: A module longer than this holds several responsibilities.
MAX_MODULE_LINES = 600
#: The same for a JavaScript file: a view model and the parts it drives live apart.
MAX_JS_LINES = 600
#: Functions still waiting for their split, by module.  Only these names may be longer,
#: and only while they are; remove an entry once it is split.
PENDING_SPLITS: dict[str, set[str]] = {}


def long_functions(source: str, limit: int = MAX_FUNCTION_LINES) -> list[tuple[str, int]]:
    """(name, lines) of every function or method in ``source`` longer than ``limit`` lines.

    A function's length runs from its ``def`` line to its last line, docstring included.
    """
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            lines = node.end_lineno - node.lineno + 1  # type: ignore[operator]
            if lines > limit:
                found.append((node.name, lines))
    return found


@pytest.mark.parametrize(
    "body_lines, too_long",
    [(MAX_FUNCTION_LINES - 1, False), (MAX_FUNCTION_LINES, True)],
)
def test_the_length_rule_counts_the_def_line_and_the_body(body_lines: int, too_long: bool) -> None:
    # A function of one ``def`` line and ``body_lines`` statements, and a short method.
    source = (
        "def f():\n" + "    x = 1\n" * body_lines + "class C:\n    def g(self):\n        pass\n"
    )
    assert bool(long_functions(source)) is too_long


def test_no_function_is_longer_than_100_lines_and_no_module_longer_than_600() -> None:
    too_long = []
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        rel = path.relative_to(PACKAGE_DIR.parent).as_posix()
        source = path.read_text(encoding="utf-8")
        lines = len(source.splitlines())
        if lines > MAX_MODULE_LINES:
            too_long.append(f"{rel}: {lines} lines")
        pending = PENDING_SPLITS.get(rel, set())
        too_long += [
            f"{rel}: {n}() {k} lines" for n, k in long_functions(source) if n not in pending
        ]
    assert too_long == []


def test_no_javascript_file_is_longer_than_600_lines() -> None:
    scripts = sorted((PACKAGE_DIR / "static" / "js").rglob("*.js"))
    assert scripts  # the check would pass vacuously if the layout moved
    lines = {
        p.relative_to(PACKAGE_DIR).as_posix(): len(p.read_text("utf-8").splitlines())
        for p in scripts
    }
    assert {name: n for name, n in lines.items() if n > MAX_JS_LINES} == {}
