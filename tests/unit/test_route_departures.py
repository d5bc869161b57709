"""Counting a route file's departures before the day's end (run.json's veh_loaded, ped_loaded)."""

from __future__ import annotations

from pathlib import Path

import pytest

from crosslight.scenarios.routes import count_departures


def _routes(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "r.rou.xml"
    path.write_text(f"<routes>{body}</routes>")
    return path


@pytest.mark.parametrize(
    ("flow", "before_600"),
    [
        ('begin="0" end="1200" number="12"', 6),  # spread evenly: half before 600 s
        ('begin="0" end="1200" period="exp(0.1)"', 60),
        ('begin="0" end="1200" probability="0.05"', 30),
        ('begin="0" end="1200" vehsPerHour="360"', 60),
        ('begin="0" end="1200" period="10"', 60),
        ('begin="0:05:00" end="0:20:00" number="9"', 3),  # from 300 s: 300, 400, 500
        ('begin="700" end="1200" number="9"', 0),
    ],
)
def test_a_flows_departures_before_the_end_are_counted(
    tmp_path: Path, flow: str, before_600: int
) -> None:
    path = _routes(tmp_path, f'<flow id="f" {flow} from="a" to="b"/>')
    assert count_departures((path,), 0.0, 600.0) == (before_600, 0)


def test_vehicles_and_persons_count_by_their_departure(tmp_path: Path) -> None:
    path = _routes(
        tmp_path,
        '<vehicle id="v" depart="00:09:59"><route edges="a"/></vehicle>'
        '<trip id="t" depart="600" from="a" to="b"/>'
        '<trip id="x" depart="triggered" from="a" to="b"/>'
        '<person id="p" depart="10"><walk edges="a"/></person>'
        '<personFlow id="pf" begin="0" end="600" number="4"><walk edges="a"/></personFlow>',
    )
    # v (599 s) and the triggered trip count; t departs at the end; p and the person flow's 4
    assert count_departures((path,), 0.0, 600.0) == (2, 5)


def test_what_departs_before_the_day_begins_is_not_loaded(tmp_path: Path) -> None:
    """SUMO discards departures before --begin: they are not the day's demand."""
    path = _routes(
        tmp_path,
        '<trip id="early" depart="25199" from="a" to="b"/>'
        '<trip id="first" depart="25200" from="a" to="b"/>'
        '<flow id="f" begin="25000" end="25400" number="4" from="a" to="b"/>'  # 25000..25300
        '<person id="p" depart="100"><walk edges="a"/></person>',
    )
    assert count_departures((path,), 25_200.0, 26_100.0) == (1 + 2, 0)
