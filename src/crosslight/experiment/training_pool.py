"""Where the days of one parallel-training round are simulated: a ``map``-like pool.

One training run with ``--train-workers W`` simulates its days in rounds of W (parallel
experience, :func:`crosslight.experiment.runner.train`): every day of a round is a picklable
job, and a pool maps the runner's day function over the round's jobs, returning the
outcomes in job order. That is all a pool is (:class:`TrainingPool`, the shape of
``multiprocessing.Pool.map`` and of ``ray.util.multiprocessing.Pool.map``), so another
backend can supply its own.

:class:`ProcessPool` simulates each round's first day in the training's own process (which
would otherwise only wait) and the others in W - 1 processes kept for the whole training,
forked where that is safe and spawned otherwise (:func:`_start_method`; libsumo holds one
simulation per process; each process imports SUMO and reads the network model once, not
once per day). As in :mod:`crosslight.experiment.scheduler`: each worker asks the kernel to
kill it when its parent dies (``PR_SET_PDEATHSIG``), ignores Ctrl-C (the parent stops it: a
terminal's Ctrl-C reaches the whole process group) and reports over its own pipe.
Leaving the ``with`` block on an error or a stop terminates the workers.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing import connection
from multiprocessing.process import BaseProcess
from types import TracebackType
from typing import Any, Literal, Protocol, TypeVar

from crosslight.control.registry import ControllerEntry, registered_entries, restore_registered
from crosslight.errors import CrosslightError, error_line

Job = TypeVar("Job")
Outcome = TypeVar("Outcome")
WorkerProgress = Callable[[int, Any], None]  # (job's position in the round, what it reported)
_STOP_WAIT_S = 10.0


class TrainingPool(Protocol):
    """Map ``fn`` over ``jobs`` (picklable), each job in a process of its own; outcomes in
    job order. ``fn`` is a module-level function (picklable by reference). ``kind`` says
    where the days ran, for ``train.json``."""

    kind: str

    def map(self, fn: Callable[[Job], Outcome], jobs: Sequence[Job]) -> list[Outcome]: ...


class TrainingWorkerError(CrosslightError):
    """A training day failed in a worker process (its error line)."""


class SerialPool:
    """The jobs one after another in this process (tests, and a check that a day job
    carries everything it needs)."""

    kind = "this process"

    def map(self, fn: Callable[[Job], Outcome], jobs: Sequence[Job]) -> list[Outcome]:
        return [fn(job) for job in jobs]


_progress_sink: Callable[[Any], None] | None = None


def worker_progress() -> Callable[[Any], None] | None:
    """In a :class:`ProcessPool` worker: where a job reports its progress (to the parent's
    ``progress`` callback); None elsewhere."""
    return _progress_sink


@dataclass
class _Worker:
    process: BaseProcess
    pipe: connection.Connection


class ProcessPool:
    """``workers`` processes: this one, and up to ``workers`` - 1 worker processes, started
    on first use and kept until the block ends.

    ``progress(i, payload)`` receives what job ``i`` of the current round passed to
    :func:`worker_progress`'s sink (called in the parent, while :meth:`map` waits).
    """

    kind = "processes"

    def __init__(self, workers: int, progress: WorkerProgress | None = None) -> None:
        if workers < 1:
            raise ValueError(f"a pool needs at least one worker, not {workers}")
        self.workers = workers
        self.progress = progress
        self._running: list[_Worker] = []

    def __enter__(self) -> ProcessPool:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if kind is None:
            self.close()
        else:
            self.terminate()

    def map(self, fn: Callable[[Job], Outcome], jobs: Sequence[Job]) -> list[Outcome]:
        """The first job runs in this process (which would only wait otherwise), the
        others in the workers; while it runs, its progress reports drain the
        workers' pipes (:meth:`_run_here`)."""
        if len(jobs) > self.workers:
            raise ValueError(f"{len(jobs)} jobs for a pool of {self.workers} workers")
        while len(self._running) < len(jobs) - 1:
            self._running.append(self._spawn())
        busy: dict[connection.Connection, int] = {}
        for i, job in enumerate(jobs[1:], start=1):
            worker = self._running[i - 1]
            worker.pipe.send((fn, job))
            busy[worker.pipe] = i
        results: dict[int, Outcome] = {}
        if jobs:
            results[0] = self._run_here(fn, jobs[0], busy, results)
        while busy:
            self._collect(busy, results, timeout_s=1.0)
        return [results[i] for i in range(len(jobs))]

    def _run_here(
        self,
        fn: Callable[[Job], Outcome],
        job: Job,
        busy: dict[connection.Connection, int],
        results: dict[int, Outcome],
    ) -> Outcome:
        """``fn(job)`` in this process, its progress reported as job 0's. Each report also
        takes what the workers have sent meanwhile, so a worker never blocks on a full
        pipe and a failed worker stops the round at once."""
        global _progress_sink  # noqa: PLW0603 -- this process's job reports here while it runs

        def report(payload: Any) -> None:
            if self.progress is not None:
                self.progress(0, payload)
            if busy:
                self._collect(busy, results, timeout_s=0.0)

        previous, _progress_sink = _progress_sink, report
        try:
            return fn(job)
        finally:
            _progress_sink = previous

    def _collect(
        self,
        busy: dict[connection.Connection, int],
        results: dict[int, Outcome],
        timeout_s: float,
    ) -> None:
        """What the busy workers have sent within ``timeout_s``: progress on, outcomes into
        ``results`` (the worker is then no longer busy), a failure or a death raised."""
        for ready in connection.wait(list(busy), timeout=timeout_s):
            pipe = ready
            assert isinstance(pipe, connection.Connection)
            i = busy[pipe]
            try:
                kind, payload = pipe.recv()
            except (EOFError, OSError):
                code = self._running[i - 1].process.exitcode
                raise TrainingWorkerError(
                    f"training worker {i} died (exit code {code}): see the error above"
                ) from None
            if kind == "step":
                if self.progress is not None:
                    self.progress(i, payload)
            elif kind == "failed":
                raise TrainingWorkerError(f"training worker {i}: {payload}")
            else:
                results[i] = payload
                del busy[pipe]

    def close(self) -> None:
        """Ask every worker to finish, wait for it; terminate one that does not."""
        for worker in self._running:
            with contextlib.suppress(OSError, ValueError):
                worker.pipe.send(None)
        self._reap(terminate=False)

    def terminate(self) -> None:
        """Stop every worker now (an error, Ctrl-C, a stop signal)."""
        for worker in self._running:
            worker.process.terminate()
        self._reap(terminate=True)

    def _reap(self, *, terminate: bool) -> None:
        for worker in self._running:
            worker.process.join(timeout=_STOP_WAIT_S if not terminate else _STOP_WAIT_S / 2)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            worker.pipe.close()
        self._running.clear()

    def _spawn(self) -> _Worker:
        import multiprocessing

        from crosslight.experiment.scheduler import _signals_held

        get = multiprocessing.get_context
        context = get("fork") if _start_method() == "fork" else get("spawn")
        # compare's run processes are daemonic (so they end with compare) and multiprocessing
        # refuses children to a daemonic process; such a run process already dies with its
        # parent (PR_SET_PDEATHSIG) and this pool stops its workers itself, so the flag
        # adds nothing here
        multiprocessing.current_process().daemon = False
        parent_end, child_end = context.Pipe(duplex=True)
        process = context.Process(
            target=_worker_main,
            args=(child_end, os.getpid(), registered_entries()),
            name=f"crosslight-train-worker-{len(self._running)}",
            daemon=True,
        )
        with _signals_held():  # the child starts with stop signals held back
            process.start()
        child_end.close()
        return _Worker(process, parent_end)


