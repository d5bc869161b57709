"""Every registered controller runs on the three kinds of scenario: grid, OSM-built, RESCO.

The OSM case is the built-in ``sunnyvale`` (the real 2013 export shipped with crosslight); its
signals include T-shaped and irregular intersections, where the learners and baselines act on the
intersection's own program phases.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from crosslight.control.registry import controller_names
from crosslight.experiment.runner import RunSettings, run
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration

HAS_SUMO_RL = importlib.util.find_spec("sumo_rl") is not None


def _run_all(scenario: str, out: Path, ped_rate: PedRate, duration_s: int) -> None:
    for controller in controller_names():
        settings = RunSettings(scenario=scenario, controller=controller, ped_rate=ped_rate,
                               seed=1, duration_s=duration_s)  # fmt: skip
        run_dir = run(settings, out)
        meta = json.loads((run_dir / "run.json").read_text())
        assert meta["shield"]["violations"] == 0, (controller, meta["shield"])
        # the independent signal monitor found nothing in what SUMO showed, and knows every link
        assert meta["monitor"]["latches"] == [], (controller, meta["monitor"])
        assert meta["monitor"]["unknown_links"] == {}, (controller, meta["monitor"])
        assert meta["veh_loaded"] > 0


def test_every_controller_on_sunnyvale(tmp_path: Path) -> None:
    _run_all("sunnyvale", tmp_path, PedRate.HIGH, 120)


@pytest.mark.skipif(not HAS_SUMO_RL, reason="needs the resco extra (pip install -e '.[resco]')")
def test_every_controller_on_resco_cologne8(tmp_path: Path) -> None:
    _run_all("resco:cologne8", tmp_path, PedRate.NONE, 120)
