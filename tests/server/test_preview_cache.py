"""The preview cache: keyed by file identity and settings, least recently used out under a cap."""

from __future__ import annotations

import os
from pathlib import Path

from octoprint_impression.preview_jobs import PreviewCache, cache_key


def test_key_changes_with_the_file_and_the_settings(tmp_path: Path) -> None:
    image = tmp_path / "a.png"
    image.write_bytes(b"one")
    k1 = cache_key(str(image), {"image": {"k": 6}})
    assert cache_key(str(image), {"image": {"k": 6}}) == k1
    assert cache_key(str(image), {"image": {"k": 7}}) != k1
    image.write_bytes(b"other content")
    os.utime(image, ns=(1, 2))
    assert cache_key(str(image), {"image": {"k": 6}}) != k1


def test_least_recently_used_results_go_first_under_the_cap() -> None:
    cache = PreviewCache(cap_bytes=300)
    blob = {"x": "y" * 80}  # about 90 bytes of JSON each
    for key in "abc":
        cache.put(key, blob)
    assert cache.get("a") is not None  # a is now the most recent
    cache.put("d", blob)
    assert cache.get("b") is None and cache.get("a") is not None and cache.get("d") is not None
    assert cache.size_bytes <= 300
    cache.put("huge", {"x": "y" * 1000})  # bigger than the cap: not kept, nothing evicted for it
    assert cache.get("huge") is None and len(cache) == 3
