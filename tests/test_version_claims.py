"""What pyproject.toml claims about versions is what `make test` runs.

The lower-bounds run installs exactly ``constraints/lower-bounds.txt``, and the version runs
use the Makefile's ``EXTRA_PYTHONS`` beside the main run's Python; these checks keep the three
files in step, so a bound or a classifier cannot change without the run that proves it.
"""

from __future__ import annotations

import re
import sys

import pytest

from harness import REPO_ROOT

tomllib = pytest.importorskip("tomllib")  # the main run is Python 3.11

PROJECT = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]


def _name(requirement: str) -> str:
    return re.split(r"[<>=!~;\[ ]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def _pins() -> dict[str, str]:
    pins = {}
    for line in (REPO_ROOT / "constraints" / "lower-bounds.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            pins[name.strip().lower()] = version.strip()
    return pins


def test_every_lower_bound_is_pinned_exactly_in_the_constraints() -> None:
    bounds = {}
    for requirement in PROJECT["dependencies"]:
        match = re.search(r">=\s*([0-9][0-9.]*)", requirement)
        assert match, f"{requirement!r} has no lower bound for the lower-bounds run to test"
        bounds[_name(requirement)] = match.group(1)
    pins = _pins()
    for name, version in bounds.items():
        assert name in pins, f"{name} is missing from constraints/lower-bounds.txt"
        # ">=10.0" is tested by "==10.0.0": the same release.
        pin, want = pins[name].split("."), version.split(".")
        assert pin[: len(want)] == want and set(pin[len(want) :]) <= {"0"}, (
            f"{name}: pyproject says >={version}, the lower-bounds run installs {pins[name]}"
        )


def test_the_oldest_octoprint_is_the_test_extras_bound() -> None:
    (octoprint,) = [r for r in PROJECT["optional-dependencies"]["test"] if _name(r) == "octoprint"]
    bound = re.search(r">=\s*([0-9.]+)", octoprint).group(1)
    assert _pins()["octoprint"].startswith(bound)


def test_the_claimed_pythons_are_the_ones_make_test_runs() -> None:
    makefile = (REPO_ROOT / "Makefile").read_text()
    extra = re.search(r"^EXTRA_PYTHONS \?= (.+)$", makefile, re.M).group(1).split()
    run = set(extra) | {f"{sys.version_info.major}.{sys.version_info.minor}"}
    classified = {
        c.rsplit(" :: ", 1)[1]
        for c in PROJECT["classifiers"]
        if re.fullmatch(r"Programming Language :: Python :: 3\.\d+", c)
    }
    assert classified == run
    low, high = re.fullmatch(r">=3\.(\d+),<3\.(\d+)", PROJECT["requires-python"]).groups()
    assert {f"3.{m}" for m in range(int(low), int(high))} == run
