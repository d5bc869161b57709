"""Frozen evaluation against the learner's own training days, per training run (issue 12).

For every training run of a ``crosslight compare`` results folder: its best training day's
cumulated vehicle queue (``training.csv``), the mean cumulated vehicle queue of its frozen
evaluations over every evaluation seed (the runs whose ``settings.trained_by`` names it), and
the ratio. The issue's bound: no frozen evaluation worse than 1.5x the best training day.

    .venv/bin/python benchmarks/frozen_vs_training.py RESULTS_FOLDER
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
from collections import defaultdict
from pathlib import Path

from crosslight.experiment.metrics import read_queue_totals

BOUND = 1.5


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path)
    args = parser.parse_args()
    frozen: dict[str, list[int]] = defaultdict(list)
    for record in sorted((args.results / "runs").glob("*/run.json")):
        settings = json.loads(record.read_text(encoding="utf-8")).get("settings", {})
        trained_by = settings.get("trained_by")
        if trained_by:
            veh, _ = read_queue_totals(record.parent / "timeseries.parquet")
            frozen[trained_by].append(veh)
    print("| training run | best training day (veh·s) | frozen, mean over seeds | ratio |")
    print("|---|---|---|---|")
    worst = 0.0
    for folder in sorted((args.results / "training").iterdir()):
        table = folder / "training.csv"
        if not table.is_file() or folder.name not in frozen:
            continue
        with table.open(encoding="utf-8") as f:
            best = min(int(row["veh_queue_cum"]) for row in csv.DictReader(f))
        mean = statistics.fmean(frozen[folder.name])
        ratio = mean / best if best else float("inf")
        worst = max(worst, ratio)
        print(f"| {folder.name} | {best:,} | {mean:,.0f} (n={len(frozen[folder.name])}) | "
              f"{ratio:.2f}x |")  # fmt: skip
    print(f"\nworst ratio {worst:.2f}x (bound {BOUND}x): {'met' if worst <= BOUND else 'MISSED'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
