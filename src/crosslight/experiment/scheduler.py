"""Run a :class:`~crosslight.experiment.plan.ComparePlan`'s jobs in parallel processes.

:func:`execute` is the scheduler every backend shares (resume, dependencies, the observer,
the outcome, stops; the contract is :mod:`crosslight.experiment.backends`). Its default
backend, :class:`ProcessBackend`, runs them ``jobs`` at a time, each in its own freshly
*spawned* process:
libsumo holds one simulation per process, and a fresh process per run means a SUMO crash
(even a segfault) fails only its own run. We manage the processes ourselves rather than through
``concurrent.futures.ProcessPoolExecutor`` because the pool can neither terminate a running
task on Ctrl-C without private attributes nor survive a worker that dies (it marks every
pending future ``BrokenProcessPool``). Each child reports through its own one-way pipe (no
manager process, no shared lock a killed child could leave held).

Resuming is safe because the runner renames a run folder into place only once it is complete
and records the digests of its files: a run whose folder
:func:`~crosslight.experiment.store.check_run` trusts is not run again; a damaged one is
redone (the observer is told why).

Stops: SIGINT, SIGTERM and SIGHUP all stop the experiment the same way (``Stopped``):
pending runs are cancelled, running ones terminated, finished ones kept; the exit code is
128 + the signal number. Every child asks the kernel to kill it when its parent dies
(``PR_SET_PDEATHSIG``), so a ``kill -9`` of the parent leaves no orphan writing into the
results folder.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import signal
import traceback
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from multiprocessing import connection
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any, Protocol

from crosslight.control.registry import ControllerEntry, registered_entries, restore_registered
from crosslight.errors import Stopped, error_line
from crosslight.experiment import store
from crosslight.experiment.backends import (
    BackendEvent,
    Ended,
    OpenBackend,
    Progressed,
    RunBackend,
)
from crosslight.experiment.plan import ComparePlan
from crosslight.experiment.runner import RunSettings, StepProgress, job_damage, job_finished
from crosslight.experiment.summary import RunFailure

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


@dataclass
class StopSignal:
    """The stop signal :func:`stop_on_signals` received, 0 before one arrives. Kept here as
    well as in the exception: a library that blocks in C code may turn the handler's
    :class:`Stopped` into a plain ``KeyboardInterrupt`` (Ray's ``ray.wait`` does)."""

    signum: int = 0


@contextlib.contextmanager
def stop_on_signals() -> Iterator[StopSignal]:
    """Turn SIGTERM and SIGHUP (and SIGINT) into :class:`Stopped` in the ``with`` block, once:
    a second signal while stopping is ignored, so the clean-up finishes. Outside the main
    thread signals are not ours to change and nothing is installed."""
    received = StopSignal()

    def handler(signum: int, frame: object) -> None:
        del frame
        if not received.signum:
            received.signum = signum
            raise Stopped(signum)

    with _stop_signals_to(handler):
        yield received


@contextlib.contextmanager
def _stop_signals_to(handler: Any) -> Iterator[None]:
    """Install ``handler`` for every stop signal in the block, then restore the previous."""
    try:
        previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    except ValueError:  # not the main thread: signals are not ours to change
        yield
        return
    try:
        yield
    finally:
        for s, old in previous.items():
            signal.signal(s, old)


@dataclass(frozen=True)
class Redo:
    """A run found on disk that cannot be trusted, and why; it is run again."""

    run_id: str
    reason: str


class CompareObserver(Protocol):
    """What :func:`execute` tells a display (all calls come from the parent process)."""

    def resumed(self, runs: Sequence[RunSettings]) -> None: ...
    def redone(self, redo: Sequence[Redo]) -> None: ...
    def started(self, settings: RunSettings) -> None: ...
    def progressed(self, settings: RunSettings, progress: StepProgress) -> None: ...
    def finished(self, settings: RunSettings) -> None: ...
    def failed(self, settings: RunSettings, failure: RunFailure) -> None: ...


class SilentObserver:
    def resumed(self, runs: Sequence[RunSettings]) -> None:
        del runs

    def redone(self, redo: Sequence[Redo]) -> None:
        del redo

    def started(self, settings: RunSettings) -> None:
        del settings

    def progressed(self, settings: RunSettings, progress: StepProgress) -> None:
        del settings, progress

    def finished(self, settings: RunSettings) -> None:
        del settings

    def failed(self, settings: RunSettings, failure: RunFailure) -> None:
        del settings, failure


@dataclass
class CompareOutcome:
    """What happened to the plan's runs."""

    plan: ComparePlan
    resumed: list[RunSettings] = field(default_factory=list)  # finished before, not rerun
    redone: list[Redo] = field(default_factory=list)  # found damaged on disk, run again
    ran: list[RunSettings] = field(default_factory=list)  # finished now
    failed: list[RunFailure] = field(default_factory=list)
    cancelled: list[RunSettings] = field(default_factory=list)  # never finished (a stop)
    interrupted: bool = False
    stop_signal: int = signal.SIGINT  # what stopped it, when interrupted

    def finished_runs(self) -> list[RunSettings]:
        """Finished runs (resumed or run now), in plan order."""
        done = {s.run_id for s in (*self.resumed, *self.ran)}
        return [s for s in self.plan.runs() if s.run_id in done]

    @property
    def exit_code(self) -> int:
        if self.interrupted:
            return 128 + self.stop_signal
        return 1 if self.failed else 0


def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux to SIGKILL this process when its parent dies; exit now if it already has."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _child_main(
    settings: RunSettings,
    out: Path,
    events: Any,
    parent_pid: int,
    registered: dict[str, ControllerEntry],
) -> None:
    """Body of one run's process: run it, stream progress, report how it ended.

    ``registered``: the parent's :func:`~crosslight.control.registry.register` calls, made
    again here (a spawned process starts with the built-in registry only).

    Messages on ``events`` (this child's end of a pipe) are ``(kind, payload)`` with kind
    ``step`` (payload a :class:`StepProgress`), ``failed`` (an error line) or ``done``.
    Whether a run finished is decided from its folder on disk, not from these messages.
    """
    _die_with_parent(parent_pid)
    child_stop_signals()  # (the parent removes a stopped run's .partial folder)
    from crosslight.experiment.runner import run

    restore_registered(registered)

    def progress(step: StepProgress) -> None:
        events.send(("step", step))

    try:
        run(settings, out, progress=progress)
    except BaseException as exc:
        log = store.failed_log(out, settings.run_id)
        with contextlib.suppress(OSError):
            store.atomic_write_text(log, traceback.format_exc())
        with contextlib.suppress(OSError):
            events.send(("failed", error_line(exc)))
        raise SystemExit(1) from None
    events.send(("done", None))


