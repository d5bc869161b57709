"""`compare`'s progress: k/N, elapsed and ETA, on a terminal and in a log file."""

from __future__ import annotations

import io
import re

from rich.console import Console

from crosslight.cli_compare import Eta, RichDisplay, duration_text
from crosslight.experiment.runner import RunSettings, StepProgress


class FakeClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def _runs() -> list[RunSettings]:
    return [RunSettings(controller="fixed-4", seed=s, duration_s=100) for s in (1, 2)]


def _drive(console: Console) -> None:
    clock = FakeClock()
    runs = _runs()
    display = RichDisplay(runs, console=console, clock=clock)
    with display:
        display.started(runs[0])
        clock.now += 5
        display.progressed(runs[0], StepProgress(0, 0, 50.0, 100.0, 10, 3, 1))
        clock.now += 5
        display.finished(runs[0])
        display.started(runs[1])
        clock.now += 10
        display.finished(runs[1])


def test_redirected_output_has_one_line_per_run_with_count_elapsed_and_eta() -> None:
    out = io.StringIO()
    _drive(Console(file=out, force_terminal=False, width=200))
    lines = [line for line in out.getvalue().splitlines() if "done" in line]
    one, two = (r.run_id for r in _runs())
    assert one.startswith("grid_fixed-4_high_s1_d100_t0_")
    assert lines == [
        f"[1/2] done {one} (elapsed 10s, ETA 10s)",
        f"[2/2] done {two} (elapsed 20s, ETA 0s)",
    ]
    assert "\x1b[" not in out.getvalue()  # no terminal control codes in a log
    assert "━" not in out.getvalue()  # nor the bars' last frame at the end


def test_terminal_shows_bar_with_count_and_eta() -> None:
    out = io.StringIO()
    _drive(Console(file=out, force_terminal=True, width=200))
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", out.getvalue())
    assert f"[1/2] done {_runs()[0].run_id}" in text
    assert re.search(r"runs .*2/2 ETA 0s", text), text


def test_eta_counts_simulated_seconds_not_runs() -> None:
    clock = FakeClock()
    eta = Eta(clock)
    eta.add(300.0)  # a learner: 2 training days + the measured day
    eta.add(100.0)
    assert eta.remaining_s() is None
    clock.now += 30
    eta.finish("short", 100.0)
    assert eta.remaining_s() == 90.0  # 100 of 400 s in 30 s: 300 s left take 90 s
    eta.progress("long", 200.0)
    assert eta.remaining_s() == 10.0
    assert [duration_text(s) for s in (None, 42, 185, 3725)] == ["?", "42s", "3m05s", "1h02m"]


def test_a_training_run_counts_its_days_and_a_run_its_measured_day_too() -> None:
    train = RunSettings(controller="maql", duration_s=100, train_days=2, role="train")
    measured = RunSettings(controller="maql", duration_s=100, train_days=2)
    display = RichDisplay([train, measured], console=Console(file=io.StringIO()))
    for settings, shown in ((train, "day 2/2 "), (measured, "day 2/3 ")):
        display.started(settings)
        display.progressed(settings, StepProgress(1, 2, 50.0, 100.0, 10, 3, 1))
        task = display.progress.tasks[display.tasks[settings.run_id]]
        assert str(task.fields["status"]).startswith(shown)
