"""One training hour of ``maql`` against one episode of sumo-rl's tabular Q-learning, map by map.

For each RESCO map (default: ``resco:cologne8``, ``resco:ingolstadt7``, ``resco:grid4x4``), in
one invocation, whole processes alternating run by run:

- **crosslight maql, one training day**: ``crosslight.experiment.runner.train`` with one
  training day of 3,600 s (``role="train"``, ``--train-days 1``): the path ``compare`` trains
  on. The day writes no SUMO outputs (no tripinfo, no detectors, no time series); it does
  write the training run's checkpoint, policy and ``training.csv``. SUMO runs with
  crosslight's settings for a day without outputs (teleport after 300 s, collisions warned;
  no emissions device and no junction collision checks, which only feed the outputs).
- **crosslight maql, as Python** (only when crosslight's per-step modules run compiled,
  ``make compile``): the same day with ``CROSSLIGHT_PURE_PYTHON=1``, every module from its
  source.
- **sumo-rl QL, one episode**: the loop of sumo-rl's own tabular Q-learning example
  (``SumoEnvironment`` through libsumo, ``LIBSUMO_AS_TRACI=1``; one ``QLAgent`` per traffic
  light with ``EpsilonGreedy``; ``delta_time`` 5, ``min_green`` 5, its default reward and
  observation), one episode of the same 3,600 s window of the same net and route files
  (read from the map's ``.sumocfg``, as crosslight's ``resco:`` scenarios are), SUMO seed 1.

Whole-process wall time (Python start-up, imports, the scenario from crosslight's cache,
simulation), one warm-up round not counted, the median of ``--repeat`` runs each; the ratio
is crosslight's median over sumo-rl's, both measured in the same invocation. The same for
each process's CPU time (user + system), which moves less when other jobs share the cores.

Runs alternate, so each round's run of a variant and sumo-rl's run of the same round share
the machine's state of that minute: a table of its own gives the ratio round by round (wall time
over sumo-rl's), its median, a 95 % interval for that median from the order statistics
(distribution-free: no assumption on how the machine's noise is shaped), and in how many
rounds the variant was the faster. Where the machine's speed drifts by tens of per cent from
run to run, this paired ratio is the figure to read; it needs ``--repeat`` 6 or more for an
interval (with fewer rounds no interval reaches 95 %), and ``--repeat`` is 11 unless given.

Then ``--split`` more runs of each side (default 3, alternating) time SUMO's steps inside
the process (a wrapper around libsumo's ``simulationStep``, on both sides, set up after the
imports): one more table gives their seconds and the rest of the whole process (start-up,
imports, the controller's Python, tear-down). The two sides' controllers make different
traffic, and SUMO's own work moves with it: the split shows how much of a ratio is SUMO's.

With ``--instructions``, each variant runs once more under valgrind's callgrind (Debian's
``valgrind``), which counts the instructions the whole process executes: the same count
for the same work whatever else the machine does (sumo-rl's exploration is not seeded, so
its count moves a little from run to run), where wall times here drift by 20-60 %. Counts
are not seconds (an instruction of the Python interpreter and one of SUMO's C++ need not
take the same time), so they complement the times, never replace them.

    .venv/bin/python benchmarks/bench_learner.py
    .venv/bin/python benchmarks/bench_learner.py --scenarios resco:ingolstadt7 --repeat 15 --split 0
    .venv/bin/python benchmarks/bench_learner.py --repeat 1 --split 0 --instructions
"""

from __future__ import annotations

import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

from bench_run import parse_timing_args, timing_parser

from crosslight import COMPILED_IN_USE
from crosslight._native import PURE_PYTHON_ENV
from crosslight.experiment.summary import median_interval
from crosslight.scenarios.resco import resco_files
from crosslight.sim.sumo_home import sumo_home, sumo_version

DEFAULT_SCENARIOS = "resco:cologne8,resco:ingolstadt7,resco:grid4x4"
CROSSLIGHT = "crosslight maql, 1 training day"
TIME_SUMO_STEPS = "CROSSLIGHT_BENCH_TIME_SUMO_STEPS"  # set: a child times SUMO's steps
SUMO_RL = "sumo-rl QL, 1 episode (libsumo)"

