"""The baselines on the grid: 3 seeds, high pedestrian rate, full 5400 s (docs/results.md).

Runs each controller through ``crosslight.experiment.runner.run`` (the same runner as
``crosslight run``), at most ``--jobs`` at once, then writes ``baselines.csv`` (one row per
run, ``RunMetrics``) and prints the mean vehicle and pedestrian waiting time per controller.

    CROSSLIGHT_CACHE=/tmp/cl-base-cache .venv/bin/python benchmarks/baselines_grid.py \
        --out /tmp/cl-baselines --jobs 2
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
from pathlib import Path

import pandas as pd

from crosslight.control.registry import controller_learns, controller_names

# Every registered controller that does not learn across days.
CONTROLLERS = tuple(c for c in controller_names() if not controller_learns(c))


def _one(args: tuple[str, int, int, str, str]) -> dict[str, object]:
    controller, seed, duration, rate, out = args
    from crosslight.experiment.metrics import compute_run_metrics
    from crosslight.experiment.runner import RunSettings, run
    from crosslight.scenarios.base import PedRate

    settings = RunSettings(controller=controller, seed=seed, duration_s=duration,
                           ped_rate=PedRate(rate))  # fmt: skip
    run_dir = Path(out) / "runs" / settings.run_id
    if not (run_dir / "run.json").exists():
        run_dir = run(settings, Path(out))
    row = compute_run_metrics(run_dir).as_row()
    print(f"{controller} s{seed}: veh {row['veh_wait_mean_s']:.1f} s, "
          f"ped {row['ped_wait_mean_s']:.1f} s", flush=True)  # fmt: skip
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("results/baselines"))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--duration", type=int, default=5400)
    parser.add_argument("--ped-rate", default="high")
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    a = parser.parse_args()
    jobs = [(c, s, a.duration, a.ped_rate, str(a.out))
            for s in range(1, a.seeds + 1) for c in a.controllers.split(",")]  # fmt: skip
    with mp.get_context("spawn").Pool(a.jobs) as pool:
        rows = pool.map(_one, jobs, chunksize=1)
    frame = pd.DataFrame(rows)
    a.out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(a.out / "baselines.csv", index=False)
    cols = ["veh_wait_mean_s", "ped_wait_mean_s", "veh_delay_mean_s", "veh_unfinished",
            "ped_unfinished", "teleports", "shield_violations"]  # fmt: skip
    table = frame.groupby("controller", sort=False)[cols].agg(["mean", "std"]).round(1)
    table.to_csv(a.out / "baselines_summary.csv")
    print(table.to_string(), file=sys.stdout)


if __name__ == "__main__":
    main()
