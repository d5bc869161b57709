"""summary.csv columns and types, confidence-interval math on hand data, improvement percent."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from crosslight.errors import CrosslightError
from crosslight.experiment.metrics import RunMetrics, energetic_mean_db
from crosslight.experiment.summary import (
    SUMMARY_COLUMNS,
    aggregate,
    improvement,
    median_interval,
    read_summary,
    t_quantile_975,
    write_summary,
)

REQUIRED = [
    "scenario",
    "controller",
    "ped_rate",
    "seed",
    "veh_queue_cum",
    "ped_queue_cum",
    "veh_wait_mean_s",
    "ped_wait_mean_s",
    "veh_wait_total_s",
    "ped_wait_total_s",
    "veh_travel_mean_s",
    "ped_travel_mean_s",
    "co2_kg",
    "co_kg",
    "fuel_l",
    "noise_db",
    "veh_arrived",
    "ped_arrived",
    "teleports",
    "collisions",
    "ped_hits_moving",
    "emergency_stops",
    "shield_overrides",
    "shield_violations",
    "wall_s",
    "veh_delay_mean_s",
    "veh_loaded",
    "ped_loaded",
    "veh_unfinished",
    "ped_unfinished",
]


def metrics(
    controller: str = "maql", ped_rate: str = "high", seed: int = 1, **kw: object
) -> RunMetrics:
    base = RunMetrics(
        run_id=f"{controller}-{ped_rate}-{seed}",
        scenario="grid2",
        controller=controller,
        ped_rate=ped_rate,
        seed=seed,
        veh_queue_cum=1000,
        ped_queue_cum=200,
        veh_wait_mean_s=30.0,
        ped_wait_mean_s=10.0,
        veh_wait_total_s=3000.0,
        ped_wait_total_s=500.0,
        veh_travel_mean_s=90.0,
        ped_travel_mean_s=200.0,
        veh_delay_mean_s=40.0,
        co2_kg=50.0,
        co_kg=0.1,
        fuel_l=21.0,
        noise_db=math.nan,
        veh_loaded=100,
        ped_loaded=50,
        veh_arrived=95,
        ped_arrived=49,
        veh_unfinished=5,
        ped_unfinished=1,
        veh_never_inserted=0,
        teleports=0,
        collisions=0,
        ped_hits_moving=0,
        emergency_stops=0,
        shield_overrides=4,
        shield_violations=0,
        wall_s=12.5,
    )
    return dataclasses.replace(base, **kw)  # type: ignore[arg-type]


def test_summary_has_every_column_in_order_and_round_trips_typed(tmp_path: Path) -> None:
    assert set(REQUIRED) <= set(SUMMARY_COLUMNS)
    assert SUMMARY_COLUMNS[:5] == ("run_id", "scenario", "controller", "ped_rate", "seed")
    path = write_summary([metrics(seed=1), metrics(seed=2, noise_db=65.5)], tmp_path / "s.csv")
    assert path.read_text().splitlines()[0] == ",".join(SUMMARY_COLUMNS)
    frame = read_summary(path)
    assert list(frame.columns) == list(SUMMARY_COLUMNS)
    assert frame["seed"].dtype == "int64" and frame["veh_queue_cum"].dtype == "int64"
    assert frame["teleports"].dtype == "int64"
    assert frame["veh_wait_mean_s"].dtype == "float64" and frame["wall_s"].dtype == "float64"
    assert pd.api.types.is_string_dtype(frame["controller"])
    assert math.isnan(frame["noise_db"].iloc[0]) and frame["noise_db"].iloc[1] == 65.5


def test_read_summary_rejects_missing_empty_and_malformed(tmp_path: Path) -> None:
    with pytest.raises(CrosslightError, match="no summary"):
        read_summary(tmp_path / "absent.csv")
    (tmp_path / "blank.csv").write_text("")
    with pytest.raises(CrosslightError, match="empty"):
        read_summary(tmp_path / "blank.csv")
    header_only = write_summary([], tmp_path / "header.csv")
    with pytest.raises(CrosslightError, match="no runs"):
        read_summary(header_only)
    good = write_summary([metrics()], tmp_path / "bad.csv").read_text()
    (tmp_path / "bad.csv").write_text(good.replace(",1000,", ",lots,"))
    with pytest.raises(CrosslightError, match="malformed"):
        read_summary(tmp_path / "bad.csv")


def test_t_quantiles_match_tables() -> None:
    assert t_quantile_975(1) == pytest.approx(12.706, abs=1e-3)
    assert t_quantile_975(4) == pytest.approx(2.776, abs=1e-3)
    assert t_quantile_975(31) == pytest.approx(2.0395, abs=2e-4)
    assert t_quantile_975(40) == pytest.approx(2.0211, abs=2e-4)
    assert t_quantile_975(120) == pytest.approx(1.9799, abs=2e-4)
    assert math.isnan(t_quantile_975(0))


def test_median_interval_takes_the_sign_test_ranks() -> None:
    # Ranks of the 95 % interval for a median from any table of the sign test.
    for n, (low, high) in {6: (1, 6), 9: (2, 8), 15: (4, 12), 20: (6, 15), 50: (18, 33)}.items():
        assert median_interval([float(v) for v in range(n, 0, -1)]) == (low, high)
    assert median_interval([1.0, 2.0, 3.0, 4.0, 5.0]) is None
    assert median_interval([]) is None
    assert median_interval([3.0] * 8, confidence=0.99) == (3.0, 3.0)


def test_median_interval_covers_a_skewed_median_at_least_95_percent_of_the_time() -> None:
    rng = np.random.default_rng(7)
    samples = rng.exponential(size=(4000, 15))  # the median of Exp(1) is ln 2
    covered = 0
    for sample in samples:
        interval = median_interval(sample.tolist())
        assert interval is not None
        covered += interval[0] <= math.log(2) <= interval[1]
    assert 0.95 <= covered / len(samples) < 0.99  # 96.5 % exactly for n = 15


def test_aggregate_mean_std_and_ci_on_hand_data() -> None:
    rows = [metrics(seed=s, veh_wait_mean_s=w) for s, w in ((1, 10.0), (2, 12.0), (3, 14.0))]
    rows.append(metrics(controller="marl", veh_wait_mean_s=20.0))
    agg = aggregate(pd.DataFrame([r.as_row() for r in rows])).set_index("controller")
    assert agg.loc["maql", "n"] == 3
    assert agg.loc["maql", "veh_wait_mean_s_mean"] == pytest.approx(12.0)
    assert agg.loc["maql", "veh_wait_mean_s_std"] == pytest.approx(2.0)
    # t(0.975, 2) = 4.3027; half-width = 4.3027 * 2 / sqrt(3)
    assert agg.loc["maql", "veh_wait_mean_s_ci95"] == pytest.approx(4.3027 * 2 / 3**0.5)
    assert agg.loc["maql", "co2_kg_ci95"] == pytest.approx(0.0)
    assert agg.loc["marl", "n"] == 1
    assert pd.isna(agg.loc["marl", "veh_wait_mean_s_std"])
    assert pd.isna(agg.loc["marl", "veh_wait_mean_s_ci95"])


def test_improvement_is_percent_lower_per_ped_rate() -> None:
    rows = [
        metrics("maql", "high", 1, veh_wait_mean_s=70.0),
        metrics("maql", "high", 2, veh_wait_mean_s=90.0),
        metrics("marl", "high", 1, veh_wait_mean_s=100.0),
        metrics("fixed-4", "high", 1, veh_wait_mean_s=200.0),
        metrics("maql", "low", 1, veh_wait_mean_s=120.0),
        metrics("marl", "low", 1, veh_wait_mean_s=100.0),
        metrics("marl", "medium", 1, veh_wait_mean_s=100.0),
    ]
    result = improvement(pd.DataFrame([r.as_row() for r in rows]))
    pct = {(r.ped_rate, r.baseline): r.improvement_pct for r in result.itertuples()}
    assert pct == pytest.approx(
        {("high", "marl"): 20.0, ("high", "fixed-4"): 60.0, ("low", "marl"): -20.0}
    )
    assert "maql" not in set(result["baseline"])
    empty = improvement(pd.DataFrame([r.as_row() for r in rows]), of="absent")
    assert empty.empty and "improvement_pct" in empty.columns


def test_energetic_mean_is_dominated_by_the_loudest_edge() -> None:
    assert energetic_mean_db([60.0, 60.0]) == pytest.approx(60.0)
    assert energetic_mean_db([50.0, 70.0]) == pytest.approx(10 * math.log10((1e5 + 1e7) / 2))
    assert math.isnan(energetic_mean_db([]))
