"""The Python API: the same code paths as the ``crosslight`` command line, results as pandas
data frames. Everything here is also exported from :mod:`crosslight` itself.

- :func:`load_scenario`: a scenario's files for one pedestrian rate and seed;
  :func:`load_network` and :func:`action_sets`: its intersections and their action sets;
- :func:`run`: one controller, one run folder, read back as a :class:`RunResult`;
- :func:`compare`: several controllers × rates × seeds in parallel processes, a
  :class:`Comparison` (``summary.csv`` as a data frame, and the report).
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, TypeVar, cast

import pandas as pd

from crosslight.control.actions import ActionSet, build_action_set
from crosslight.control.options import ControllerOptions, learner_fields, parse_actions
from crosslight.control.registry import refuse_learner_options, resolve_factory
from crosslight.control.timing import DEFAULT_PED_MAX_WAIT_S, parse_timing
from crosslight.errors import ConfigError
from crosslight.experiment import store
from crosslight.experiment.backends import open_backend
from crosslight.experiment.checks import (
    check_cache_writable,
    check_run_inputs,
    existing_run_note,
    ped_rate_for,
)
from crosslight.experiment.metrics import RunMetrics, compute_run_metrics
from crosslight.experiment.plan import ComparePlan, PlanRequest, make_plan, parse_list
from crosslight.experiment.runner import ProgressFn, RunSettings, run_dir
from crosslight.experiment.runner import run as run_settings
from crosslight.experiment.scheduler import CompareOutcome, execute
from crosslight.experiment.summary import summarise_runs
from crosslight.experiment.trips import read_trips
from crosslight.model.build import build_network_model
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import DemandSpec, PedRate, Scenario, ScenarioSource
from crosslight.scenarios.registry import get_source
from crosslight.scenarios.user_demand import UserDemand, with_user_demand

# The checks the API shares with the command line name its flags; a Python caller is told
# the argument instead ("add force=True", not "add --force").
_ARGUMENTS: dict[str, str] = {
    "--force": "force=True",
    "--duration": "duration_s",
    "--eval": "evals",
}
_FLAG = re.compile(r"(?<![\w-])--([a-z][a-z0-9-]*)(?![\w.-])")


def _in_python_words(message: str) -> str:
    """``message`` with each command-line flag named as the API's argument (or option)."""
    return _FLAG.sub(lambda m: _ARGUMENTS.get(m.group(0), m.group(1).replace("-", "_")), message)


_F = TypeVar("_F", bound=Callable[..., Any])


def _python_errors(function: _F) -> _F:
    """Re-raise a :class:`ConfigError` of ``function`` in the API's words."""

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return function(*args, **kwargs)
        except ConfigError as exc:
            raise ConfigError(_in_python_words(str(exc))) from None

    return cast(_F, wrapper)


def scenario_source(
    name: str = "grid",
    *,
    routes: Sequence[str | Path] | None = None,
    counts: str | Path | None = None,
) -> ScenarioSource:
    """The scenario family ``name`` (as ``--scenario``), with your own vehicle demand if
    ``routes`` (SUMO route files) or ``counts`` (a ``begin,end,edge,count`` CSV) is given."""
    return with_user_demand(get_source(name), UserDemand.from_options(routes, counts))


@_python_errors
def load_scenario(
    name: str = "grid",
    *,
    ped_rate: str | PedRate | None = None,
    seed: int = 1,
    duration_s: int = 3600,
    demand_scale: float = 1.0,
    routes: Sequence[str | Path] | None = None,
    counts: str | Path | None = None,
) -> Scenario:
    """Build (or find in the cache) scenario ``name`` for one pedestrian rate and seed.

    ``ped_rate`` defaults to ``high`` (``none`` on vehicle-only maps). The result names its
    SUMO files (``net_file``, ``route_files``) and what the report says about it
    (``description``, ``attribution``).
    """
    user = UserDemand.from_options(_paths(routes), counts)
    source = with_user_demand(get_source(name), user)
    rate = ped_rate_for(name, ped_rate, user)
    return source.materialise(DemandSpec(rate, seed, duration_s, demand_scale))


def load_network(name: str = "grid") -> NetworkModel:
    """The intersection model of scenario ``name``: every signalised intersection's
    approaches, crosswalks, signal links and neighbours (what ``scenario show`` prints)."""
    return build_network_model(get_source(name).network())


def action_sets(network: NetworkModel, actions: str | int = 4) -> dict[str, ActionSet]:
    """Each intersection's action set, as the runner builds them for ``--actions``."""
    n_actions = parse_actions(actions)
    return {tls: build_action_set(network[tls], n_actions) for tls in network.ids}


