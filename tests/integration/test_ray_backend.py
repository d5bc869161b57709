"""`crosslight compare --backend ray` on a local Ray (the `ray` extra), with tiny studies.

A local Ray costs several seconds to start, so each test starts it once or twice at most.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import crosslight
from crosslight.control import registry
from crosslight.control.base import Controller
from crosslight.control.options import ControllerOptions
from crosslight.control.registry import make_controller, register
from crosslight.experiment.summary import read_summary

pytestmark = pytest.mark.integration

CLI = (sys.executable, "-c", "from crosslight.cli import main; main()")


def crosslight_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, check=False, timeout=300)


def popen_in_own_group(*args: str) -> subprocess.Popen[str]:
    """The CLI as a terminal runs it: the leader of its own process group (a terminal's
    Ctrl-C goes to the whole group, a local Ray's processes included)."""
    return subprocess.Popen(
        [*CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip


def processes_in_group(group: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if os.getpgid(int(entry.name)) == group:
                    found.append(int(entry.name))
            except OSError:  # gone meanwhile
                continue
    return found


def is_done(folder: Path) -> bool:
    try:
        return bool(json.loads((folder / "run.json").read_text()).get("status") == "done")
    except (OSError, ValueError):
        return False


def without_wall(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns="wall_s").sort_values("run_id").reset_index(drop=True)


def make_fixed_copy(options: ControllerOptions) -> Controller:
    """A registered controller's factory: module-level, so a Ray worker imports it by name
    (through the driver's sys.path, which holds this test folder)."""
    return make_controller("fixed-4", options)


@pytest.fixture
def fixed_copy(monkeypatch: pytest.MonkeyPatch) -> str:
    # this test's registration must not outlive it
    monkeypatch.setattr(registry, "_ENTRIES", dict(registry._ENTRIES))
    monkeypatch.setattr(registry, "_REGISTERED", {})
    register("fixed-copy", make_fixed_copy)
    return "fixed-copy"


def test_ray_reproduces_the_summary_of_local_processes_and_resumes(
    fixed_copy: str, tmp_path: Path
) -> None:
    # maql trains once, then its frozen policy is evaluated: the evaluation task may only
    # be submitted once the training task's policy is on disk. fixed-copy is registered in
    # this process only: it must reach the Ray workers as it reaches spawned children.
    def study(out: Path, backend: str) -> crosslight.Comparison:
        return crosslight.compare(
            "grid", ["maql", fixed_copy], ped_rates=["low"], seeds=1, duration_s=120,
            train_days=1, train_runs=1, jobs=2, out=out, preset="demo", report=False,
            backend=backend,
        )  # fmt: skip

    local = study(tmp_path / "local", "processes")
    assert not local.failed and len(local.outcome.ran) == 3
    on_ray = study(tmp_path / "ray", "ray")
    assert not on_ray.failed, on_ray.outcome.failed
    assert len(on_ray.outcome.ran) == 3
    assert sorted(read_summary(tmp_path / "ray" / "summary.csv")["controller"]) == sorted(
        ["maql", fixed_copy]
    )
    pd.testing.assert_frame_equal(
        without_wall(read_summary(tmp_path / "ray" / "summary.csv")),
        without_wall(read_summary(tmp_path / "local" / "summary.csv")),
    )
    assert len(list((tmp_path / "ray" / "training").iterdir())) == 1

    again = study(tmp_path / "ray", "ray")  # resume: all three read back, none run again
    assert len(again.outcome.resumed) == 3 and not again.outcome.ran


def test_parallel_training_days_run_as_ray_tasks_with_the_same_tables(tmp_path: Path) -> None:
    # --train-workers 2: each round's two days are Ray tasks of their own; the merged
    # tables, and so the frozen evaluation, are those of local worker processes
    def study(out: Path, backend: str) -> crosslight.Comparison:
        return crosslight.compare(
            "grid", ["maql"], ped_rates=["low"], seeds=1, duration_s=120, train_days=2,
            train_runs=1, jobs=2, out=out, preset="demo", report=False, backend=backend,
            options={"train_workers": 2},
        )  # fmt: skip

    local = study(tmp_path / "local", "processes")
    on_ray = study(tmp_path / "ray", "ray")
    assert not local.failed and not on_ray.failed, on_ray.outcome.failed
    pd.testing.assert_frame_equal(
        without_wall(read_summary(tmp_path / "ray" / "summary.csv")),
        without_wall(read_summary(tmp_path / "local" / "summary.csv")),
    )

    def training(out: Path) -> tuple[dict[str, object], bytes]:
        (folder,) = (out / "training").iterdir()
        return json.loads((folder / "train.json").read_text()), (folder / "policy.npz").read_bytes()

    (ray_meta, ray_policy), (local_meta, local_policy) = (
        training(tmp_path / "ray"),
        training(tmp_path / "local"),
    )
    assert ray_meta["days_ran_in"] == "ray tasks" and local_meta["days_ran_in"] == "processes"
    assert ray_meta["train_workers"] == 2
    assert ray_policy == local_policy


def make_crash(options: ControllerOptions) -> Controller:
    """A controller whose worker dies as a segfaulting SUMO would take it down (only in a Ray
    task: in the test's own process it raises)."""
    del options
    import ray

    if ray.get_runtime_context().get_task_id() is None:
        raise RuntimeError("make_crash called outside a Ray task")
    with Path(os.environ["CROSSLIGHT_TEST_CRASHES"]).open("a") as log:
        log.write(f"{os.getpid()}\n")
    os._exit(3)


def test_a_dying_worker_fails_only_its_run_and_is_not_retried(
    fixed_copy: str, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    register("crash", make_crash)
    crashes = tmp_path / "crashes.txt"
    monkeypatch.setenv("CROSSLIGHT_TEST_CRASHES", str(crashes))  # a local Ray inherits it
    result = crosslight.compare(
        "grid", ["crash", fixed_copy], ped_rates=["low"], seeds=1, duration_s=120, jobs=2,
        out=tmp_path / "study", preset="demo", report=False, backend="ray",
    )  # fmt: skip
    assert [s.controller for s in result.outcome.ran] == [fixed_copy]
    (failure,) = result.outcome.failed
    assert failure.error.startswith("Ray task failed: ") and "\n" not in failure.error
    assert result.outcome.exit_code == 1
    assert len(crashes.read_text().splitlines()) == 1  # not retried
    assert list(pd.read_csv(tmp_path / "study" / "summary.csv")["controller"]) == [fixed_copy]


def test_ctrl_c_cancels_the_ray_tasks_and_a_rerun_resumes(tmp_path: Path) -> None:
    args = ("compare", "--scenario", "grid", "--controllers", "sumo-static",
            "--ped-rates", "high", "--seeds", "3", "--duration", "250", "--jobs", "1",
            "--out", str(tmp_path), "--backend", "ray")  # fmt: skip
    proc = popen_in_own_group(*args)
    runs = tmp_path / "runs"
    deadline = time.monotonic() + 120
    while not any(is_done(p) for p in runs.glob("*")) and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(0.5)  # the second task is under way (its fresh worker alone takes longer)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C on a terminal
    _stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "cancelled (interrupted)" in stderr
    assert "Ray tasks on a local Ray, 1 at once" in stderr
    done = sorted(p.name for p in runs.glob("*") if is_done(p))
    assert 1 <= len(done) < 3
    assert sorted(read_summary(tmp_path / "summary.csv")["run_id"]) == done
    time.sleep(1.0)  # a task left running would finish its run now
    assert sorted(p.name for p in runs.glob("*") if is_done(p)) == done
    assert processes_in_group(proc.pid) == []  # no Ray process (worker, raylet) left

    # the stop left a folder local processes resume (the store is the same)
    resumed = crosslight_cli(*args[:-2])
    assert resumed.returncode == 0, resumed.stderr
    assert f"skipped {len(done)} finished run" in resumed.stderr
    assert len(read_summary(tmp_path / "summary.csv")) == 3


def _one_error_line(proc: subprocess.CompletedProcess[str], *words: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    for word in words:
        assert word in lines[0], lines[0]


def test_backend_mistakes_are_one_error_line(tmp_path: Path) -> None:
    out = ("--out", str(tmp_path / "out"))
    study = ("compare", "--scenario", "grid", "--controllers", "sumo-static", *out)
    _one_error_line(crosslight_cli(*study, "--backend", "dask"), "dask", "processes", "ray")
    _one_error_line(crosslight_cli(*study, "--address", "auto"), "--address", "--backend ray")
    ray = (*study, "--backend", "ray", "--address")
    _one_error_line(crosslight_cli(*ray, "127.0.0.1:1"), "cannot reach", "127.0.0.1:1", "ray start")
    _one_error_line(crosslight_cli(*ray, "headnode"), "not a Ray address", "HOST:6379")
    # without Ray installed (a None in sys.modules makes `import ray` fail)
    no_ray = subprocess.run(
        [sys.executable, "-c", "import sys; sys.modules['ray'] = None; "
         "from crosslight.cli import main; main()", *study, "--backend", "ray"],
        capture_output=True, text=True, check=False, timeout=120,
    )  # fmt: skip
    _one_error_line(no_ray, "Ray", "not installed", "pip install 'crosslight[ray]'")
    assert not (tmp_path / "out").exists()
