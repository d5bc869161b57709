"""The frozen policy's quality after every training day, on validation seeds.

A learning curve (training.csv) shows a learner *while it explores*; what `compare --eval
frozen` measures is the greedy policy at the end. This script trains one learner day by day
on the training seeds `compare` uses and, after every day, evaluates the policy of that day
frozen (greedy, no learning) on validation seeds that are neither training nor final
evaluation seeds. It shows whether a policy is stable from day to day or collapses on some
days (docs/results.md, "What the frozen learners do").

    CROSSLIGHT_CACHE=... .venv/bin/python benchmarks/frozen_curve.py --scenario sunnyvale \
        --controller maql --train-seed 102 --days 10 --out curve-sv

With ``--train-workers W`` (W > 1) the learner is trained by the runner's parallel training
(rounds of W days from the same tables, merged) and the tables saved after each round are
evaluated (the row's day is the round's last day): the same total days of experience as a
1-worker curve on the same training seeds, for comparing the frozen quality of the two.

Writes OUT/curve.csv: one row per (training day, validation seed).
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from crosslight.control.base import Learner
from crosslight.control.options import build_options
from crosslight.control.registry import make_controller
from crosslight.experiment import runner
from crosslight.experiment.metrics import compute_run_metrics
from crosslight.model.build import build_network_model
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import PedRate, ScenarioSource
from crosslight.scenarios.registry import get_source

FIELDS = [
    "day", "validation_seed", "train_veh_queue_cum", "train_ped_queue_cum",
    "veh_wait_mean_s", "ped_wait_mean_s", "combined_s", "veh_queue_cum", "wall_s",
]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="sunnyvale")
    parser.add_argument("--controller", default="maql")
    parser.add_argument("--ped-rate", default="high")
    parser.add_argument("--train-seed", type=int, default=100)
    parser.add_argument("--days", type=int, default=10)
    parser.add_argument("--duration", type=int, default=5400)
    parser.add_argument("--validation-seeds", default="201,202,203")
    parser.add_argument("--options", default="{}", help="controller options as JSON")
    parser.add_argument("--train-workers", type=int, default=1)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    seeds = [int(s) for s in args.validation_seeds.split(",")]
    given = json.loads(args.options)
    if args.train_workers > 1:
        given["train_workers"] = args.train_workers
    options = build_options(given)
    rate = PedRate(args.ped_rate)
    settings = runner.RunSettings(
        scenario=args.scenario, controller=args.controller, ped_rate=rate,
        seed=args.train_seed, duration_s=args.duration, train_days=args.days,
        options=options, role="train",
    )  # fmt: skip
    source = get_source(args.scenario)
    network = build_network_model(source.network())
    controller = make_controller(args.controller, options)
    if not isinstance(controller, Learner):
        raise SystemExit(f"{args.controller} does not learn")
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "curve.csv").open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=FIELDS)
        writer.writeheader()
        for day, trained, policy in trained_days(args, settings, source, network, controller):
            started = time.perf_counter()
            for seed in seeds:
                frozen = runner.RunSettings(
                    scenario=args.scenario, controller=args.controller, ped_rate=rate,
                    seed=seed, duration_s=args.duration,
                    options=build_options(given, greedy=True), load_policy=policy,
                    label=f"{args.controller}-day{day}",
                )  # fmt: skip
                run_dir = runner.run(frozen, args.out / "eval")
                m = compute_run_metrics(run_dir)
                shutil.rmtree(run_dir)
                writer.writerow({
                    "day": day, "validation_seed": seed,
                    "train_veh_queue_cum": trained["veh_queue_cum"],
                    "train_ped_queue_cum": trained["ped_queue_cum"],
                    "veh_wait_mean_s": round(m.veh_wait_mean_s, 3),
                    "ped_wait_mean_s": round(m.ped_wait_mean_s, 3),
                    "combined_s": round(m.veh_wait_mean_s + m.ped_wait_mean_s, 3),
                    "veh_queue_cum": m.veh_queue_cum,
                    "wall_s": round(time.perf_counter() - started, 1),
                })  # fmt: skip
                handle.flush()
            print(f"day {day} done", flush=True)


def trained_days(
    args: argparse.Namespace,
    settings: runner.RunSettings,
    source: ScenarioSource,
    network: NetworkModel,
    controller: Learner,
) -> Iterator[tuple[int, dict[str, Any], Path]]:
    """(day, its training.csv row, the policy to evaluate) after each day, or after each
    round of a parallel training (trained in full first)."""
    if args.train_workers <= 1:
        for day in range(args.days):
            trained = runner._training_day(source, network, controller, settings, day, None)  # type: ignore[arg-type]
            policy = args.out / f"policy_day{day}.npz"
            controller.save_policy(policy)
            yield day, runner._day_row(trained), policy
        return
    folder = runner.train(settings, args.out / "training")
    with (folder / "training.csv").open(encoding="utf-8") as handle:
        rows = {int(row["day"]): row for row in csv.DictReader(handle)}
    for day in runner._snapshot_days(settings):
        yield day, rows[day], folder / f"policy_day{day}.npz"


if __name__ == "__main__":
    main()
