"""The `crosslight` command on real SUMO: a run writes its outputs; bad input exits 2."""

from __future__ import annotations

import ast
import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

pytestmark = pytest.mark.integration


def crosslight(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "crosslight.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=dict(os.environ),
        check=False,
    )


def test_run_static_writes_outputs(tmp_path: Path) -> None:
    proc = crosslight(
        "run", "--scenario", "grid", "--controller", "sumo-static", "--ped-rate", "high",
        "--seed", "1", "--duration", "300", "--out", str(tmp_path),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    (run_dir,) = (tmp_path / "runs").glob("grid_sumo-static_high_s1_d300_t0_*")
    for name in ("run.json", "timeseries.parquet", "tripinfo.xml", "statistics.xml",
                 "collisions.xml", "noise.xml"):  # fmt: skip
        assert (run_dir / name).stat().st_size > 0, name
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["controller"] == "sumo-static" and meta["status"] == "done"
    assert meta["veh_loaded"] > 50 and meta["ped_loaded"] > 50
    series = pd.read_parquet(run_dir / "timeseries.parquet")
    assert set(series["tls_id"].astype(str)) == {f"{c}{r}" for c in "ABC" for r in range(3)}
    assert series["time"].max() == 300
    assert len(series) == 9 * 300
    assert series["veh_queue"].sum() > 0 and series["ped_waiting"].sum() > 0


def test_result_line_of_a_run_without_pedestrians_says_so(tmp_path: Path) -> None:
    """A mean over no pedestrian trips is not a number: the line says why there is none
    instead of printing ``nan s``."""
    proc = crosslight(
        "run", "--scenario", "grid", "--controller", "sumo-static", "--ped-rate", "none",
        "--duration", "300", "--out", str(tmp_path),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    result = proc.stdout.strip().splitlines()[-1]
    assert re.match(r"result: vehicle wait \d+\.\d s, pedestrian wait - \(no pedestrian trips\), "
                    r"vehicle delay \d+\.\d s per trip;", result), result  # fmt: skip
    assert "nan" not in result


# Runs `crosslight run` in this interpreter and prints which of MODULES it loaded.
_IMPORTS_OF_A_RUN = """
import sys
from crosslight.cli import main
try:
    main()
except SystemExit as exit:
    assert not exit.code, exit.code
print(sorted(m for m in MODULES if m in sys.modules))
"""


def _loaded_by_a_run(tmp_path: Path, modules: tuple[str, ...]) -> list[str]:
    """Which of ``modules`` a 30 s run of SUMO's own programs on the grid imports."""
    proc = subprocess.run(
        [sys.executable, "-c", _IMPORTS_OF_A_RUN.replace("MODULES", repr(modules)), "run",
         "--scenario", "grid", "--controller", "sumo-static", "--duration", "30", "--out",
         str(tmp_path)],
        capture_output=True, text=True, env=dict(os.environ), check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "result: vehicle wait" in proc.stdout
    return list(ast.literal_eval(proc.stdout.strip().splitlines()[-1]))


def test_a_run_loads_neither_pandas_nor_compare_nor_the_report(tmp_path: Path) -> None:
    """Start-up time and memory of a run (docs/benchmarks.md): pandas alone is ~0.4 s,
    pyarrow.compute ~0.05 s."""
    heavy = ("pandas", "matplotlib", "crosslight.experiment.compare", "crosslight.report.build",
             "pyarrow.compute")  # fmt: skip
    assert _loaded_by_a_run(tmp_path, heavy) == []


def test_a_sumo_program_run_loads_neither_learners_nor_shields_nor_faults(tmp_path: Path) -> None:
    """What only driven signals, faults and learners use is imported where they start
    (docs/benchmarks.md: ~17 ms of a run's start-up)."""
    unused = ("crosslight.learn", "crosslight.control.shield", "crosslight.control.actions",
              "crosslight.faults.cabinet", "crosslight.experiment.training_pool",
              "multiprocessing")  # fmt: skip
    assert _loaded_by_a_run(tmp_path, unused) == []


def test_same_seed_same_result(tmp_path: Path) -> None:
    args = ("run", "--duration", "200", "--seed", "5", "--ped-rate", "low")
    first = crosslight(*args, "--out", str(tmp_path / "a"))
    second = crosslight(*args, "--out", str(tmp_path / "b"))
    assert first.returncode == 0 and second.returncode == 0
    (one,) = (tmp_path / "a" / "runs").glob("grid_sumo-static_low_s5_d200_t0_*")
    two = tmp_path / "b" / "runs" / one.name  # the same content: the same run id
    pd.testing.assert_frame_equal(
        pd.read_parquet(one / "timeseries.parquet"), pd.read_parquet(two / "timeseries.parquet")
    )


def _assert_one_line_error(proc: subprocess.CompletedProcess[str], *words: str) -> None:
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ")
    assert "Traceback" not in proc.stderr
    for word in words:
        assert word in lines[0]


def test_unknown_scenario(tmp_path: Path) -> None:
    _assert_one_line_error(crosslight("run", "--scenario", "atlantis", "--out", str(tmp_path)),
                           "atlantis", "grid")  # fmt: skip


def test_unknown_controller(tmp_path: Path) -> None:
    _assert_one_line_error(crosslight("run", "--controller", "magic", "--out", str(tmp_path)),
                           "magic", "sumo-static")  # fmt: skip


def test_bad_ped_rate(tmp_path: Path) -> None:
    _assert_one_line_error(crosslight("run", "--ped-rate", "lots"), "lots", "high")


def test_bad_option_value() -> None:
    _assert_one_line_error(crosslight("run", "--duration", "soon"), "--duration")
    _assert_one_line_error(crosslight("run", "--duration", "-5"), "--duration")


def test_missing_net_file(tmp_path: Path) -> None:
    _assert_one_line_error(
        crosslight("scenario", "show", str(tmp_path / "nowhere.net.xml")), "not found"
    )


def test_malformed_net_file(tmp_path: Path) -> None:
    bad = tmp_path / "broken.net.xml"
    bad.write_text("<net><edge id='a'")
    _assert_one_line_error(crosslight("scenario", "show", str(bad)), "not valid XML")


def test_network_without_traffic_lights(tmp_path: Path) -> None:
    from crosslight.sim.sumo_home import run_tool

    net = tmp_path / "plain.net.xml"
    run_tool("netgenerate", ["--grid", "--grid.number", "2", "-o", str(net)], what="test net")
    _assert_one_line_error(crosslight("scenario", "show", str(net)), "no traffic lights")
    _assert_one_line_error(
        crosslight("run", "--scenario", str(net), "--duration", "60", "--out", str(tmp_path)),
        "no traffic lights",
    )


def test_existing_results_survive_a_failed_run(tmp_path: Path) -> None:
    keep = tmp_path / "runs" / "earlier" / "run.json"
    keep.parent.mkdir(parents=True)
    keep.write_text("{}")
    crosslight("run", "--scenario", "atlantis", "--out", str(tmp_path))
    assert keep.read_text() == "{}"


def test_scenario_list_and_show() -> None:
    listing = crosslight("scenario", "list")
    assert listing.returncode == 0 and "grid" in listing.stdout
    show = crosslight("scenario", "show", "grid")
    assert show.returncode == 0, show.stderr
    assert "signalised intersections: 9" in show.stdout
    assert "action sets (--actions 4):" in show.stdout
    assert show.stdout.count(": nema-4, 4 actions (NS-lefts") == 9
    program = crosslight("scenario", "show", "grid", "--actions", "program")
    assert program.returncode == 0 and ": program, 4 actions (phase-0" in program.stdout
    _assert_one_line_error(crosslight("scenario", "show", "grid", "--actions", "5"), "--actions")


@pytest.mark.skipif(
    importlib.util.find_spec("sumo_rl") is None, reason="needs the resco extra (sumo-rl)"
)
def test_scenario_show_says_why_a_set_differs_from_the_request() -> None:
    show = crosslight("scenario", "show", "resco:cologne8")
    assert show.returncode == 0, show.stderr
    assert "247379907: nema-4, 2 actions (NS-through" in show.stdout
    assert "1 lane," in show.stdout and "1 lanes" not in show.stdout  # single-lane approaches
    assert "left turns share a lane with the through" in show.stdout
    assert "nema-4 needs a '+' intersection, this is 'T'" in show.stdout


def test_gui_without_a_display_is_one_clear_error(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", "run", "--gui", "--duration", "30",
         "--out", str(tmp_path)],
        capture_output=True, text=True, env=env, check=False,
    )  # fmt: skip
    _assert_one_line_error(proc, "--gui", "display")
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())
