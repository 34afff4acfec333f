"""The preview cache: keyed by file identity and settings, least recently used out under a cap."""

from __future__ import annotations

import os
from pathlib import Path

from octoprint_impression.preview_jobs import PreviewCache, cache_key
from octoprint_impression.recent_jobs import RecentItems, RecentSlice, picture_key, slice_key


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


def test_a_slice_finds_a_preview_only_for_the_same_file_settings_and_name(tmp_path: Path) -> None:
    image = tmp_path / "a.png"
    image.write_bytes(b"one")
    key = slice_key(str(image), {"image": {"k": 6}}, None)
    assert slice_key(str(image), {"image": {"k": 6}}, "a.png") == key  # the default name
    assert slice_key(str(image), {"image": {"k": 6}}, "b.png") != key  # the header names it
    assert slice_key(str(image), {"image": {"k": 7}}, None) != key
    os.utime(image, ns=(1, 2))
    assert slice_key(str(image), {"image": {"k": 6}}, None) != key
    assert slice_key(str(tmp_path / "gone.png"), {}, None) is None


def test_a_picture_is_known_by_the_file_alone(tmp_path: Path) -> None:
    image = tmp_path / "a.png"
    image.write_bytes(b"one")
    key = picture_key(str(image))
    assert picture_key(str(image)) == key
    os.utime(image, ns=(1, 2))
    assert picture_key(str(image)) != key
    assert picture_key(str(tmp_path / "gone.png")) is None


def test_recent_gcode_keeps_the_latest_texts_under_its_cap() -> None:
    recent: RecentItems[RecentSlice] = RecentItems(250, lambda item: len(item.text))
    for key in "abc":
        recent.keep(key, RecentSlice("G1" * 50, {}, {}))  # 100 characters each
    assert recent.get("a") is None and recent.get("b") is not None
    recent.keep("d", RecentSlice("G1" * 50, {}, {}))
    assert recent.get("c") is None  # b was asked for since, so c went first
    assert recent.get("b").text == "G1" * 50 and recent.get("d") is not None
    recent.keep("huge", RecentSlice("x" * 300, {}, {}))  # over the cap: not kept, nothing lost
    assert recent.get("huge") is None and len(recent) == 2
    recent.keep(None, RecentSlice("G1", {}, {}))  # a job with no file: nothing to key it by
    assert recent.get(None) is None and len(recent) == 2
