"""Fixtures of the hardening tests: the bad-input corpus files (helpers: :mod:`harness.corpus`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from harness.corpus import corpus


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
