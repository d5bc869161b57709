"""The parallel-training pool: a round's first job runs in the training's own process, the
others in spawned workers; progress and failures of the workers arrive while it runs."""

from __future__ import annotations

import os
import time
from typing import Any

import pytest

from crosslight.errors import ConfigError
from crosslight.experiment import training_pool
from crosslight.experiment.training_pool import ProcessPool, TrainingWorkerError, worker_progress


def _job(job: tuple[str, int]) -> tuple[int, int]:
    """(job number, pid); "report" reports once, "fail" fails, "wait" reports until the
    deadline (a day that takes long)."""
    kind, number = job
    sink = worker_progress()
    if kind == "fail":
        raise ConfigError(f"day {number} cannot be simulated")
    if kind == "wait":
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            assert sink is not None
            sink(number)
            time.sleep(0.02)
    elif sink is not None:
        sink(number)
    return number, os.getpid()


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_the_first_job_runs_here_and_the_others_in_kept_workers(
    method: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(training_pool, "_start_method", lambda: method)
    seen: list[tuple[int, Any]] = []
    with ProcessPool(3, progress=lambda i, payload: seen.append((i, payload))) as pool:
        first = pool.map(_job, [("report", 10), ("report", 11), ("report", 12)])
        second = pool.map(_job, [("report", 20), ("report", 21)])
    assert [n for n, _ in first] == [10, 11, 12] and [n for n, _ in second] == [20, 21]
    here = os.getpid()
    assert first[0][1] == here and second[0][1] == here
    workers = {pid for _, pid in first[1:]}
    assert len(workers) == 2 and here not in workers
    assert second[1][1] == first[1][1]  # the same worker process, kept between rounds
    assert sorted(seen) == [(0, 10), (0, 20), (1, 11), (1, 21), (2, 12)]


def test_a_round_of_one_job_spawns_no_worker() -> None:
    with ProcessPool(2) as pool:
        assert pool.map(_job, [("report", 1)]) == [(1, os.getpid())]
        assert pool._running == []


def test_a_worker_that_fails_stops_the_round_while_the_job_here_still_runs() -> None:
    started = time.monotonic()
    failed = "training worker 1: day 1 cannot be simulated"
    with pytest.raises(TrainingWorkerError, match=failed), ProcessPool(2) as pool:
        pool.map(_job, [("wait", 0), ("fail", 1)])
    assert time.monotonic() - started < 20.0  # not after the 30 s of the job here
    assert worker_progress() is None  # this process's sink is restored


def test_workers_are_forked_only_from_one_thread_without_sumo_loaded(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import sys
    import threading

    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delitem(sys.modules, "libsumo", raising=False)
    monkeypatch.delitem(sys.modules, "traci", raising=False)
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    assert training_pool._start_method() == "fork"
    monkeypatch.setattr(threading, "active_count", lambda: 2)  # e.g. a progress display
    assert training_pool._start_method() == "spawn"
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    monkeypatch.setitem(sys.modules, "libsumo", sys)  # a simulation may be running
    assert training_pool._start_method() == "spawn"
    monkeypatch.delitem(sys.modules, "libsumo")
    monkeypatch.setattr(sys, "platform", "darwin")
    assert training_pool._start_method() == "spawn"
