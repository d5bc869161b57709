"""Clean stops of `crosslight compare`: SIGTERM and SIGHUP like Ctrl-C, no orphan after
``kill -9`` of the parent, and a damaged finished run redone. Processes are checked by PID."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from crosslight.experiment import store
from crosslight.experiment.summary import read_summary

# signals land at a moment the test picks: with another test process beside it on the same
# cores that moment can slip (make test runs these alone, after the rest)
pytestmark = [pytest.mark.integration, pytest.mark.alone]

COMPARE = ("compare", "--scenario", "grid", "--controllers", "sumo-static", "--ped-rates",
           "high", "--seeds", "3", "--duration", "400")  # fmt: skip


def _popen(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", "from crosslight.cli import main; main()", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _children(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from /proc)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found: set[int] = set()
    frontier = {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for(condition: object, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():  # type: ignore[operator]
            return True
        time.sleep(0.1)
    return False


def _finished(out: Path) -> list[str]:
    return [p.name for p in store.finished_runs(out)]


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_sigterm_and_sighup_stop_like_ctrl_c(tmp_path: Path, signum: int, code: int) -> None:
    proc = _popen(*COMPARE, "--jobs", "1", "--out", str(tmp_path))
    try:
        assert _wait_for(lambda: _finished(tmp_path), 180), "no run finished"
        time.sleep(0.5)  # the next run is under way
        children = _children(proc.pid)
        assert children, "a run process should be running"
        proc.send_signal(signum)
        _out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == code, err
    assert "Traceback" not in err
    done = _finished(tmp_path)
    assert 1 <= len(done) < 3
    assert sorted(read_summary(tmp_path / "summary.csv")["run_id"]) == sorted(done)
    assert _wait_for(lambda: not any(_alive(pid) for pid in children), 10), children
    time.sleep(1.0)  # nothing left that could still write a run
    assert _finished(tmp_path) == done
    assert not list(store.runs_dir(tmp_path).glob("*.partial"))


def test_kill_9_of_the_parent_leaves_no_orphan(tmp_path: Path) -> None:
    proc = _popen(*COMPARE, "--jobs", "2", "--out", str(tmp_path))
    try:
        assert _wait_for(lambda: len(_children(proc.pid)) >= 2, 120), "no run started"
        time.sleep(1.0)
        children = _children(proc.pid)
        proc.kill()
        proc.wait(timeout=30)
    finally:
        proc.kill()
        proc.communicate()
    assert _wait_for(lambda: not any(_alive(pid) for pid in children), 15), [
        pid for pid in children if _alive(pid)
    ]
    # the lock died with its holder: the next compare resumes and finishes the work
    again = subprocess.run(
        [sys.executable, "-c", "from crosslight.cli import main; main()", *COMPARE,
         "--jobs", "2", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert len(read_summary(tmp_path / "summary.csv")) == 3


def test_a_damaged_finished_run_is_redone(tmp_path: Path) -> None:
    args = [sys.executable, "-c", "from crosslight.cli import main; main()", "run",
            "--controller", "fixed-4", "--duration", "60", "--out", str(tmp_path)]  # fmt: skip
    first = subprocess.run(args, capture_output=True, text=True, timeout=300, check=False)
    assert first.returncode == 0, first.stderr
    (run,) = store.finished_runs(tmp_path)
    whole = (run / "tripinfo.xml").read_bytes()
    (run / "tripinfo.xml").write_bytes(whole[: len(whole) // 2])
    assert store.check_run(run, run.name).startswith("tripinfo.xml changed")
    again = subprocess.run(args, capture_output=True, text=True, timeout=300, check=False)
    assert again.returncode == 0, again.stderr
    assert f"redoing run {run.name}: tripinfo.xml changed" in again.stderr
    body = (run / "tripinfo.xml").read_bytes().split(b"-->", 1)[1]  # after SUMO's dated header
    assert body == whole.split(b"-->", 1)[1]  # the same content: the same trips
    assert store.check_run(run, run.name) == ""
    refused = subprocess.run(args, capture_output=True, text=True, timeout=300, check=False)
    assert refused.returncode == 2 and "--force" in refused.stderr
    forced = subprocess.run([*args, "--force"], capture_output=True, text=True, timeout=300,
                            check=False)  # fmt: skip
    assert forced.returncode == 0, forced.stderr
    assert os.listdir(store.runs_dir(tmp_path)) == [run.name]


def test_a_damaged_run_in_a_compare_is_redone_and_said_so(tmp_path: Path) -> None:
    args = [sys.executable, "-c", "from crosslight.cli import main; main()", *COMPARE[:7],
            "--seeds", "1", "--duration", "60", "--jobs", "1", "--out", str(tmp_path)]  # fmt: skip
    first = subprocess.run(args, capture_output=True, text=True, timeout=300, check=False)
    assert first.returncode == 0, first.stderr
    (run,) = store.finished_runs(tmp_path)
    (run / "tripinfo.xml").write_text("<tripinfos>")
    again = subprocess.run(args, capture_output=True, text=True, timeout=300, check=False)
    assert again.returncode == 0, again.stderr
    assert f"redoing {run.name}: tripinfo.xml changed" in again.stderr
    assert "skipped" not in again.stderr
    assert list(read_summary(tmp_path / "summary.csv")["run_id"]) == [run.name]


# A SIGTERM taken while typer runs the command (here: while the run's inputs are checked):
# typer turns every KeyboardInterrupt out of a command into exit code 130.
_STOP_WHILE_CHECKING = """
import signal, sys
from crosslight import cli
import crosslight.experiment.checks as checks
def check_run_inputs(*args, **kwargs):
    cli._stop_on_signal(signal.SIGTERM, None)  # what the handler does on a SIGTERM
checks.check_run_inputs = check_run_inputs
sys.argv = ["crosslight", "run", "--scenario", "grid", "--duration", "10", "--out", sys.argv[1]]
cli.main()
"""


def test_a_sigterm_inside_a_command_exits_143_not_ctrl_c_s_130(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", _STOP_WHILE_CHECKING, str(tmp_path)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 128 + signal.SIGTERM, proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("delay_s", [0.3, 1.0, 2.0])
def test_a_stop_during_start_up_gives_no_traceback(tmp_path: Path, delay_s: float) -> None:
    proc = _popen(*COMPARE, "--jobs", "1", "--out", str(tmp_path))
    time.sleep(delay_s)
    proc.send_signal(signal.SIGTERM)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode in (143, -signal.SIGTERM), err  # -15: before the handlers exist
    assert "Traceback" not in err
