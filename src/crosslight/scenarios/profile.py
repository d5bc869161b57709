"""Hourly demand profiles and simulation windows, read from the user's words or files.

``load_profile("pems-i280")`` is the built-in profile: the Caltrans PeMS typical weekday
(Tue-Thu, Mar-May and Sep-Nov 2017) of the four I-280 mainline stations next to the seed paper's
Sunnyvale box (400292, 400414, 400429, 400560), percent of daily flow per hour, as published by
the Metropolitan Transportation Commission (github.com/BayAreaMetro/pems-typical-weekday).

Any CSV with an ``hour`` column (0-23) and one share or flow column works too, e.g. a PeMS
station export: rows that share an hour (several stations, directions or years) are summed,
since only each hour's share of the day matters.
"""

from __future__ import annotations

import csv
import math
import re
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from crosslight.errors import ConfigError
from crosslight.scenarios.demand import PEMS_I280, DemandWindow, HourlyProfile

BUILTIN_PROFILES: dict[str, HourlyProfile] = {"pems-i280": PEMS_I280}

# Column names that hold a share or a flow, in the order they are preferred.
_VALUE_COLUMNS = ("share", "pct", "flow", "avg_flow")
_HOUR_COLUMN = "hour"
# Columns that are numeric but never a demand value (PeMS station exports carry them).
_NOT_VALUES = {
    "year", "station", "route", "lanes", "latitude", "longitude", "abs_pm", "days_observed",
    "median_flow", "sd_flow", "avg_speed",
}  # fmt: skip


def load_profile(spec: str, *, column: str | None = None) -> HourlyProfile:
    """A built-in profile by name (``pems-i280``) or one read from a CSV file.

    ``column`` picks the value column of a CSV that has several candidates.
    """
    key = spec.strip().lower()
    if key in BUILTIN_PROFILES and column is None:
        return BUILTIN_PROFILES[key]
    path = Path(spec).expanduser()
    if not path.is_file():
        names = ", ".join(sorted(BUILTIN_PROFILES))
        raise ConfigError(
            f"profile {spec!r} is neither a built-in profile ({names}) nor a CSV file: "
            "give a built-in name or the path of a CSV with an 'hour' column"
        )
    return _profile_from_csv(path, column)


def other_separator(header: Sequence[str]) -> str | None:
    """The separator a CSV's header shows instead of commas (``;`` from a spreadsheet in a
    comma-decimal locale, a tab, ``|``): the header then reads as one column holding it."""
    return next((sep for sep in ";\t|" if len(header) == 1 and sep in header[0]), None)


def _profile_from_csv(path: Path, column: str | None) -> HourlyProfile:
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            rows = list(csv.DictReader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ConfigError(f"cannot read profile {path}: {exc}") from None
    if not rows or rows[0] is None:
        raise ConfigError(f"profile {path} is empty: it needs a header and 24 hourly rows")
    header = [name for name in rows[0] if name is not None]
    hour_col = next((h for h in header if h.strip().lower() == _HOUR_COLUMN), None)
    if hour_col is None:
        other = other_separator(header)
        if other is not None:
            raise ConfigError(
                f"profile {path} separates its columns with {other!r}: give a comma-separated "
                "CSV (hour,share)"
            )
        raise ConfigError(
            f"profile {path} has no 'hour' column (columns: {', '.join(header)}): "
            "add one with the hour of day 0-23"
        )
    value_col = column if column is not None else _pick_value_column(path, header, rows, hour_col)
    if value_col not in header:
        raise ConfigError(
            f"profile {path} has no column {value_col!r}: choose one of {', '.join(header)}"
        )
    totals: dict[int, float] = defaultdict(float)
    for line, row in enumerate(rows, start=2):
        hour = _hour(row.get(hour_col), path, line)
        value = _number(row.get(value_col))
        if value is None:
            raise ConfigError(
                f"profile {path}, line {line}: {value_col!r} is {row.get(value_col)!r}, "
                "not a number"
            )
        totals[hour] += value
    missing = [h for h in range(24) if h not in totals]
    if missing:
        raise ConfigError(
            f"profile {path} has no rows for hour(s) {', '.join(map(str, missing))}: "
            "a profile needs every hour 0-23"
        )
    return HourlyProfile(tuple(totals[h] for h in range(24)), f"{path.stem}:{value_col}")


def _pick_value_column(
    path: Path, header: list[str], rows: list[dict[str, str]], hour_col: str
) -> str:
    for wanted in _VALUE_COLUMNS:
        named = [h for h in header if h.strip().lower() == wanted]
        if named:
            return named[0]
    numeric = [
        h
        for h in header
        if h != hour_col
        and h.strip().lower() not in _NOT_VALUES
        and all(_number(row.get(h)) is not None for row in rows)
    ]
    if len(numeric) == 1:
        return numeric[0]
    if not numeric:
        raise ConfigError(f"profile {path} has no numeric share or flow column besides 'hour'")
    raise ConfigError(
        f"profile {path} has several value columns ({', '.join(numeric)}): choose one with --column"
    )


def _number(text: str | None) -> float | None:
    if text is None or not text.strip():
        return None
    try:
        value = float(text)
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def _hour(text: str | None, path: Path, line: int) -> int:
    value = _number(text)
    if value is None or value != int(value) or not 0 <= value <= 23:
        raise ConfigError(f"profile {path}, line {line}: hour {text!r} is not a whole hour 0-23")
    return int(value)


_CLOCK = re.compile(r"^\s*(\d{1,2}):(\d{2})\s*$")


_DAY_S = 24 * 3600


def parse_window(text: str) -> DemandWindow:
    """``"07:00-08:30"`` → the window starting at 25,200 s and lasting 5,400 s; an end
    before the start is on the next day (``"23:30-00:30"``: one hour across midnight)."""
    parts = text.split("-")
    if len(parts) != 2:
        raise ConfigError(f"window {text!r} must look like 07:00-08:30 (start-end, 24 h clock)")
    start, end = (_clock_seconds(p, text) for p in parts)
    if end == start:
        raise ConfigError(
            f"window {text!r} is empty: give start-end on a 24 h clock, e.g. 07:00-08:30"
        )
    duration = end - start if end > start else end + _DAY_S - start  # across midnight
    return DemandWindow(start_s=start % _DAY_S, duration_s=duration)


def _clock_seconds(part: str, whole: str) -> int:
    match = _CLOCK.match(part)
    if match is None:
        raise ConfigError(f"window {whole!r}: {part.strip()!r} is not a time like 07:00")
    hours, minutes = int(match.group(1)), int(match.group(2))
    if minutes > 59 or hours > 24 or (hours == 24 and minutes):
        raise ConfigError(f"window {whole!r}: {part.strip()!r} is not a time of day")
    return hours * 3600 + minutes * 60
