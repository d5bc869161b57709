"""The fault matrix: every fault kind × controller × seed against the same fault-free run.

``crosslight faults`` runs, on one scenario and pedestrian rate, every controller on seeds
1..N without faults and once per fault (one fault at a time), and writes ``faults.csv``:
one row per fault, controller and seed with the degradation of the combined waiting
(vehicle mean + pedestrian mean per trip) against the fault-free run of the same
controller and seed, the safety counters and whether the run aborted.

Learners are measured as ``compare`` measures them (``--eval frozen``): each is trained
once (``train_runs``) for ``train_days`` days on training seeds (100, ...) without faults,
and the frozen policy is evaluated on every seed with and without each fault, so the
degradation is the policy's, not a difference in training. Every run (fault-free ones
included) has the same watchdog, with an agent time budget so ``agent-hang`` is caught.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

from crosslight.control.failsafe import WatchdogSettings
from crosslight.errors import ConfigError
from crosslight.experiment import store
from crosslight.experiment.metrics import compute_run_metrics
from crosslight.experiment.plan import ComparePlan
from crosslight.experiment.runner import RunSettings, job_finished, run_dir
from crosslight.experiment.scheduler import CompareOutcome
from crosslight.faults.plan import FaultPlan, parse_fault

FAULTS_CSV = "faults.csv"
FAULT_COLUMNS = (
    "fault",
    "controller",
    "seed",
    "degradation_pct",
    "shield_violations",
    "monitor_latches",
    "aborted",
)
# The matrix: detector stuck / dropout on 30 % of the approaches, 30 % message loss,
# 5 s message delay, one agent throwing at every 100th decision; and noise and a hang.
DEFAULT_FAULTS = (
    "stuck-on:share=0.3",
    "stuck-off:share=0.3",
    "dropout:share=0.3,rate=0.5",
    "noise:share=0.3,rate=1",
    "message-loss:p=0.3",
    "message-delay:s=5",
    "agent-exception:every=100",
    "agent-hang:every=100,seconds=0.5",
)
MATRIX_BUDGET_S = 0.25  # the watchdog's budget per decide call in the matrix


@dataclass(frozen=True)
class FaultMatrixPlan(ComparePlan):
    """A :class:`ComparePlan` whose measured runs are repeated once per fault."""

    faults: tuple[FaultPlan, ...] = ()
    watchdog: WatchdogSettings = field(
        default_factory=lambda: WatchdogSettings(agent_budget_s=MATRIX_BUDGET_S)
    )

    detector_diagnostics: bool = True  # in every run, the fault-free ones too

    def clean_runs(self) -> list[RunSettings]:
        return [
            replace(r, watchdog=self.watchdog, detector_diagnostics=self.detector_diagnostics)
            for r in super().runs()
        ]

    def runs(self) -> list[RunSettings]:
        clean = self.clean_runs()
        return clean + [replace(r, faults=f) for f in self.faults for r in clean]


def parse_faults(items: list[str], seed: int = 0) -> tuple[FaultPlan, ...]:
    """One single-fault plan per item (flag spelling); duplicates kept once."""
    plans = {}
    for item in items:
        fault = parse_fault(item)
        plans[fault.label] = FaultPlan(faults=(fault,), seed=seed)
    if not plans:
        raise ConfigError("--faults is empty: give fault kinds like stuck-on,message-loss:0.3")
    return tuple(plans.values())


def fault_rows(plan: FaultMatrixPlan, outcome: CompareOutcome) -> pd.DataFrame:
    """``faults.csv``'s rows: degradation and safety counters of every faulted run."""
    failed = {f.run_id for f in outcome.failed} | {s.run_id for s in outcome.cancelled}
    clean = {_key(r): _measure(plan.out, r, failed) for r in plan.clean_runs()}
    rows: list[dict[str, Any]] = []
    for settings in plan.runs():
        if settings.faults is None:
            continue
        mine = _measure(plan.out, settings, failed)
        base = clean.get(_key(settings))
        degradation = float("nan")
        if mine["combined"] is not None and base is not None and base["combined"]:
            degradation = 100.0 * (mine["combined"] - base["combined"]) / base["combined"]
        rows.append(
            {
                "fault": settings.faults.label,
                "controller": settings.shown_as,
                "seed": settings.seed,
                "degradation_pct": round(degradation, 2),
                "shield_violations": mine["violations"],
                "monitor_latches": mine["latches"],
                "aborted": mine["aborted"],
                **{k: v for k, v in mine.items() if k.startswith("x_")},
            }
        )
    frame = pd.DataFrame(rows, columns=[*FAULT_COLUMNS, *_EXTRA])
    return frame


_EXTRA = ("x_detectors_failed", "x_agent_fallback_steps", "x_local_only_share", "x_combined_s")


def write_faults_csv(frame: pd.DataFrame, out: Path) -> Path:
    """``faults.csv`` with the issue's columns (the ``x_`` extras feed the report)."""
    path = out / FAULTS_CSV
    with store.atomic_path(path) as tmp:
        frame[list(FAULT_COLUMNS)].to_csv(tmp, index=False)
    with store.atomic_path(out / "faults_detail.csv") as tmp:
        frame.to_csv(tmp, index=False)
    return path


def _key(settings: RunSettings) -> tuple[str, int, str]:
    return (settings.shown_as, settings.seed, settings.trained_by)


def _measure(out: Path, settings: RunSettings, failed: set[str]) -> dict[str, Any]:
    empty: dict[str, Any] = {
        "combined": None, "violations": None, "latches": None, "aborted": True,
        "x_detectors_failed": None, "x_agent_fallback_steps": None,
        "x_local_only_share": None, "x_combined_s": None,
    }  # fmt: skip
    if settings.run_id in failed or not job_finished(out, settings):
        return empty
    folder = run_dir(out, settings)
    metrics = compute_run_metrics(folder)
    info = store.read_record(folder).as_dict()
    failsafe = info.get("failsafe") or {}
    # a run without pedestrian trips (a map without pedestrians) waits for vehicles only
    ped_wait = metrics.ped_wait_mean_s
    combined = metrics.veh_wait_mean_s + (0.0 if math.isnan(ped_wait) else ped_wait)
    stats = info.get("controller_stats") or {}
    return {
        "combined": combined,
        "violations": int(metrics.shield_violations),
        "latches": monitor_latches(info),
        "aborted": False,
        "x_detectors_failed": int((failsafe.get("detectors") or {}).get("failed", 0)),
        "x_agent_fallback_steps": int((failsafe.get("agents") or {}).get("fallback_steps", 0)),
        "x_local_only_share": stats.get("local_only_share"),
        "x_combined_s": round(combined, 3),
    }


def monitor_latches(info: dict[str, Any]) -> int:
    """Intersections the signal monitor latched in a run (``run.json`` → ``monitor`` →
    ``latches``; the shield audit's ``latched`` list in runs written before the monitor)."""
    monitor = info.get("monitor") or {}
    if isinstance(monitor.get("latches"), list):
        return len(monitor["latches"])
    shield = info.get("shield") or {}
    latched = shield.get("latched") or []
    return len(latched) if isinstance(latched, list) else int(latched)
