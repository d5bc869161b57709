"""Experiment files for `crosslight compare --config`: read, checked, merged under the CLI."""

from __future__ import annotations

from pathlib import Path

import pytest

from crosslight.errors import ConfigError
from crosslight.experiment.plan import PlanRequest
from crosslight.experiment.study_file import apply_study, read_study


def test_a_study_file_is_read_with_paths_relative_to_it(tmp_path: Path) -> None:
    path = tmp_path / "study.toml"
    path.write_text(
        'scenario = "grid"\ncontrollers = ["fixed-4", "max-pressure"]\nped_rates = "high,low"\n'
        'seeds = 2\nduration = 600\nout = "res"\nroutes = ["mine.rou.xml"]\nactions = 8\n'
    )
    study = read_study(path)
    assert study["controllers"] == ["fixed-4", "max-pressure"]
    assert study["ped_rates"] == ["high", "low"]
    assert study["out"] == tmp_path / "res"
    assert study["routes"] == [str(tmp_path / "mine.rou.xml")]
    assert study["seeds"] == 2 and study["actions"] == 8
    assert study["scenario"] == "grid"  # a scenario's name stays a name


def test_a_network_file_scenario_is_relative_to_the_study_file(tmp_path: Path) -> None:
    path = tmp_path / "study.toml"
    path.write_text('scenario = "nets/mine.net.xml"\n')
    assert read_study(path)["scenario"] == str(tmp_path / "nets" / "mine.net.xml")
    path.write_text('scenario = "/elsewhere/mine.net.xml.gz"\n')
    assert read_study(path)["scenario"] == "/elsewhere/mine.net.xml.gz"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("scenaro = 'grid'\n", "unknown key"),
        ("seeds = '3'\n", "seeds must be int"),
        ("seeds = true\n", "seeds must be int"),
        ("controllers = [1, 2]\n", "list of strings"),
        ("scenario = \n", "not valid TOML"),
    ],
)
def test_bad_study_files_are_one_config_error(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "study.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        read_study(path)
    with pytest.raises(ConfigError, match=r"not found|No such file"):
        read_study(tmp_path / "missing.toml")


def test_explicit_cli_options_override_the_file(tmp_path: Path) -> None:
    path = tmp_path / "study.toml"
    path.write_text('scenario = "grid"\nseeds = 2\nduration = 600\ncontrollers = ["a", "b"]\n')
    cli = PlanRequest(scenario="", seeds=5, out=Path("x"))
    merged = apply_study(cli, read_study(path), explicit={"seeds"})
    assert merged.scenario == "grid" and merged.seeds == 5
    assert merged.duration_s == 600 and list(merged.controllers or ()) == ["a", "b"]
    assert merged.out == Path("x")


def test_controller_options_in_a_study_file_reach_the_plan_under_the_cli(tmp_path: Path) -> None:
    from crosslight.experiment.plan import make_plan

    path = tmp_path / "study.toml"
    path.write_text(
        'scenario = "grid"\ncontrollers = ["maql"]\ndecision_interval = 10\nepsilon = 0.2\n'
        "share = false\n"
    )
    cli = PlanRequest(scenario="", options={"epsilon": 0.1, "decision_interval_s": 5})
    merged = apply_study(cli, read_study(path), explicit={"epsilon"})
    options = make_plan(merged).plan.options
    assert options.decision_interval_s == 10  # from the file
    assert options.epsilon == 0.1  # given on the command line: wins
    assert options.share is False


def test_a_bad_controller_option_in_a_study_file_is_one_config_error(tmp_path: Path) -> None:
    from crosslight.experiment.plan import make_plan

    path = tmp_path / "study.toml"
    path.write_text('scenario = "grid"\ncontrollers = ["maql"]\nexploration = "sometimes"\n')
    with pytest.raises(ConfigError, match=r"--exploration.*sometimes"):
        make_plan(apply_study(PlanRequest(scenario=""), read_study(path), explicit=set()))


def test_a_study_file_saved_with_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    """Windows' Notepad may save UTF-8 with a byte-order mark; tomllib alone refuses it
    ("Invalid statement at line 1, column 1")."""
    path = tmp_path / "study.toml"
    path.write_bytes(b'\xef\xbb\xbfscenario = "grid"\nseeds = 2\n')
    assert read_study(path) == {"scenario": "grid", "seeds": 2}
