"""Wall time of one ``crosslight compare`` study on local processes against a local Ray.

The same study (default: the grid, sumo-static, fixed-4 and max-pressure, one pedestrian
rate, 2 seeds, 900 s days, ``--jobs 2``) is run as a whole ``crosslight compare`` process
with ``--backend processes`` and with ``--backend ray`` (a local Ray started for the call),
the two alternating run by run into fresh results folders, after one warm-up round not
counted (it fills the scenario cache). Reported: the median wall time of each, the ratio
of the medians (Ray against processes, measured in the same invocation), and the time a
local Ray takes to start, run one empty task and shut down, measured in this process the
same number of times (what ``--backend ray`` adds to any study, whatever its size). Each
call also checks that the two backends' ``summary.csv`` agree (wall times aside).

    .venv/bin/python benchmarks/bench_backends.py --repeat 3
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import pandas as pd

BACKENDS = ("processes", "ray")


def study_args(args: argparse.Namespace) -> list[str]:
    return ["compare", "--scenario", args.scenario, "--controllers", args.controllers,
            "--ped-rates", "low", "--seeds", str(args.seeds), "--duration", str(args.duration),
            "--jobs", str(args.jobs)]  # fmt: skip


def run_study(args: argparse.Namespace, backend: str, out: Path) -> float:
    command = [sys.executable, "-c", "from crosslight.cli import main; main()",
               *study_args(args), "--backend", backend, "--out", str(out)]  # fmt: skip
    start = time.perf_counter()
    proc = subprocess.run(command, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{backend} failed (exit {proc.returncode}):\n{proc.stderr}")
    return wall


def ray_start_stop_s() -> float:
    import ray

    start = time.perf_counter()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
             object_store_memory=80 * 1024 * 1024, logging_level=logging.WARNING)  # fmt: skip

    @ray.remote(max_calls=1)
    def nothing() -> int:
        return 0

    ray.get(nothing.remote())
    ray.shutdown()
    return time.perf_counter() - start


def summary_without_wall(out: Path) -> pd.DataFrame:
    frame = pd.read_csv(out / "summary.csv").drop(columns="wall_s")
    return frame.sort_values("run_id").reset_index(drop=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="grid")
    parser.add_argument("--controllers", default="sumo-static,fixed-4,max-pressure")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--duration", type=int, default=900)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    walls: dict[str, list[float]] = {b: [] for b in BACKENDS}
    starts: list[float] = []
    loads: list[float] = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory(prefix="bench-backends-") as tmp:
        root = Path(tmp)
        for round_ in range(args.repeat + 1):  # round 0: warm-up
            order = BACKENDS if round_ % 2 == 0 else BACKENDS[::-1]
            for backend in order:
                out = root / f"{backend}-{round_}"
                wall = run_study(args, backend, out)
                if round_:
                    walls[backend].append(wall)
                loads.append(os.getloadavg()[0])
            pd.testing.assert_frame_equal(
                summary_without_wall(root / f"ray-{round_}"),
                summary_without_wall(root / f"processes-{round_}"),
            )
            if round_:
                starts.append(ray_start_stop_s())
    median = {b: statistics.median(w) for b, w in walls.items()}
    now = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    print(f"{now}; {' '.join(study_args(args))}; median of {args.repeat}; "
          f"load average (1 min) {min(loads):.1f}-{max(loads):.1f}")  # fmt: skip
    print("| backend | median wall time | ratio to processes | runs |")
    print("|---|---|---|---|")
    for backend in BACKENDS:
        runs = walls[backend]
        print(f"| `--backend {backend}` | {median[backend]:.1f} s | "
              f"{median[backend] / median['processes']:.2f}x | "
              f"{min(runs):.1f}-{max(runs):.1f} s |")  # fmt: skip
    print(f"| a local Ray: start, one empty task, shut down | {statistics.median(starts):.1f} s "
          f"| | {min(starts):.1f}-{max(starts):.1f} s |")  # fmt: skip
    print("summary.csv of the two backends equal (wall times aside) in every round")


if __name__ == "__main__":
    main()