# One training day of maql, in a fresh process (the path compare trains on).
_SUMO_TIMER = """
import os, sys, time
sumo_s = [0.0]
if os.environ.get(TIME_SUMO_STEPS):  # the split runs: SUMO's steps timed apart
    import libsumo
    _step = libsumo.simulationStep
    def _timed_step(*args):
        t = time.perf_counter()
        try:
            return _step(*args)
        finally:
            sumo_s[0] += time.perf_counter() - t
    for _module in (libsumo, sys.modules.get("traci")):  # traci: libsumo's alias (sumo-rl)
        if getattr(_module, "simulationStep", None) is _step:
            _module.simulationStep = _timed_step
"""

_CROSSLIGHT_CHILD = """
import sys, tempfile, time
start = time.perf_counter()
timer = sys.argv.pop(1)
from pathlib import Path
from crosslight.experiment.runner import RunSettings, train
from crosslight.scenarios.base import PedRate
exec(timer)  # _SUMO_TIMER, after the imports (their order as in the timed runs)
scenario, duration, seed, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
settings = RunSettings(scenario=scenario, controller="maql", ped_rate=PedRate.NONE, seed=seed,
                       duration_s=duration, train_days=1, role="train")
train(settings, Path(tempfile.mkdtemp(dir=out)))  # fresh: no resume
print(time.perf_counter() - start, sumo_s[0])
"""

# sumo-rl's tabular Q-learning example loop, one episode, libsumo.
_SUMO_RL_CHILD = """
import os, sys, time
start = time.perf_counter()
os.environ["LIBSUMO_AS_TRACI"] = "1"
timer = sys.argv.pop(1)
from sumo_rl import SumoEnvironment
from sumo_rl.agents import QLAgent
from sumo_rl.exploration import EpsilonGreedy
exec(timer)  # _SUMO_TIMER, after the imports (libsumo first would break traci's alias of it)
net, routes = sys.argv[1], sys.argv[2]
begin, duration, seed = (int(a) for a in sys.argv[3:6])
env = SumoEnvironment(net_file=net, route_file=routes, use_gui=False, begin_time=begin,
                      num_seconds=duration, min_green=5, delta_time=5, sumo_seed=seed,
                      sumo_warnings=False)
states = env.reset()
agents = {
    ts: QLAgent(starting_state=env.encode(states[ts], ts),
                state_space=env.observation_spaces(ts), action_space=env.action_spaces(ts),
                alpha=0.1, gamma=0.99,
                exploration_strategy=EpsilonGreedy(initial_epsilon=0.05, min_epsilon=0.005,
                                                   decay=1.0))
    for ts in env.ts_ids
}
done = {"__all__": False}
while not done["__all__"]:
    actions = {ts: agent.act() for ts, agent in agents.items()}
    s, r, done, _ = env.step(action=actions)
    for ts in s:
        agents[ts].learn(next_state=env.encode(s[ts], ts), reward=r[ts])
env.close()
print(time.perf_counter() - start, sumo_s[0])
"""


def _cpu_of_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _environment(cmd: list[str]) -> tuple[dict[str, str], list[str]]:
    """The environment a variant runs in (its leading ``NAME=VALUE`` words on top of this
    process's) and the command after them."""
    env = dict(os.environ)
    while cmd and re.fullmatch(r"[A-Z_]+=.*", cmd[0]):
        key, _, value = cmd[0].partition("=")
        env[key] = value
        cmd = cmd[1:]
    return env, cmd


def timed(name: str, cmd: list[str], *, sumo_steps: bool = False) -> tuple[float, float]:
    """Wall and CPU seconds (user + system) of one whole process, start-up included. CPU
    time moves less than wall time when other jobs share the cores. Leading ``NAME=VALUE``
    words set the process's environment (``PYTHONPATH=DIR``: that crosslight source tree;
    ``CROSSLIGHT_PURE_PYTHON=1``: the compiled modules run as Python). ``sumo_steps``: the
    process times SUMO's steps, and the second number is their seconds instead."""
    env, cmd = _environment(cmd)
    if sumo_steps:
        env[TIME_SUMO_STEPS] = "1"
    cpu, start = _cpu_of_children(), time.perf_counter()
    done = subprocess.run(cmd, check=False, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"error: {name} failed: {done.stderr[-2000:]}")
    if sumo_steps:
        return wall, float(done.stdout.split()[-1])
    return wall, _cpu_of_children() - cpu


