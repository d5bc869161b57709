"""Paired differences between controllers in a compare's summary.csv, per scenario and rate.

The baselines and every frozen policy run on the same evaluation seeds, so the difference
between two controllers is taken per seed (a learner's value per seed is the mean over its
training runs), and its 95 % interval is Student's t over the seeds. Prints, per rate, the
combined waiting (vehicle mean + pedestrian mean per trip) of each controller and the
paired difference of ``--of`` against each other controller (also of the vehicles' delay,
RESCO's measure: time loss plus departure delay per vehicle).

    .venv/bin/python benchmarks/paired.py results/summary.csv --of maql
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from crosslight.experiment.summary import t_quantile_975

METRICS = ("combined_s", "veh_wait_mean_s", "ped_wait_mean_s", "veh_delay_mean_s")


def per_seed(summary: pd.DataFrame) -> pd.DataFrame:
    """Combined waiting per (scenario, rate, controller, seed), learners averaged over runs."""
    frame = summary.copy()
    frame["combined_s"] = frame["veh_wait_mean_s"] + frame["ped_wait_mean_s"].fillna(0.0)
    keys = ["scenario", "ped_rate", "controller", "seed"]
    return frame.groupby(keys, observed=True)[list(METRICS)].mean().reset_index()


def paired(seeds: pd.DataFrame, of: str) -> pd.DataFrame:
    rows = []
    for (scenario, rate), group in seeds.groupby(["scenario", "ped_rate"], observed=True):
        ours = group[group["controller"] == of].set_index("seed")
        for other, theirs in group[group["controller"] != of].groupby("controller"):
            for metric in METRICS:
                diff = (ours[metric] - theirs.set_index("seed")[metric]).dropna()
                n = len(diff)
                half = t_quantile_975(n - 1) * diff.std(ddof=1) / n**0.5 if n > 1 else float("nan")
                rows.append({
                    "scenario": scenario, "ped_rate": rate, "baseline": other, "metric": metric,
                    "n": n, f"{of}_minus_baseline_s": round(diff.mean(), 2),
                    "ci95_s": round(half, 2),
                    "significant": bool(n > 1 and abs(diff.mean()) > half),
                    "pct": round(100 * diff.mean() / theirs[metric].mean(), 1),
                })  # fmt: skip
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("summary", type=Path)
    parser.add_argument("--of", default="maql")
    a = parser.parse_args()
    seeds = per_seed(pd.read_csv(a.summary))
    means = seeds.groupby(["scenario", "ped_rate", "controller"], observed=True)[
        ["combined_s", "veh_wait_mean_s", "ped_wait_mean_s"]
    ].mean()
    print(means.round(1).to_string())
    print()
    print(paired(seeds, a.of).to_string(index=False))


if __name__ == "__main__":
    main()