def execute(
    plan: ComparePlan,
    observer: CompareObserver | None = None,
    backend: OpenBackend | None = None,
) -> CompareOutcome:
    """Run every unfinished run of ``plan``; a stop signal ends cleanly (``outcome.interrupted``).

    ``backend``: where the runs execute, :class:`LocalProcesses` (spawned processes on this
    machine) unless given, e.g. :class:`crosslight.experiment.backends_ray.RayCluster`.
    Processes are started with ``spawn``, so a script calling this must guard its entry
    point with ``if __name__ == "__main__":`` (the ``crosslight`` command does).
    """
    from crosslight.model.build import build_network_model
    from crosslight.scenarios.registry import get_source

    watch = observer or SilentObserver()
    outcome = CompareOutcome(plan)
    work = plan.work()
    # Fails once here on an unusable network (e.g. no traffic lights) rather than in every
    # child, and builds a generated network once instead of in several children at a time.
    build_network_model(get_source(plan.scenario).network())

    todo: list[tuple[RunSettings, str]] = []
    for settings, needs in work:
        damage = job_damage(plan.out, settings)
        if not damage:
            outcome.resumed.append(settings)
            continue
        if not damage.startswith("not "):  # "not run yet", "not trained yet"
            outcome.redone.append(Redo(settings.run_id, damage))
        todo.append((settings, needs))
    if outcome.resumed:
        watch.resumed(outcome.resumed)
    if outcome.redone:
        watch.redone(outcome.redone)
    if not todo:
        return outcome
    # Longest first (training days dominate): fewer cores idle at the end; a run waiting
    # for its training run starts once that has finished.
    todo.sort(key=lambda job: -job[0].days_simulated)
    store.runs_dir(plan.out).mkdir(parents=True, exist_ok=True)

    scheduler: _Scheduler | None = None
    received = StopSignal()
    try:
        with stop_on_signals() as received, (backend or LocalProcesses())(plan) as opened:
            scheduler = _Scheduler(plan, todo, opened, watch, outcome)
            try:
                scheduler.loop()
            except KeyboardInterrupt:
                with _signals_ignored():
                    scheduler.stop()  # while the backend is still open
                raise
    except KeyboardInterrupt as exc:
        outcome.interrupted = True
        outcome.stop_signal = (
            exc.signum if isinstance(exc, Stopped) else received.signum or signal.SIGINT
        )
        if scheduler is None:  # stopped while the backend was opening: nothing ran
            outcome.cancelled.extend(settings for settings, _needs in todo)
    return outcome