def instructions(name: str, cmd: list[str]) -> int:
    """Instructions one whole process executes (valgrind --tool=callgrind)."""
    env, cmd = _environment(cmd)
    done = subprocess.run(
        ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *cmd],
        check=False, capture_output=True, text=True, env=env,
    )  # fmt: skip
    found = re.search(r"Collected : (\d+)", done.stderr)
    if done.returncode != 0 or found is None:
        raise SystemExit(f"error: {name} under valgrind failed: {done.stderr[-2000:]}")
    return int(found.group(1))


def print_paired(raw: dict[str, dict[str, list[tuple[float, float]]]]) -> None:
    """Each variant's wall time over sumo-rl's in the same round (the runs alternate)."""
    print()
    print("| map | variant | paired ratio to sumo-rl (median) | 95 % interval | "
          "rounds faster than sumo-rl |")  # fmt: skip
    print("|---|---|---|---|---|")
    for scenario, times in raw.items():
        base = [w for w, _ in times[SUMO_RL]]
        for name, runs in times.items():
            if name == SUMO_RL:
                continue
            ratios = [w / b for (w, _), b in zip(runs, base, strict=True)]
            interval = median_interval(ratios)
            shown = "too few rounds" if interval is None else (
                f"{interval[0]:.2f}–{interval[1]:.2f}x")  # fmt: skip
            faster = sum(r < 1.0 for r in ratios)
            print(f"| {scenario} | {name} | {statistics.median(ratios):.2f}x | {shown} | "
                  f"{faster} of {len(ratios)} |", flush=True)  # fmt: skip


def print_instructions(counts: dict[str, dict[str, int]]) -> None:
    print()
    print("| map | variant | instructions (whole process) | ratio to sumo-rl |")
    print("|---|---|---|---|")
    for scenario, by_variant in counts.items():
        base = by_variant[SUMO_RL]
        for name, n in by_variant.items():
            print(f"| {scenario} | {name} | {n / 1e9:.2f} G | {n / base:.2f}x |", flush=True)


def commands(
    scenario: str, duration: int, seed: int, work: Path, other_src: Path | None = None
) -> dict[str, list[str]]:
    files = resco_files(scenario.removeprefix("resco:"))
    routes = ",".join(str(p) for p in files.route_files)
    timer = _SUMO_TIMER.replace("TIME_SUMO_STEPS", repr(TIME_SUMO_STEPS))
    crosslight = [sys.executable, "-c", _CROSSLIGHT_CHILD, timer, scenario, str(duration),
                  str(seed), str(work / "crosslight")]  # fmt: skip
    cmds = {
        CROSSLIGHT: crosslight,
        SUMO_RL: [sys.executable, "-c", _SUMO_RL_CHILD, timer, str(files.net_file), routes,
                  str(files.begin_s), str(duration), str(seed)],
    }  # fmt: skip
    if COMPILED_IN_USE:  # the same code as Python, alternating with the compiled build
        cmds[f"{CROSSLIGHT}, as Python"] = [f"{PURE_PYTHON_ENV}=1", *crosslight]
    if other_src is not None:  # e.g. the code before a change, alternating with this one
        cmds[f"{CROSSLIGHT}, {other_src}"] = [f"PYTHONPATH={other_src}", *crosslight]
    return cmds


def bench(
    cmds: dict[str, list[str]], repeat: int, *, sumo_steps: bool = False
) -> dict[str, list[tuple[float, float]]]:
    """Every command ``repeat`` times, alternating: (wall, CPU) seconds of each run, after
    one warm-up round not counted. ``sumo_steps`` (the split runs, after the timed ones):
    no warm-up, and (wall, SUMO's steps) seconds, SUMO's timed inside the process by a
    wrapper around ``simulationStep`` on both sides."""
    if not sumo_steps:
        for name, cmd in cmds.items():
            timed(name, cmd)
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in cmds}
    for _ in range(repeat):
        for name, cmd in cmds.items():
            times[name].append(timed(name, cmd, sumo_steps=sumo_steps))
    return times


