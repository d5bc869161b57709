"""``summary.csv``: one row per run, and the statistics over seeds the report shows.

``aggregate`` gives, per (scenario, controller, ped_rate), the mean, the sample standard
deviation (ddof = 1), the number of runs ``n`` and the half-width of the 95 % confidence
interval of the mean, t(0.975, n − 1) · std / √n (Student's t; NaN for n = 1).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Final, get_type_hints

import pandas as pd

from crosslight.errors import CrosslightError, error_line
from crosslight.experiment import store
from crosslight.experiment.metrics import NOT_COUNTED, RunMetrics, compute_run_metrics

_TYPE_TO_DTYPE: Final = {str: "string", int: "int64", float: "float64"}

_HINTS: Final = get_type_hints(RunMetrics)
SUMMARY_DTYPES: Final[dict[str, str]] = {
    f.name: _TYPE_TO_DTYPE[_HINTS[f.name]] for f in fields(RunMetrics)
}
SUMMARY_COLUMNS: Final[tuple[str, ...]] = tuple(SUMMARY_DTYPES)
GROUP_KEYS: Final[tuple[str, ...]] = ("scenario", "controller", "ped_rate")
IDENTITY_COLUMNS: Final[tuple[str, ...]] = ("run_id", "scenario", "controller", "ped_rate", "seed")
METRIC_COLUMNS: Final[tuple[str, ...]] = tuple(
    c for c in SUMMARY_COLUMNS if c not in IDENTITY_COLUMNS
)

# Two-sided 95 % Student t quantiles t(0.975, df) for df = 1..30 (any statistics table).
_T975: Final[tuple[float, ...]] = (
    12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281,
    2.2010, 2.1788, 2.1604, 2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860,
    2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555, 2.0518, 2.0484, 2.0452, 2.0423,
)  # fmt: skip
_Z975: Final = 1.959963984540054


def t_quantile_975(df: int) -> float:
    """t(0.975, df); beyond the table, the Cornish-Fisher expansion (Abramowitz-Stegun 26.7.5)."""
    if df < 1:
        return math.nan
    if df <= len(_T975):
        return _T975[df - 1]
    z = _Z975
    g1 = (z**3 + z) / 4
    g2 = (5 * z**5 + 16 * z**3 + 3 * z) / 96
    g3 = (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / 384
    g4 = (79 * z**9 + 776 * z**7 + 1482 * z**5 - 1920 * z**3 - 945 * z) / 92160
    return z + g1 / df + g2 / df**2 + g3 / df**3 + g4 / df**4


def median_interval(
    values: Sequence[float], confidence: float = 0.95
) -> tuple[float, float] | None:
    """A distribution-free interval for the median of ``values`` (the sign test's): the k-th
    smallest and the k-th largest value, k the largest rank with
    P(Binomial(n, 1/2) < k) <= (1 - confidence) / 2, so it covers the median with at least
    ``confidence`` whatever the values' distribution. None when there are too few values for
    any interval to reach ``confidence`` (fewer than 6 at 95 %)."""
    n, ordered = len(values), sorted(values)
    tail, k = 0.0, 0
    while True:
        tail += math.comb(n, k) / 2**n  # P(Binomial(n, 1/2) <= k)
        if tail > (1 - confidence) / 2:
            break
        k += 1
    return None if k == 0 else (ordered[k - 1], ordered[n - k])


def write_summary(rows: Iterable[RunMetrics], path: Path) -> Path:
    """Write ``summary.csv`` (columns in :data:`SUMMARY_COLUMNS` order, atomically) and return
    its path."""
    handle = io.StringIO(newline="")
    writer = csv.DictWriter(handle, fieldnames=list(SUMMARY_COLUMNS))
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _csv_value(v) for k, v in row.as_row().items()})
    with store.atomic_path(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as out:
        out.write(handle.getvalue())
    return path


_REBUILD: Final = "delete it and run `crosslight report` to recompute it from the run folders"


def read_summary(path: Path) -> pd.DataFrame:
    """Read ``summary.csv`` with the column types enforced; raises if it is missing, empty or
    malformed (one line naming the file and the fix)."""
    if not path.is_file():
        raise CrosslightError(f"no summary at {path}: run the experiments first")
    try:
        frame = pd.read_csv(path, dtype={c: "string" for c in IDENTITY_COLUMNS[:4]})
    except pd.errors.EmptyDataError:
        raise CrosslightError(f"summary {path} is empty: {_REBUILD}") from None
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError, OSError) as exc:
        reason = " ".join(str(exc).split())[:120]
        raise CrosslightError(
            f"summary {path} is not a readable CSV ({reason}): {_REBUILD}"
        ) from None
    if "monitor_latches" not in frame.columns:  # written before the signal monitor existed
        frame["monitor_latches"] = 0
    if "ped_cut_offs" not in frame.columns:  # written before the crossing watch existed
        frame["ped_cut_offs"] = NOT_COUNTED
    missing = [c for c in SUMMARY_COLUMNS if c not in frame.columns]
    if missing:
        raise CrosslightError(f"summary {path} lacks columns {', '.join(missing)}: {_REBUILD}")
    if frame.empty:
        raise CrosslightError(f"summary {path} has no runs: {_REBUILD}")
    try:
        typed = frame[list(SUMMARY_COLUMNS)].astype(SUMMARY_DTYPES)
    except (TypeError, ValueError) as exc:
        reason = " ".join(str(exc).split())[:120]
        raise CrosslightError(
            f"summary {path} has a malformed value ({reason}): {_REBUILD}"
        ) from None
    if typed[list(IDENTITY_COLUMNS)].isna().any().any():
        raise CrosslightError(f"summary {path} has rows without a run id or seed: {_REBUILD}")
    return typed


def aggregate(df: pd.DataFrame, metrics: Iterable[str] = METRIC_COLUMNS) -> pd.DataFrame:
    """Per (scenario, controller, ped_rate): ``n`` and ``<metric>_{mean,std,ci95}``."""
    wanted = [m for m in metrics if m in df.columns]
    groups = df.groupby(list(GROUP_KEYS), sort=True, observed=True)
    out = groups.size().rename("n").to_frame()
    for metric in wanted:
        values = groups[metric]
        mean = values.mean()
        std = values.std(ddof=1)
        count = values.count()
        t = count.map(lambda n: t_quantile_975(int(n) - 1))
        out[f"{metric}_mean"] = mean
        out[f"{metric}_std"] = std
        out[f"{metric}_ci95"] = t * std / count.pow(0.5)
    return out.reset_index()


def improvement(
    df: pd.DataFrame, of: str = "maql", metric: str = "veh_wait_mean_s"
) -> pd.DataFrame:
    """How much lower (percent) ``of``'s mean ``metric`` is than each other controller's.

    ``df`` is a per-run summary. One row per (scenario, ped_rate, baseline):
    ``100 · (baseline_mean − of_mean) / baseline_mean``; positive means ``of`` is better
    for a lower-is-better metric. Empty if ``of`` has no runs.
    """
    columns = ["scenario", "ped_rate", "baseline", "of_mean", "baseline_mean", "improvement_pct"]
    means = df.groupby(list(GROUP_KEYS), observed=True)[metric].mean().reset_index()
    ours = means[means["controller"] == of].drop(columns="controller")
    others = means[means["controller"] != of]
    merged = others.merge(ours, on=["scenario", "ped_rate"], suffixes=("_base", "_of"))
    if merged.empty:
        return pd.DataFrame({c: pd.Series(dtype="float64") for c in columns})
    base = merged[f"{metric}_base"]
    result = pd.DataFrame(
        {
            "scenario": merged["scenario"],
            "ped_rate": merged["ped_rate"],
            "baseline": merged["controller"],
            "of_mean": merged[f"{metric}_of"],
            "baseline_mean": base,
            "improvement_pct": 100.0 * (base - merged[f"{metric}_of"]) / base.where(base != 0),
        }
    )
    return result.reset_index(drop=True)


def _csv_value(value: object) -> object:
    if isinstance(value, float) and math.isnan(value):
        return ""
    return value


def difference_ci95(a: Iterable[float], b: Iterable[float]) -> tuple[float, float]:
    """Mean of ``a`` minus mean of ``b`` and the half-width of its 95 % interval.

    Welch's interval for two samples with unequal variances: t(0.975, ν) · √(s²ₐ/nₐ + s²ᵦ/nᵦ)
    with the Welch-Satterthwaite ν rounded down (conservative). NaN half-width if either
    sample has fewer than two values.
    """
    xs = [v for v in a if not math.isnan(v)]
    ys = [v for v in b if not math.isnan(v)]
    if not xs or not ys:
        return math.nan, math.nan
    diff = sum(xs) / len(xs) - sum(ys) / len(ys)
    if len(xs) < 2 or len(ys) < 2:
        return diff, math.nan
    va = _variance(xs) / len(xs)
    vb = _variance(ys) / len(ys)
    if va + vb == 0:
        return diff, 0.0
    nu = (va + vb) ** 2 / (va**2 / (len(xs) - 1) + vb**2 / (len(ys) - 1))
    return diff, t_quantile_975(max(1, math.floor(nu))) * math.sqrt(va + vb)


def _variance(values: list[float]) -> float:
    mean = sum(values) / len(values)
    return sum((v - mean) ** 2 for v in values) / (len(values) - 1)


# --- summarising run folders ----------------------------------------------------------------


@dataclass(frozen=True)
class RunFailure:
    run_id: str
    error: str  # one line


@dataclass(frozen=True)
class Summary:
    rows: list[RunMetrics]
    failures: list[RunFailure]  # finished folders whose metrics could not be read
    path: Path | None  # None if there was nothing to write


def summarise(folders: Sequence[Path], summary_path: Path) -> Summary:
    """Metrics of every run folder into ``summary_path`` (not written if none is readable)."""
    rows: list[RunMetrics] = []
    failures: list[RunFailure] = []
    for folder in folders:
        try:
            rows.append(compute_run_metrics(folder))
        except (CrosslightError, OSError, ValueError) as exc:
            failures.append(RunFailure(folder.name, f"metrics: {error_line(exc)}"))
    if not rows:
        return Summary(rows, failures, None)
    return Summary(rows, failures, write_summary(rows, summary_path))


def summarise_runs(results_dir: Path, run_ids: Sequence[str]) -> Summary:
    """``summary.csv`` of these runs only (a plan's finished runs: no stale settings)."""
    folders = [store.run_folder(results_dir, run_id) for run_id in run_ids]
    return summarise(folders, results_dir / store.SUMMARY_CSV)


def rebuild_summary(results_dir: Path) -> Summary:
    """``summary.csv`` from every finished run stored in ``results_dir`` (for ``report``)."""
    if not results_dir.is_dir():
        raise CrosslightError(f"results folder {results_dir} not found: check the path")
    runs = store.runs_dir(results_dir)
    stored = sorted(runs.iterdir()) if runs.is_dir() else []
    for folder in stored:
        damage = store.check_run(folder, folder.name) if folder.is_dir() else ""
        if damage and not folder.name.endswith(store.PARTIAL_SUFFIX):
            raise CrosslightError(
                f"run folder {folder} cannot be read ({damage}): rerun the compare that made "
                f"{results_dir} to redo it, or delete the folder"
            )
    folders = store.finished_runs(results_dir)
    if not folders:
        raise CrosslightError(
            f"no finished runs in {store.runs_dir(results_dir)}: run `crosslight compare` first"
        )
    summary = summarise(folders, results_dir / store.SUMMARY_CSV)
    if summary.path is None:
        first = summary.failures[0]
        raise CrosslightError(f"no readable run in {results_dir}: {first.run_id}: {first.error}")
    return summary


def mixed_settings(rows: Sequence[RunMetrics], results_dir: Path) -> list[str]:
    """Settings that differ between runs of one group (they should not be averaged)."""
    seen: dict[str, set[str]] = {}
    for row in rows:
        try:
            record = store.read_record(store.run_folder(results_dir, row.run_id))
        except CrosslightError:
            continue
        seen.setdefault("duration_s", set()).add(str(record.duration_s))
    return [f"{k}: {', '.join(sorted(v))}" for k, v in seen.items() if len(v) > 1]
