"""Wall time and peak memory of ``crosslight run`` against plain ``sumo -c``, map by map.

For each scenario (default: ``resco:ingolstadt21``, ``resco:cologne8`` and ``grid``), one
simulated hour: ``crosslight run --controller sumo-static`` (the network's own programs, so
the signal plan is the same on both sides) against plain ``sumo -c`` with a configuration
that asks SUMO for the same outputs crosslight asks for: the emissions device on every
vehicle, tripinfo with unfinished trips, statistics, collisions, Harmonoise edge noise,
junction collision checks and the same teleport time (the configuration is written by
crosslight's own ``SimConfig``, so the two cannot drift apart). crosslight additionally
measures every intersection every step, runs the signal monitor, writes its induction-loop
detectors and the Parquet time series.

Whole processes (Python start-up, imports, scenario from the cache, simulation, outputs),
variants alternating run by run so a drift in machine speed hits both; the median of
``--repeat`` runs each, the ratio of the medians against plain SUMO measured in the same
invocation, and each variant's median peak memory (resident set, from ``wait4``) and CPU
time (user + system, which moves less than wall time when other jobs share the cores).

With ``--floor``, two more variants. libsumo alone: a bare Python loop stepping the same
configuration through libsumo until crosslight's loop would stop (the window's end, or no
vehicle left to come), then closing it (SUMO writes the same outputs). No crosslight is
imported: it is the floor any in-process controller starts from, Python and libsumo's own
cost included, and the ratio of ``crosslight run`` to it is crosslight's own part. And plain
``sumo -c`` without its schema checks (``--xml-validation never``): the binary checks the route
and additional files against SUMO's XML schemas as it reads them, libsumo does not (not even
when told to), so this is the binary doing libsumo's work.

    .venv/bin/python benchmarks/bench_run.py --repeat 5
    .venv/bin/python benchmarks/bench_run.py --scenarios grid --duration 5400 --traci
    .venv/bin/python benchmarks/bench_run.py --scenarios resco:ingolstadt21 --floor
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from crosslight.experiment.runner import _noise_additional
from crosslight.scenarios.base import DemandSpec, PedRate
from crosslight.scenarios.registry import get_source
from crosslight.sim.simulation import SimConfig
from crosslight.sim.sumo_home import sumo_binary, sumo_home, sumo_version

DEFAULT_SCENARIOS = "resco:ingolstadt21,resco:cologne8,grid"
PLAIN = "plain `sumo -c`"
FLOOR = "libsumo alone (a bare stepping loop)"
UNCHECKED = "plain `sumo -c`, no schema checks"

# --floor: the same configuration stepped through libsumo with nothing else in the process
_FLOOR_CHILD = """
import sys
import libsumo
config, end = sys.argv[1], float(sys.argv[2])
libsumo.start(["sumo", "-c", config])
while libsumo.simulation.getTime() < end and libsumo.simulation.getMinExpectedNumber() > 0:
    libsumo.simulationStep()
libsumo.close()
"""


@dataclass
class Timings:
    """Wall seconds and peak resident memory (MiB) of every run of one variant."""

    wall_s: list[float] = field(default_factory=list)
    peak_mib: list[float] = field(default_factory=list)
    cpu_s: list[float] = field(default_factory=list)  # user + system


def compile_sources(*folders: Path) -> None:
    """Compile crosslight's sources (and any ``--other-src``) to bytecode before timing, as
    pip does when it installs a wheel. An editable install is not compiled, and where
    PYTHONDONTWRITEBYTECODE is set (it is on the machines these numbers come from) every
    process would otherwise compile ~60 modules again at start-up (~0.15 s)."""
    import compileall

    import crosslight

    for folder in (Path(crosslight.__file__).parent, *folders):
        compileall.compile_dir(str(folder), quiet=1)


# Runs one command from a small, fresh Python and reports its wall time and peak memory: a
# child forked from this process would count this process's pages in its peak (Linux keeps
# the high-water mark across exec).
_MEASURE = """
import os, subprocess, sys, time
start = time.perf_counter()
proc = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
err = proc.stderr.read()
_, status, usage = os.wait4(proc.pid, 0)
wall = time.perf_counter() - start
code = os.waitstatus_to_exitcode(status)
if code:
    sys.stderr.buffer.write(err)
