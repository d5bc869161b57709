"""The controllers' options: one model is the defaults, the help and the validation of
`run`, `compare`, experiment files and the API; a bad value fails before any work."""

from __future__ import annotations

import dataclasses
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest

from crosslight.control.options import (
    ControllerOptions,
    LearnerOptions,
    SignalOptions,
    build_options,
    option_specs,
)
from crosslight.errors import ConfigError


def test_the_defaults_are_the_models() -> None:
    options = build_options({})
    assert options == ControllerOptions()
    assert options.actions == 4 and options.exploration == "eps" and options.epsilon == 0.3
    fields = {f.name for f in dataclasses.fields(ControllerOptions)}
    families = {f.name for family in (SignalOptions, LearnerOptions)
                for f in dataclasses.fields(family)}  # fmt: skip
    assert fields == families


def test_text_options_are_checked_and_read_typed() -> None:
    options = build_options(weights="0.5,0.25,0.25", state_bins="0,1,3", actions="program")
    assert options.actions is None
    assert options.reward_weights.w1 == 0.5
    assert options.vehicle_bins == (0.0, 1.0, 3.0)
    assert build_options(epsilon_final=-1).epsilon_final is None  # negative: ε constant


@pytest.mark.parametrize(
    ("values", "words"),
    [
        ({"exploration": "foo"}, ("--exploration", "foo", "eps")),
        ({"epsilon": 1.5}, ("--epsilon", "[0, 1]")),
        ({"epsilon": "often"}, ("--epsilon", "often")),
        ({"gamma": 1.0}, ("--gamma", "[0, 1)")),
        ({"decision_interval": 0}, ("--decision-interval", "1 s")),
        ({"backoff": -1}, ("--backoff", "0 or more")),
        ({"weights": "1,2"}, ("--weights", "three numbers")),
        ({"state_bins": "a,b"}, ("--state-bins", "a,b")),
        ({"pressure_edges": "x"}, ("--pressure-edges",)),
        ({"learner_state": "deep"}, ("--learner-state", "compact", "queues")),
        ({"actions": 5}, ("--actions", "4, 6, 8 or program")),
        ({"temperature": 0}, ("--temperature",)),
        ({"no_such_option": 1}, ("no_such_option", "epsilon")),
    ],
)
def test_a_bad_value_is_one_config_error_naming_the_option(
    values: dict[str, object], words: tuple[str, ...]
) -> None:
    with pytest.raises(ConfigError) as info:
        build_options(values)
    message = str(info.value)
    assert "\n" not in message
    for word in words:
        assert word in message, message


def test_run_and_compare_offer_every_option_with_the_models_defaults() -> None:
    from crosslight.cli import run_command
    from crosslight.cli_compare import compare_command

    shown = [s for s in option_specs() if not s.hidden]
    for command in (run_command, compare_command):
        parameters = inspect.signature(command).parameters
        for spec in shown:
            assert spec.field in parameters, (command.__name__, spec.field)
            default = parameters[spec.field].default
            assert default == ("program" if spec.default is None and spec.text else
                               str(spec.default) if spec.text else spec.default)  # fmt: skip


@pytest.mark.parametrize("command", ["run", "compare"])
@pytest.mark.parametrize("option", [("--exploration", "foo"), ("--epsilon", "2")])
def test_a_bad_option_fails_before_any_network_or_demand_is_built(
    tmp_path: Path, command: str, option: tuple[str, str]
) -> None:
    cache, out = tmp_path / "cache", tmp_path / "out"
    cache.mkdir()
    proc = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", command, "--scenario", "grid",
         "--out", str(out), *option],
        capture_output=True, text=True, check=False,
        env=dict(os.environ, CROSSLIGHT_CACHE=str(cache)),
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {option[0]}"), proc.stderr
    assert "Traceback" not in proc.stderr
    assert list(cache.iterdir()) == []  # no network generated, no demand
    assert not out.exists()
