"""The persons of the user's route files are a study's pedestrians: one rate, ``files``.

Before, ``compare`` ran such files at high, medium and low alike: three identical studies
under three names (and three trainings of every learner), a report with three columns of
the same people."""

from __future__ import annotations

from pathlib import Path

import pytest

from crosslight.errors import ConfigError
from crosslight.experiment.checks import DEFAULT_PED_RATES, ped_rate_for, ped_rates_for
from crosslight.scenarios.base import PedRate
from crosslight.scenarios.user_demand import UserDemand

CARS = '<flow id="f" begin="0" end="60" number="5" from="a" to="b"/>'
WALKERS = '<personFlow id="w" begin="0" end="60" number="5"><walk from="a" to="b"/></personFlow>'


def _demand(tmp_path: Path, body: str) -> UserDemand:
    path = tmp_path / "r.rou.xml"
    path.write_text(f"<routes>{body}</routes>")
    return UserDemand(routes=(path,))


def test_persons_in_the_route_files_make_the_one_rate_files(tmp_path: Path) -> None:
    people = _demand(tmp_path, CARS + WALKERS)
    assert people.holds_persons
    assert ped_rates_for("grid", None, people) == (PedRate.FILES,)
    assert ped_rates_for("grid", ["files"], people) == (PedRate.FILES,)
    assert ped_rate_for("grid", None, people) is PedRate.FILES
    assert PedRate.FILES.ratio == 0.0  # none generated beside them


@pytest.mark.parametrize("given", [["high"], ["high", "low"], ["none"], ["files", "medium"]])
def test_a_rate_beside_the_route_files_persons_is_refused(tmp_path: Path, given: list[str]) -> None:
    people = _demand(tmp_path, CARS + WALKERS)
    with pytest.raises(ConfigError, match="hold persons, and they are the pedestrians"):
        ped_rates_for("grid", given, people)
    if given[0] != "files":
        with pytest.raises(ConfigError, match="leave --ped-rate out"):
            ped_rate_for("grid", given[0], people)


def test_files_without_persons_is_refused(tmp_path: Path) -> None:
    cars = _demand(tmp_path, CARS)
    assert not cars.holds_persons
    for demand in (cars, None):
        with pytest.raises(ConfigError, match="files takes the pedestrians from --routes"):
            ped_rates_for("grid", ["files"], demand)
    assert ped_rates_for("grid", None, cars) == DEFAULT_PED_RATES  # generated, as before
    assert ped_rate_for("grid", None, cars) is PedRate.HIGH
    assert ped_rates_for("grid", ["low", "low"], cars) == (PedRate.LOW,)


def test_an_empty_list_of_rates_is_refused() -> None:
    with pytest.raises(ConfigError, match="--ped-rates is empty"):
        ped_rates_for("grid", [])