print(wall, usage.ru_maxrss / 1024, code, usage.ru_utime + usage.ru_stime)
"""


def measured(cmd: list[str]) -> tuple[float, float, float]:
    """Wall seconds, peak resident memory in MiB and CPU seconds (the process and the
    children it waited for, e.g. compare's workers) of one whole process.

    A command starting with ``PYTHONPATH=DIR`` runs with that crosslight source tree."""
    env = None
    if cmd[0].startswith("PYTHONPATH="):
        env = {**os.environ, "PYTHONPATH": cmd[0].removeprefix("PYTHONPATH=")}
        cmd = cmd[1:]
    measure = [sys.executable, "-c", _MEASURE, *cmd]
    done = subprocess.run(measure, check=False, capture_output=True, text=True, env=env)
    wall, peak, code, cpu = done.stdout.split()
    if int(code) != 0:
        raise SystemExit(f"error: {' '.join(cmd[:6])} ... failed ({code}): {done.stderr}")
    return float(wall), float(peak), float(cpu)  # ru_maxrss is in KiB on Linux


def timed(cmd: list[str]) -> tuple[float, float]:
    """Wall seconds and peak resident memory in MiB of one whole process."""
    wall, peak, _cpu = measured(cmd)
    return wall, peak


def variants(
    scenario_name: str,
    duration: int,
    seed: int,
    traci: bool,
    other_src: Path | None = None,
    floor: bool = False,
) -> dict[str, list[str]]:
    """The commands to time on one scenario: plain SUMO first."""
    source = get_source(scenario_name)
    scenario = source.materialise(DemandSpec(PedRate.HIGH, seed, duration))
    if scenario.vehicles_only:  # RESCO's published demand: no pedestrians to ask for
        scenario = source.materialise(DemandSpec(PedRate.NONE, seed, duration))
    ped_rate = PedRate.NONE if scenario.vehicles_only else PedRate.HIGH
    work = Path(tempfile.mkdtemp(prefix="crosslight-bench-"))
    plain_out = work / "plain"
    plain_out.mkdir()
    config = SimConfig(
        net_file=scenario.net_file,
        route_files=scenario.route_files,
        additional_files=(*scenario.additional_files, _noise_additional(plain_out, scenario)),
        begin_s=scenario.begin_s,
        end_s=scenario.end_s,
        seed=seed,
        out_dir=plain_out,
    )
    sumocfg = work / "plain.sumocfg"
    subprocess.run([*config.command(), "--save-configuration", str(sumocfg)], check=True,
                   capture_output=True)  # fmt: skip
    crosslight = [str(Path(sys.executable).with_name("crosslight")), "run", "--scenario",
                  scenario_name, "--controller", "sumo-static", "--ped-rate", ped_rate.value,
                  "--seed", str(seed), "--duration", str(duration), "--force"]  # fmt: skip
    commands = {
        PLAIN: [str(sumo_binary("sumo")), "-c", str(sumocfg)],
        "crosslight run (libsumo)": [*crosslight, "--out", str(work / "libsumo")],
    }
    if other_src is not None:  # e.g. the code before a change, alternating with this one
        commands[f"crosslight run (libsumo), {other_src}"] = [
            f"PYTHONPATH={other_src}", *crosslight, "--out", str(work / "other")]  # fmt: skip
    if floor:
        commands[FLOOR] = [sys.executable, "-c", _FLOOR_CHILD, str(sumocfg), str(scenario.end_s)]
        commands[UNCHECKED] = [*commands[PLAIN], "--xml-validation", "never",
                               "--xml-validation.routes", "never"]  # fmt: skip
    if traci:
        commands["crosslight run (traci)"] = [*crosslight, "--backend", "traci", "--out",
                                              str(work / "traci")]  # fmt: skip
    return commands


def bench(commands: dict[str, list[str]], repeat: int) -> dict[str, Timings]:
    """Run every command ``repeat`` times, alternating (one warm-up round not counted)."""
    for cmd in commands.values():
        measured(cmd)  # warm-up: the scenario's cache, the page cache
    times = {name: Timings() for name in commands}
    for _ in range(repeat):
        for name, cmd in commands.items():
            wall, peak, cpu = measured(cmd)
            times[name].wall_s.append(wall)
            times[name].peak_mib.append(peak)
            times[name].cpu_s.append(cpu)
    return times


def table_rows(scenario: str, times: dict[str, Timings]) -> list[str]:
    base = statistics.median(times[PLAIN].wall_s)
    base_cpu = statistics.median(times[PLAIN].cpu_s)
    rows = []
    for name, t in times.items():
        med, cpu = statistics.median(t.wall_s), statistics.median(t.cpu_s)
        spread = f"{min(t.wall_s):.2f}–{max(t.wall_s):.2f}"
        rows.append(f"| {scenario} | {name} | {med:.2f} s | {med / base:.2f}x | "
                    f"{statistics.median(t.peak_mib):.0f} MiB | {spread} s | {cpu:.2f} s | "
                    f"{cpu / base_cpu:.2f}x |")  # fmt: skip
    return rows


def timing_parser(doc: str | None, scenarios: str) -> argparse.ArgumentParser:
    """The options every whole-process timing script here shares: the maps, the runs per
    variant, the simulated seconds, the seed and an ``--other-src`` to time beside."""
    parser = argparse.ArgumentParser(
        description=doc, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenarios", default=scenarios, help="comma-separated")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--duration", type=int, default=3600, help="simulated seconds")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--other-src", type=Path, help="also time crosslight from this src/ "
                        "folder (e.g. a worktree of the code before a change)")  # fmt: skip
    return parser


def parse_timing_args(parser: argparse.ArgumentParser) -> argparse.Namespace:
    """Parse :func:`timing_parser`'s options (exit 2 on a bad count), then compile the
    sources to be timed."""
    args = parser.parse_args()
    if args.repeat < 1 or args.duration < 1:
        parser.exit(2, "error: --repeat and --duration must be 1 or more\n")
    compile_sources(*([args.other_src] if args.other_src else []))
    return args


def main() -> None:
    parser = timing_parser(__doc__, DEFAULT_SCENARIOS)
    parser.add_argument("--traci", action="store_true", help="also time the traci backend")
    parser.add_argument("--floor", action="store_true",
                        help="also time libsumo alone (a bare stepping loop)")  # fmt: skip
    args = parse_timing_args(parser)
    if args.floor:  # libsumo alone needs it (crosslight sets its own, the binary finds its data)
        os.environ["SUMO_HOME"] = str(sumo_home())
    load = os.getloadavg()[0]
    print(f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, {args.duration} s simulated, seed "
          f"{args.seed}, SUMO {sumo_version()}, {os.cpu_count()} cores, load average at the "
          f"start {load:.1f}, median of {args.repeat}")  # fmt: skip
    print(
        "| scenario | variant | median wall time | ratio to plain SUMO | peak memory | runs | "
        "median CPU time | CPU ratio |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for scenario in args.scenarios.split(","):
        commands = variants(
            scenario, args.duration, args.seed, args.traci, args.other_src, args.floor
        )
        times = bench(commands, args.repeat)
        print("\n".join(table_rows(scenario, times)), flush=True)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
