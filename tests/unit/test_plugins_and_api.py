"""Controllers from outside crosslight (module:Name, entry points) and the public API's
names: exported lazily, each documented, each in docs/api.md."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import crosslight
from crosslight.control.base import Controller
from crosslight.control.options import ControllerOptions
from crosslight.control.registry import (
    is_controller,
    make_controller,
    resolve_factory,
)
from crosslight.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]


class _NoOptions:
    name = "no-options"
    drives_signals = True

    def reset(self, network: object, action_sets: object, seed: int) -> None:
        del network, action_sets, seed

    def decide(self, time: float, observations: object) -> dict[str, int]:
        del time, observations
        return {}

    def end_day(self) -> None:
        return None


class _WithOptions(_NoOptions):
    def __init__(self, options: ControllerOptions) -> None:
        self.options = options


def _not_a_controller(options: ControllerOptions) -> object:
    del options
    return object()


def test_module_name_resolves_classes_with_and_without_options() -> None:
    here = __name__
    made = make_controller(f"{here}:_NoOptions")
    assert isinstance(made, Controller)
    with_options = make_controller(f"{here}:_WithOptions", ControllerOptions(actions=8))
    assert isinstance(with_options, _WithOptions) and with_options.options.actions == 8
    assert is_controller(f"{here}:_WithOptions")


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("no_such_module_xyz:Agent", "cannot import"),
        (f"{__name__}:Missing", "has no"),
        (f"{__name__}:_not_a_controller", "lacks the Controller protocol"),
        ("not-a-controller", "unknown controller"),
        (":Agent", "module:Name"),
    ],
)
def test_bad_plugin_names_are_one_config_error(name: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        make_controller(name)
    assert not is_controller(name) or message == "lacks the Controller protocol"


def test_builtin_names_still_resolve() -> None:
    assert resolve_factory("max-pressure") is resolve_factory("max-pressure")


def test_cli_run_rejects_an_unknown_plugin_in_one_line() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", "from crosslight.cli import main; main()", "run",
         "--controller", "nowhere_mod:Agent", "--duration", "10"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: controller 'nowhere_mod:Agent': cannot import")
    assert len(proc.stderr.strip().splitlines()) == 1


def test_public_names_are_exported_documented_and_listed() -> None:
    from crosslight import _EXPORTS

    assert sorted(crosslight.__all__) == sorted(["__version__", *_EXPORTS])
    api_page = (REPO / "docs" / "api.md").read_text(encoding="utf-8")
    for name in _EXPORTS:
        value = getattr(crosslight, name)
        assert (value.__doc__ or "").strip(), f"{name} has no docstring"
        assert f"| `{name}` |" in api_page, f"docs/api.md does not list {name}"
    with pytest.raises(AttributeError):
        _ = crosslight.no_such_name


def test_import_crosslight_stays_light() -> None:
    code = (
        "import sys, crosslight\n"
        "heavy = [m for m in ('libsumo', 'traci', 'pandas', 'matplotlib', 'pettingzoo') "
        "if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "assert 'run' in dir(crosslight)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_api_takes_one_string_where_it_takes_a_list(tmp_path: Path) -> None:
    """One name or one path, as the command line takes them, not split into letters."""
    gone = tmp_path / "mine.rou.xml"
    with pytest.raises(ConfigError, match=r"demand file .*mine\.rou\.xml not found"):
        crosslight.run("grid", "sumo-static", routes=str(gone), out=tmp_path / "a")
    with pytest.raises(ConfigError, match="'no-such-controller'"):
        crosslight.compare("grid", "no-such-controller", out=tmp_path / "b")
    with pytest.raises(ConfigError, match="'extreme'"):
        crosslight.compare("grid", "fixed-4,max-pressure", ped_rates="extreme", out=tmp_path)


def test_api_errors_name_the_python_arguments_not_the_flags(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="leave train_days out") as caught:
        crosslight.run("grid", "max-pressure", train_days=1, out=tmp_path)
    assert "--" not in str(caught.value)
    with pytest.raises(ConfigError, match="duration_s must be"):
        crosslight.run("grid", "fixed-4", duration_s=0, out=tmp_path)


def test_the_api_refuses_learner_options_for_a_controller_that_does_not_learn(
    tmp_path: Path,
) -> None:
    import crosslight

    with pytest.raises(ConfigError, match="options epsilon: learner options, and fixed-4"):
        crosslight.run("grid", "fixed-4", options=crosslight.ControllerOptions(epsilon=0.1),
                       duration_s=60, out=tmp_path)  # fmt: skip
    assert not any(tmp_path.iterdir())  # refused before anything was written
