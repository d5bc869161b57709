"""A results folder whose path holds a ':' (named like a scenario: ``results/resco:cologne8``).

SUMO reads an output path with a ':' as host:port and pyarrow a relative one as a URI; both
are given paths they read as files (a colon-free alias, open files)."""

from __future__ import annotations

from pathlib import Path

import pytest

import crosslight
from crosslight.experiment import store
from crosslight.sim.simulation import SimConfig

pytestmark = pytest.mark.integration


def test_sumo_is_told_the_outputs_through_the_alias() -> None:
    out = Path("/r/grid:a")
    config = SimConfig(Path("n.net.xml"), additional_files=(out / "d.add.xml", Path("x.add.xml")),
                       out_dir=out)  # fmt: skip
    cmd = config.command(out_as=Path("/tmp/alias"))
    assert cmd[cmd.index("--additional-files") + 1] == "/tmp/alias/d.add.xml,x.add.xml"
    assert cmd[cmd.index("--tripinfo-output") + 1] == "/tmp/alias/tripinfo.xml"
    assert config.command()[cmd.index("--tripinfo-output") + 1] == "/r/grid:a/tripinfo.xml"


@pytest.mark.parametrize("relative", [False, True])
def test_a_run_into_a_folder_with_a_colon(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, relative: bool
) -> None:
    monkeypatch.chdir(tmp_path)
    out = Path("results:v2") if relative else tmp_path / "resco:grid"
    result = crosslight.run("grid", "fixed-4", duration_s=60, out=out)
    assert result.summary["veh_loaded"] > 0
    assert not result.timeseries.empty
    assert (result.folder / store.TRIPINFO_XML).stat().st_size > 0
    assert (result.folder / "detectors.xml").stat().st_size > 0  # an additional's output
    assert [p.name for p in store.finished_runs(out)] == [result.folder.name]
