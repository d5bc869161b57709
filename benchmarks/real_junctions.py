"""Controllers on real junctions: RESCO delay per map, controller and timing profile.

The measurement behind docs/results.md "Real junctions": every (map, controller, timing
profile, seed) is one ``crosslight.experiment.runner.run`` (the code path of ``crosslight
run``), at most ``--jobs`` at once. RESCO maps run their own one-hour window, vehicles only,
without teleports (``--time-to-teleport -1``, as RESCO and sumo-rl run them); other scenarios
run ``--duration`` seconds at the ``--ped-rate``.

A controller is a registered name (``sumo-static``, ``max-pressure``, ``maql`` ...) or a
max-pressure variant ``max-pressure[mg=10,di=5,actions=program]`` (mg: minimum green s,
di: decision interval s, actions: 4|6|8|program, count: present|halting, up:
lanes|share|none, pm: 1|0 per-movement pressure, pw: permissive weight). Learners get
``--train-days`` training days first. Writes ``runs.csv`` (one row per run) and
``table.csv`` (mean and 95 % interval per map, controller and profile) under ``--out`` and
prints the table beside the best peer max-pressure measured for RESCO's maps.

    .venv/bin/python benchmarks/real_junctions.py --out /tmp/rj --jobs 2 --seeds 1-5 \\
        --maps resco:cologne8,resco:ingolstadt7,resco:grid4x4 \\
        --controllers sumo-static,max-pressure --timing program,mutcd
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import re
import sys
from pathlib import Path

import pandas as pd

from crosslight.experiment.summary import t_quantile_975

# Best max-pressure measured with a plain loop on sumo-rl's environment (program greens and
# program yellows, SUMO 1.28, 5 seeds), and the maps' own static programs the same way.
PEER_MAX_PRESSURE_S = {"resco:cologne8": 25.8, "resco:ingolstadt7": 30.0, "resco:grid4x4": 44.1}
PEER_STATIC_S = {"resco:cologne8": 49.1, "resco:ingolstadt7": 124.2, "resco:grid4x4": 91.4}

_VARIANT = re.compile(r"^max-pressure\[(?P<args>[^\]]*)\]$")


def _seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        if "-" in part:
            lo, hi = part.split("-")
            seeds.extend(range(int(lo), int(hi) + 1))
        elif part:
            seeds.append(int(part))
    return seeds


def _register_variant(name: str) -> tuple[str, int | None]:
    """Register a max-pressure variant under ``name``; returns (name, its action set)."""
    from crosslight.control.maxpressure import MaxPressure, MaxPressureSettings
    from crosslight.control.options import ControllerOptions, parse_actions
    from crosslight.control.registry import register

    match = _VARIANT.match(name)
    if match is None:
        return name, 4
    args = dict(kv.split("=") for kv in match["args"].split(",") if kv)
    settings = MaxPressureSettings(
        min_green_s=float(args.get("mg", MaxPressureSettings.min_green_s)),
        decision_interval_s=float(args.get("di", MaxPressureSettings.decision_interval_s)),
        count=args.get("count", MaxPressureSettings.count),  # type: ignore[arg-type]
        upstream=args.get("up", MaxPressureSettings.upstream),  # type: ignore[arg-type]
        per_movement=args.get("pm", str(int(MaxPressureSettings.per_movement))) == "1",
        permissive_weight=float(args.get("pw", MaxPressureSettings.permissive_weight)),
    )
    actions = parse_actions(args.get("actions", "4"))

    def factory(options: ControllerOptions) -> MaxPressure:
        del options
        return MaxPressure(settings, n_actions=actions)

    safe = "mp-" + re.sub(r"[^A-Za-z0-9]+", "-", match["args"]).strip("-")
    register(safe, factory)
    return safe, actions


def _one(job: tuple[str, str, str, int, int, int, str, str]) -> dict[str, object]:
    scenario, controller, timing, seed, duration, train_days, ped_rate, out = job
    from crosslight.control.options import ControllerOptions
    from crosslight.control.registry import controller_learns
    from crosslight.control.timing import TimingProfile
    from crosslight.experiment.metrics import compute_run_metrics
    from crosslight.experiment.runner import RunSettings, run
    from crosslight.scenarios.base import PedRate

    registered, actions = _register_variant(controller)
    resco = scenario.startswith("resco:")
    if resco:
        from crosslight.scenarios.resco import resco_files

        files = resco_files(scenario.removeprefix("resco:"))
        duration = files.end_s - files.begin_s
    settings = RunSettings(
        scenario=scenario,
        controller=registered,
        ped_rate=PedRate.NONE if resco else PedRate(ped_rate),
        seed=seed,
        duration_s=duration,
        train_days=train_days if controller_learns(registered) else 0,
        time_to_teleport_s=-1 if resco else 300,
        timing=TimingProfile(timing),
        options=ControllerOptions(actions=actions),
    )
    run_dir = Path(out) / "runs" / settings.run_id
    if not (run_dir / "run.json").exists():
        run_dir = run(settings, Path(out))
    row = compute_run_metrics(run_dir).as_row()
    keep = ("veh_delay_mean_s", "veh_wait_mean_s", "ped_wait_mean_s", "teleports",
            "shield_violations", "wall_s")  # fmt: skip
    result: dict[str, object] = {"map": scenario, "controller": controller, "timing": timing,
                                 "seed": seed} | {k: row[k] for k in keep}  # fmt: skip
    print(f"{scenario} {controller} {timing} s{seed}: delay {row['veh_delay_mean_s']:.1f} s",
          flush=True)  # fmt: skip
    return result


def summarise(frame: pd.DataFrame) -> pd.DataFrame:
    """Mean and 95 % half-interval of the delay per map, controller and timing profile."""
    rows = []
    for (scenario, controller, timing), group in frame.groupby(
        ["map", "controller", "timing"], sort=False
    ):
        delay = group["veh_delay_mean_s"]
        n = len(delay)
        half = t_quantile_975(n - 1) * delay.std(ddof=1) / n**0.5 if n > 1 else float("nan")
        rows.append({
            "map": scenario, "controller": controller, "timing": timing, "n": n,
            "delay_s": round(delay.mean(), 1), "ci95_s": round(half, 1),
            "peer_max_pressure_s": PEER_MAX_PRESSURE_S.get(str(scenario)),
            "peer_static_s": PEER_STATIC_S.get(str(scenario)),
            "violations": int(group["shield_violations"].sum()),
            "teleports": int(group["teleports"].sum()),
        })  # fmt: skip
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("results/real-junctions"))
    parser.add_argument("--maps", default="resco:cologne8,resco:ingolstadt7,resco:grid4x4")
    parser.add_argument("--controllers", default="sumo-static,max-pressure")
    parser.add_argument("--timing", default="program,mutcd")
    parser.add_argument("--seeds", default="1-5")
    parser.add_argument("--duration", type=int, default=3600, help="non-RESCO scenarios, s")
    parser.add_argument("--ped-rate", default="high", help="non-RESCO scenarios")
    parser.add_argument("--train-days", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=2)
    a = parser.parse_args()
    controllers = re.findall(r"[^,\[]+(?:\[[^\]]*\])?", a.controllers)
    jobs = [
        (scenario, controller.strip(), timing, seed, a.duration, a.train_days, a.ped_rate,
         str(a.out))
        for scenario in a.maps.split(",")
        for controller in controllers
        for timing in (a.timing.split(",") if controller != "sumo-static" else ["program"])
        for seed in _seeds(a.seeds)
    ]  # fmt: skip
    with mp.get_context("spawn").Pool(a.jobs) as pool:
        rows = pool.map(_one, jobs, chunksize=1)
    frame = pd.DataFrame(rows)
    a.out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(a.out / "runs.csv", index=False)
    table = summarise(frame)
    table.to_csv(a.out / "table.csv", index=False)
    print(table.to_string(index=False), file=sys.stdout)


if __name__ == "__main__":
    main()