@contextlib.contextmanager
def _signals_ignored() -> Iterator[None]:
    """Stop signals ignored in the block: while the parent stops its children (a second
    signal must not cut the clean-up short)."""
    with _stop_signals_to(signal.SIG_IGN):
        yield


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Stop signals noted in the block and raised again to the handler before once it ends:
    around a step of the study's bookkeeping (a run started and recorded as running, an
    ended run moved to the outcome), which a stop must not cut halfway: a run would be in
    neither list, so neither stopped, summarised nor cleaned up."""
    arrived: list[int] = []

    def note(signum: int, frame: object) -> None:
        del frame
        arrived.append(signum)

    try:
        with _stop_signals_to(note):
            yield
    finally:
        for signum in dict.fromkeys(arrived):
            signal.raise_signal(signum)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Stop signals held back in the block and delivered when it ends: while a child starts.

    Two things hold them. This thread blocks them, and the child inherits that mask over
    fork and exec, so a terminal's Ctrl-C (it reaches the whole process group) cannot kill
    it with a traceback while it still imports; it unblocks them once its own dispositions
    are set (:func:`child_stop_signals`). And the process's handlers only note a signal
    another thread took (a mask is per thread: a progress display's thread may take it),
    so the child's start is not cut off halfway (:func:`_signals_deferred`): held, not
    ignored, a SIGTERM to the parent in that moment still stops the study (an ignored one
    would be lost)."""
    from multiprocessing import resource_tracker

    # multiprocessing starts its resource tracker with the first spawned child and unblocks
    # SIGINT and SIGTERM after that: started first, it leaves the mask alone
    resource_tracker.ensure_running()
    with _signals_deferred():
        try:
            previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        except (AttributeError, ValueError):  # no signal masks here (not POSIX)
            previous = None
        try:
            yield
        finally:
            if previous is not None:
                signal.pthread_sigmask(signal.SIG_SETMASK, previous)  # pending ones: noted


