"""How crosslight scales with the number of signals: generated grids 3x3 ... 15x15.

For each grid size (``grid:5x5`` ..., each with the 3x3 grid's demand per intersection), one
simulated hour of ``crosslight run`` with ``sumo-static``, ``max-pressure`` and ``maql``
(learning online, no training days) against plain ``sumo -c`` of the same scenario with the
same outputs (the plain side is ``bench_run.py``'s, written by crosslight's own ``SimConfig``).
Whole processes, variants alternating run by run, median of ``--repeat``; wall time per
simulated hour, peak memory, and from each run's ``run.json`` (``timing_s``) SUMO's step,
observation, control and monitor time per intersection-step. A size may be given a shorter
duration (``15x15@1800``); wall times are then scaled to one simulated hour.

``--plot`` draws wall time per simulated hour against signals (log-log, with a line
proportional to signals through each variant's smallest grid); ``--jobs-matrix`` also times
``crosslight compare --scenario grid --preset demo`` with ``--jobs 1`` and ``--jobs 2`` (fresh
``--out`` every time, alternating), wall and CPU time.

    .venv/bin/python benchmarks/bench_scale.py --repeat 3 --plot docs/figures/scale.png
    .venv/bin/python benchmarks/bench_scale.py --sizes none --jobs-matrix --jobs-repeat 2

``--demand-check`` first counts, per size, the vehicles passing each signal in the peak hour
(the check of the grid's demand scaling, ``scenarios/grid.py``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from bench_run import PLAIN, measured, variants

from crosslight.experiment.runner import MODEL_CACHE
from crosslight.model.build import cached_network_model
from crosslight.scenarios.base import cache_root
from crosslight.scenarios.registry import get_source
from crosslight.sim.sumo_home import sumo_version

DEFAULT_SIZES = "3x3,5x5,7x7,10x10,15x15"
CONTROLLERS = ("sumo-static", "max-pressure", "maql")
PHASES = ("sumo_step", "observe", "control", "monitor")


@dataclass
class Variant:
    """Every run of one variant on one grid size."""

    wall_s: list[float] = field(default_factory=list)
    cpu_s: list[float] = field(default_factory=list)
    peak_mib: list[float] = field(default_factory=list)
    timing_s: list[dict[str, float]] = field(default_factory=list)


@dataclass
class SizeResult:
    name: str
    signals: int
    duration_s: int
    variants: dict[str, Variant]

    def per_hour(self, variant: str, cpu: bool = False) -> float:
        got = self.variants[variant]
        return statistics.median(got.cpu_s if cpu else got.wall_s) * 3600 / self.duration_s


def load_results(path: Path) -> list[SizeResult]:
    """What ``--json`` wrote."""
    return [
        SizeResult(
            r["name"],
            r["signals"],
            r["duration_s"],
            {k: Variant(**v) for k, v in r["variants"].items()},
        )
        for r in json.loads(path.read_text())
    ]


def parse_size(text: str, duration: int) -> tuple[str, int]:
    """``10x10`` or ``15x15@1800`` → (scenario name, simulated seconds)."""
    size, _, seconds = text.partition("@")
    name = "grid" if size == "3x3" else f"grid:{size}"
    return name, int(seconds) if seconds else duration


def commands(name: str, duration: int, seed: int) -> dict[str, tuple[list[str], Path | None]]:
    """Plain SUMO and one ``crosslight run`` per controller, each with its results folder."""
    base = variants(name, duration, seed, traci=False)
    run = base["crosslight run (libsumo)"]
    at = run.index("--controller") + 1
    out = Path(run[run.index("--out") + 1]).parent
    found: dict[str, tuple[list[str], Path | None]] = {PLAIN: (base[PLAIN], None)}
    for controller in CONTROLLERS:
        folder = out / controller
        cmd = [*run[:at], controller, *run[at + 1 : run.index("--out")], "--out", str(folder)]
        found[controller] = (cmd, folder)
    return found


def run_timing(folder: Path) -> dict[str, float]:
    (record,) = folder.glob("runs/*/run.json")
    timing: dict[str, float] = json.loads(record.read_text())["timing_s"]
    return timing


def bench_size(name: str, duration: int, seed: int, repeat: int) -> SizeResult:
    source = get_source(name)
    signals = len(cached_network_model(source.network(), cache_root() / MODEL_CACHE))
    cmds = commands(name, duration, seed)  # builds the demand first
    result = SizeResult(name, signals, duration, {v: Variant() for v in cmds})
    for _ in range(repeat):
        for variant, (cmd, folder) in cmds.items():
            wall, peak, cpu = measured(cmd)
            got = result.variants[variant]
            got.wall_s.append(wall)
            got.cpu_s.append(cpu)
            got.peak_mib.append(peak)
            if folder is not None:
                got.timing_s.append(run_timing(folder))
            print(f"  {name} {variant}: {wall:.2f} s, CPU {cpu:.2f} s, {peak:.0f} MiB, load "
                  f"{os.getloadavg()[0]:.1f}", file=sys.stderr, flush=True)  # fmt: skip
    return result


def per_intersection_step_us(r: SizeResult, variant: str, phase: str) -> float:
    runs = r.variants[variant].timing_s
    return statistics.median(t[phase] / (t["steps"] * r.signals) for t in runs) * 1e6


def table(results: list[SizeResult]) -> list[str]:
    rows = [
        "| grid | signals | variant | wall per simulated hour | ratio to plain SUMO | "
        "per signal | CPU per simulated hour | CPU ratio | peak memory | SUMO step | observe | "
        "control | monitor | runs (wall per hour) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        base, cpu_base = r.per_hour(PLAIN), r.per_hour(PLAIN, cpu=True)
        for variant, got in r.variants.items():
            hour, cpu = r.per_hour(variant), r.per_hour(variant, cpu=True)
            scale = 3600 / r.duration_s
            spread = f"{min(got.wall_s) * scale:.1f}–{max(got.wall_s) * scale:.1f} s"
            costs = (
                [f"{per_intersection_step_us(r, variant, p):.1f} µs" for p in PHASES]
                if got.timing_s
                else ["", "", "", ""]
            )
            label = r.name if r.duration_s == 3600 else f"{r.name} ({r.duration_s} s)"
            rows.append(
                f"| {label} | {r.signals} | {variant} | {hour:.1f} s | {hour / base:.2f}x | "
                f"{hour / r.signals * 1000:.0f} ms | {cpu:.1f} s | {cpu / cpu_base:.2f}x | "
                f"{statistics.median(got.peak_mib):.0f} MiB | "
                + " | ".join(costs)
                + f" | {spread} |"
            )
    return rows


def _slopes(signals: list[int], hours: list[float]) -> tuple[float, float]:
    """Least-squares log-log slope over all points, and the slope between the last two."""
    xs, ys = [math.log(s) for s in signals], [math.log(h) for h in hours]
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sum(
        (x - mx) ** 2 for x in xs
    )
    return slope, (ys[-1] - ys[-2]) / (xs[-1] - xs[-2])


def growth(results: list[SizeResult], cpu: bool = False) -> list[str]:
    """The log-log slope of wall (or CPU) time per simulated hour against signals, per
    variant: over all sizes (least squares) and between the two biggest (1 = linear). With
    ``cpu``, also of crosslight's own part: a run's CPU time less plain SUMO's."""
    lines: list[str] = []
    if len(results) < 2:
        return lines
    signals = [r.signals for r in results]
    names = (results[-2].signals, results[-1].signals)
    for variant in results[0].variants:
        slope, last = _slopes(signals, [r.per_hour(variant, cpu) for r in results])
        lines.append(f"- {variant}: slope {slope:.2f} over all sizes, {last:.2f} between "
                     f"{names[0]} and {names[1]} signals")  # fmt: skip
    for variant in results[0].variants if cpu else []:
        own = [r.per_hour(variant, True) - r.per_hour(PLAIN, True) for r in results]
        if variant != PLAIN and min(own) > 0:
            slope, last = _slopes(signals, own)
            lines.append(f"- {variant} less plain SUMO (crosslight's own CPU time): slope "
                         f"{slope:.2f} over all sizes, {last:.2f} for the last two")  # fmt: skip
    return lines


