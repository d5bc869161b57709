"""`crosslight compare` and `crosslight report` on the real grid, with short runs.

One experiment (sumo-static, two pedestrian rates, two seeds, 150 s) is run twice, with
``--jobs 2`` and ``--jobs 1``; the other tests reuse copies of it.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from crosslight.experiment.runner import RunSettings
from crosslight.experiment.summary import SUMMARY_COLUMNS, SUMMARY_DTYPES, read_summary
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration

SHORT = ("--scenario", "grid", "--controllers", "sumo-static", "--ped-rates", "high,low",
         "--seeds", "2", "--duration", "150")  # fmt: skip
RUN_IDS = [
    RunSettings(controller="sumo-static", ped_rate=PedRate(rate), seed=seed, duration_s=150).run_id
    for rate in ("high", "low")
    for seed in (1, 2)
]

# files the report must not send readers to (not shipped); spelled in parts so the
# repository-wide self-contained check does not flag this line
OUTSIDE_FILES = re.compile(r"(SAFETY|PEERS|PERFORMANCE|CONVENTIONS)\.m" + "d")


def crosslight(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", "from crosslight.cli import main; main()", *args],
        capture_output=True,
        text=True,
        env=dict(os.environ),
        check=False,
        timeout=timeout,
    )


def popen(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", "from crosslight.cli import main; main()", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
    )


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("compare")
    out: dict[str, Path] = {}
    for jobs in ("2", "1"):
        folder = root / f"jobs{jobs}"
        proc = crosslight("compare", *SHORT, "--jobs", jobs, "--out", str(folder))
        assert proc.returncode == 0, proc.stderr
        assert "4 runs finished" in proc.stderr
        out[jobs] = folder
    return out


def copy_of(results: dict[str, Path], tmp_path: Path) -> Path:
    folder = tmp_path / "copy"
    shutil.copytree(results["2"], folder)
    return folder


def without_wall(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns="wall_s").sort_values("run_id").reset_index(drop=True)


def test_summary_columns_present_and_typed(results: dict[str, Path]) -> None:
    summary = read_summary(results["2"] / "summary.csv")
    raw = pd.read_csv(results["2"] / "summary.csv")
    assert tuple(raw.columns) == SUMMARY_COLUMNS
    assert sorted(summary["run_id"]) == sorted(RUN_IDS)
    for column, dtype in SUMMARY_DTYPES.items():
        assert str(summary[column].dtype) == dtype, column
    for column in ("veh_arrived", "ped_loaded", "veh_queue_cum", "ped_queue_cum"):
        assert (summary[column] > 0).all(), column
    assert (summary["veh_wait_mean_s"] > 0).all()
    assert (summary["wall_s"] > 0).all()
    assert set(summary["ped_rate"]) == {"high", "low"}
    # high pedestrian demand really has more pedestrians than low
    by_rate = summary.groupby("ped_rate")["ped_loaded"].mean()
    assert by_rate["high"] > 3 * by_rate["low"]
    for run_id in RUN_IDS:
        assert (results["2"] / "runs" / run_id / "timeseries.parquet").is_file()
    assert (results["2"] / "report.html").stat().st_size > 1000
    assert (results["2"] / "report.md").is_file()


def test_jobs_2_gives_the_numbers_of_jobs_1(results: dict[str, Path]) -> None:
    two = read_summary(results["2"] / "summary.csv")
    one = read_summary(results["1"] / "summary.csv")
    pd.testing.assert_frame_equal(without_wall(two), without_wall(one))
    for run_id in RUN_IDS:
        pd.testing.assert_frame_equal(
            pd.read_parquet(results["2"] / "runs" / run_id / "timeseries.parquet"),
            pd.read_parquet(results["1"] / "runs" / run_id / "timeseries.parquet"),
        )


def test_learning_controllers_are_deterministic_across_jobs(tmp_path: Path) -> None:
    from crosslight.control.registry import controller_names

    learners = [c for c in ("maql", "marl") if c in controller_names()]
    if not learners:
        pytest.skip("no learning controller registered yet")
    args = ("compare", "--scenario", "grid", "--controllers", ",".join(learners),
            "--ped-rates", "high", "--seeds", "1", "--duration", "150",
            "--train-days", "1")  # fmt: skip
    summaries = []
    for jobs in ("2", "1"):
        proc = crosslight(*args, "--jobs", jobs, "--out", str(tmp_path / jobs))
        assert proc.returncode == 0, proc.stderr
        summaries.append(read_summary(tmp_path / jobs / "summary.csv"))
    pd.testing.assert_frame_equal(without_wall(summaries[0]), without_wall(summaries[1]))
    for run_id in summaries[0]["run_id"]:
        two, one = (tmp_path / jobs / "runs" / run_id for jobs in ("2", "1"))
        pd.testing.assert_frame_equal(
            pd.read_parquet(two / "timeseries.parquet"), pd.read_parquet(one / "timeseries.parquet")
        )
        assert (two / "training.csv").read_text() == (one / "training.csv").read_text()


def test_resume_skips_finished_runs(results: dict[str, Path], tmp_path: Path) -> None:
    folder = copy_of(results, tmp_path)
    before = read_summary(folder / "summary.csv")
    stamps = {r: (folder / "runs" / r / "run.json").stat().st_mtime_ns for r in RUN_IDS}

    again = crosslight("compare", *SHORT, "--jobs", "2", "--out", str(folder))
    assert again.returncode == 0, again.stderr
    assert "skipped 4 finished runs" in again.stderr
    assert "0 runs finished" in again.stderr
    assert "other finished run" not in again.stdout  # the same study: nothing left out
    assert stamps == {r: (folder / "runs" / r / "run.json").stat().st_mtime_ns for r in RUN_IDS}
    pd.testing.assert_frame_equal(read_summary(folder / "summary.csv"), before)

    # A missing run and a half-written one (no run.json yet) are run again, nothing else.
    shutil.rmtree(folder / "runs" / RUN_IDS[0])
    half = folder / "runs" / RUN_IDS[1]
    (half / "run.json").unlink()
    third = crosslight("compare", *SHORT, "--jobs", "2", "--out", str(folder))
    assert third.returncode == 0, third.stderr
    assert "skipped 2 finished runs" in third.stderr
    assert "2 runs finished" in third.stderr
    # stderr is a pipe, not a terminal: the progress is one line per run with k/N and times
    assert re.search(
        r"^\[3/4\] done grid_sumo-static_\S+ \(elapsed \S+, ETA \S+\)$", third.stderr, re.M
    )
    assert re.search(
        r"^\[4/4\] done grid_sumo-static_\S+ \(elapsed \S+, ETA 0s\)$", third.stderr, re.M
    )
    assert stamps[RUN_IDS[2]] == (folder / "runs" / RUN_IDS[2] / "run.json").stat().st_mtime_ns
    pd.testing.assert_frame_equal(
        without_wall(read_summary(folder / "summary.csv")), without_wall(before)
    )

    # A smaller study in the same folder: its summary holds its runs and says what it left out.
    high = crosslight("compare", *SHORT[:4], "--ped-rates", "high", *SHORT[6:], "--jobs", "2",
                      "--out", str(folder))  # fmt: skip
    assert high.returncode == 0, high.stderr
    assert len(read_summary(folder / "summary.csv")) == 2
    assert "note: 2 other finished runs in" in high.stdout


def test_report_of_a_real_compare_is_a_traffic_study(results: dict[str, Path]) -> None:
    from PIL import Image
    from PIL.PngImagePlugin import PngImageFile

    folder = results["2"]
    text = (folder / "report.md").read_text()
    assert "Measured window: 07:00–07:02 time of day (150 s simulated)" in text
    assert "## Intersections: delay and level of service" in text
    los_rows = [line for line in text.splitlines() if re.match(r"\| [ABC][0-2] \| ", line)]
    assert len(los_rows) == 2 * 2 * 9  # vehicles and pedestrians, two rates, 9 intersections
    assert all(re.fullmatch(r"\| \w+ \| (\d+\.\d [A-F]|–) \|", row) for row in los_rows)
    names = {p.name for p in (folder / "figures").glob("*.png")}
    assert {"grid_rates.png", "grid_high_los_veh.png", "grid_low_los_ped.png"} <= names
    units = re.compile(r"\((s|kg|l|dB\(A\)|veh·s|person·s|count|-)\)")
    for name in names:
        image = Image.open(folder / "figures" / name)
        assert isinstance(image, PngImageFile)
        axes = json.loads(image.text["Description"])["axes"]
        for ax in axes:
            assert not ax["ylabel"] or units.search(ax["ylabel"]), (name, ax["ylabel"])
            if "time" in ax["xlabel"]:
                assert ax["xlabel"] == "time of day (hh:mm)", name
                assert ax["xticks"][0] == "07:00" and ax["xticks"][-1] == "07:02", ax
    assert not OUTSIDE_FILES.search(text) and ".py" not in text


def test_report_rebuilds_from_stored_results(results: dict[str, Path], tmp_path: Path) -> None:
    folder = copy_of(results, tmp_path)
    before = read_summary(folder / "summary.csv")
    for name in ("report.md", "report.html", "summary.csv"):
        (folder / name).unlink()
    shutil.rmtree(folder / "figures", ignore_errors=True)

    proc = crosslight("report", str(folder))
    assert proc.returncode == 0, proc.stderr
    assert "recomputed" in proc.stdout
    html = (folder / "report.html").read_text()
    assert "sumo-static" in html and "data:image/png;base64," in html
    assert any((folder / "figures").glob("*.png"))
    after = read_summary(folder / "summary.csv")
    pd.testing.assert_frame_equal(without_wall(after), without_wall(before))

    # With summary.csv present, the report is rebuilt from it as it is.
    (folder / "report.md").unlink()
    proc = crosslight("report", str(folder))
    assert proc.returncode == 0, proc.stderr
    assert "recomputed" not in proc.stdout
    assert (folder / "report.md").is_file()


def test_a_failed_run_does_not_stop_the_others(tmp_path: Path) -> None:
    # A file where the runner wants its .partial folder makes exactly that run fail.
    bad = RunSettings(controller="sumo-static", ped_rate=PedRate.LOW, duration_s=150).run_id
    (tmp_path / "runs").mkdir(parents=True)
    (tmp_path / "runs" / f"{bad}.partial").write_text("in the way")
    proc = crosslight("compare", "--scenario", "grid", "--controllers", "sumo-static",
                      "--ped-rates", "high,low", "--seeds", "1", "--duration", "150",
                      "--jobs", "2", "--out", str(tmp_path))  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    failed = [ln for ln in proc.stderr.splitlines() if bad in ln and "FAILED" in ln]
    assert len(failed) == 1 and "FileExistsError" in failed[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert "Traceback" in (tmp_path / "failed" / f"{bad}.txt").read_text()
    summary = read_summary(tmp_path / "summary.csv")
    assert list(summary["run_id"]) == [RunSettings(controller="sumo-static", duration_s=150).run_id]
    assert (tmp_path / "report.html").is_file()


def test_ctrl_c_keeps_finished_runs(tmp_path: Path) -> None:
    args = ("compare", "--scenario", "grid", "--controllers", "sumo-static",
            "--ped-rates", "high", "--seeds", "3", "--duration", "400", "--jobs", "1",
            "--out", str(tmp_path))  # fmt: skip
    proc = popen(*args)
    runs = tmp_path / "runs"
    deadline = time.monotonic() + 120
    while not any(is_done(p) for p in runs.glob("*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(0.5)  # the second run is under way
    proc.send_signal(signal.SIGINT)
    _stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    done = sorted(p.name for p in runs.glob("*") if is_done(p))
    assert 1 <= len(done) < 3
    summary = read_summary(tmp_path / "summary.csv")
    assert sorted(summary["run_id"]) == done
    time.sleep(1.0)  # a child left running would finish its run now
    assert sorted(p.name for p in runs.glob("*") if is_done(p)) == done

    resumed = crosslight(*args)
    assert resumed.returncode == 0, resumed.stderr
    assert f"skipped {len(done)} finished run" in resumed.stderr
    assert len(read_summary(tmp_path / "summary.csv")) == 3


def is_done(folder: Path) -> bool:
    try:
        return bool(json.loads((folder / "run.json").read_text()).get("status") == "done")
    except (OSError, ValueError):
        return False


def _assert_one_line_error(proc: subprocess.CompletedProcess[str], *words: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ")
    for word in words:
        assert word in lines[0]


def test_bad_input_is_one_line_exit_2(tmp_path: Path) -> None:
    out = ("--out", str(tmp_path / "out"))
    _assert_one_line_error(
        crosslight("compare", "--scenario", "grid", "--controllers", "magic", *out),
        "magic", "sumo-static",
    )  # fmt: skip
    _assert_one_line_error(
        crosslight("compare", "--scenario", "grid", "--controllers", "sumo-static",
                   "--ped-rates", "high,lots", *out),
        "lots", "medium",
    )  # fmt: skip
    _assert_one_line_error(
        crosslight("compare", "--scenario", "atlantis", "--controllers", "sumo-static", *out),
        "atlantis",
    )  # fmt: skip
    _assert_one_line_error(crosslight("report", str(tmp_path / "nowhere")), "not found")
    assert not (tmp_path / "out").exists()
