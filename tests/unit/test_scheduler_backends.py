"""The scheduler's backend-independent part, on an in-memory backend; the backend choice.

No SUMO and no Ray: runs "end" when the backend says so, and none writes a folder, so a run
only counts as finished if its folder is on disk (here: never).
"""

from __future__ import annotations

import os
import signal
from collections.abc import Sequence
from pathlib import Path

import pytest

from crosslight.errors import ConfigError, Stopped
from crosslight.experiment.backends import BackendChoice, BackendEvent, Ended, open_backend
from crosslight.experiment.backends_ray import run_task
from crosslight.experiment.plan import ComparePlan
from crosslight.experiment.runner import RunSettings
from crosslight.experiment.scheduler import (
    CompareOutcome,
    SilentObserver,
    _Scheduler,
    stop_on_signals,
)
from crosslight.scenarios.base import PedRate


class InMemoryBackend:
    """Ends the oldest started run at each wait, failing the runs named in ``errors``."""

    def __init__(self, slots: int, errors: dict[str, str]) -> None:
        self._slots = slots
        self.errors = errors
        self.started: list[str] = []
        self.running: list[RunSettings] = []
        self.most_at_once = 0

    @property
    def slots(self) -> int:
        return self._slots

    def start(self, settings: RunSettings) -> None:
        self.started.append(settings.run_id)
        self.running.append(settings)
        self.most_at_once = max(self.most_at_once, len(self.running))

    def wait(self, timeout_s: float) -> Sequence[BackendEvent]:
        del timeout_s
        if not self.running:
            return []
        ended = self.running.pop(0)
        return [Ended(ended, self.errors.get(ended.run_id, ""))]

    def stop(self) -> Sequence[RunSettings]:
        stopped, self.running = self.running, []
        return stopped


def _plan(out: Path) -> ComparePlan:
    return ComparePlan("grid", ("maql",), (PedRate.LOW,), (1,), 120, 1, jobs=2, out=out)


TRAIN = RunSettings(controller="maql", ped_rate=PedRate.LOW, seed=100, duration_s=120,
                    role="train", train_days=1)  # fmt: skip
STATIC = RunSettings(controller="sumo-static", ped_rate=PedRate.LOW, duration_s=120)
FIXED = RunSettings(controller="fixed-4", ped_rate=PedRate.LOW, duration_s=120)


def _evaluation(training: RunSettings) -> RunSettings:
    return RunSettings(controller="maql", ped_rate=PedRate.LOW, duration_s=120,
                       trained_by=training.run_id)  # fmt: skip


def test_an_evaluation_of_a_failed_training_fails_without_starting(tmp_path: Path) -> None:
    evaluation = _evaluation(TRAIN)
    todo = [(TRAIN, ""), (evaluation, TRAIN.run_id), (STATIC, "")]
    backend = InMemoryBackend(slots=2, errors={TRAIN.run_id: "RuntimeError: boom"})
    outcome = CompareOutcome(_plan(tmp_path))
    _Scheduler(outcome.plan, todo, backend, SilentObserver(), outcome).loop()
    assert evaluation.run_id not in backend.started
    assert backend.started == [TRAIN.run_id, STATIC.run_id]
    errors = {f.run_id: f.error for f in outcome.failed}
    assert errors[TRAIN.run_id] == "RuntimeError: boom"
    assert errors[evaluation.run_id] == f"its training run {TRAIN.run_id} failed"
    # the backend said STATIC ended well, but its folder is not there: not finished
    assert errors[STATIC.run_id] == "its run folder is incomplete"
    assert not outcome.ran


def test_no_more_runs_at_once_than_the_backend_has_slots(tmp_path: Path) -> None:
    todo = [(STATIC, ""), (FIXED, ""), (TRAIN, "")]
    backend = InMemoryBackend(slots=1, errors={})
    outcome = CompareOutcome(_plan(tmp_path))
    _Scheduler(outcome.plan, todo, backend, SilentObserver(), outcome).loop()
    assert backend.most_at_once == 1 and len(backend.started) == 3


