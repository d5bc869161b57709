"""The report's fault section, from ``faults.csv`` (``crosslight faults``)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from crosslight.report.blocks import Block, Heading, Paragraph, Table

FAULTS_DETAIL_CSV = "faults_detail.csv"  # faults.csv plus the x_ columns


def faults_section(results_dir: Path) -> list[Block]:
    """Per fault kind and controller: degradation against the fault-free run and the safety
    counters; nothing if the folder holds no fault matrix."""
    path = results_dir / FAULTS_DETAIL_CSV
    if not path.is_file():
        path = results_dir / "faults.csv"
    if not path.is_file():
        return []
    frame = pd.read_csv(path)
    if frame.empty:
        return []
    rows = []
    for (fault, controller), group in frame.groupby(["fault", "controller"], sort=False):
        deg = group["degradation_pct"].dropna()
        spread = f" ({deg.min():+.1f} … {deg.max():+.1f})" if len(deg) > 1 else ""
        rows.append(
            (
                str(fault),
                str(controller),
                str(len(group)),
                f"{deg.mean():+.1f}{spread}" if len(deg) else "–",
                _total(group, "shield_violations"),
                _total(group, "monitor_latches"),
                str(int(group["aborted"].astype(bool).sum())),
                _mean(group, "x_detectors_failed"),
                _mean(group, "x_agent_fallback_steps"),
            )
        )
    return [
        Heading(2, "Faults"),
        Paragraph(
            "Each fault injected alone into the same runs as the fault-free ones above (same "
            "controller, seed and, for learners, the same frozen policy). Degradation: the "
            "combined waiting (vehicle mean + pedestrian mean per trip) against the "
            "fault-free run of the same controller and seed, in percent (mean over seeds, "
            "range in brackets; negative: waiting fell). Violations and latches must be 0 and "
            "no run may abort. Detectors failed (mean per run): detectors the diagnostics "
            "declared failed (each then places a constant call); fallback steps (mean per "
            "run): intersection-steps on the fallback plan after an agent failure. Message "
            "faults change nothing for a "
            "controller that exchanges no messages."
        ),
        Table(_HEADER, tuple(rows)),
    ]


_HEADER = (
    "fault", "controller", "runs", "degradation %", "violations", "latches", "aborted",
    "detectors failed", "fallback steps",
)  # fmt: skip


def _total(group: pd.DataFrame, column: str) -> str:
    values = group[column].dropna()
    return str(int(values.sum())) if len(values) else "–"


def _mean(group: pd.DataFrame, column: str) -> str:
    if column not in group:
        return "–"
    values = group[column].dropna()
    if not len(values):
        return "–"
    mean = float(values.mean())  # a count per run: whole where the runs agree on it
    return f"{mean:.0f}" if mean.is_integer() else f"{mean:.1f}"
