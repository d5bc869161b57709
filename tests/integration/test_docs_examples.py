"""Every Python example of the docs runs as shown, in order, one folder per page.

A block whose first line is ``# file: NAME`` is saved as ``NAME`` (a module the next blocks
import, as a user's script folder would hold it); every other ``python`` block is executed.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
PAGES = ("docs/api.md", "docs/scenarios.md", "README.md")
FILE_MARK = re.compile(r"#\s*file:\s*(\S+)\n")


def python_blocks(page: str) -> list[str]:
    text = (REPO / page).read_text(encoding="utf-8")
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_api_page_has_examples() -> None:
    blocks = python_blocks("docs/api.md")
    assert len(blocks) >= 5
    assert any(FILE_MARK.match(b) for b in blocks)


@pytest.mark.parametrize("page", [p for p in PAGES if python_blocks(p)])
def test_docs_examples_run(
    page: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))  # as `python script.py` puts its folder first
    namespace: dict[str, object] = {"__name__": "__main__"}
    for number, block in enumerate(python_blocks(page), 1):
        mark = FILE_MARK.match(block)
        if mark:
            (tmp_path / mark.group(1)).write_text(block, encoding="utf-8")
            continue
        code = compile(block, f"{page} block {number}", "exec")
        exec(code, namespace)
    assert capsys.readouterr().out  # the examples print what they show