def _start_method() -> Literal["fork", "spawn"]:
    """How a worker starts: ``fork`` where it is safe, which spares the worker Python's
    start-up and the imports (~0.5 s, which the round's first day would wait for): on Linux,
    from a process with one thread and no SUMO library loaded yet (a fork copies no other
    thread and no running simulation). ``spawn`` otherwise."""
    if (
        sys.platform == "linux"
        and threading.active_count() == 1
        and not {"libsumo", "traci"} & sys.modules.keys()
    ):
        return "fork"
    return "spawn"


def _worker_main(
    pipe: connection.Connection, parent_pid: int, registered: dict[str, ControllerEntry]
) -> None:
    """A worker: run ``(fn, job)`` messages until ``None``; report ``step``, ``done`` (the
    outcome) or ``failed`` (an error line, then exit)."""
    from crosslight.experiment.scheduler import _die_with_parent, child_stop_signals

    global _progress_sink  # noqa: PLW0603 -- this process's one job at a time reports here
    _die_with_parent(parent_pid)
    child_stop_signals()
    restore_registered(registered)
    _progress_sink = lambda payload: pipe.send(("step", payload))  # noqa: E731
    while True:
        try:
            message = pipe.recv()
        except EOFError:  # the parent is gone
            return
        if message is None:
            return
        fn, job = message
        try:
            outcome = fn(job)
        except BaseException as exc:
            if not isinstance(exc, CrosslightError):  # a bug: its traceback, for the log
                traceback.print_exc()
            with contextlib.suppress(OSError):
                pipe.send(("failed", error_line(exc)))
            raise SystemExit(1) from None
        pipe.send(("done", outcome))
