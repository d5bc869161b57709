"""Cached demand folders carry digests: a damaged (truncated) cached file is rebuilt."""

from __future__ import annotations

from pathlib import Path

from crosslight.scenarios.base import COMPLETE_MARKER, cache_complete, mark_complete


def _cached(folder: Path) -> Path:
    folder.mkdir()
    (folder / "vehicles.rou.xml").write_text("<routes><vehicle id='v' depart='0'/></routes>")
    mark_complete(folder)
    return folder


def test_an_intact_cache_folder_is_used(tmp_path: Path) -> None:
    folder = _cached(tmp_path / "high-s1")
    assert cache_complete(folder)
    assert (folder / "vehicles.rou.xml").is_file()


def test_a_truncated_cached_file_is_discarded(tmp_path: Path) -> None:
    folder = _cached(tmp_path / "high-s1")
    (folder / "vehicles.rou.xml").write_text("<routes><vehic")
    assert not cache_complete(folder)
    assert not folder.exists()  # the caller builds it again
    assert list(tmp_path.iterdir()) == []


def test_an_older_marker_is_checked_by_parsing_and_upgraded(tmp_path: Path) -> None:
    good = _cached(tmp_path / "good")
    (good / COMPLETE_MARKER).write_text("ok\n")
    assert cache_complete(good)
    assert "vehicles.rou.xml" in (good / COMPLETE_MARKER).read_text()
    bad = _cached(tmp_path / "bad")
    (bad / COMPLETE_MARKER).write_text("ok\n")
    (bad / "vehicles.rou.xml").write_text("<routes>")
    assert not cache_complete(bad)
    assert not bad.exists()
