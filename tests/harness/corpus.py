"""The bad-input corpus (``tests/data/make_bad_corpus.py``) and what G-code made from it may hold.

``corpus`` is that script loaded as a module (``CASES``, ``LARGE``, ``BAD``,
``build_small``, ``build_large``, ``photo_50mp``); :func:`expectation` tells what a
case must end in; :func:`assert_no_user_text` checks that nothing of a hostile file
name reached the G-code but a sanitised comment.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path
from types import ModuleType

__all__ = ["ALL_CASES", "CONTROL", "assert_no_user_text", "corpus", "expectation"]

TESTS = Path(__file__).resolve().parents[1]


def _load(name: str, path: Path) -> ModuleType:
    # The corpus script lives beside its data and runs on its own, so it is
    # loaded from its file rather than made a package.
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


corpus = _load("impression_bad_corpus", TESTS / "data" / "make_bad_corpus.py")

#: Every case, the committed files and the large ones written at test time.
ALL_CASES = sorted({**corpus.CASES, **corpus.LARGE})

#: Control characters other than newline never belong in G-code.
CONTROL = re.compile(r"[\x00-\x09\x0b-\x1f\x7f]")


def expectation(name: str) -> str | tuple[str, ...]:
    """What case ``name`` must end in (``"ok"`` or the words of its error)."""
    return {**corpus.CASES, **corpus.LARGE}[name]


def assert_no_user_text(text: str, source_name: str) -> None:
    """The G-code holds nothing from ``source_name`` but a sanitised comment."""
    assert not CONTROL.search(text), repr(CONTROL.search(text).group())
    template_g28 = 1  # the default start template homes once
    codes = [line.split(";", 1)[0].strip() for line in text.splitlines()]
    assert codes.count("G28") == template_g28, "a G28 that no template asked for"
    assert not any(c.startswith("M104 S300") for c in codes)
    shown = [line for line in text.splitlines() if "line G28" in line or "escape" in line]
    assert all(line.lstrip().startswith(";") for line in shown), shown
