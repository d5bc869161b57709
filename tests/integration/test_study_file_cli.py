"""`crosslight compare --config study.toml` runs the study the file describes; options on
the command line override it; a bad file is one error line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

pytestmark = pytest.mark.integration


def crosslight(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", "from crosslight.cli import main; main()", *args],
        capture_output=True, text=True, cwd=cwd, check=False, timeout=600,
    )  # fmt: skip


def test_compare_from_an_experiment_file(tmp_path: Path) -> None:
    study = tmp_path / "study.toml"
    study.write_text(
        'scenario = "grid"\ncontrollers = ["fixed-4"]\nped_rates = ["low", "none"]\n'
        'seeds = 1\nduration = 60\njobs = 1\nout = "from-file"\n',
        encoding="utf-8",
    )
    proc = crosslight("compare", "--config", str(study), "--ped-rates", "low", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = pd.read_csv(tmp_path / "from-file" / "summary.csv")
    assert list(summary["ped_rate"]) == ["low"]  # the command line's --ped-rates won
    assert list(summary["controller"]) == ["fixed-4"]


def test_bad_experiment_files_are_one_error_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('scenario = "grid"\nseed = 3\n', encoding="utf-8")
    for args in (["--config", str(bad)], ["--config", str(tmp_path / "missing.toml")], []):
        proc = crosslight("compare", *args, cwd=tmp_path)
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
