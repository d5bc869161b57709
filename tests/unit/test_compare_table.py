"""compare's closing table: waiting per controller and rate, latched runs marked."""

from __future__ import annotations

import dataclasses
import io
from typing import Any

import pytest
from rich.console import Console

from crosslight import cli_compare
from crosslight.experiment.metrics import RunMetrics


def _metrics(controller: str, wait: float, latches: int = 0) -> RunMetrics:
    counts: dict[str, Any] = {
        f.name: 0 for f in dataclasses.fields(RunMetrics) if f.type in (int, float, "int", "float")
    }
    counts.update(veh_wait_mean_s=wait, ped_wait_mean_s=wait / 2, monitor_latches=latches, seed=1)
    return RunMetrics(run_id=f"{controller}_1", scenario="grid", controller=controller,
                      ped_rate="high", **counts)  # fmt: skip


def _printed(monkeypatch: pytest.MonkeyPatch, rows: list[RunMetrics]) -> str:
    out = io.StringIO()
    monkeypatch.setattr(cli_compare, "console", Console(file=out, width=120))
    cli_compare._print_waiting_table(rows)
    return out.getvalue()


def test_a_latched_controller_is_marked_with_a_note(monkeypatch: pytest.MonkeyPatch) -> None:
    text = _printed(monkeypatch, [_metrics("sumo-static", 4.0, latches=9), _metrics("maql", 9.0)])
    assert "4.0 / 2.0 (latched)" in text
    assert "9.0 / 4.5 " in text and "9.0 / 4.5 (latched)" not in text
    assert "(latched): the signal monitor latched intersections of these runs" in text


def test_without_a_latch_nothing_is_marked(monkeypatch: pytest.MonkeyPatch) -> None:
    assert "latched" not in _printed(monkeypatch, [_metrics("maql", 9.0)])
