"""Every `crosslight` example in the README parses, and the cheap ones run as shown.

Each example is run with ``--help`` appended (the command and all its options must exist:
click rejects an unknown option before it shows help); the cheap ones (help, version,
scenario list/show, a short run) are run for real.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

README = Path(__file__).resolve().parents[2] / "README.md"


def readme_commands() -> list[list[str]]:
    """The `crosslight ...` lines of the README's bash blocks, continuations joined."""
    text = README.read_text(encoding="utf-8")
    commands: list[list[str]] = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        joined = re.sub(r"\\\n\s*", " ", block)
        for raw in joined.splitlines():
            words = shlex.split(raw.split("#", 1)[0].strip())
            if words and Path(words[0]).name == "crosslight":
                commands.append(words[1:])
    return commands


def crosslight(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", "from crosslight.cli import main; main()", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=dict(os.environ),
        check=False,
        timeout=300,
    )


def test_readme_has_the_examples_we_expect() -> None:
    commands = [" ".join(c[:2]) for c in readme_commands()]
    for expected in ("--help", "--version", "scenario list", "scenario show", "run --scenario",
                     "compare --scenario", "report results"):  # fmt: skip
        assert any(c.startswith(expected) for c in commands), expected


@pytest.mark.parametrize(
    "args",
    [c for c in readme_commands() if not c[0].startswith("--")],  # --help, --version: below
    ids=lambda a: " ".join(a)[:60],
)
def test_every_readme_example_parses(args: list[str]) -> None:
    proc = crosslight(*args, "--help")
    assert proc.returncode == 0, proc.stderr
    assert "Usage" in proc.stdout


def test_help_texts_keep_their_brackets() -> None:
    # rich reads [name] as markup: the TOML table of --faults must show as written
    proc = crosslight("run", "--help")
    assert proc.returncode == 0 and "[[fault]]" in proc.stdout, proc.stdout


def test_cheap_readme_examples_run(tmp_path: Path) -> None:
    assert crosslight("--help").returncode == 0
    version = crosslight("--version")
    assert version.returncode == 0 and re.fullmatch(
        r"crosslight \S+ \(SUMO \S+\)\n", version.stdout
    ), version
    listing = crosslight("scenario", "list")
    assert listing.returncode == 0 and "grid" in listing.stdout
    show = crosslight("scenario", "show", "grid")
    assert show.returncode == 0 and "signalised intersections: 9" in show.stdout
    first_run = next(c for c in readme_commands() if c[0] == "run")
    proc = crosslight(*first_run, "--duration", "60", cwd=tmp_path)  # the last option wins
    assert proc.returncode == 0, proc.stderr
    result = proc.stdout.strip().splitlines()[-1]
    assert re.match(r"result: vehicle wait \d+\.\d s, pedestrian wait \d+\.\d s", result)
    assert "teleports 0" in result and "shield violations 0" in result
    assert len(list((tmp_path / "results" / "runs").glob("grid_sumo-static_high_s1_d60_t0_*"))) == 1


def test_readme_claims_match_the_code() -> None:
    from crosslight.experiment.plan import DEFAULT_CONTROLLERS

    text = README.read_text(encoding="utf-8")
    assert f"{len(DEFAULT_CONTROLLERS)} controllers" in text
    assert not re.search(r"make demo.*all controllers", text)
    for line in text.splitlines():
        if "compare" in line and "--preset" in line:
            assert "--scenario" in line, line
    assert "../" not in text.replace("](../", "")  # no files outside the repository
