"""Where the days of one parallel-training round are simulated: a ``map``-like pool.

One training run with ``--train-workers W`` simulates its days in rounds of W (parallel
experience, :func:`crosslight.experiment.runner.train`): every day of a round is a picklable
job, and a pool maps the runner's day function over the round's jobs, returning the
outcomes in job order. That is all a pool is (:class:`TrainingPool`, the shape of
``multiprocessing.Pool.map`` and of ``ray.util.multiprocessing.Pool.map``), so another
backend can supply its own.

:class:`ProcessPool` keeps W *spawned* processes for the whole training (libsumo holds one
simulation per process; each process imports SUMO and reads the network model once, not
once per day). As in :mod:`crosslight.experiment.scheduler`: each worker asks the kernel
to kill it when its parent dies (``PR_SET_PDEATHSIG``), ignores Ctrl-C (the parent stops
it: a terminal's Ctrl-C reaches the whole process group) and reports over its own pipe.
Leaving the ``with`` block on an error or a stop terminates the workers.
"""

from __future__ import annotations

import contextlib
import os
import signal
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing import connection
from multiprocessing.process import BaseProcess
from types import TracebackType
from typing import Any, Protocol, TypeVar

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
    """Up to ``workers`` spawned processes, started on first use, kept until the block ends.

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
        if len(jobs) > self.workers:
            raise ValueError(f"{len(jobs)} jobs for a pool of {self.workers} workers")
        while len(self._running) < len(jobs):
            self._running.append(self._spawn())
        busy: dict[connection.Connection, int] = {}
        for i, job in enumerate(jobs):
            worker = self._running[i]
            worker.pipe.send((fn, job))
            busy[worker.pipe] = i
        results: dict[int, Outcome] = {}
        while busy:
            for ready in connection.wait(list(busy), timeout=1.0):
                pipe = ready
                assert isinstance(pipe, connection.Connection)
                i = busy[pipe]
                try:
                    kind, payload = pipe.recv()
                except (EOFError, OSError):
                    code = self._running[i].process.exitcode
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
        return [results[i] for i in range(len(jobs))]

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

        from crosslight.experiment.scheduler import _signals_ignored

        context = multiprocessing.get_context("spawn")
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
        with _signals_ignored():  # the child starts with stop signals ignored
            process.start()
        child_end.close()
        return _Worker(process, parent_end)


def _worker_main(
    pipe: connection.Connection, parent_pid: int, registered: dict[str, ControllerEntry]
) -> None:
    """A worker: run ``(fn, job)`` messages until ``None``; report ``step``, ``done`` (the
    outcome) or ``failed`` (an error line, then exit)."""
    from crosslight.experiment.scheduler import _die_with_parent

    global _progress_sink  # noqa: PLW0603 -- this process's one job at a time reports here
    _die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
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
