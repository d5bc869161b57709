"""A controller from outside crosslight, declared by an installed package's entry point,
runs through `crosslight compare --jobs 2` (spawned workers) and the shield into the report."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

pytestmark = pytest.mark.integration

PLUGIN = '''
"""A third party's controller: the longest queue's action, every 10 s."""

from crosslight import ControllerOptions, Stage


class Busiest:
    name = "busiest"
    drives_signals = True

    def __init__(self, options: ControllerOptions) -> None:
        self.options = options

    def reset(self, network, action_sets, seed):
        self.network, self.action_sets, self.next_at = network, action_sets, {}

    def decide(self, time, observations):
        out = {}
        for tls, o in observations.items():
            if o.signal.stage is not Stage.GREEN or not o.signal.may_switch:
                continue
            if time < self.next_at.get(tls, 0.0):
                continue
            self.next_at[tls] = time + 10
            queue = o.snapshot.veh_queue_by_link
            aset = self.action_sets[tls]

            def served(a):
                return sum(q for q, c in zip(queue, aset.actions[a].green) if c in "Gg")

            out[tls] = max(o.signal.legal_next, key=served)
        return out

    def end_day(self):
        pass
'''


def _install_fake_package(site: Path) -> None:
    """A package and its dist-info on PYTHONPATH: importlib.metadata finds its entry point
    exactly as it would after `pip install`."""
    (site / "busiest_pkg").mkdir(parents=True)
    (site / "busiest_pkg" / "__init__.py").write_text(PLUGIN, encoding="utf-8")
    info = site / "busiest_pkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: busiest-pkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        textwrap.dedent("""\
            [crosslight.controllers]
            busiest = busiest_pkg:Busiest
        """)
    )


def test_entry_point_controller_runs_in_compare_workers_and_the_report(tmp_path: Path) -> None:
    site = tmp_path / "site"
    _install_fake_package(site)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(site),
               os.environ.get("PYTHONPATH")])))  # fmt: skip
    out = tmp_path / "results"
    proc = subprocess.run(
        [sys.executable, "-c", "from crosslight.cli import main; main()", "compare",
         "--scenario", "grid", "--controllers", "busiest,fixed-4", "--ped-rates", "low",
         "--seeds", "1", "--duration", "120", "--jobs", "2", "--out", str(out)],
        capture_output=True, text=True, env=env, check=False, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = pd.read_csv(out / "summary.csv")
    assert set(summary["controller"]) == {"busiest", "fixed-4"}
    assert (summary["shield_violations"] == 0).all()
    mine = summary[summary["controller"] == "busiest"].iloc[0]
    assert mine["shield_overrides"] >= 0 and mine["veh_arrived"] > 0
    assert "busiest" in (out / "report.md").read_text(encoding="utf-8")
    listed = subprocess.run(
        [sys.executable, "-c",
         "from crosslight.control.registry import controller_names; print(controller_names())"],
        capture_output=True, text=True, env=env, check=True,
    )  # fmt: skip
    assert "busiest" in listed.stdout
