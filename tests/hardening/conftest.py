"""Fixtures of the hardening tests: the bad-input corpus and helpers shared with tests/server."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

TESTS = Path(__file__).resolve().parents[1]
# The server tests' helpers (slicing outcomes, worker processes, job directories).
sys.path.insert(0, str(TESTS / "server"))


def _load(name: str, path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


#: tests/data/make_bad_corpus.py (CASES, NAMED, build_small, build_large, photo_50mp).
corpus = _load("impression_bad_corpus", TESTS / "data" / "make_bad_corpus.py")


@pytest.fixture(scope="session")
def bad_corpus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every corpus file: the committed ones and the large ones written now; name -> path."""
    committed = corpus.BAD
    files = {name: committed / name for name in corpus.CASES}
    files["photo.png"] = committed / "photo.png"
    missing = [n for n, p in files.items() if not p.exists()]
    assert not missing, f"run tests/data/make_bad_corpus.py: missing {missing}"
    files.update(corpus.build_large(tmp_path_factory.mktemp("bad-large")))
    return files


def expectation(name: str) -> str | tuple[str, ...]:
    return {**corpus.CASES, **corpus.LARGE}[name]


ALL_CASES = sorted({**corpus.CASES, **corpus.LARGE})
