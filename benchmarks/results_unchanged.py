"""Results unchanged: a refactoring must not move a single number of ``compare``.

Runs ``crosslight compare`` on the grid with every registered controller, one seed, 900 s
days (learners: one training day, one training run, measured frozen and online), then
compares the ``summary.csv`` it writes with the reference kept next to this script,
column by column and row by row, ignoring wall times (every column whose name contains
``wall``) and the run id (a content hash that covers the crosslight version, so it changes
by design; the rows are matched by scenario, controller, rate and seed). Exit 0 when
identical, 1 with the differing cells listed otherwise.

    CROSSLIGHT_CACHE=/tmp/cl-cache .venv/bin/python benchmarks/results_unchanged.py \
        --out /tmp/cl-unchanged --jobs 2

``--record`` writes the reference from the current code instead (do that on the code
before a refactoring, commit it, then check after).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pandas as pd

from crosslight.control.registry import controller_names

REFERENCE = Path(__file__).with_name("reference") / "results_unchanged_grid.csv"
KEYS = ["scenario", "controller", "ped_rate", "seed"]


def compare_command(out: Path, jobs: int) -> list[str]:
    """The ``crosslight compare`` command line the reference was made with."""
    return [
        str(Path(sys.executable).with_name("crosslight")), "compare", "--scenario", "grid",
        "--controllers", ",".join(controller_names()), "--ped-rates", "high",
        "--seeds", "1", "--duration", "900", "--train-days", "1", "--train-runs", "1",
        "--eval", "frozen,online", "--jobs", str(jobs), "--out", str(out),
    ]  # fmt: skip


def result_columns(frame: pd.DataFrame) -> pd.DataFrame:
    """The frame without wall-time columns and run ids, rows in a fixed order."""
    kept = [c for c in frame.columns if "wall" not in c and c != "run_id"]
    return frame[kept].sort_values(KEYS).reset_index(drop=True)


def differences(reference: pd.DataFrame, current: pd.DataFrame) -> list[str]:
    """Every difference between two summaries, one line each (empty: identical)."""
    ref, cur = result_columns(reference), result_columns(current)
    lines: list[str] = []
    if list(ref.columns) != list(cur.columns):
        lines.append(f"columns differ: {sorted(set(ref.columns) ^ set(cur.columns))}")
        return lines
    ref_keys = ref[KEYS].astype(str).agg("/".join, axis=1).tolist()
    cur_keys = cur[KEYS].astype(str).agg("/".join, axis=1).tolist()
    if ref_keys != cur_keys:
        lines.append(f"runs differ: {sorted(set(ref_keys) ^ set(cur_keys))}")
        return lines
    for column in ref.columns:
        for key, a, b in zip(ref_keys, ref[column], cur[column], strict=True):
            same = (pd.isna(a) and pd.isna(b)) or a == b
            if not same:
                lines.append(f"{key} {column}: reference {a!r}, now {b!r}")
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="results folder (fresh)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--record", action="store_true", help="write the reference")
    args = parser.parse_args()
    command = compare_command(args.out, args.jobs)
    print("crosslight " + " ".join(command[1:]), flush=True)
    subprocess.run(command, check=True)
    current = pd.read_csv(args.out / "summary.csv")
    if args.record:
        REFERENCE.parent.mkdir(exist_ok=True)
        result_columns(current).to_csv(REFERENCE, index=False)
        print(f"reference written: {REFERENCE} ({len(current)} runs)")
        return 0
    found = differences(pd.read_csv(REFERENCE), current)
    for line in found:
        print(line)
    print(f"{'DIFFERENT' if found else 'identical'}: {len(current)} runs, "
          f"{len(found)} differing cells (wall times ignored)")  # fmt: skip
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
