"""Ablation of the learners' options under a frozen evaluation (docs/results.md, issue 12).

For each configuration: train with ``crosslight run --train-days N --seed 101
--save-policy P`` (training days on demand seeds 102000+, then the day of seed 101, still
learning), then evaluate the frozen policy greedily (``--load-policy P --greedy``, no learning,
no exploration) on the *validation* seeds 201-203. Seeds 1-5 are left for the final
evaluation and are never used here. Baselines without learning run on the validation seeds
directly. At most ``--jobs`` chains run at once (each chain: training, then its evaluations).

    CROSSLIGHT_CACHE=.crosslight-cache .venv/bin/python benchmarks/learner_ablation.py \
        --scenario grid --duration 3600 --train-days 3 --jobs 2 --out /tmp/ablation-grid \
        --configs maql,marl,max-pressure

Writes ``OUT/ablation.csv`` (one row per evaluation run) and prints a markdown table: mean
vehicle / pedestrian waiting over the validation seeds, their person-weighted mean, the share
of frozen decisions taken by the max-pressure fallback, and the wall time of each chain.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pandas as pd

VALIDATION_SEEDS = (201, 202, 203)
TRAIN_SEED = 101

# name -> (controller, extra options of `crosslight run`), each relative to the defaults
CONFIGS: dict[str, tuple[str, tuple[str, ...]]] = {
    "max-pressure": ("max-pressure", ()),
    "max-pressure-ped": ("max-pressure-ped", ()),
    "maql": ("maql", ()),
    "marl": ("marl", ()),
    "maql-paper-literal": ("maql", ("--paper-literal",)),
    "marl-paper-literal": ("marl", ("--paper-literal",)),
    # one option changed at a time
    "maql-no-share": ("maql", ("--no-share",)),
    "maql-no-semi-mdp": ("maql", ("--no-semi-mdp",)),
    "maql-no-fallback": ("maql", ("--fallback-visits", "0")),
    "maql-no-schedules": ("maql", ("--epsilon-final", "-1", "--alpha-floor", "0")),
    "maql-queues-state": ("maql", ("--learner-state", "queues")),
    "maql-no-long-wait": ("maql", ("--long-wait", "0")),
    "maql-elapsed": ("maql", ("--elapsed-state",)),
    "marl-elapsed": ("marl", ("--elapsed-state",)),
    "marl-no-long-wait": ("marl", ("--long-wait", "0")),
    "maql-per-person": ("maql", ("--per-person",)),
    "maql-ped-fallback": ("maql", ("--ped-pressure", "1")),
    "maql-boltzmann": ("maql", ("--exploration", "boltzmann")),
    "maql-ucb": ("maql", ("--exploration", "ucb")),
    # the first rounds' bases: elapsed green (then the default), and the pressure feature
    "maql-elapsed-no-share": ("maql", ("--elapsed-state", "--no-share")),
    "maql-elapsed-no-semi-mdp": ("maql", ("--elapsed-state", "--no-semi-mdp")),
    "maql-elapsed-no-fallback": ("maql", ("--elapsed-state", "--fallback-visits", "0")),
    "maql-elapsed-no-schedules": (
        "maql",
        ("--elapsed-state", "--epsilon-final", "-1", "--alpha-floor", "0"),
    ),
    "maql-elapsed-no-long-wait": ("maql", ("--elapsed-state", "--long-wait", "0")),
    "maql-elapsed-per-person": ("maql", ("--elapsed-state", "--per-person")),
    "maql-elapsed-ped-fallback": ("maql", ("--elapsed-state", "--ped-pressure", "1")),
    "maql-elapsed-boltzmann": ("maql", ("--elapsed-state", "--exploration", "boltzmann")),
    "maql-pressure": ("maql", ("--elapsed-state", "--pressure-state")),
    "marl-pressure": ("marl", ("--elapsed-state", "--pressure-state")),
    "maql-pressure-sign": (
        "maql",
        ("--elapsed-state", "--pressure-state", "--pressure-edges", "0"),
    ),
    "maql-pressure-sign-no-elapsed": (
        "maql",
        ("--pressure-state", "--pressure-edges", "0"),
    ),
    "maql-pressure-ped": ("maql", ("--elapsed-state", "--pressure-state", "--ped-pressure", "1")),
    "maql-pressure-no-share": ("maql", ("--elapsed-state", "--pressure-state", "--no-share")),
    "maql-pressure-no-semi-mdp": ("maql", ("--elapsed-state", "--pressure-state", "--no-semi-mdp")),
    "maql-pressure-no-fallback": (
        "maql",
        ("--elapsed-state", "--pressure-state", "--fallback-visits", "0"),
    ),
    "maql-pressure-no-schedules": (
        "maql",
        ("--elapsed-state", "--pressure-state", "--epsilon-final", "-1", "--alpha-floor", "0"),
    ),
    "maql-pressure-per-person": ("maql", ("--elapsed-state", "--pressure-state", "--per-person")),
    # the phase-competition state (control/phase_state.py)
    "maql-phase": ("maql", ("--learner-state", "phase")),
    "marl-phase": ("marl", ("--learner-state", "phase")),
    "maql-phase-no-share": ("maql", ("--learner-state", "phase", "--no-share")),
    "maql-phase-no-fallback": ("maql", ("--learner-state", "phase", "--fallback-visits", "0")),
    "maql-phase-no-long-wait": ("maql", ("--learner-state", "phase", "--long-wait", "0")),
    "maql-phase-per-person": ("maql", ("--learner-state", "phase", "--per-person")),
    "maql-phase-no-semi-mdp": ("maql", ("--learner-state", "phase", "--no-semi-mdp")),
    "maql-phase-no-schedules": (
        "maql",
        ("--learner-state", "phase", "--epsilon-final", "-1", "--alpha-floor", "0"),
    ),
    "maql-phase-boltzmann": ("maql", ("--learner-state", "phase", "--exploration", "boltzmann")),
    "maql-phase-ucb": ("maql", ("--learner-state", "phase", "--exploration", "ucb")),
    # eq. (1) without the neighbours' term: on a vehicle-only map the one reward difference
    # between maql and marl (the downstream load from the messages stays)
    "maql-phase-own-reward": ("maql", ("--learner-state", "phase", "--weights", "1,0,0")),
    "maql-pressure-queues-state": (
        "maql",
        ("--elapsed-state", "--pressure-state", "--learner-state", "queues"),
    ),
}
LEARNERS = {"maql", "marl"}


def _crosslight(args: list[str]) -> None:
    cmd = [sys.executable, "-m", "crosslight.cli", *args]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _chain(
    job: tuple[str, str, int, int, str, tuple[str, ...], int],
) -> list[dict[str, object]]:
    name, scenario, duration, train_days, out, every, train_seed = job
    from crosslight.experiment.metrics import compute_run_metrics

    controller, extra = CONFIGS[name]
    root = Path(out) / name
    common = ["run", "--scenario", scenario, "--controller", controller,
              "--duration", str(duration), *every, *extra]  # fmt: skip
    started = time.perf_counter()
    policy = root / "policy.npz"
    root.mkdir(parents=True, exist_ok=True)
    if controller in LEARNERS and not policy.exists():
        _crosslight([*common, "--seed", str(train_seed), "--train-days", str(train_days),
                     "--save-policy", str(policy), "--out", str(root / "train")])  # fmt: skip
    rows: list[dict[str, object]] = []
    for seed in VALIDATION_SEEDS:
        folder = root / f"eval-{seed}"
        if not list(folder.glob("runs/*/run.json")):
            frozen = ["--load-policy", str(policy), "--greedy"] if controller in LEARNERS else []
            _crosslight([*common, "--seed", str(seed), *frozen, "--out", str(folder)])
        run_dir = next(folder.glob("runs/*/run.json")).parent
        metrics = compute_run_metrics(run_dir).as_row()
        meta = json.loads((run_dir / "run.json").read_text())
        stats = meta.get("controller_stats", {})
        rows.append({
            "config": name, "scenario": scenario, "seed": seed,
            "veh_wait_mean_s": metrics["veh_wait_mean_s"],
            "ped_wait_mean_s": metrics["ped_wait_mean_s"],
            "veh_wait_total_s": metrics["veh_wait_total_s"],
            "ped_wait_total_s": metrics["ped_wait_total_s"],
            "veh_arrived": metrics["veh_arrived"], "ped_arrived": metrics["ped_arrived"],
            "veh_queue_cum": metrics["veh_queue_cum"],
            "veh_delay_mean_s": metrics["veh_delay_mean_s"],
            "teleports": metrics["teleports"],
            "shield_violations": metrics["shield_violations"],
            "fallback_share": stats.get("fallback_share"),
            "states": stats.get("states"),
            "median_state_visits": stats.get("median_state_visits"),
        })  # fmt: skip
    wall = time.perf_counter() - started
    for row in rows:
        row["chain_wall_s"] = round(wall, 1)
    print(f"{name}: done in {wall:.0f} s", flush=True)
    return rows


def combined_wait(group: pd.DataFrame) -> float:
    """Waiting per person, vehicles (one occupant each) and pedestrians together:
    Σ waiting / Σ persons, where each run's count is its total over its mean."""
    totals = group["veh_wait_total_s"] + group["ped_wait_total_s"]
    persons = group["veh_wait_total_s"] / group["veh_wait_mean_s"] + (
        group["ped_wait_total_s"] / group["ped_wait_mean_s"]
    )
    return float(totals.sum() / persons.sum())