def by_duration(results: list[SizeResult]) -> dict[int, list[SizeResult]]:
    """The sizes measured with the same simulated duration, longest duration first: times
    per simulated hour compare only within one (a short window is emptier on average)."""
    groups: dict[int, list[SizeResult]] = {}
    for r in sorted(results, key=lambda r: (-r.duration_s, r.signals)):
        groups.setdefault(r.duration_s, []).append(r)
    return groups


def plot(results: list[SizeResult], path: Path, note: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    groups = by_duration(results)
    styles = ["o-", "s--", "^-."]
    for ax, cpu in zip(axes, (False, True), strict=True):
        for g, (duration, group) in enumerate(groups.items()):
            signals = [r.signals for r in group]
            for k, variant in enumerate(group[0].variants):
                hours = [r.per_hour(variant, cpu) for r in group]
                ax.plot(signals, hours, styles[g % 3], color=f"C{k}",
                        label=variant if g == 0 else None)  # fmt: skip
                if g == 0:
                    ref = [hours[0] * s / signals[0] for s in signals]
                    ax.plot(signals, ref, ":", color=f"C{k}", linewidth=1)
            ax.plot([], [], styles[g % 3], color="grey", label=f"{duration} s simulated")
        ax.plot([], [], "k:", linewidth=1, label="∝ signals (through the smallest grid)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ticks = sorted({r.signals for r in results})
        ax.set_xticks(ticks, [str(s) for s in ticks])
        ax.minorticks_off()
        ax.set_xlabel("signalised intersections (grid 3x3 … 15x15)")
        what = "CPU" if cpu else "wall"
        ax.set_ylabel(f"{what} time per simulated hour (s)")
        ax.set_title(f"{what} time, the 3x3 grid's demand per intersection", fontsize=10)
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=7)
    fig.text(0.01, 0.01, note, fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def demand_check(names: list[str], seed: int) -> list[str]:
    """Vehicles passing each signal in the peak hour (07:00-08:00, pedestrians off): how well
    the grid's demand scaling keeps the 3x3 grid's per intersection."""
    import xml.etree.ElementTree as ET

    from crosslight.scenarios.base import DemandSpec, PedRate
    from crosslight.scenarios.grid import GridSource

    rows = ["| grid | signals | vehicles | signals crossed per trip | vehicles per signal "
            "(min–max) |", "|---|---|---|---|---|"]  # fmt: skip
    for name in names:
        source = get_source(name)
        assert isinstance(source, GridSource)
        scenario = source.materialise(DemandSpec(PedRate.NONE, seed, 3600))
        net = ET.parse(scenario.net_file).getroot()
        to_node = {e.get("id"): e.get("to") for e in net.iter("edge") if not e.get("function")}
        signals = set(source.params.tls_ids)
        passes = dict.fromkeys(signals, 0)
        trips = crossed = 0
        for vehicle in ET.parse(scenario.route_files[0]).getroot().iter("vehicle"):
            route = vehicle.find("route")
            assert route is not None
            hit = [to_node[e] for e in route.get("edges", "").split() if to_node.get(e) in signals]
            trips, crossed = trips + 1, crossed + len(hit)
            for node in hit:
                passes[node] += 1
        per = sum(passes.values()) / len(signals)
        rows.append(f"| {name} | {len(signals)} | {trips} | {crossed / trips:.2f} | {per:.0f} "
                    f"({min(passes.values())}–{max(passes.values())}) |")  # fmt: skip
    return rows


def jobs_matrix(repeat: int) -> list[str]:
    """``compare --scenario grid --preset demo`` with ``--jobs 1`` and ``--jobs 2``."""
    crosslight = str(Path(sys.executable).with_name("crosslight"))
    work = Path(tempfile.mkdtemp(prefix="crosslight-jobs-"))
    times: dict[int, list[tuple[float, float]]] = {1: [], 2: []}
    for k in range(repeat):
        for jobs in (1, 2):
            out = work / f"j{jobs}-{k}"
            cmd = [crosslight, "compare", "--scenario", "grid", "--preset", "demo",
                   "--jobs", str(jobs), "--out", str(out)]  # fmt: skip
            load = os.getloadavg()[0]
            wall, _peak, cpu = measured(cmd)
            times[jobs].append((wall, cpu))
            now = os.getloadavg()[0]
            print(f"  demo matrix --jobs {jobs}: {wall:.1f} s wall, {cpu:.1f} s CPU, load "
                  f"{load:.1f} → {now:.1f}", file=sys.stderr, flush=True)  # fmt: skip
    med = {j: statistics.median(w for w, _ in t) for j, t in times.items()}
    cpu = {j: statistics.median(c for _, c in t) for j, t in times.items()}
    rows = ["| `--jobs` | median wall time | median CPU time | runs (wall) |", "|---|---|---|---|"]
    for j in (1, 2):
        spread = ", ".join(f"{w:.1f}" for w, _ in times[j])
        rows.append(f"| {j} | {med[j]:.1f} s | {cpu[j]:.1f} s | {spread} s |")
    rows.append(f"\nspeed-up of --jobs 2: {med[1] / med[2]:.2f}x (median wall times)")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", default=DEFAULT_SIZES,
                        help="comma-separated ROWSxCOLS[@SECONDS], or none")  # fmt: skip
    parser.add_argument("--repeat", type=int, default=3, help="0: do not time the sizes")
    parser.add_argument("--duration", type=int, default=3600, help="simulated seconds")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--plot", type=Path, help="PNG of wall time per hour against signals")
    parser.add_argument("--json", type=Path, help="write every measurement here (per size)")
    parser.add_argument("--with-json", type=Path, action="append", default=[],
                        help="add the sizes another call wrote with --json to the table "
                        "and the plot")  # fmt: skip
    parser.add_argument("--jobs-matrix", action="store_true",
                        help="also time compare --preset demo with --jobs 1 and 2")  # fmt: skip
    parser.add_argument("--jobs-repeat", type=int, default=2)
    parser.add_argument("--note", help="the plot's footnote (default: date, SUMO, load, runs)")
    parser.add_argument("--demand-check", action="store_true",
                        help="also count the vehicles passing each signal per size")  # fmt: skip
    args = parser.parse_args()
    if args.repeat < 0 or args.duration < 1 or args.jobs_repeat < 1:
        parser.exit(
            2, "error: --jobs-repeat and --duration must be 1 or more, --repeat 0 or more\n"
        )
    sizes = (
        []
        if args.sizes == "none"
        else [parse_size(s, args.duration) for s in args.sizes.split(",")]
    )
    started = datetime.now(UTC)
    load = os.getloadavg()
    print(f"{started:%Y-%m-%d %H:%M} UTC, seed {args.seed}, SUMO {sumo_version()}, "
          f"{os.cpu_count()} cores, load average at the start {load[0]:.1f} "
          f"(5 min {load[1]:.1f}), median of {args.repeat}")  # fmt: skip
    if args.demand_check:
        print("\n".join(demand_check([name for name, _ in sizes], args.seed)) + "\n")
    results = [r for path in args.with_json for r in load_results(path)]
    measured_here: list[SizeResult] = []
    for name, duration in sizes if args.repeat else []:
        measured_here.append(bench_size(name, duration, args.seed, args.repeat))
        print(f"  done {name}, load {os.getloadavg()[0]:.1f}", file=sys.stderr, flush=True)
        if args.json:  # after every size: a stopped call keeps what it measured
            args.json.write_text(json.dumps([asdict(r) for r in measured_here], indent=1))
    results = sorted([*results, *measured_here], key=lambda r: (r.signals, -r.duration_s))
    if results:
        print("\n".join(table(results)))
        for duration, group in by_duration(results).items():
            for what, cpu in (("wall", False), ("CPU", True)):
                print(f"\nlog-log slope of {what} time per simulated hour against signals "
                      f"(1 = linear), {duration} s simulated:")  # fmt: skip
                print("\n".join(growth(group, cpu)))
    end_load = os.getloadavg()
    print(f"load average at the end {end_load[0]:.1f} (15 min {end_load[2]:.1f})", flush=True)
    if args.plot and results:
        note = args.note or (f"{started:%Y-%m-%d}, SUMO {sumo_version()}, 2 shared cores (load "
                f"{load[0]:.1f}–{end_load[0]:.1f}), median of {args.repeat}")  # fmt: skip
        plot(results, args.plot, note)
    if args.jobs_matrix:
        print("\n".join(jobs_matrix(args.jobs_repeat)))
        print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