def test_a_stop_cancels_the_pending_and_the_running(tmp_path: Path) -> None:
    todo = [(STATIC, ""), (FIXED, ""), (TRAIN, "")]
    backend = InMemoryBackend(slots=2, errors={})
    outcome = CompareOutcome(_plan(tmp_path))
    scheduler = _Scheduler(outcome.plan, todo, backend, SilentObserver(), outcome)
    for settings in (STATIC, FIXED):  # what loop() does before its first wait
        backend.start(settings)
        scheduler.running[settings.run_id] = settings
    scheduler.pending.popleft()
    scheduler.pending.popleft()
    scheduler.stop()
    assert [s.run_id for s in outcome.cancelled] == [STATIC.run_id, FIXED.run_id, TRAIN.run_id]
    assert not backend.running and not scheduler.pending


def test_a_ray_task_that_cannot_see_the_results_folder_says_how_to_fix_it(
    tmp_path: Path,
) -> None:
    host, error = run_task(STATIC, tmp_path / "elsewhere", b"", (str(tmp_path), []))
    assert host and "not found on Ray node" in error
    assert "--out must be a folder that the driver and every node share" in error


def test_the_backend_choice_is_checked() -> None:
    assert BackendChoice.parse(" Ray ") is BackendChoice.RAY
    assert open_backend("processes") is None
    with pytest.raises(ConfigError, match="unknown --backend 'dask'"):
        open_backend("dask")
    with pytest.raises(ConfigError, match="--address applies to --backend ray only"):
        open_backend("processes", address="auto")


def test_the_stop_signal_is_kept_where_a_library_cannot_lose_it() -> None:
    # Ray's ray.wait turns the handler's Stopped into a plain KeyboardInterrupt: the signal
    # must still be known, for the exit code (143 for SIGTERM, not 130)
    with pytest.raises(KeyboardInterrupt) as caught, stop_on_signals() as received:
        try:
            os.kill(os.getpid(), signal.SIGTERM)
        except Stopped:
            raise KeyboardInterrupt from None
    assert type(caught.value) is KeyboardInterrupt
    assert received.signum == signal.SIGTERM


class SignalledBackend(InMemoryBackend):
    """Receives a SIGTERM in the middle of starting each run (after it has started)."""

    def start(self, settings: RunSettings) -> None:
        super().start(settings)
        os.kill(os.getpid(), signal.SIGTERM)


def _stopped_loop(tmp_path: Path, backend: InMemoryBackend) -> tuple[_Scheduler, CompareOutcome]:
    """The scheduler of STATIC and FIXED on ``backend``, its loop ended by a stop signal."""
    outcome = CompareOutcome(_plan(tmp_path))
    todo = [(STATIC, ""), (FIXED, "")]
    scheduler = _Scheduler(outcome.plan, todo, backend, SilentObserver(), outcome)
    with pytest.raises(Stopped), stop_on_signals():
        scheduler.loop()
    return scheduler, outcome


def test_a_stop_while_a_run_starts_finds_the_run_recorded(tmp_path: Path) -> None:
    backend = SignalledBackend(slots=2, errors={})
    scheduler, outcome = _stopped_loop(tmp_path, backend)
    # the signal landed once the first run was started and known to be running
    assert backend.started == [STATIC.run_id]
    assert list(scheduler.running) == [STATIC.run_id]
    scheduler.stop()
    assert [s.run_id for s in outcome.cancelled] == [STATIC.run_id, FIXED.run_id]


def test_a_stop_while_a_run_is_settled_keeps_it_in_the_outcome(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import crosslight.experiment.scheduler as scheduler_module

    def finished_then_signalled(out: Path, settings: RunSettings) -> bool:
        del out, settings
        os.kill(os.getpid(), signal.SIGTERM)  # lands while the run's folder is checked
        return True

    monkeypatch.setattr(scheduler_module, "job_finished", finished_then_signalled)
    scheduler, outcome = _stopped_loop(tmp_path, InMemoryBackend(slots=1, errors={}))
    assert [s.run_id for s in outcome.ran] == [STATIC.run_id]  # not lost between the lists
    assert STATIC.run_id not in scheduler.running
    scheduler.stop()
    assert [s.run_id for s in outcome.cancelled] == [FIXED.run_id]