def table(df: pd.DataFrame) -> str:
    """Markdown: per config, means over the validation seeds."""
    lines = [
        "| config | veh wait (s) | ped wait (s) | per person (s) | veh delay (s) | "
        "fallback share | states | median visits | chain wall (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, group in df.groupby("config", sort=False):
        veh, ped = group["veh_wait_mean_s"].mean(), group["ped_wait_mean_s"].mean()
        combined = combined_wait(group)
        share = group["fallback_share"].mean()
        states = group["states"].mean()
        visits = group["median_state_visits"].mean()

        def fmt(x: float, spec: str) -> str:
            return "–" if pd.isna(x) else format(x, spec)

        lines.append(
            f"| {name} | {veh:.1f} | {ped:.1f} | {combined:.1f} | "
            f"{group['veh_delay_mean_s'].mean():.1f} | {fmt(share, '.1%')} | "
            f"{fmt(states, '.0f')} | {fmt(visits, '.1f')} | {group['chain_wall_s'].iloc[0]:.0f} |"
        )
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="grid")
    parser.add_argument("--duration", type=int, default=3600)
    parser.add_argument("--train-days", type=int, default=3)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--configs", default=",".join(CONFIGS))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument(
        "--train-seed",
        type=int,
        default=TRAIN_SEED,
        help="seed of the training run (its days use demand seeds 1000*(SEED+1)+day)",
    )
    parser.add_argument(
        "--extra",
        default="",
        help="options added to every run, e.g. '--ped-rate none --timing program'",
    )
    args = parser.parse_args()
    names = [c.strip() for c in args.configs.split(",") if c.strip()]
    unknown = sorted(set(names) - set(CONFIGS))
    if unknown:
        parser.error(f"unknown configs {unknown}; choose from {', '.join(CONFIGS)}")
    every = tuple(args.extra.split())
    jobs = [
        (n, args.scenario, args.duration, args.train_days, str(args.out), every, args.train_seed)
        for n in names
    ]
    # An executor, not a Pool: a worker that dies raises BrokenProcessPool instead of hanging.
    with ProcessPoolExecutor(max(1, args.jobs), mp_context=mp.get_context("spawn")) as pool:
        results = list(pool.map(_chain, jobs))
    df = pd.DataFrame([row for rows in results for row in rows])
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / f"ablation-{args.scenario}.csv", index=False)
    print(table(df))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