def child_stop_signals() -> None:
    """A child's stop signals, set first thing in a child started under
    :func:`_signals_held`: Ctrl-C and SIGHUP belong to the parent, which stops its children
    with SIGTERM (its default action: no clean-up in the child). Then the signals held since
    the start are taken: one that arrived meanwhile is delivered now, or dropped if ignored."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    with contextlib.suppress(AttributeError, ValueError):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


class _Scheduler:
    """The part of a study that does not depend on the backend: what may start, in which
    order, and what each ending means for the outcome and the observer."""

    def __init__(
        self,
        plan: ComparePlan,
        todo: Iterable[tuple[RunSettings, str]],
        backend: RunBackend,
        observer: CompareObserver,
        outcome: CompareOutcome,
    ) -> None:
        self.plan = plan
        self.pending = deque(todo)
        self.backend = backend
        self.observer = observer
        self.outcome = outcome
        self.running: dict[str, RunSettings] = {}
        self.failed_ids: set[str] = set()

    def _next(self) -> RunSettings | None:
        """The first pending job whose training run (if any) has finished; a job whose
        training run failed fails too."""
        for job in list(self.pending):
            settings, needs = job
            if needs and needs in self.failed_ids:
                self.pending.remove(job)
                failure = RunFailure(settings.run_id, f"its training run {needs} failed")
                self.failed_ids.add(settings.run_id)
                self.outcome.failed.append(failure)
                self.observer.failed(settings, failure)
                continue
            if needs and (needs in self.running or any(p[0].run_id == needs for p in self.pending)):
                continue
            self.pending.remove(job)
            return settings
        return None

    def loop(self) -> None:
        while self.pending or self.running:
            while self.pending and len(self.running) < self.backend.slots:
                with _signals_deferred():  # a run started is a run known to be running
                    job = self._next()
                    if job is not None:
                        self.backend.start(job)
                        self.running[job.run_id] = job
                if job is None:
                    break
                self.observer.started(job)
            if not self.running:
                continue  # _next failed every job left (their training runs failed)
            for event in self.backend.wait(timeout_s=0.2):
                if isinstance(event, Progressed):
                    if event.settings.run_id in self.running:
                        self.observer.progressed(event.settings, event.progress)
                else:
                    self._settle(event)

    def _settle(self, ended: Ended) -> None:
        with _signals_deferred():  # the run is running or in the outcome, never neither
            settings = self.running.pop(ended.settings.run_id)
            if not ended.error and job_finished(self.plan.out, settings):
                self.outcome.ran.append(settings)
                failure = None
            else:
                failure = RunFailure(settings.run_id, ended.error or "its run folder is incomplete")
                self.failed_ids.add(settings.run_id)
                self.outcome.failed.append(failure)
        if failure is None:
            self.observer.finished(settings)
        else:
            self.observer.failed(settings, failure)

    def stop(self) -> None:
        """A stop signal: cancel what has not started, end what runs, keep what finished."""
        self.backend.stop()
        for settings in self.running.values():
            # A run that completed just before the signal is kept like any other.
            if job_finished(self.plan.out, settings):
                self.outcome.ran.append(settings)
            else:
                self.outcome.cancelled.append(settings)
                # A run killed while it wrote (SIGTERM's default action: no clean-up in
                # the child) leaves its .partial folder; the backend has waited for the
                # kill, so nothing writes there any more.
                shutil.rmtree(store.partial_run_folder(self.plan.out, settings.run_id), True)
        self.running.clear()
        self.outcome.cancelled.extend(settings for settings, _needs in self.pending)
        self.pending.clear()


class LocalProcesses:
    """The default backend: spawned processes on this machine, ``plan.jobs`` at a time."""

    @contextlib.contextmanager
    def __call__(self, plan: ComparePlan) -> Iterator[ProcessBackend]:
        """Any child still running when the block ends is terminated."""
        import multiprocessing

        backend = ProcessBackend(plan.out, plan.jobs, multiprocessing.get_context("spawn"))
        try:
            yield backend
        finally:
            backend.stop()

    def describe(self, plan: ComparePlan, runs: int) -> str:
        return f"{min(plan.jobs, runs)} at once"


@dataclass
class _Child:
    process: BaseProcess
    settings: RunSettings
    events: connection.Connection
    error: str = ""


class ProcessBackend:
    """One freshly spawned process per run (see the module's docstring), reporting over its
    own pipe."""

    def __init__(self, out: Path, jobs: int, context: Any) -> None:
        self.out = out
        self.jobs = jobs
        self.context = context
        self.running: dict[str, _Child] = {}

    @property
    def slots(self) -> int:
        return self.jobs

    def start(self, settings: RunSettings) -> None:
        reader, writer = self.context.Pipe(duplex=False)
        process = self.context.Process(
            target=_child_main,
            args=(settings, self.out, writer, os.getpid(), registered_entries()),
            name=f"crosslight-run-{settings.run_id}",
            daemon=True,  # terminated when the parent exits normally
        )
        with _signals_held():  # a signal in the start lands once the child is recorded
            process.start()
            writer.close()  # the child holds its end: EOF here once it exits
            self.running[settings.run_id] = _Child(process, settings, reader)

    def wait(self, timeout_s: float) -> list[BackendEvent]:
        events: list[BackendEvent] = []
        self._drain(events, timeout_s)
        for run_id, child in list(self.running.items()):
            if not child.process.is_alive():
                child.process.join()
                self._drain(events, timeout_s=0.0)  # its last message was sent before it exited
                del self.running[run_id]
                child.events.close()
                code = child.process.exitcode
                error = "" if code == 0 else child.error or f"run process died (exit code {code})"
                events.append(Ended(child.settings, error))
        return events

    def _drain(self, events: list[BackendEvent], timeout_s: float) -> None:
        readers = {child.events: child for child in self.running.values()}
        if not readers:
            return
        for ready in connection.wait(list(readers), timeout=timeout_s):
            child = readers[ready]  # type: ignore[index]
            while True:
                try:
                    if not child.events.poll():
                        break
                    kind, payload = child.events.recv()
                except (EOFError, OSError, ValueError):  # exited, or killed mid-message
                    break
                if kind == "step":
                    events.append(Progressed(child.settings, payload))
                elif kind == "failed":
                    child.error = str(payload)

    def stop(self) -> list[RunSettings]:
        stopped = [child.settings for child in self.running.values()]
        for child in self.running.values():
            child.process.terminate()
        for child in self.running.values():
            child.process.join(timeout=10)
            if child.process.is_alive():
                child.process.kill()
                child.process.join()
            child.events.close()
        self.running.clear()
        return stopped
