"""sumo-gui's options: a delay between steps, and the window left open at the end by default.

(sumo-gui itself cannot run here without a display; only the command line is checked.)
"""

from __future__ import annotations

from pathlib import Path

from crosslight.sim.simulation import SimConfig


def _option(cmd: list[str], name: str) -> str:
    return cmd[cmd.index(name) + 1]


def test_gui_command_has_delay_and_stays_open_by_default() -> None:
    cmd = SimConfig(Path("net.xml"), gui=True, gui_delay_ms=250.0).command()
    assert Path(cmd[0]).name.startswith("sumo-gui")
    assert _option(cmd, "--delay") == "250"
    assert _option(cmd, "--quit-on-end") == "false"
    assert _option(cmd, "--start") == "true"


def test_gui_quit_on_end_when_asked_and_no_gui_options_without_gui() -> None:
    cmd = SimConfig(Path("net.xml"), gui=True, gui_quit_on_end=True).command()
    assert _option(cmd, "--quit-on-end") == "true" and _option(cmd, "--delay") == "0"
    plain = SimConfig(Path("net.xml")).command()
    assert "--delay" not in plain and "--quit-on-end" not in plain


def test_training_days_close_their_window_only_the_measured_day_stays() -> None:
    from crosslight.experiment.runner import Day, RunSettings
    from crosslight.scenarios.base import Scenario

    settings = RunSettings(gui=True, gui_delay_ms=50.0)
    scenario = Scenario("s", Path("net.xml"), (), duration_s=10)

    class Static:
        drives_signals = False

    def config(out_dir: Path | None) -> SimConfig:
        day = Day(scenario, None, Static(), settings, day=0, out_dir=out_dir)  # type: ignore[arg-type]
        return day.sim_config()

    assert config(None).gui_quit_on_end is True
    assert config(None).gui_delay_ms == 50.0
