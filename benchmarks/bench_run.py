"""Wall time of ``crosslight run`` against plain ``sumo -c`` on the same scenario and seed.

Both write the same SUMO outputs (tripinfo, statistics, collisions, noise); crosslight also
measures every intersection every step and writes its Parquet time series. Runs alternate
between the variants, and each variant's median over ``--repeat`` runs is reported, with its
ratio to plain SUMO measured in the same invocation (docs/benchmarks.md: ratios drift ±10 %).

    .venv/bin/python benchmarks/bench_run.py --repeat 5 --duration 5400
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from crosslight.experiment.runner import _noise_additional
from crosslight.scenarios.base import DemandSpec, PedRate
from crosslight.scenarios.grid import GridSource
from crosslight.sim.simulation import SimConfig
from crosslight.sim.sumo_home import sumo_binary, sumo_version


def _timed(cmd: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--duration", type=int, default=5400)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--traci", action="store_true", help="also time the traci backend")
    args = parser.parse_args()

    scenario = GridSource().materialise(DemandSpec(PedRate.HIGH, args.seed, args.duration))
    work = Path(tempfile.mkdtemp(prefix="crosslight-bench-"))
    plain_out = work / "plain"
    plain_out.mkdir()
    config = SimConfig(
        net_file=scenario.net_file,
        route_files=scenario.route_files,
        additional_files=(_noise_additional(plain_out, scenario),),
        begin_s=0,
        end_s=args.duration,
        seed=args.seed,
        out_dir=plain_out,
    )
    sumocfg = work / "plain.sumocfg"
    subprocess.run([*config.command(), "--save-configuration", str(sumocfg)], check=True)
    crosslight = [sys.executable, "-m", "crosslight.cli", "run", "--scenario", "grid",
                  "--controller", "sumo-static", "--ped-rate", "high", "--seed", str(args.seed),
                  "--duration", str(args.duration)]  # fmt: skip
    variants: dict[str, list[str]] = {
        "plain `sumo -c`": [str(sumo_binary("sumo")), "-c", str(sumocfg)],
        "crosslight run (libsumo)": [*crosslight, "--out", str(work / "libsumo")],
    }
    if args.traci:
        variants["crosslight run (traci)"] = [*crosslight, "--backend", "traci", "--out",
                                              str(work / "traci")]  # fmt: skip
    times: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.repeat):
        for name, cmd in variants.items():
            times[name].append(_timed(cmd))
    base = statistics.median(times["plain `sumo -c`"])
    print(f"grid 3x3, {args.duration} s, high pedestrian rate, seed {args.seed}, "
          f"SUMO {sumo_version()}, {os.cpu_count()} cores, median of {args.repeat}")  # fmt: skip
    print("| variant | median wall time | ratio to plain SUMO | runs (s) |")
    print("|---|---|---|---|")
    for name, values in times.items():
        med = statistics.median(values)
        runs = ", ".join(f"{v:.2f}" for v in values)
        print(f"| {name} | {med:.2f} s | {med / base:.2f}x | {runs} |")


if __name__ == "__main__":
    main()
