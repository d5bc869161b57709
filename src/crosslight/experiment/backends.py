"""Where a compare's runs execute: the contract between the scheduler and a backend.

:func:`~crosslight.experiment.scheduler.execute` owns everything about a study that does not
depend on where runs execute: which runs are already finished (resume), which may start (an
evaluation waits for its training run's policy), the observer's events, the outcome, what a
stop keeps. A :class:`RunBackend` only starts runs, reports how they end and stops them:

- ``processes`` (:class:`~crosslight.experiment.scheduler.ProcessBackend`, the default): one
  freshly spawned process per run on this machine, ``--jobs`` at a time;
- ``ray`` (:class:`~crosslight.experiment.backends_ray.RayBackend`, the ``ray`` extra): one
  Ray task per run, on an existing cluster (``--address``) or a local Ray started for the
  call.

Whether a run finished is always decided by the scheduler from the results folder
(:func:`~crosslight.experiment.runner.job_finished`), never from what a backend says, so a
backend cannot make a damaged or missing run count as done.
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

from crosslight.errors import ConfigError
from crosslight.experiment.plan import ComparePlan
from crosslight.experiment.runner import RunSettings, StepProgress


class BackendChoice(StrEnum):
    """``compare --backend``."""

    PROCESSES = "processes"
    RAY = "ray"

    @classmethod
    def parse(cls, text: str) -> BackendChoice:
        try:
            return cls(text.strip().lower())
        except ValueError:
            raise ConfigError(
                f"unknown --backend {text!r}: use processes (this machine, the default) or ray"
            ) from None


@dataclass(frozen=True)
class Progressed:
    """A running run's progress (backends that can stream it)."""

    settings: RunSettings
    progress: StepProgress


@dataclass(frozen=True)
class Ended:
    """A run's worker is gone; ``error`` is why it failed, empty when it said it finished.
    The scheduler still checks the run folder before counting it finished."""

    settings: RunSettings
    error: str = ""


BackendEvent = Progressed | Ended


class RunBackend(Protocol):
    """Starts runs, tells how they end, stops them. All calls come from the driver process,
    from :func:`~crosslight.experiment.scheduler.execute`'s loop."""

    @property
    def slots(self) -> int:
        """How many runs may be started before one has ended (the scheduler keeps at most
        this many started)."""
        ...

    def start(self, settings: RunSettings) -> None:
        """Start one run; its folder goes to the plan's results folder."""
        ...

    def wait(self, timeout_s: float) -> Sequence[BackendEvent]:
        """Events since the last call, waiting up to ``timeout_s`` for the first."""
        ...

    def stop(self) -> Sequence[RunSettings]:
        """A stop signal: end every started run that has not ended, and return them (the
        scheduler keeps those that completed just before, from their folders)."""
        ...


class OpenBackend(Protocol):
    """A backend as :func:`execute` takes it: opened only when there is something to run (a
    resumed study that is complete starts no processes and no Ray), closed when it returns."""

    def __call__(self, plan: ComparePlan) -> AbstractContextManager[RunBackend]: ...

    def describe(self, plan: ComparePlan, runs: int) -> str:
        """How the runs will execute, for the header line (e.g. ``2 at once``)."""
        ...


def open_backend(
    choice: BackendChoice | str, address: str | None = None, jobs: int | None = None
) -> OpenBackend | None:
    """The backend ``--backend``/``--address`` ask for (``None``: local processes, the
    scheduler's default), checked before any work: a missing Ray is one :class:`ConfigError`
    saying how to install it. ``jobs`` caps the tasks at once on a cluster."""
    if not isinstance(choice, BackendChoice):
        choice = BackendChoice.parse(choice)
    if choice is not BackendChoice.RAY:
        if address is not None:
            raise ConfigError(
                "--address applies to --backend ray only: add --backend ray, or leave --address out"
            )
        return None
    from crosslight.experiment.backends_ray import RayCluster, check_reachable, require_ray

    require_ray()
    if address is not None:
        check_reachable(address)
    return RayCluster(address, max_running=jobs if address is not None else None)
