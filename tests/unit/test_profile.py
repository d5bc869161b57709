"""Hourly profiles from names and CSV files, and simulation windows."""

from __future__ import annotations

from pathlib import Path

import pytest

from crosslight.errors import ConfigError
from crosslight.scenarios.demand import PEMS_I280, DemandWindow, HourlyProfile, slice_rates
from crosslight.scenarios.profile import load_profile, parse_window

# Two stations, as in a Caltrans PeMS typical-weekday station export (one row per hour).
STATION_HEADER = (
    "year,station,route,direction,type,lanes,latitude,longitude,abs_pm,"
    "hour,median_flow,avg_flow,sd_flow,avg_speed,days_observed"
)


def _station_csv(tmp_path: Path, hours: range = range(24)) -> Path:
    lines = [STATION_HEADER]
    for station, base in ((400292, 100.0), (400414, 50.0)):
        for h in hours:
            flow = base * (h + 1)
            lines.append(
                f"2017.0,{station},280,S,ML,4.0,37.3,-121.9,7.1,{h}.0,{flow - 1},{flow},3.0,65.0,27"
            )
    path = tmp_path / "stations.csv"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_builtin_name_is_the_pems_i280_profile() -> None:
    profile = load_profile("pems-i280")
    assert profile is PEMS_I280
    assert profile.shares[9] == pytest.approx(6.67)
    assert sum(profile.shares) == pytest.approx(100.0, abs=0.1)


def test_station_rows_of_one_hour_are_summed_from_avg_flow(tmp_path: Path) -> None:
    profile = load_profile(str(_station_csv(tmp_path)))
    # avg_flow, not median_flow: 100(h+1) + 50(h+1)
    assert profile.shares[0] == pytest.approx(150.0)
    assert profile.shares[23] == pytest.approx(150.0 * 24)


def test_single_numeric_column_is_taken(tmp_path: Path) -> None:
    path = tmp_path / "p.csv"
    path.write_text("hour,I280_near_box_ML_2017\n" + "".join(f"{h},{h + 0.5}\n" for h in range(24)))
    assert load_profile(str(path)).shares[3] == pytest.approx(3.5)


def test_several_value_columns_need_a_choice(tmp_path: Path) -> None:
    path = tmp_path / "p.csv"
    path.write_text("hour,a_pct_2016,b_pct_2017\n" + "".join(f"{h},1,{h + 1}\n" for h in range(24)))
    with pytest.raises(ConfigError, match="--column"):
        load_profile(str(path))
    assert load_profile(str(path), column="b_pct_2017").shares[4] == pytest.approx(5.0)


def test_missing_hours_are_named(tmp_path: Path) -> None:
    path = _station_csv(tmp_path, hours=range(23))  # no hour 23
    with pytest.raises(ConfigError, match=r"hour\(s\) 23"):
        load_profile(str(path))


def test_bad_hour_and_missing_hour_column(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("hour,share\n" + "".join(f"{h},1\n" for h in range(23)) + "25,1\n")
    with pytest.raises(ConfigError, match="not a whole hour"):
        load_profile(str(bad))
    no_hour = tmp_path / "nohour.csv"
    no_hour.write_text("h,share\n0,1\n")
    with pytest.raises(ConfigError, match="no 'hour' column"):
        load_profile(str(no_hour))


def test_unknown_name_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="neither a built-in profile"):
        load_profile("no-such-profile")


def test_parse_window() -> None:
    assert parse_window("07:00-08:30") == DemandWindow(start_s=25200, duration_s=5400)
    assert parse_window(" 16:15 - 17:00 ") == DemandWindow(start_s=58500, duration_s=2700)
    # an end before the start is the next day: one hour across midnight
    assert parse_window("23:30-00:30") == DemandWindow(start_s=84600, duration_s=3600)
    assert parse_window("00:00-24:00") == DemandWindow(start_s=0, duration_s=86400)
    for bad in ("07:00", "07:00-07:00", "7-8", "07:75-08:00", "25:00-26:00"):
        with pytest.raises(ConfigError):
            parse_window(bad)


def test_rates_follow_the_profile_hour_by_hour(tmp_path: Path) -> None:
    profile = load_profile(str(_station_csv(tmp_path)))  # share grows with the hour
    rates = slice_rates(profile, parse_window("07:00-09:00"), peak_per_hour=1000.0)
    assert len(rates) == 8
    # hour 8 is the busiest (share 9 units) and gets the peak; hour 7 has 8/9 of it.
    assert rates[4:] == pytest.approx([1000.0] * 4)
    assert rates[:4] == pytest.approx([1000.0 * 8 / 9] * 4)


def test_a_window_without_traffic_is_refused() -> None:
    from crosslight.errors import ScenarioError
    from crosslight.scenarios.osm import check_window_has_demand

    shares = tuple(0.0 if hour == 7 else 1.0 for hour in range(24))
    night = HourlyProfile(shares, "mine")
    with pytest.raises(ScenarioError, match="no traffic from 07:00 to 07:05"):
        check_window_has_demand(night, parse_window("07:00-07:05"))
    check_window_has_demand(night, parse_window("07:00-08:30"))  # 08:00 has traffic


def test_a_semicolon_separated_profile_is_named_as_such(tmp_path: Path) -> None:
    path = tmp_path / "p.csv"
    path.write_text("hour;share\n" + "".join(f"{h};1\n" for h in range(24)))
    with pytest.raises(ConfigError, match="separates its columns with ';'"):
        load_profile(str(path))
