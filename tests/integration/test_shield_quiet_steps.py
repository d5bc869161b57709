"""The shield's short way for a step where nothing happens (no crosswalk, nothing asked, a
green below max green or a yellow or all-red whose time is not over) is the whole step's
outcome: whole training days with and without it are the same."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from crosslight.control.shield import Shield
from crosslight.experiment.runner import RunSettings, run
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration


@pytest.mark.skipif(
    importlib.util.find_spec("sumo_rl") is None, reason="needs the resco extra (sumo-rl)"
)
@pytest.mark.sources  # switches the short way off on the class
@pytest.mark.parametrize("controller", ["maql", "max-pressure", "actuated-4"])
def test_short_quiet_steps_change_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, controller: str
) -> None:
    calls = {"short": 0}
    step = Shield.step

    def counted(self: Shield, time: float, proposal: int | None, snapshot: object) -> str:
        before = self._last_time
        state = step(self, time, proposal, snapshot)  # type: ignore[arg-type]
        calls["short"] += self.quiet_steps and proposal is None and before is not None
        return state

    def one(name: str) -> tuple[dict[str, object], bytes, bytes]:
        settings = RunSettings(
            scenario="resco:cologne8", controller=controller, ped_rate=PedRate.NONE, seed=5,
            duration_s=600, train_days=1 if controller == "maql" else 0,
        )  # fmt: skip
        folder = run(settings, tmp_path / name)
        meta = json.loads((folder / "run.json").read_text())
        return (
            {k: meta.get(k) for k in ("shield", "monitor", "controller_stats", "veh_loaded")},
            (folder / "timeseries.parquet").read_bytes(),
            # every vehicle's trip (after SUMO's header, which names the files and the date)
            (folder / "tripinfo.xml").read_bytes().partition(b"<tripinfos")[2],
        )

    monkeypatch.setattr(Shield, "step", counted)
    short = one("short")
    assert calls["short"] > 1000  # most steps are a green running on or a change's timer
    monkeypatch.setattr(Shield, "short_quiet_steps", False)
    whole = one("whole")
    assert short[0] == whole[0]
    assert short[1] == whole[1]
    assert short[2] == whole[2]
