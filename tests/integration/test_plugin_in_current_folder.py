"""A controller module in the folder the ``crosslight`` command runs in is found, by the
command and by every ``compare`` worker, as ``python -m`` would find it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from crosslight.experiment.summary import read_summary

pytestmark = pytest.mark.integration

AGENT = """
class Idle:
    name = "idle"
    drives_signals = False  # SUMO's own programs run

    def reset(self, network, action_sets, seed):
        pass

    def decide(self, time, observations):
        return {}

    def end_day(self):
        pass
"""


def test_a_module_beside_the_command_is_a_controller(tmp_path: Path) -> None:
    (tmp_path / "my_local_agents.py").write_text(AGENT)
    command = Path(sys.executable).with_name("crosslight")  # its path does not hold the folder
    proc = subprocess.run(
        [str(command), "compare", "--scenario", "grid", "--controllers",
         "my_local_agents:Idle,fixed-4", "--ped-rates", "low", "--seeds", "1",
         "--duration", "60", "--jobs", "2", "--out", "study"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = read_summary(tmp_path / "study" / "summary.csv")
    assert sorted(summary["controller"]) == ["fixed-4", "my_local_agents:Idle"]
    missing = subprocess.run(
        [str(command), "run", "--controller", "not_here_agents:Idle", "--duration", "10"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert missing.returncode == 2 and "put its folder on PYTHONPATH" in missing.stderr
