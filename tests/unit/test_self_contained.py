"""The repository stands on its own: docs, code and tests name only files it contains; the
shipped Sunnyvale map is the documented export with its licence notice beside it."""

from __future__ import annotations

import hashlib
import lzma
import re
from pathlib import Path

import pytest

from crosslight.scenarios.base import BUILTIN_NAMES
from crosslight.scenarios.registry import builtin_sources
from crosslight.scenarios.sunnyvale import NOTICE_FILE, OSM_FILE

REPO = Path(__file__).resolve().parents[2]
# Files that live beside the repository on its developers' machines, never inside it.
OUTSIDE = re.compile(r"shared/|SAFETY\.md|PEERS\.md|PERFORMANCE\.md|CONVENTIONS\.md")
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _texts() -> list[Path]:
    files = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]
    for folder in ("src", "tests", "benchmarks"):
        files += [p for p in sorted((REPO / folder).rglob("*")) if p.suffix in (".py", ".md")
                  and not any(part.endswith(".egg-info") for part in p.parts)
                  and p != Path(__file__).resolve()]  # fmt: skip
    return files


def test_docs_and_code_name_no_file_outside_the_repository() -> None:
    found = [
        f"{path.relative_to(REPO)}:{number}: {line.strip()}"
        for path in _texts()
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if OUTSIDE.search(line)
    ]
    assert not found, "\n".join(found)


@pytest.mark.parametrize(
    "doc", ["README.md", *(f"docs/{p.name}" for p in (REPO / "docs").glob("*.md"))]
)
def test_relative_links_resolve(doc: str) -> None:
    path = REPO / doc
    missing = [
        target
        for target in LINK.findall(path.read_text(encoding="utf-8"))
        if "://" not in target and not (path.parent / target).exists()
    ]
    assert not missing, f"{doc} links to missing files: {missing}"


def test_shipped_map_is_the_documented_export_with_its_notice() -> None:
    raw = lzma.decompress(OSM_FILE.read_bytes())
    assert len(raw) == 942_302
    digest = hashlib.sha256(raw).hexdigest()
    notice = NOTICE_FILE.read_text(encoding="utf-8")
    assert digest in notice
    assert "ODbL" in notice and "© OpenStreetMap contributors" in notice
    assert b'license="http://opendatacommons.org/licenses/odbl/1-0/"' in raw[:400]
    assert raw.count(b'v="traffic_signals"') == 24


def test_built_in_names_are_the_registry_s() -> None:
    assert set(builtin_sources()) == BUILTIN_NAMES


def test_listing_the_built_in_builds_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CROSSLIGHT_CACHE", str(tmp_path))
    source = builtin_sources()["sunnyvale"]
    assert "Sunnyvale" in source.description
    assert source.attribution == "Map data © OpenStreetMap contributors, ODbL 1.0"
    assert not any(tmp_path.iterdir())