def main() -> None:
    parser = timing_parser(__doc__, DEFAULT_SCENARIOS)
    parser.set_defaults(repeat=11)  # enough rounds for the paired ratio's interval
    parser.add_argument("--json", type=Path, help="also write the raw times here")
    parser.add_argument(
        "--split", type=int, default=3,
        help="runs more of each variant timing SUMO's steps apart (0: none)",
    )  # fmt: skip
    parser.add_argument(
        "--instructions", action="store_true",
        help="also count each variant's instructions once, under valgrind's callgrind",
    )  # fmt: skip
    args = parse_timing_args(parser)
    if args.split < 0:
        parser.exit(2, "error: --split must be 0 or more\n")
    if args.instructions and shutil.which("valgrind") is None:
        parser.exit(2, "error: --instructions needs valgrind (apt-get install valgrind)\n")
    os.environ["SUMO_HOME"] = str(sumo_home())  # sumo-rl needs it; crosslight finds it itself
    scenarios = [s for s in args.scenarios.split(",") if s]
    bad = [s for s in scenarios if not s.startswith("resco:")]
    if bad:
        parser.exit(2, f"error: {', '.join(bad)}: sumo-rl runs RESCO maps only (resco:NAME)\n")
    build = f"{len(COMPILED_IN_USE)} compiled modules" if COMPILED_IN_USE else "pure Python"
    print(f"{datetime.now(UTC):%Y-%m-%d %H:%M} UTC, SUMO {sumo_version()}, crosslight {build}, "
          f"load average {os.getloadavg()[0]:.1f} at the start")  # fmt: skip
    print(
        "| map | variant | median wall time | ratio to sumo-rl | runs | median CPU time | "
        "CPU ratio |"
    )
    print("|---|---|---|---|---|---|---|")
    raw: dict[str, dict[str, list[tuple[float, float]]]] = {}
    splits: dict[str, dict[str, list[tuple[float, float]]]] = {}
    counts: dict[str, dict[str, int]] = {}
    for scenario in scenarios:
        with tempfile.TemporaryDirectory(prefix="crosslight-bench-learner-") as tmp:
            (Path(tmp) / "crosslight").mkdir()
            cmds = commands(scenario, args.duration, args.seed, Path(tmp), args.other_src)
            times = bench(cmds, args.repeat)
            if args.split:
                splits[scenario] = bench(cmds, args.split, sumo_steps=True)
            if args.instructions:
                counts[scenario] = {name: instructions(name, cmd) for name, cmd in cmds.items()}
        raw[scenario] = times
        base = statistics.median(w for w, _ in times[SUMO_RL])
        base_cpu = statistics.median(c for _, c in times[SUMO_RL])
        for name, runs in times.items():
            wall = [w for w, _ in runs]
            med, cpu = statistics.median(wall), statistics.median(c for _, c in runs)
            print(f"| {scenario} | {name} | {med:.2f} s | {med / base:.2f}x | "
                  f"{min(wall):.2f}–{max(wall):.2f} s | {cpu:.2f} s | {cpu / base_cpu:.2f}x |",
                  flush=True)  # fmt: skip
    print_paired(raw)
    if splits:
        print_split(splits)
    if counts:
        print_instructions(counts)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    if args.json is not None:
        args.json.write_text(
            json.dumps({"runs": raw, "split": splits, "instructions": counts}, indent=1)
        )


def print_split(splits: dict[str, dict[str, list[tuple[float, float]]]]) -> None:
    """Where each side's time goes: SUMO's steps, and the rest of the whole process
    (start-up, imports, the controller's Python, tear-down)."""
    print()
    print("| map | variant | SUMO's steps | the rest of the process | runs (wall) |")
    print("|---|---|---|---|---|")
    for scenario, times in splits.items():
        for name, runs in times.items():
            sumo = [s for _, s in runs]
            rest = [w - s for w, s in runs]
            wall = [w for w, _ in runs]
            print(f"| {scenario} | {name} | {statistics.median(sumo):.2f} s "
                  f"({min(sumo):.2f}–{max(sumo):.2f}) | {statistics.median(rest):.2f} s "
                  f"({min(rest):.2f}–{max(rest):.2f}) | {min(wall):.2f}–{max(wall):.2f} s |",
                  flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
