"""A report of a learner run without training days says it learned online, not that no
controller learns."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import crosslight

pytestmark = pytest.mark.integration


def test_an_untrained_learner_is_named_as_learning_online(tmp_path: Path) -> None:
    crosslight.run("grid", "maql", ped_rate="low", duration_s=60, out=tmp_path)
    crosslight.run("grid", "fixed-4", ped_rate="low", duration_s=60, out=tmp_path)
    proc = subprocess.run([sys.executable, "-m", "crosslight.cli", "report", str(tmp_path)],
                          capture_output=True, text=True, timeout=300, check=False)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "report.md").read_text()
    assert "maql started untrained and learned during the measured day" in text
    assert "no learning controllers" not in text
    assert "| person holds capped |" in text  # a column of the shield audit