@dataclass(frozen=True)
class RunResult:
    """A finished run folder, read back on demand."""

    folder: Path

    @cached_property
    def meta(self) -> dict[str, Any]:
        """``run.json``: settings, versions, shield audit."""
        return store.read_record(self.folder).as_dict()

    @cached_property
    def metrics(self) -> RunMetrics:
        """The run's row of ``summary.csv`` as a typed record."""
        return compute_run_metrics(self.folder)

    @property
    def summary(self) -> pd.Series:
        """The run's row of ``summary.csv`` (columns: README, "Outputs")."""
        return pd.Series(self.metrics.as_row())

    @property
    def timeseries(self) -> pd.DataFrame:
        """Per step and intersection: ``time``, ``tls_id``, ``veh_queue``, ``ped_waiting``,
        ``ped_crossing``, ``action``."""
        path = self.folder / store.TIMESERIES_PARQUET
        return pd.read_parquet(store.local_path(path), filesystem=store.local_files())

    @property
    def trips(self) -> pd.DataFrame:
        """One row per vehicle and person (:func:`crosslight.experiment.trips.read_trips`)."""
        record = self.meta  # an unfinished person's duration runs to the day's end
        end_s = float(record.get("begin_s", 0)) + float(record["duration_s"])
        return read_trips(self.folder / store.TRIPINFO_XML, end_s)

    @property
    def shield(self) -> dict[str, Any]:
        """The shield audit: ``overrides``, ``violations``, by reason and intersection."""
        audit: dict[str, Any] = self.meta["shield"]
        return audit


@_python_errors
def run(
    scenario: str = "grid",
    controller: str = "sumo-static",
    *,
    ped_rate: str | PedRate | None = None,
    seed: int = 1,
    duration_s: int = 3600,
    train_days: int = 0,
    out: str | Path = "results",
    force: bool = False,
    options: ControllerOptions | None = None,
    actions: str | int | None = None,
    timing: str = "mutcd",
    ped_max_wait_s: float | None = DEFAULT_PED_MAX_WAIT_S,
    routes: str | Path | Sequence[str | Path] | None = None,
    counts: str | Path | None = None,
    load_policy: str | Path | None = None,
    save_policy: str | Path | None = None,
    progress: ProgressFn | None = None,
) -> RunResult:
    """Run one controller as ``crosslight run`` does; return its folder ``OUT/runs/<run id>``.

    ``controller`` is a built-in name, ``module:Name`` or an entry-point name
    (:mod:`crosslight.control.registry`); ``options`` are the learners' and max-pressure's
    settings (``actions`` overrides ``options.actions``: 4, 6, 8 or ``"program"``).
    ``ped_rate`` defaults to ``high`` (``none`` on vehicle-only maps). ``ped_max_wait_s``:
    the shield's bound on a pedestrian's wait (``None``: no bound). A finished run is not
    run again unless ``force``; the inputs are checked as ``crosslight run`` checks them.
    """
    resolve_factory(controller)
    opts = options or ControllerOptions()
    if actions is not None:
        opts = replace(opts, actions=parse_actions(actions))
    _refuse_learner_options(controller, opts)
    user = UserDemand.from_options(_paths(routes), counts)
    settings = RunSettings(
        scenario=scenario,
        controller=controller,
        ped_rate=ped_rate_for(scenario, ped_rate, user),
        seed=seed,
        duration_s=duration_s,
        train_days=train_days,
        options=opts,
        timing=parse_timing(timing),
        ped_max_wait_s=ped_max_wait_s,
        load_policy=Path(load_policy) if load_policy is not None else None,
        save_policy=Path(save_policy) if save_policy is not None else None,
        user_demand=user,
    )
    get_source(scenario)  # an unknown scenario fails before anything is written
    out_dir = Path(out)
    check_run_inputs(settings, out_dir)
    with store.locked(out_dir):
        existing_run_note(settings, out_dir, force=force)
        return RunResult(run_settings(settings, out_dir, progress=progress))


def _refuse_learner_options(controller: str, options: ControllerOptions) -> None:
    """Learner options set (away from their defaults) for a built-in controller that does
    not learn are refused, as ``crosslight run`` refuses them."""
    default = ControllerOptions()
    changed = [f for f in learner_fields() if getattr(options, f) != getattr(default, f)]
    refuse_learner_options(controller, f"options {', '.join(changed)}" if changed else "")


