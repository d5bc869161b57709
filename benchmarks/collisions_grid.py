"""Collisions on the built-in grid at 1:1 pedestrians: every controller, 5 seeds, 900 s (issue 14).

For each corner radius in ``--radii`` (default ``4,8``: netconvert's default, which the grid
used before, and the grid's own since issue 14) the script builds the grid with that radius,
runs every registered controller on seeds 1..N through ``crosslight.experiment.runner.run``
(the same runner as ``crosslight run``; learners online, no training days) and sorts every
record of SUMO's ``collisions.xml``:

- ``ped_walkthrough``: a person walking through a vehicle that stands (< 0.1 m/s), SUMO's
  pedestrian model squeezing past a blocker after its crossing jam time (a model artefact);
- ``ped_hit_moving``: a moving vehicle into a person (a real conflict);
- ``vehicle``: vehicle–vehicle records (real, whoever moved);

and adds the real conflicts of the signal (``monitor_latches``: states SUMO showed that the
independent signal monitor latched on), the gridlock signs (teleports, vehicles unfinished or
never inserted) and the mean waits. It also measures the geometry behind the artefact: per
right turn that waits inside the junction (an internal junction), how long the internal lane
piece before its waiting point is, against the width of the crosswalk it first crosses plus
a car length (the car clears the near crosswalk only if the piece is longer).

Writes ``DIR/collisions.csv`` (one row per run) and prints totals per radius and controller.

    CROSSLIGHT_CACHE=/tmp/cl-col-cache .venv/bin/python benchmarks/collisions_grid.py \
        --out /tmp/cl-collisions --jobs 2
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pandas as pd

from crosslight.control.registry import controller_names

MOVING_MPS = 0.1
PEDESTRIAN_TYPES = {"crossing", "walkingarea", "sharedLane"}
CAR_LENGTH_M = 5.0  # SUMO's default passenger car


def _use_radius(radius: float) -> None:
    """Make ``grid`` the grid with this corner radius in this process (a cache of its own)."""
    from crosslight.scenarios import registry
    from crosslight.scenarios.grid import GridParams, GridSource

    registry.GridSource = lambda: GridSource(GridParams(junction_radius_m=radius))  # type: ignore[assignment,misc]


def _classify(path: Path) -> dict[str, int]:
    counts = {"ped_walkthrough": 0, "ped_hit_moving": 0, "vehicle": 0}
    if not path.is_file():
        return counts
    for record in ET.parse(path).getroot().iter("collision"):
        speed = float(record.get("colliderSpeed", "0"))
        if record.get("type") in PEDESTRIAN_TYPES:
            counts["ped_hit_moving" if speed >= MOVING_MPS else "ped_walkthrough"] += 1
        else:
            counts["vehicle"] += 1
    return counts


def _one(job: tuple[float, str, int, int, str]) -> dict[str, Any]:
    radius, controller, seed, duration, out = job
    _use_radius(radius)
    from crosslight.experiment.metrics import compute_run_metrics
    from crosslight.experiment.runner import RunSettings, run
    from crosslight.scenarios.base import PedRate

    root = Path(out) / f"r{radius:g}"
    settings = RunSettings(controller=controller, seed=seed, duration_s=duration,
                           ped_rate=PedRate.HIGH)  # fmt: skip
    run_dir = root / "runs" / settings.run_id
    if not (run_dir / "run.json").exists():
        run_dir = run(settings, root)
    m = compute_run_metrics(run_dir)
    row: dict[str, Any] = {
        "radius_m": radius,
        "controller": controller,
        "seed": seed,
        "collisions": m.collisions,
        **_classify(run_dir / "collisions.xml"),
        "monitor_latches": m.monitor_latches,
        "shield_violations": m.shield_violations,
        "teleports": m.teleports,
        "veh_unfinished": m.veh_unfinished,
        "veh_never_inserted": m.veh_never_inserted,
        "veh_wait_mean_s": m.veh_wait_mean_s,
        "ped_wait_mean_s": m.ped_wait_mean_s,
    }
    hits = row["ped_hit_moving"]
    print(f"r{radius:g} {controller} s{seed}: collisions {m.collisions} (moving hits {hits}), "
          f"teleports {m.teleports}", flush=True)  # fmt: skip
    return row


def waiting_room(radius: float) -> pd.DataFrame:
    """Per right turn with an internal junction: the lane piece before its waiting point."""
    _use_radius(radius)
    from crosslight.scenarios.registry import get_source

    net = ET.parse(get_source("grid").network()).getroot()
    lengths = {lane.get("id"): float(lane.get("length", "0")) for lane in net.iter("lane")}
    widths = {
        lane.get("id"): float(lane.get("width", "4"))
        for edge in net.iter("edge")
        if edge.get("function") == "crossing"
        for lane in edge.iter("lane")
    }
    crossing_width = max(widths.values(), default=4.0)
    rows = []
    for c in net.iter("connection"):
        via = c.get("via")
        if c.get("tl") is None or c.get("dir") != "r" or not via:
            continue
        piece = lengths.get(via, 0.0)
        rows.append({"radius_m": radius, "via": via, "piece_m": piece})
    frame = pd.DataFrame(rows)
    frame["needed_m"] = crossing_width + CAR_LENGTH_M
    return frame


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("results/collisions"))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--duration", type=int, default=900)
    parser.add_argument("--radii", default="4,8")
    parser.add_argument("--controllers", default=",".join(controller_names()))
    a = parser.parse_args()
    radii = [float(r) for r in a.radii.split(",")]
    for radius in radii:
        room = waiting_room(radius)
        print(f"radius {radius:g} m: right turns waiting inside the junction: {len(room)}, "
              f"lane piece before the waiting point {room['piece_m'].min():.2f}-"
              f"{room['piece_m'].max():.2f} m, a car clears the near crosswalk from "
              f"{room['needed_m'].iloc[0]:.1f} m")  # fmt: skip
    jobs = [(r, c, s, a.duration, str(a.out)) for r in radii
            for s in range(1, a.seeds + 1) for c in a.controllers.split(",")]  # fmt: skip
    with mp.get_context("spawn").Pool(a.jobs) as pool:
        rows = pool.map(_one, jobs, chunksize=1)
    frame = pd.DataFrame(rows)
    a.out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(a.out / "collisions.csv", index=False)
    counts = ["collisions", "ped_walkthrough", "ped_hit_moving", "vehicle", "monitor_latches",
              "teleports", "veh_never_inserted"]  # fmt: skip
    table = frame.groupby(["radius_m", "controller"])[counts].sum()
    table[["veh_wait_mean_s", "ped_wait_mean_s"]] = frame.groupby(["radius_m", "controller"])[
        ["veh_wait_mean_s", "ped_wait_mean_s"]
    ].mean()
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(table.round(1).to_string())
        print(frame.groupby("radius_m")[counts].sum().to_string())


if __name__ == "__main__":
    main()
