"""The built wheel is a complete OctoPrint plugin: assets, translations, entry point.

The wheel is built from a copy of the working tree (so the build leaves no ``build/`` or
``*.egg-info`` behind in the repo) with the venv's own setuptools, which works offline.
"""

from __future__ import annotations

import configparser
import re
import shutil
import subprocess
import sys
import zipfile

import pytest

from harness import REPO_ROOT

PACKAGE = "octoprint_impression"
SKIP_DIRS = {".git", ".venv", ".basedir", "build", "dist", "test-artifacts", "node_modules"}


def _ignore(directory: str, names: list[str]) -> set[str]:
    return {
        n
        for n in names
        if n in SKIP_DIRS
        or n.endswith(".egg-info")
        or n in {"__pycache__", ".pytest_cache", ".ruff_cache", ".hypothesis"}
    }


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> zipfile.ZipFile:
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(REPO_ROOT, src, ignore=_ignore)
    out = tmp / "dist"
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
        + ["--no-cache-dir", "-q", "-w", str(out), str(src)],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    (built,) = out.glob("*.whl")
    with zipfile.ZipFile(built) as zf:
        yield zf


def _names(wheel: zipfile.ZipFile) -> set[str]:
    return set(wheel.namelist())


def _repo_files(pattern: str) -> list[str]:
    """Files of the package in the repo matching ``pattern``, as wheel paths."""
    root = REPO_ROOT / PACKAGE
    return sorted(
        str(p.relative_to(REPO_ROOT)).replace("\\", "/")
        for p in root.glob(pattern)
        if p.is_file() and "__pycache__" not in p.parts
    )


@pytest.mark.parametrize(
    "pattern",
    ["templates/*.jinja2", "static/**/*.js", "static/**/*.css", "**/*.py"],
)
def test_wheel_holds_every_package_file(wheel: zipfile.ZipFile, pattern: str) -> None:
    expected = _repo_files(pattern)
    assert expected, f"nothing in the repo matches {pattern}"
    assert sorted(set(expected) - _names(wheel)) == []


def test_wheel_holds_compiled_translations(wheel: zipfile.ZipFile) -> None:
    names = _names(wheel)
    mo = f"{PACKAGE}/translations/de/LC_MESSAGES/messages.mo"
    po = f"{PACKAGE}/translations/de/LC_MESSAGES/messages.po"
    assert mo in names and po in names
    # The shipped catalog is the compiled one, not an empty file.
    assert wheel.read(mo) == (REPO_ROOT / mo).read_bytes()


def test_wheel_registers_the_octoprint_entry_point(wheel: zipfile.ZipFile) -> None:
    (entry_points,) = [n for n in _names(wheel) if n.endswith(".dist-info/entry_points.txt")]
    parser = configparser.ConfigParser()
    parser.read_string(wheel.read(entry_points).decode("utf-8"))
    assert dict(parser["octoprint.plugin"]) == {"impression": PACKAGE}


def test_wheel_declares_the_runtime_dependencies(wheel: zipfile.ZipFile) -> None:
    (metadata,) = [n for n in _names(wheel) if n.endswith(".dist-info/METADATA")]
    text = wheel.read(metadata).decode("utf-8")
    requires = {
        re.split(r"[ <>=!~;\[(]", line.split(":", 1)[1].strip())[0].lower()
        for line in text.splitlines()
        if line.startswith("Requires-Dist:") and "extra ==" not in line
    }
    for name in ("numpy", "scikit-image", "colour-science"):
        assert name in requires, sorted(requires)
    # Installing the plugin must never make pip up- or downgrade the user's OctoPrint
    # (the plugin checks OctoPrint's version when it loads: __plugin_check__).
    assert "octoprint" not in requires, sorted(requires)
    assert any(r.startswith("opencv") for r in requires), sorted(requires)


PKG_RESOURCES = re.compile(r"^\s*(import\s+pkg_resources|from\s+pkg_resources\s+import)", re.M)


def test_nothing_imports_pkg_resources() -> None:
    # setuptools 82 removed pkg_resources; a plugin importing it no longer loads.
    offenders = []
    for path in REPO_ROOT.rglob("*.py"):
        rel = path.relative_to(REPO_ROOT)
        if rel.parts[0] in SKIP_DIRS or rel.parts[0].startswith("."):
            continue
        if PKG_RESOURCES.search(path.read_text(encoding="utf-8", errors="replace")):
            offenders.append(str(rel))
    assert offenders == []


def test_wheel_carries_the_licence_text(wheel: zipfile.ZipFile) -> None:
    (licence,) = [n for n in _names(wheel) if re.search(r"\.dist-info/(licenses/)?LICENSE$", n)]
    assert wheel.read(licence) == (REPO_ROOT / "LICENSE").read_bytes()
    (metadata,) = [n for n in _names(wheel) if n.endswith(".dist-info/METADATA")]
    assert "AGPL-3.0-or-later" in wheel.read(metadata).decode("utf-8")
