"""The compiled build's guard (crosslight._native): an extension runs only while its manifest
matches the sources; otherwise every compiled module loads from its ``.py``. Pure logic on a
hand-made package folder: no compiler, no simulator."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from crosslight import _native


def _package(tmp_path: Path, modules: dict[str, str]) -> Path:
    """A package folder ``crosslight`` with these modules' sources (name -> text)."""
    root = tmp_path / "crosslight"
    for name, text in modules.items():
        path = _native.source_path(name, root)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def _manifest(root: Path, modules: list[str]) -> None:
    digests = {m: _native.source_hash(_native.source_path(m, root)) for m in modules}
    (root / _native.MANIFEST).write_text(json.dumps(digests))


def test_a_module_name_maps_to_its_source_file(tmp_path: Path) -> None:
    path = _native.source_path("crosslight.control.shield", tmp_path)
    assert path == tmp_path / "control" / "shield.py"


def test_a_manifest_matching_its_sources_has_nothing_stale(tmp_path: Path) -> None:
    root = _package(tmp_path, {"crosslight.a.b": "X = 1\n", "crosslight.c": "Y = 2\n"})
    _manifest(root, ["crosslight.a.b", "crosslight.c"])
    recorded = _native.read_manifest(root)
    assert set(recorded) == {"crosslight.a.b", "crosslight.c"}
    assert _native.stale_modules(recorded, root) == []


def test_an_edited_or_missing_source_is_stale(tmp_path: Path) -> None:
    root = _package(tmp_path, {"crosslight.a.b": "X = 1\n", "crosslight.c": "Y = 2\n"})
    _manifest(root, ["crosslight.a.b", "crosslight.c"])
    (root / "a" / "b.py").write_text("X = 2\n")  # edited after the build
    (root / "c.py").unlink()
    assert _native.stale_modules(_native.read_manifest(root), root) == [
        "crosslight.a.b",
        "crosslight.c",
    ]


@pytest.mark.parametrize("text", [None, "{not json", "[1, 2]"])
def test_no_manifest_or_a_broken_one_reads_as_a_pure_build(
    tmp_path: Path, text: str | None
) -> None:
    root = _package(tmp_path, {"crosslight.a": "X = 1\n"})
    if text is not None:
        (root / _native.MANIFEST).write_text(text)
    assert _native.read_manifest(root) == {}


def _finders_added(
    monkeypatch: pytest.MonkeyPatch, root: Path
) -> tuple[list[str], list[_native._SourceFinder]]:
    """use_sources_if_stale on ``root``, with sys.meta_path restored afterwards."""
    before = list(sys.meta_path)
    finders = list(before)
    monkeypatch.setattr(sys, "meta_path", finders)
    in_use = _native.use_sources_if_stale(root)
    added = [f for f in finders if not any(f is b for b in before)]
    assert all(isinstance(f, _native._SourceFinder) for f in added)
    return in_use, [f for f in added if isinstance(f, _native._SourceFinder)]


def _full_package(tmp_path: Path) -> Path:
    root = _package(tmp_path, {m: f"NAME = {m!r}\n" for m in _native.COMPILED})
    _manifest(root, list(_native.COMPILED))
    return root


def test_a_build_matching_its_sources_runs_compiled(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(_native.PURE_PYTHON_ENV, raising=False)
    in_use, finders = _finders_added(monkeypatch, _full_package(tmp_path))
    assert in_use == list(_native.COMPILED)
    assert finders == []


def test_one_stale_module_sends_every_compiled_module_to_its_source(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(_native.PURE_PYTHON_ENV, raising=False)
    root = _full_package(tmp_path)
    edited = _native.source_path(_native.COMPILED[0], root)
    edited.write_text(edited.read_text() + "# edited\n")
    in_use, finders = _finders_added(monkeypatch, root)
    assert in_use == []
    assert len(finders) == 1
    for module in _native.COMPILED:  # all of them, the unedited ones too
        spec = finders[0].find_spec(module)
        assert spec is not None
        assert spec.origin == str(_native.source_path(module, root))
    assert finders[0].find_spec("crosslight.experiment.runner") is None


def test_pure_python_asked_for_runs_the_sources(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(_native.PURE_PYTHON_ENV, "1")
    in_use, finders = _finders_added(monkeypatch, _full_package(tmp_path))
    assert in_use == []
    assert len(finders) == 1


def test_a_manifest_of_other_modules_runs_the_sources(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A build from before the list of compiled modules changed."""
    monkeypatch.delenv(_native.PURE_PYTHON_ENV, raising=False)
    root = _full_package(tmp_path)
    _manifest(root, list(_native.COMPILED[1:]))
    in_use, finders = _finders_added(monkeypatch, root)
    assert in_use == []
    assert len(finders) == 1


def test_the_finder_loads_a_module_from_its_source(tmp_path: Path) -> None:
    root = _package(tmp_path, {"crosslight.zz_probe": "VALUE = 42\n"})
    finder = _native._SourceFinder(["crosslight.zz_probe"], root)
    spec = finder.find_spec("crosslight.zz_probe")
    assert spec is not None and spec.loader is not None
    import importlib.util

    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.VALUE == 42


def test_an_edited_module_the_compiled_ones_import_makes_the_build_stale(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """mypyc may build a value of an imported module into the code (a Final constant): the
    manifest lists those modules too, and an edit of one sends every compiled module to its
    source."""
    monkeypatch.delenv(_native.PURE_PYTHON_ENV, raising=False)
    imported = "crosslight.model.topology"
    root = _package(tmp_path, {m: f"NAME = {m!r}\n" for m in (*_native.COMPILED, imported)})
    _manifest(root, [*_native.COMPILED, imported])
    in_use, _ = _finders_added(monkeypatch, root)
    assert in_use == list(_native.COMPILED)
    _native.source_path(imported, root).write_text("TURNAROUNDS = 1\n")
    in_use, finders = _finders_added(monkeypatch, root)
    assert in_use == []
    assert len(finders) == 1
