"""``compare --backend ray``: a study's runs as Ray tasks (the ``ray`` extra).

One task per run, one CPU each, on an existing cluster (``--address``) or on a local Ray
started for the call (``--jobs`` CPUs, no dashboard) and shut down after it. The scheduler
(:func:`~crosslight.experiment.scheduler.execute`) is the same as for local processes: resume,
dependencies (an evaluation is submitted once its training run's policy is on disk), the
observer's events and the summary do not depend on the backend.

- **Results**: each task runs :func:`~crosslight.experiment.runner.run` and writes its run
  folder into the plan's results folder, by its absolute path. On a cluster that folder must be
  on a filesystem the driver and every node share (NFS or similar): a task first checks that
  it sees ``runs/`` there, and the driver checks that a run a task finished is in its own
  folder; either failure names the fix.
- **Isolation**: a worker process runs one task and exits (``max_calls=1``), as a spawned
  child does: libsumo holds one simulation per process, and a SUMO crash fails only its run
  (never retried: ``max_retries=0``).
- **The driver's process context**, as a spawned child gets it: the task changes to the
  driver's working directory (relative paths of the plan: ``--out``, policies, route files)
  and adds the driver's ``sys.path`` entries it lacks to its own; then it unpickles the registered
  controllers (:func:`~crosslight.control.registry.register`), so a factory importable in the
  driver (a test module, a script's folder) is importable on a local worker. On a cluster
  crosslight and any plugin's module must be installed on the nodes, and the working
  directory is used where it exists.
- **Stops**: Ctrl-C, SIGTERM and SIGHUP cancel every task (``ray.cancel(force=True)`` kills its
  worker; the scheduler removes the ``.partial`` folder it leaves) and keep what
  finished. A local Ray's processes die with the driver (Ray's fate sharing).
- **Progress**: started, finished and failed; no per-step progress (a progress actor would
  cost a worker process per study for a display).
- **Parallel training**: a training run with ``--train-workers W`` > 1 simulates each round's
  W days as W Ray tasks of their own (:class:`RayTrainingPool`, one CPU and one process each,
  the same driver context), not as processes inside its task; its own task waits in
  ``ray.get``, which gives its CPU back to Ray meanwhile, so W workers need W CPUs, not W + 1.
  The merged tables are the same as with local processes (days keep their demand seeds, ε
  and random streams; the merge is in day order). ``train.json`` records ``days_ran_in:
  "ray tasks"``. A failing day fails its training run with that day's error line.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pickle
import signal
import socket
import sys
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crosslight.control.registry import ControllerEntry, registered_entries, restore_registered
from crosslight.errors import ConfigError, error_line
from crosslight.experiment import store
from crosslight.experiment.backends import BackendEvent, Ended
from crosslight.experiment.plan import ComparePlan
from crosslight.experiment.runner import RunSettings, job_finished
from crosslight.experiment.scheduler import STOP_SIGNALS
from crosslight.experiment.training_pool import Job, Outcome, TrainingWorkerError

INSTALL_HINT = "pip install 'crosslight[ray]' (or pip install 'ray[client]>=2.40,<3')"
ADDRESS_FORMS = "ray://HOST:10001, HOST:6379 or auto"
REACH_TIMEOUT_S = 5.0
# Ray's own memory for task arguments and results: ours are small (settings in, a line out).
LOCAL_OBJECT_STORE_BYTES = 80 * 1024 * 1024


def require_ray() -> Any:
    """The ``ray`` module, or one :class:`ConfigError` saying how to install it."""
    try:
        import ray
    except ImportError:
        message = f"--backend ray needs Ray, which is not installed: {INSTALL_HINT}"
        raise ConfigError(message) from None
    return ray


def check_reachable(address: str) -> None:
    """One :class:`ConfigError` unless something listens at ``address``'s host and port:
    ``ray.init`` would otherwise retry an unreachable cluster for minutes. ``auto`` (the
    cluster this machine's ``ray start`` joined) is left to Ray."""
    if address == "auto":
        return
    where = address.removeprefix("ray://")
    host, _, port = where.rpartition(":")
    if not host or not port.isdigit():
        raise ConfigError(f"--address {address!r} is not a Ray address: use {ADDRESS_FORMS}")
    try:
        socket.create_connection((host, int(port)), timeout=REACH_TIMEOUT_S).close()
    except OSError as exc:
        raise ConfigError(
            f"cannot reach the Ray cluster at {address} ({exc.strerror or exc}): check "
            f"--address ({ADDRESS_FORMS}) and that the cluster is up (ray start --head)"
        ) from None


@dataclass(frozen=True)
class RayCluster:
    """The backend :func:`~crosslight.experiment.scheduler.execute` opens: Ray at ``address``
    (``ray://host:10001``, ``host:6379`` or ``auto``), or a local Ray with ``plan.jobs``
    CPUs when ``None``. ``max_running``: at most this many tasks at once on a cluster
    (default: the cluster's CPUs)."""

    address: str | None = None
    max_running: int | None = None

    @contextlib.contextmanager
    def __call__(self, plan: ComparePlan) -> Iterator[RayBackend]:
        ray = require_ray()
        kept = {s: signal.getsignal(s) for s in STOP_SIGNALS}  # ray.init sets SIGTERM's
        try:
            if self.address is None:
                ray.init(
                    address="local",
                    num_cpus=plan.jobs,
                    include_dashboard=False,
                    object_store_memory=LOCAL_OBJECT_STORE_BYTES,
                    log_to_driver=False,
                    logging_level=logging.WARNING,
                )
                slots = plan.jobs
            else:
                try:
                    ray.init(
                        address=self.address, log_to_driver=False, logging_level=logging.WARNING
                    )
                except (ConnectionError, ValueError, RuntimeError) as exc:
                    raise ConfigError(
                        f"cannot use the Ray cluster at {self.address}: {error_line(exc)}"
                    ) from None
                cpus = int(ray.cluster_resources().get("CPU", 1))
                slots = max(1, min(cpus, self.max_running or cpus))
            for s, handler in kept.items():
                signal.signal(s, handler)
            backend = RayBackend(ray, plan.out, slots)
            try:
                yield backend
            finally:
                backend.stop()
        finally:
            ray.shutdown()

    def describe(self, plan: ComparePlan, runs: int) -> str:
        if self.address is None:
            return f"Ray tasks on a local Ray, {min(plan.jobs, runs)} at once"
        most = f", at most {self.max_running} at once" if self.max_running else ""
        return f"Ray tasks on the cluster at {self.address}{most}"


def task_options(settings: RunSettings) -> dict[str, Any]:
    """Ray options of one run's task (on top of the task's ``max_calls=1``). One CPU per run,
    a parallel training included: its days are tasks of their own (:class:`RayTrainingPool`)
    and its own task holds no CPU while it waits for them."""
    del settings
    return {"num_cpus": 1, "max_retries": 0}


class RayTrainingPool:
    """The days of a parallel-training round as Ray tasks (the runner's
    :class:`~crosslight.experiment.training_pool.TrainingPool`): used inside a run's task,
    where ``ray`` is already connected. Each day's task runs in a fresh worker process
    (``max_calls=1``: libsumo holds one simulation per process) with the driver's context."""

    kind = "ray tasks"

    def __init__(self, ray: Any, registered: bytes, driver: tuple[str, list[str]]) -> None:
        self.ray = ray
        self.registered = registered
        self.driver = driver
        self.task = ray.remote(max_calls=1)(training_day_task)

    def map(self, fn: Callable[[Job], Outcome], jobs: Sequence[Job]) -> list[Outcome]:
        options = {"num_cpus": 1, "max_retries": 0}
        refs = [
            self.task.options(**options).remote(fn, job, self.registered, self.driver)
            for job in jobs
        ]
        outcomes: list[Outcome] = []
        for ref in refs:  # in job order; every day's task has ended once ray.get returns
            try:
                outcome, error = self.ray.get(ref)
            except self.ray.exceptions.RayError as exc:  # its worker died
                error = _ray_error_line(exc)
            if error:
                for other in refs:  # the round is lost: stop the other days
                    with contextlib.suppress(Exception):
                        self.ray.cancel(other, force=True)
                raise TrainingWorkerError(f"a training day failed: {error}")
            outcomes.append(outcome)
        return outcomes


def _ray_error_line(exc: Exception) -> str:
    """One line for a task whose worker died or was cancelled (Ray's messages run over many
    lines)."""
    lines = str(exc).strip().splitlines()
    first = " ".join(lines[0].split()) if lines else ""
    return f"Ray task failed: {type(exc).__name__}: {first}"


def _enter_driver_dir(driver: tuple[str, list[str]]) -> None:
    """A spawned child's view of the driver's files: its working directory (relative paths of
    the plan: ``--out``, policies) and its ``sys.path`` entries (appended: on a cluster the
    node's own packages win)."""
    cwd, path = driver
    with contextlib.suppress(OSError):
        os.chdir(cwd)
    sys.path.extend(p for p in path if p not in sys.path and os.path.isdir(p))


def _restore_driver_registry(registered: bytes) -> None:
    """The driver's registered controllers (once its modules can be found)."""
    entries: dict[str, ControllerEntry] = pickle.loads(registered)  # our own, from the driver
    restore_registered(entries)


def training_day_task(
    fn: Callable[[Job], Outcome], job: Job, registered: bytes, driver: tuple[str, list[str]]
) -> tuple[Outcome | None, str]:
    """Body of one training day's Ray task: ``(its outcome, "")`` or ``(None, error line)``."""
    try:
        _enter_driver_dir(driver)
        _restore_driver_registry(registered)
        return fn(job), ""
    except Exception as exc:
        return None, error_line(exc)


class RayBackend:
    """Submits runs as Ray tasks and collects how they end (see the module's docstring)."""

    def __init__(self, ray: Any, out: Path, slots: int) -> None:
        self.ray = ray
        self.out = out
        self._slots = slots
        self.task = ray.remote(max_calls=1)(run_task)
        self.running: dict[Any, RunSettings] = {}  # ObjectRef → its run
        self.registered = pickle.dumps(registered_entries())
        self.driver = (os.getcwd(), list(sys.path))

    @property
    def slots(self) -> int:
        return self._slots

    def start(self, settings: RunSettings) -> None:
        ref = self.task.options(**task_options(settings)).remote(
            settings, self.out, self.registered, self.driver
        )
        self.running[ref] = settings

    def wait(self, timeout_s: float) -> list[BackendEvent]:
        if not self.running:
            return []
        refs = list(self.running)
        ready, _ = self.ray.wait(refs, num_returns=1, timeout=timeout_s)
        if ready:
            ready, _ = self.ray.wait(refs, num_returns=len(refs), timeout=0)
        return [self._ended(ref) for ref in ready]

    def _ended(self, ref: Any) -> Ended:
        settings = self.running.pop(ref)
        try:
            host, error = self.ray.get(ref)
        except self.ray.exceptions.RayError as exc:  # the worker died, or was cancelled
            return Ended(settings, _ray_error_line(exc))
        if error or job_finished(self.out, settings):
            return Ended(settings, error)
        return Ended(
            settings,
            f"the run finished on Ray node {host}, but its folder is not in {self.out.resolve()} "
            "here: "
            "on a Ray cluster, --out must be a folder that this machine and every node share "
            "(e.g. NFS)",
        )

    def stop(self) -> list[RunSettings]:
        stopped = list(self.running.values())
        for ref in self.running:
            with contextlib.suppress(Exception):  # it may have ended meanwhile
                self.ray.cancel(ref, force=True)
        if self.running:  # wait for the kills, so no task writes after we return
            self.ray.wait(list(self.running), num_returns=len(self.running), timeout=10)
        self.running.clear()
        return stopped


def run_task(
    settings: RunSettings, out: Path, registered: bytes, driver: tuple[str, list[str]]
) -> tuple[str, str]:
    """Body of one run's Ray task: ``(this node's host name, an error line or "")``.

    ``driver``: the driver's working directory and ``sys.path``, taken on first (this worker
    runs one task only). ``registered``: the driver's
    :func:`~crosslight.control.registry.register` calls, pickled there and unpickled here once
    the driver's modules can be found.
    """
    host = socket.gethostname()
    _enter_driver_dir(driver)
    if not store.runs_dir(out).is_dir():
        return host, (
            f"results folder {Path(out).resolve()} not found on Ray node {host}: on a Ray "
            "cluster, --out must be a folder that the driver and every node share (e.g. NFS)"
        )
    from crosslight.experiment.runner import run

    try:
        _restore_driver_registry(registered)
        pool = None
        if settings.role == "train" and settings.train_workers > 1:
            import ray

            pool = RayTrainingPool(ray, registered, driver)
        run(settings, out, pool=pool)
    except Exception as exc:
        with contextlib.suppress(OSError):
            store.atomic_write_text(store.failed_log(out, settings.run_id), traceback.format_exc())
        return host, error_line(exc)
    return host, ""
