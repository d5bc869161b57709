"""Training throughput: one training run in 1 worker against the same run in 2 (or more).

A training run of ``--days`` days of maql on the grid (``crosslight compare``'s training
runs: ``role="train"``, the default learner options) with ``--train-workers 1`` and with
each count in ``--workers``, and plain ``sumo -c`` stepping the same training days' demand
one day after another (no outputs, as training days write none) as the floor. Whole
processes (Python start-up, imports, scenario from the cache, the training, its files),
variants alternating run by run so a drift in machine speed hits all of them; one warm-up
round not counted, then the median of ``--repeat`` runs each. For each variant: wall time,
simulated seconds per wall second (the throughput; ratios against 1 worker and against
plain SUMO from the same invocation) and CPU time (user + system of the process and every
process it waited for: on a shared machine the CPU time shows whether a slow run was
slow or only waiting for a core).

    CROSSLIGHT_CACHE=... .venv/bin/python benchmarks/bench_training.py --repeat 3
    .venv/bin/python benchmarks/bench_training.py --days 4 --duration 3600 --workers 2,4
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from bench_run import measured

from crosslight.control.options import ControllerOptions
from crosslight.experiment.runner import RunSettings, _training_seed, train
from crosslight.scenarios.base import DemandSpec, PedRate
from crosslight.scenarios.registry import get_source
from crosslight.sim.simulation import SimConfig
from crosslight.sim.sumo_home import sumo_binary, sumo_version

PLAIN = "plain `sumo -c`, the days one after another"


@dataclass
class Timings:
    """Wall and CPU seconds of every run of one variant."""

    wall_s: list[float] = field(default_factory=list)
    cpu_s: list[float] = field(default_factory=list)

    def add(self, wall: float, cpu: float) -> None:
        self.wall_s.append(wall)
        self.cpu_s.append(cpu)


def timed(cmd: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one whole process (and its waited-for descendants: the
    training pool joins its workers), measured by ``bench_run.measured``."""
    wall, _peak, cpu = measured(cmd)
    return wall, cpu


def settings(days: int, duration: int, seed: int, workers: int) -> RunSettings:
    return RunSettings(
        scenario="grid", controller="maql", ped_rate=PedRate.HIGH, seed=seed,
        duration_s=duration, train_days=days, role="train",
        options=ControllerOptions(train_workers=workers),
    )  # fmt: skip


def plain_configs(days: int, duration: int, seed: int, work: Path) -> list[Path]:
    """A ``.sumocfg`` per training day: that day's demand, no outputs."""
    source = get_source("grid")
    configs = []
    for day in range(days):
        demand = DemandSpec(PedRate.HIGH, _training_seed(seed, day), duration)
        scenario = source.materialise(demand)
        config = SimConfig(
            net_file=scenario.net_file, route_files=scenario.route_files,
            additional_files=scenario.additional_files, begin_s=scenario.begin_s,
            end_s=scenario.end_s, seed=demand.seed, out_dir=None,
        )  # fmt: skip
        path = work / f"day{day}.sumocfg"
        subprocess.run([*config.command(), "--save-configuration", str(path)], check=True,
                       capture_output=True)  # fmt: skip
        configs.append(path)
    return configs


def one_training(args: argparse.Namespace) -> None:
    """``--one W``: the training run itself (what the parent times)."""
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    folder = train(settings(args.days, args.duration, args.seed, args.one), out)
    meta = json.loads((folder / "train.json").read_text(encoding="utf-8"))
    (out / "throughput.json").write_text(json.dumps(meta["sim_s_per_wall_s"]))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--days", type=int, default=4, help="training days")
    parser.add_argument("--duration", type=int, default=3600, help="simulated s per day")
    parser.add_argument("--workers", default="2", help="worker counts besides 1, e.g. 2,4")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one is not None:
        one_training(args)
        return
    try:
        counts = [1, *(int(w) for w in args.workers.split(",") if w.strip())]
    except ValueError:
        parser.exit(2, f"error: --workers {args.workers!r}: give counts like 2,4\n")
    if args.repeat < 1 or args.days < 1 or args.duration < 1 or min(counts) < 1:
        parser.exit(2, "error: --repeat, --days, --duration and --workers must be 1 or more\n")
    work = Path(tempfile.mkdtemp(prefix="crosslight-bench-training-"))
    sumo = str(sumo_binary("sumo"))
    configs = plain_configs(args.days, args.duration, args.seed, work)
    script = [sys.executable, str(Path(__file__).resolve()), "--days", str(args.days),
              "--duration", str(args.duration), "--seed", str(args.seed)]  # fmt: skip
    commands = {
        f"{w} worker{'s' if w > 1 else ''}": [*script, "--one", str(w), "--out", str(work / f"{w}")]
        for w in counts
    }
    load_start = os.getloadavg()
    times = {name: Timings() for name in (PLAIN, *commands)}
    inner: dict[str, list[float]] = {name: [] for name in commands}
    for round_ in range(args.repeat + 1):  # the first round warms caches, not counted
        plain_wall = plain_cpu = 0.0
        for config in configs:
            wall, cpu = timed([sumo, "-c", str(config)])
            plain_wall, plain_cpu = plain_wall + wall, plain_cpu + cpu
        if round_:
            times[PLAIN].add(plain_wall, plain_cpu)
        for name, cmd in commands.items():
            wall, cpu = timed(cmd)
            if round_:
                times[name].add(wall, cpu)
                out = Path(cmd[-1])
                inner[name].append(float(json.loads((out / "throughput.json").read_text())))
        print(f"round {round_} done (load {os.getloadavg()[0]:.1f})", file=sys.stderr, flush=True)
    load_end = os.getloadavg()
    simulated = args.days * args.duration
    base = statistics.median(times["1 worker"].wall_s)
    plain = statistics.median(times[PLAIN].wall_s)
    print(
        f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, maql on the grid, {args.days} training days "
        f"of {args.duration} s ({simulated} simulated s), seed {args.seed}, SUMO "
        f"{sumo_version()}, {os.cpu_count()} cores, load average (1/5/15 min) at the start "
        f"{'/'.join(f'{x:.1f}' for x in load_start)}, at the end "
        f"{'/'.join(f'{x:.1f}' for x in load_end)}; median of {args.repeat} whole processes"
    )
    print(
        "| variant | wall time | simulated s per wall s | throughput vs 1 worker | "
        "wall vs plain SUMO | CPU time | train()'s own sim s per wall s | runs (wall) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, t in times.items():
        med = statistics.median(t.wall_s)
        own = f"{statistics.median(inner[name]):.0f}" if name in inner else "-"
        spread = f"{min(t.wall_s):.1f}–{max(t.wall_s):.1f} s"
        print(
            f"| {name} | {med:.1f} s | {simulated / med:.0f} | {base / med:.2f}x | "
            f"{med / plain:.2f}x | {statistics.median(t.cpu_s):.1f} s | {own} | {spread} |"
        )
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