@dataclass
class Comparison:
    """What :func:`compare` did: the plan, each run, ``summary.csv`` and the report."""

    plan: ComparePlan
    outcome: CompareOutcome
    summary_path: Path | None
    report_path: Path | None = None
    runs: list[RunResult] = field(default_factory=list)

    @property
    def summary(self) -> pd.DataFrame:
        """``summary.csv``: one row per finished run (empty if none finished)."""
        if self.summary_path is None:
            return pd.DataFrame()
        return pd.read_csv(self.summary_path)

    @property
    def failed(self) -> list[str]:
        """``run id: error`` of each failed run."""
        return [f"{f.run_id}: {f.error}" for f in self.outcome.failed]

    def timeseries(self) -> pd.DataFrame:
        """Every run's time series, with ``controller``, ``ped_rate`` and ``seed`` columns."""
        return self._stack(lambda r: r.timeseries)

    def trips(self) -> pd.DataFrame:
        """Every run's trips, with ``controller``, ``ped_rate`` and ``seed`` columns."""
        return self._stack(lambda r: r.trips)

    def _stack(self, frame: Callable[[RunResult], pd.DataFrame]) -> pd.DataFrame:
        parts = []
        for result in self.runs:
            df = frame(result)
            meta = result.meta
            df.insert(0, "seed", meta["seed"])
            df.insert(0, "ped_rate", meta["ped_rate"])
            df.insert(0, "controller", meta["controller"])
            parts.append(df)
        return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


@_python_errors
def compare(
    scenario: str = "grid",
    controllers: str | Sequence[str] | None = None,
    *,
    ped_rates: str | Sequence[str] | None = None,
    seeds: int | None = None,
    duration_s: int | None = None,
    train_days: int | None = None,
    jobs: int | None = None,
    preset: str = "paper",
    out: str | Path = "results",
    actions: str | int = 4,
    exploration: str = "eps",
    timing: str = "mutcd",
    ped_max_wait_s: float | None = DEFAULT_PED_MAX_WAIT_S,
    routes: str | Path | Sequence[str | Path] | None = None,
    counts: str | Path | None = None,
    evals: str = "frozen",
    train_runs: int | None = None,
    report: bool = True,
    options: Mapping[str, Any] | None = None,
    backend: str = "processes",
    address: str | None = None,
) -> Comparison:
    """Run an experiment as ``crosslight compare`` does (parallel, resumable) and write
    ``summary.csv`` and, if ``report``, ``report.md``/``report.html``.

    ``None`` means the preset's value (``paper``: 5,400 s days, 3 seeds, 5 training days, 3
    training runs; or ``demo``). ``evals``: how learners are measured, ``"frozen"`` (trained
    ``train_runs`` times, each frozen policy evaluated on every seed), ``"online"`` (the
    paper's protocol) or ``"frozen,online"``. Runs execute in spawned processes: a script
    calling this needs an ``if __name__ == "__main__":`` guard. ``options``: any other
    controller option by name, as ``crosslight run`` takes them (e.g. ``{"epsilon": 0.1}``;
    :class:`~crosslight.control.options.ControllerOptions`). ``backend="ray"``: the runs as
    Ray tasks (the ``ray`` extra), on a local Ray or the cluster at ``address``, as
    ``compare --backend ray --address`` does.
    """
    where = open_backend(backend, address, jobs)
    resolved = make_plan(
        PlanRequest(
            scenario=scenario,
            controllers=_names(controllers),
            ped_rates=_names(ped_rates),
            seeds=seeds,
            duration_s=duration_s,
            train_days=train_days,
            jobs=jobs,
            preset=preset,
            options={"actions": actions, "exploration": exploration, **(options or {})},
            timing=timing,
            ped_max_wait=ped_max_wait_s,
            out=Path(out),
            routes=_paths(routes) or [],
            counts=Path(counts) if counts is not None else None,
            evals=evals,
            train_runs=train_runs,
        )
    )
    plan = resolved.plan
    store.check_writable_folder(plan.out)
    check_cache_writable()
    plan.check_random_demand()
    with store.locked(plan.out):
        outcome = execute(plan, backend=where)
        finished = outcome.finished_runs()
        summary = summarise_runs(plan.out, [s.run_id for s in finished])
        result = Comparison(plan, outcome, summary.path)
        result.runs = [RunResult(run_dir(plan.out, s)) for s in finished]
        if report and summary.path is not None and not outcome.interrupted:
            from crosslight.report.build import build_report

            _md, html = build_report(plan.out)
            result.report_path = html
    return result


def _names(given: str | Sequence[str] | None) -> list[str] | None:
    """A list of names from a list, or from one string as the command line takes it
    (``"fixed-4"``, ``"fixed-4,max-pressure"``); None stays None (the default)."""
    if given is None:
        return None
    return parse_list(given) if isinstance(given, str) else list(given)


def _paths(given: str | Path | Sequence[str | Path] | None) -> list[str | Path] | None:
    """A list of files from a list or from one path (or one comma-separated string)."""
    if given is None:
        return None
    if isinstance(given, str | Path):
        return [given]
    return list(given)
