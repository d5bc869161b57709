"""Build ``report.md`` and a self-contained ``report.html`` from stored results only.

Inputs, all under ``results_dir``: ``summary.csv`` (see :mod:`crosslight.experiment.summary`)
and, per run, ``runs/<run_id>/run.json``, ``timeseries.parquet`` and ``training.csv``. The
report is composed once as a list of blocks and rendered twice, so both files say the same.
Controllers or pedestrian rates without runs are simply absent.
"""

from __future__ import annotations

import base64
import functools
import hashlib
import html
import math
import re
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import pandas as pd

from crosslight.errors import CrosslightError
from crosslight.experiment import store
from crosslight.experiment.intersections import (
    PEDESTRIAN_LOS_BOUNDS_S,
    VEHICLE_LOS_BOUNDS_S,
    intersection_delays,
    pedestrian_los,
    vehicle_los,
)
from crosslight.experiment.summary import (
    aggregate,
    difference_ci95,
    improvement,
    read_summary,
    t_quantile_975,
)
from crosslight.report.blocks import Block, Bullets, Heading, Image, Paragraph, Table
from crosslight.report.drawing import FigureDrawer, figure_drawer
from crosslight.report.faults import faults_section
from crosslight.report.figures import (
    BAR_FIGURES,
    LATCHED_MARK,
    NetworkDrawing,
    bar_figure,
    clock_text,
    learning_curve_figure,
    los_map_figure,
    mean_curve,
    network_queue_curve,
    ordered_controllers,
    ordered_ped_rates,
    queue_curve_figure,
    rate_figure,
    read_network_drawing,
)
from crosslight.scenarios.base import PedRate
from crosslight.scenarios.registry import is_net_file

if TYPE_CHECKING:
    from crosslight.model.topology import NetworkModel

SUMMARY_CSV: Final = store.SUMMARY_CSV
FIGURES_DIR: Final = store.FIGURES_DIR
OURS: Final = "maql"
# The seed paper, section V: MAQL's vehicle waiting time is this much lower than MARL's (%).
PAPER_VEH_WAIT_LOWER_THAN_MARL_PCT: Final[dict[str, float]] = {
    "high": 16.7,
    "medium": 12.2,
    "low": 7.0,
}
RESULT_METRICS: Final[tuple[tuple[str, str], ...]] = (
    ("veh_queue_cum", "veh queue cum. (veh·s)"),
    ("ped_queue_cum", "ped queue cum. (person·s)"),
    ("veh_wait_mean_s", "veh wait (s)"),
    ("ped_wait_mean_s", "ped wait (s)"),
    ("veh_travel_mean_s", "veh travel (s)"),
    ("ped_travel_mean_s", "ped travel (s)"),
    ("veh_delay_mean_s", "veh delay (s)"),
    ("co2_kg", "CO2 (kg)"),
    ("co_kg", "CO (kg)"),
    ("fuel_l", "fuel (l)"),
    ("noise_db", "noise (dB(A))"),
)
SIGNIFICANT_DIGITS: Final = 3


@dataclass(frozen=True, slots=True)
class StoredRun:
    """One run folder's ``run.json`` and where the folder is."""

    run_dir: Path
    info: dict[str, Any]


def build_report(
    results_dir: Path, *, attribution: str | None = None, jobs: int = 1
) -> tuple[Path, Path]:
    """Write ``report.md``, ``report.html`` and ``figures/*.png``; return the two reports.

    ``attribution`` is printed small on every figure; by default it is the ``attribution``
    stored in the runs' ``run.json`` (top level or in ``settings``), if any. ``jobs``: the
    figures are drawn in up to this many processes (:mod:`crosslight.report.drawing`).
    Raises :class:`~crosslight.errors.CrosslightError` if ``summary.csv`` is missing or empty.
    """
    summary = read_summary(results_dir / SUMMARY_CSV)
    runs = load_stored_runs(results_dir, summary["run_id"])
    if attribution is None:
        attribution = _stored_attribution(runs.values())
    precision = _Precision(summary)
    figures_dir = results_dir / FIGURES_DIR
    with figure_drawer(jobs) as drawer:
        blocks = _blocks(results_dir, summary, runs, attribution, precision, figures_dir, drawer)
    md_path = store.atomic_write_text(
        results_dir / store.REPORT_MD, render_markdown(blocks, results_dir)
    )
    html_path = store.atomic_write_text(results_dir / store.REPORT_HTML, render_html(blocks))
    return md_path, html_path


def _blocks(
    results_dir: Path,
    summary: pd.DataFrame,
    runs: dict[str, StoredRun],
    attribution: str,
    precision: _Precision,
    figures_dir: Path,
    drawer: FigureDrawer,
) -> list[Block]:
    """The whole report, its figures asked of ``drawer``."""
    return [
        Heading(1, "crosslight results"),
        Paragraph(
            f"Built from the stored results in {results_dir.name}/ ({len(summary)} runs). "
            + _n_sentence(summary)
            + " Definitions of every metric are at the end of this report."
        ),
        *([Paragraph(attribution)] if attribution else []),
        *_setup_section(summary, runs),
        *_results_section(summary, precision),
        *_improvement_section(summary, precision),
        *_intersection_section(summary, runs, figures_dir, attribution, drawer),
        *_shield_section(summary, runs),
        *_safety_section(summary),
        *_figures_section(summary, runs, figures_dir, attribution, drawer),
        *faults_section(results_dir),
        *_definitions_section(),
    ]


def _n_sentence(summary: pd.DataFrame) -> str:
    counts = summary.groupby(["scenario", "controller", "ped_rate"], observed=True).size()
    ns = sorted({int(n) for n in counts})
    runs = "runs (one per seed; a frozen learner's, one per training run and seed)"
    if len(ns) == 1:
        n = ns[0]
        text = f"Every cell is the mean over n = {n} {runs}" + (
            f" with the half-width of its 95 % confidence interval (Student's t, "
            f"t(0.975, {n - 1}) = {t_quantile_975(n - 1):.3g})."
            if n > 1
            else " (a single run: no confidence interval)."
        )
    else:
        text = (
            f"Cells are means over n = {', '.join(map(str, ns))} {runs} (n per row in the "
            "tables) with the half-width of the 95 % confidence interval (Student's t)."
        )
    if ns[0] < 5:
        text += (
            f" With as few as {ns[0]} run{'s' if ns[0] > 1 else ''} the intervals are wide: "
            "treat a difference as real "
            'only where it is not marked "n.s." (not significant: the 95 % interval of the '
            "difference includes zero)."
        )
    return text


def load_stored_runs(results_dir: Path, run_ids: Iterable[str]) -> dict[str, StoredRun]:
    """The validated ``run.json`` of every run in ``run_ids`` whose folder is stored, by run
    id; a damaged one is an error naming the file and the fix (a report never drops a run
    silently). A run without a folder (a summary.csv alone) reports its row only."""
    runs: dict[str, StoredRun] = {}
    for run_id in dict.fromkeys(str(r) for r in run_ids):
        folder = store.run_folder(results_dir, run_id)
        if folder.is_dir():
            runs[run_id] = StoredRun(folder, store.read_record(folder).as_dict())
    return runs


# --- sections -------------------------------------------------------------------------------


def _setup_section(summary: pd.DataFrame, runs: dict[str, StoredRun]) -> list[Block]:
    infos = [runs[r].info for r in summary["run_id"] if r in runs]

    def values(key: str, source: Iterable[dict[str, Any]] = infos) -> str:
        found = sorted({str(i[key]) for i in source if key in i}, key=_natural)
        return ", ".join(found) if found else "not recorded"

    learning = [i for i in infos if int(i.get("train_days", 0) or 0) > 0]
    train_days = sorted({f"{i['controller']}: {i['train_days']}" for i in learning})
    versions = [i.get("versions", {}) for i in infos]
    settings = [i.get("settings", {}) for i in infos]
    budget = training_budget(runs)
    if train_days:
        before = ", ".join(train_days)
    elif budget:  # frozen policies, trained in runs of their own (the budget's lines)
        before = "none (the learners act on frozen policies trained in separate runs)"
    elif online := _learners(i.get("controller", "") for i in infos):
        before = (
            f"none: {', '.join(online)} started untrained and learned during the measured day "
            "(its results are those of a learner still exploring)"
        )
    else:
        before = "none (no learning controllers)"
    blocks: list[Block] = [
        Heading(2, "Setup"),
        Bullets(
            (
                f"Scenarios: {', '.join(sorted(summary['scenario'].unique()))}",
                f"Controllers: {', '.join(ordered_controllers(summary['controller']))}",
                "Pedestrian rates: "
                + ", ".join(map(_rate_name, ordered_ped_rates(summary["ped_rate"]))),
                f"Seeds: {', '.join(sorted(map(str, summary['seed'].unique()), key=_natural))}",
                f"Measured window: {_window_text(infos)}",
                f"Training days before the measured day: {before}",
                *(f"Training budget, {line}" for line in budget),
                f"Change intervals (--timing): {values('timing', settings)} (mutcd: yellow and "
                "all-red from ITE's formulas within MUTCD's limits; program: those of the "
                "network's own signal programs; every other safety rule is the same under both)",
                *_change_interval_lines(summary, runs),
                "A pedestrian's longest wait before the shield serves the crosswalk "
                f"(--ped-max-wait): {_ped_max_wait_text(settings)}",
                f"crosslight version: {values('crosslight', versions)}; "
                f"SUMO version: {values('sumo', versions)}",
            )
        ),
    ]
    demand = (
        summary.groupby(["scenario", "ped_rate"], observed=True)[["veh_loaded", "ped_loaded"]]
        .mean()
        .reset_index()
    )
    rows = [
        (str(r.scenario), str(r.ped_rate), _fmt(r.veh_loaded), _fmt(r.ped_loaded))
        for r in _sort_rates(demand).itertuples()
    ]
    descriptions = sorted(
        {
            (str(i.get("scenario", "")), str(i["scenario_description"]))
            for i in infos
            if i.get("scenario_description")
        }
    )
    blocks += [
        Paragraph(
            "Demand: the vehicles and persons the runs loaded, departing in the window (the "
            "mean over runs); below the table, where they come from."
        ),
        Table(("scenario", "ped rate", "vehicles", "persons"), tuple(rows)),
        *([Bullets(tuple(f"{n}: {text}" for n, text in descriptions))] if descriptions else []),
    ]
    return blocks


def _drives_signals(info: Mapping[str, Any]) -> bool:
    """Whether a stored run's controller drove the signals through the shield (its audit
    has intersections), not SUMO's own programs."""
    return bool((info.get("shield") or {}).get("by_intersection"))


def _change_interval_lines(summary: pd.DataFrame, runs: dict[str, StoredRun]) -> list[str]:
    """Per scenario where SUMO's own programs ran beside controllers the shield drove with
    mutcd timing: the change intervals each group showed (they switch at different costs)."""
    lines = []
    for scenario, group in summary.groupby("scenario", observed=True):
        infos = [runs[str(r)].info for r in group["run_id"] if str(r) in runs]
        programs = sorted({str(i["controller"]) for i in infos if not _drives_signals(i)})
        shielded = sorted(
            {
                str(i["controller"])
                for i in infos
                if _drives_signals(i) and (i.get("settings") or {}).get("timing") == "mutcd"
            }
        )
        net = _net_file_of(runs, group)
        if not programs or not shielded or net is None:
            continue
        program, mutcd = _change_intervals_of(net)
        lines.append(
            f"Change intervals on {scenario}: SUMO's own programs ({', '.join(programs)}) "
            f"show the network's, {program}, whatever --timing says; under mutcd the "
            f"controllers the shield drives ({', '.join(ordered_controllers(shielded))}) "
            f"show {mutcd} (over the signals' vehicle links): the two groups do not pay the "
            "same lost time per change"
        )
    return lines


@functools.lru_cache(maxsize=4)
def _change_intervals_of(net_file: str) -> tuple[str, str]:
    """The yellow and all-red ranges of ``net_file``'s own programs and of mutcd, as text."""
    from crosslight.control.timing import (
        ShieldConfig,
        TimingProfile,
        program_change_intervals,
        signal_timing,
    )

    config = ShieldConfig(timing=TimingProfile.MUTCD)
    prog_y: list[float] = []
    prog_r: list[float] = []
    mut_y: list[float] = []
    mut_r: list[float] = []
    model = _model_of(net_file)
    for tls_id in model.ids:
        inter = model[tls_id]
        vehicle = [k.index for k in inter.links if not k.is_pedestrian]
        copied = program_change_intervals(inter)
        if copied is not None:
            prog_y += [copied[0][i] for i in vehicle]
            prog_r += [copied[1][i] for i in vehicle]
        timing = signal_timing(inter, config)
        mut_y += [config.steps(timing.yellow_s[i]) for i in vehicle]
        mut_r += [config.steps(timing.all_red_s[i]) for i in vehicle]

    def span(values: list[float]) -> str:
        low, high = min(values), max(values)
        return f"{_fmt(low)} s" if low == high else f"{_fmt(low)}–{_fmt(high)} s"

    program = f"yellow {span(prog_y)} and all-red {span(prog_r)}" if prog_y else "no yellow at all"
    return program, f"yellow {span(mut_y)} and all-red {span(mut_r)}"


def _window_text(infos: Sequence[dict[str, Any]]) -> str:
    """``07:00–07:30 (time of day; 1,800 s simulated)`` or the simulation times."""
    windows = sorted(
        {
            (i.get("clock_start_s"), int(i.get("begin_s", 0) or 0), int(i["duration_s"]))
            for i in infos
            if "duration_s" in i
        },
        key=str,
    )
    if not windows:
        return "not recorded"
    texts = []
    for clock, begin, duration in windows:
        if clock is None:
            texts.append(f"simulation time {begin:,}–{begin + duration:,} s")
        else:
            start = int(clock) + begin
            texts.append(
                f"{clock_text(start)}–{clock_text(start + duration)} time of day "
                f"({duration:,} s simulated)"
            )
    return "; ".join(texts)


def _results_section(summary: pd.DataFrame, precision: _Precision) -> list[Block]:
    agg = aggregate(summary, [m for m, _ in RESULT_METRICS])
    uniform_n = agg["n"].nunique() == 1
    blocks: list[Block] = [
        Heading(2, "Results (mean ± 95 % CI over runs)"),
        Paragraph(
            'Bold: the best (lowest) mean of the column, and any mean equal to it. "n.s.": not '
            "significantly different from the best (the 95 % Welch interval of the difference "
            "includes zero; not marked where a single run leaves no interval). Totals "
            "(queues, CO2, CO, fuel) are per measured day over the whole network."
        ),
    ]
    for (scenario, rate), group in _by_scenario_rate(agg):
        mine = summary[(summary["scenario"] == scenario) & (summary["ped_rate"] == rate)]
        controllers = ordered_controllers(group["controller"])
        offset = 1 if uniform_n else 2
        # nobody walks here (a map without pedestrians): the persons' columns have no values,
        # not a best of zeros
        nobody = not _anyone_walks(mine)
        latched = _latched_runs(mine)
        rows = []
        bold: set[tuple[int, int]] = set()
        for controller in controllers:
            row = group[group["controller"] == controller].iloc[0]
            cells = [
                "–" if nobody and metric.startswith("ped_") else precision.mean_ci(metric, row)
                for metric, _ in RESULT_METRICS
            ]
            name = f"{controller} {LATCHED_MARK}" if controller in latched else controller
            rows.append([name, *([] if uniform_n else [str(int(row["n"]))]), *cells])
        # a row with a latch measured flash (or all-red) from then on: never the best
        judged = mine[~mine["controller"].isin(latched)]
        for j, (metric, _) in enumerate(RESULT_METRICS):
            if nobody and metric.startswith("ped_"):
                continue
            means = judged.groupby("controller", observed=True)[metric].mean().dropna()
            if means.empty:
                continue
            best, low = str(means.idxmin()), float(means.min())
            shown = [str(r[j + offset]).split(" ±")[0] for r in rows]  # the means as printed
            best_shown = shown[controllers.index(best)] if best in controllers else None
            for i, controller in enumerate(controllers):
                if controller not in means.index:
                    continue
                if (
                    math.isclose(float(means[controller]), low, rel_tol=1e-12, abs_tol=1e-12)
                    or shown[i] == best_shown
                ):
                    bold.add((i, j + offset))  # the best, and every mean tied with it as shown
                elif _significant(mine, metric, controller, best) is False:
                    rows[i][j + offset] += " n.s."
        header = (
            "controller",
            *([] if uniform_n else ["n"]),
            *(label for _, label in RESULT_METRICS),
        )
        blocks += [
            Heading(3, _rate_title(scenario, rate)),
            Table(header, tuple(tuple(r) for r in rows), frozenset(bold)),
        ]
        if latched:
            blocks.append(Paragraph(_latched_note(latched)))
        cut_off = _cut_off_note(mine, controllers)
        if cut_off:
            blocks.append(Paragraph(cut_off))
    return blocks


def _cut_off_note(runs: pd.DataFrame, controllers: Sequence[str]) -> str:
    """A line under a results table whose runs gave vehicles green across a crossing people
    were still on (summary rows' ``ped_cut_offs``): who did, how often per run. Empty when
    none did."""
    by_controller = runs.groupby("controller", observed=True)["ped_cut_offs"]
    uncounted = {str(c) for c, v in by_controller.min().items() if int(v) < 0}  # stored before
    totals = {str(c): int(v) for c, v in by_controller.sum().items() if str(c) not in uncounted}
    sizes = {str(c): int(v) for c, v in by_controller.size().items()}
    hit = [c for c in controllers if totals.get(c, 0) > 0]
    if not hit:
        return ""
    parts = [f"{c} {totals[c] / sizes[c]:,.1f} a run" for c in hit]
    clean = [c for c in controllers if c in totals and c not in hit]
    rest = f"; {', '.join(clean)}: none" if clean else ""
    return (
        "Pedestrians cut off (vehicles shown a green across a crossing people were still on, "
        f"counted on what SUMO showed): {', '.join(parts)}{rest}. A controller that does it "
        "takes that time from the people on the crossing: its waits are not bought at the "
        "same safety (see Safety counters)."
    )


def _latched_runs(runs: pd.DataFrame) -> dict[str, tuple[int, int, int]]:
    """Per controller whose runs (summary rows) the signal monitor latched: (runs with a
    latch, its runs, intersections latched over them)."""
    out: dict[str, tuple[int, int, int]] = {}
    for controller, group in runs.groupby("controller", observed=True):
        latches = group["monitor_latches"].fillna(0).astype(int)
        if int(latches.sum()) > 0:
            out[str(controller)] = (int((latches > 0).sum()), len(group), int(latches.sum()))
    return out


def _latched_note(latched: Mapping[str, tuple[int, int, int]]) -> str:
    parts = [
        f"{controller}: {hit} of {n} run{'s' if n != 1 else ''}, {total} intersection"
        f"{'s' if total != 1 else ''}"
        for controller, (hit, n, total) in latched.items()
    ]
    return (
        f"{LATCHED_MARK}: the signal monitor latched intersections in these runs "
        f"({'; '.join(parts)}): a state SUMO showed had foes active together or a green "
        "ending without yellow (see Signal monitor). From the latch on, such an "
        "intersection flashes (or shows all-red) for the rest of the run, so the row "
        "measures that, not the controller alone; it is never marked best."
    )


def _anyone_walks(runs: pd.DataFrame) -> bool:
    """Whether any of these runs (summary rows) had a pedestrian in its demand."""
    return bool((runs["ped_loaded"] > 0).any())


def _rate_name(rate: str) -> str:
    """A rate as the set-up lists it: ``files`` says whose pedestrians they are."""
    return "files (the persons of the route files)" if rate == PedRate.FILES else rate


def _rate_title(scenario: object, rate: object) -> str:
    """``grid, high pedestrian rate``; ``resco:cologne8, no pedestrians`` for rate none;
    ``grid, pedestrians from the route files`` for rate files."""
    if rate == PedRate.NONE:
        return f"{scenario}, no pedestrians"
    if rate == PedRate.FILES:
        return f"{scenario}, pedestrians from the route files"
    return f"{scenario}, {rate} pedestrian rate"


def _values(runs: pd.DataFrame, metric: str, controller: str) -> list[float]:
    return [float(v) for v in runs.loc[runs["controller"] == controller, metric]]


def _significant(runs: pd.DataFrame, metric: str, a: str, b: str) -> bool | None:
    """Whether the 95 % interval of mean(a) − mean(b) excludes zero; None without an
    interval (a single run on either side)."""
    diff, half = difference_ci95(_values(runs, metric, a), _values(runs, metric, b))
    return None if math.isnan(half) else abs(diff) > half


def _improvement_section(summary: pd.DataFrame, precision: _Precision) -> list[Block]:
    blocks: list[Block] = [Heading(2, f"Improvement of {OURS} over each baseline")]
    if OURS not in set(summary["controller"]):
        return [*blocks, Paragraph(f"No {OURS} runs in these results.")]
    blocks.append(
        Paragraph(
            f"Percent lower mean waiting time of {OURS} than the baseline (positive: {OURS} "
            "waits less), and the difference of the means with its 95 % Welch interval "
            "(n.s.: the interval includes zero, so the seeds do not show a difference). The "
            "seed paper reports 16.7 %, 12.2 % and 7.0 % lower vehicle waiting time than MARL "
            "at high, medium and low pedestrian rates (shown for reference; its map, demand "
            "and simulator version differ)."
        )
    )
    veh = improvement(summary, of=OURS, metric="veh_wait_mean_s")
    ped = improvement(summary, of=OURS, metric="ped_wait_mean_s")
    merged = veh.merge(
        ped, on=["scenario", "ped_rate", "baseline"], how="left", suffixes=("_veh", "_ped")
    )
    rows = []
    any_latched = False
    for (scenario, rate), group in _by_scenario_rate(merged):
        mine = summary[(summary["scenario"] == scenario) & (summary["ped_rate"] == rate)]
        latched = _latched_runs(mine)
        any_latched = any_latched or bool(latched)
        for baseline in ordered_controllers(group["baseline"]):
            r = group[group["baseline"] == baseline].iloc[0]
            paper = PAPER_VEH_WAIT_LOWER_THAN_MARL_PCT.get(rate) if baseline == "marl" else None
            shown = f"{baseline} {LATCHED_MARK}" if baseline in latched else baseline
            cells: list[str] = [str(r["scenario"]), rate, shown]
            for kind, metric in (("veh", "veh_wait_mean_s"), ("ped", "ped_wait_mean_s")):
                diff, half = difference_ci95(
                    _values(mine, metric, baseline), _values(mine, metric, OURS)
                )
                ours = precision.fmt(metric, r[f"of_mean_{kind}"])
                cells += [
                    f"{ours}{' ' + LATCHED_MARK if OURS in latched else ''} vs "
                    f"{precision.fmt(metric, r[f'baseline_mean_{kind}'])}",
                    _pct(r[f"improvement_pct_{kind}"]),
                    precision.diff(metric, diff, half),
                ]
                if kind == "veh":
                    cells.append("–" if paper is None else f"{paper:.1f} %")
            rows.append(tuple(cells))
    header = (
        "scenario",
        "ped rate",
        "baseline",
        f"veh wait (s), {OURS} vs baseline",
        "veh wait lower by",
        "veh wait saved (s), 95 % CI",
        "paper (vs MARL)",
        f"ped wait (s), {OURS} vs baseline",
        "ped wait lower by",
        "ped wait saved (s), 95 % CI",
    )
    blocks.append(Table(header, tuple(rows)))
    if any_latched:
        blocks.append(
            Paragraph(
                f"{LATCHED_MARK}: the signal monitor latched some of that controller's "
                "intersections (see the results' note and Signal monitor): from the latch "
                "on, the comparison is with flash (or all-red) operation."
            )
        )
    return blocks


def _intersection_section(
    summary: pd.DataFrame,
    runs: dict[str, StoredRun],
    figures_dir: Path,
    attribution: str,
    drawer: FigureDrawer,
) -> list[Block]:
    veh_bounds = ", ".join(
        f"{g} ≤ {b:g} s" for g, b in zip("ABCDE", VEHICLE_LOS_BOUNDS_S, strict=True)
    )
    ped_bounds = ", ".join(
        f"{g} ≤ {b:g} s" for g, b in zip("ABCDE", PEDESTRIAN_LOS_BOUNDS_S, strict=True)
    )
    blocks: list[Block] = [
        Heading(2, "Intersections: delay and level of service"),
        Paragraph(
            "Delay per vehicle at an intersection: the time vehicles spent halting (speed "
            "< 0.1 m/s) on its approaches up to 200 m back, summed over the measured day, "
            "divided by the vehicles that crossed its stop lines (counted by a detector 0.5 m "
            "before each stop line). This is the time-in-queue estimate of the HCM's field "
            "method for control delay, sampled every second; it omits the HCM's acceleration-"
            "deceleration correction, so it is a lower bound of control delay. Delay per "
            "pedestrian: the time pedestrians stood waiting at its crosswalk ends, divided by "
            'the pedestrians counted crossing. Means over seeds; "all" is the network '
            "total (all delay over all vehicles or pedestrians served)."
        ),
        Paragraph(
            f"Level of service (LOS), vehicles: the HCM signalised-intersection thresholds "
            f"on control delay per vehicle ({veh_bounds}, F above 80 s). Pedestrians: the "
            f"HCM 2000 thresholds for pedestrian delay at signalised crossings ({ped_bounds}, "
            "F above 60 s); later HCM editions grade pedestrians by a score of which delay is "
            "one part."
        ),
    ]
    per_run: list[dict[str, Any]] = []
    for r in summary.itertuples():
        run = runs.get(str(r.run_id))
        if run is None:
            continue
        for d in intersection_delays(run.run_dir):
            per_run.append(
                {
                    "scenario": r.scenario,
                    "ped_rate": r.ped_rate,
                    "controller": r.controller,
                    "run_id": r.run_id,
                    "tls_id": d.tls_id,
                    "veh_served": d.veh_served,
                    "ped_served": d.ped_served,
                    "veh_delay_total": d.veh_delay_s * d.veh_served if d.veh_served else 0.0,
                    "ped_delay_total": d.ped_delay_s * d.ped_served if d.ped_served else 0.0,
                    "veh_delay_s": d.veh_delay_s,
                    "ped_delay_s": d.ped_delay_s,
                }
            )
    if not per_run:
        return [
            *blocks,
            Paragraph(
                "Not measured in these runs (their folders hold no detectors.xml: they were "
                "made by an older crosslight; rerun them to get this section)."
            ),
        ]
    frame = pd.DataFrame(per_run)
    for (scenario, rate), group in _by_scenario_rate(frame):
        title = _rate_title(scenario, rate)
        stem = f"{_scenario_slug(scenario)}_{_slug(rate)}"
        controllers = ordered_controllers(group["controller"])
        tls_ids = sorted(group["tls_id"].unique(), key=_natural_id)
        blocks.append(Heading(3, title))
        for who, kind, grade in (
            ("vehicles", "veh", vehicle_los),
            ("pedestrians", "ped", pedestrian_los),
        ):
            if not group[f"{kind}_served"].any():  # e.g. a map without pedestrians
                blocks.append(
                    Paragraph(
                        f"No {who[:-1]} was counted at a signal in these runs ({title}): "
                        f"no {who[:-1]} delay or level of service to grade."
                    )
                )
                continue
            means = group.groupby(["controller", "tls_id"])[f"{kind}_delay_s"].mean()
            always_green = _always_green(runs, group)
            counted = group[~group["tls_id"].isin(always_green)]
            network = counted.groupby(["controller", "run_id"])[
                [f"{kind}_delay_total", f"{kind}_served"]
            ].sum()
            network_delay = (
                (network[f"{kind}_delay_total"] / network[f"{kind}_served"].where(lambda v: v > 0))
                .groupby(level="controller")
                .mean()
            )
            rows = []
            grades: dict[str, dict[str, str]] = {c: {} for c in controllers}
            for tls_id in [*tls_ids, "all"]:
                cells = [f"{tls_id} (one green)" if tls_id in always_green else tls_id]
                for controller in controllers:
                    if tls_id == "all":
                        value = float(network_delay.get(controller, math.nan))
                    else:
                        value = float(means.get((controller, tls_id), math.nan))
                        grades[controller][tls_id] = grade(value)
                    cells.append("–" if math.isnan(value) else f"{value:.1f} {grade(value)}")
                rows.append(tuple(cells))
            note = (
                f" The {len(always_green)} signals marked one green have a single green phase "
                "(ramp signals: crosslight's controllers keep them green, SUMO's program cycles "
                'them through a short red); they are left out of "all", which they would '
                "dilute with vehicles that hardly stop."
                if always_green and kind == "veh"
                else ""
            )
            blocks += [
                Paragraph(f"Delay per {who[:-1]} (s) and LOS, {title}:{note}"),
                Table(("intersection", *controllers), tuple(rows)),
            ]
            drawing = _network_drawing(runs, group)
            if drawing is not None:
                path = figures_dir / f"{stem}_los_{kind}.png"
                drawer.draw(los_map_figure, drawing, grades, path, title, who, attribution)
                blocks.append(Image(path, f"Level of service of {who} per intersection ({title})."))
    return blocks


def _net_file_of(runs: dict[str, StoredRun], group: pd.DataFrame) -> str | None:
    """The net file ``group``'s runs name, if it still exists."""
    for run_id in group["run_id"].unique():
        net = runs[str(run_id)].info.get("net_file") if str(run_id) in runs else None
        if net and Path(net).is_file():
            return str(net)
    return None


def _network_drawing(runs: dict[str, StoredRun], group: pd.DataFrame) -> NetworkDrawing | None:
    """The map of the runs' network, from the net file they name, if it still exists."""
    net = _net_file_of(runs, group)
    return _drawing_of(net) if net is not None else None


def _always_green(runs: dict[str, StoredRun], group: pd.DataFrame) -> frozenset[str]:
    """The signals of ``group``'s network with one green phase (a ramp signal: a controller
    of crosslight's keeps it green, SUMO's program cycles it through a short red); empty if
    the network file is not at hand."""
    net = _net_file_of(runs, group)
    return _always_green_of(net) if net is not None else frozenset()


@functools.lru_cache(maxsize=4)
def _model_of(net_file: str) -> NetworkModel:
    from crosslight.model.build import build_network_model

    return build_network_model(Path(net_file))


@functools.lru_cache(maxsize=4)
def _always_green_of(net_file: str) -> frozenset[str]:
    model = _model_of(net_file)
    found = set()
    for tls_id in model.ids:
        inter = model[tls_id]
        vehicle = [k.index for k in inter.links if not k.is_pedestrian]
        greens = {
            "".join(p.state[i] for i in vehicle)
            for p in inter.program
            if any(p.state[i] in "Gg" for i in vehicle)
        }
        if len(greens) == 1:
            found.add(tls_id)
    return frozenset(found)


@functools.lru_cache(maxsize=4)
def _drawing_of(net_file: str) -> NetworkDrawing:
    model = _model_of(net_file)
    positions = {i: (model[i].x, model[i].y) for i in model.ids}
    return read_network_drawing(Path(net_file), positions)


def _ped_max_wait_text(settings: Sequence[Mapping[str, Any]]) -> str:
    """The bounds the runs' shields kept (a run from before the bound has none recorded)."""
    found: set[str] = set()
    for s in settings:
        if "ped_max_wait_s" not in s:
            found.add("none (runs from before the bound)")
        elif s["ped_max_wait_s"] is None:
            found.add("none (--ped-max-wait none)")
        else:
            found.add(f"{float(s['ped_max_wait_s']):g} s")
    return ", ".join(sorted(found)) or "not recorded"


def _shield_section(summary: pd.DataFrame, runs: dict[str, StoredRun]) -> list[Block]:
    rows = []
    for controller in ordered_controllers(summary["controller"]):
        mine = summary[summary["controller"] == controller]
        reasons: Counter[str] = Counter()
        kinds: Counter[str] = Counter()  # "kind at intersection" of each violation
        caps = served_at_bound = 0
        for run_id in mine["run_id"]:
            shield = runs[run_id].info.get("shield") or {} if run_id in runs else {}
            reasons.update({str(k): int(v) for k, v in (shield.get("by_reason") or {}).items()})
            for tls_id, audit in (shield.get("by_intersection") or {}).items():
                caps += int(audit.get("ped_hold_caps", 0) or 0)
                served_at_bound += int(audit.get("forced_by_ped_wait", 0) or 0)
                for kind, count in (audit.get("violations") or {}).items():
                    kinds[f"{kind} at {tls_id}"] += int(count)
        by_reason = ", ".join(f"{k}: {v}" for k, v in reasons.most_common()) or "–"
        violations = str(int(mine["shield_violations"].sum()))
        if kinds:
            violations += " (" + ", ".join(f"{k}: {v}" for k, v in kinds.most_common()) + ")"
        rows.append(
            (
                controller,
                str(len(mine)),
                str(int(mine["shield_overrides"].sum())),
                violations,
                str(caps),
                str(served_at_bound),
                str(int(mine["monitor_latches"].sum())),
                by_reason,
            )
        )
    return [
        Heading(2, "Shield audit"),
        Paragraph(
            "Totals over all runs: proposals the safety shield replaced (overrides), unsafe "
            "states the shield's own check found in what it sent (violations, must be 0; "
            "by kind and intersection), the holds for a person still on a crossing that ran "
            "to their cap (a person who does not leave cannot hold a signal for ever: after "
            "the cap the green changes, and a person still there counts as cut off), the "
            "changes made for a pedestrian who had waited the longest a request may wait "
            "(--ped-max-wait, in the set-up above; the controller's proposal set aside), and "
            "intersections the independent signal monitor latched (must be 0)."
        ),
        Table(
            (
                "controller",
                "runs",
                "overrides",
                "violations",
                "person holds capped",
                "served at the wait bound",
                "monitor latches",
                "overrides by reason",
            ),
            tuple(rows),
        ),
        *_monitor_section(summary, runs),
    ]


def _monitor_section(summary: pd.DataFrame, runs: dict[str, StoredRun]) -> list[Block]:
    """Every latch of the signal monitor: run, intersection, time, what it saw."""
    rows = []
    for run_id in summary["run_id"]:
        monitor = runs[run_id].info.get("monitor") or {} if run_id in runs else {}
        for latch in monitor.get("latches") or ():
            for event in latch.get("events") or ():
                rows.append(
                    (
                        str(run_id),
                        str(latch.get("tls_id", "")),
                        f"{float(event.get('time', math.nan)):g}",
                        str(event.get("kind", "")),
                        " ".join(str(i) for i in event.get("links") or ()),
                        f"{event.get('previous_state') or '–'} → {event.get('state', '')}",
                    )
                )
    text = (
        "The signal monitor reads back the state SUMO shows at every intersection every step "
        "and checks it against SUMO's own right-of-way data from the network file (not the "
        "shield's tables), for every controller including SUMO's own programs: foes active "
        "together without one giving way, a link without right-of-way data active with "
        "another, a green ending without yellow, a yellow shorter than the minimum. On a "
        "violation it latches the intersection (flash or all-red) for the rest of the run."
    )
    if not rows:
        return [Heading(3, "Signal monitor"), Paragraph(text + " No run latched.")]
    return [
        Heading(3, "Signal monitor"),
        Paragraph(text + f" {len(rows)} violation(s) latched an intersection:"),
        Table(("run", "intersection", "time (s)", "kind", "links", "states"), tuple(rows)),
    ]


_SAFETY_COUNTS = (
    "teleports",
    "collisions",
    "ped_hits_moving",
    "ped_cut_offs",
    "monitor_latches",
    "emergency_stops",
    "veh_unfinished",
    "veh_never_inserted",
)


def _safety_section(summary: pd.DataFrame) -> list[Block]:
    keys = ["scenario", "controller", "ped_rate"]
    totals = summary.groupby(keys, observed=True)[list(_SAFETY_COUNTS)].sum().reset_index()
    # a row with a run stored before pedestrians cut off were counted has no total of them
    uncounted = (
        summary.assign(uncounted=summary["ped_cut_offs"] < 0)
        .groupby(keys, observed=True)["uncounted"]
        .any()
    )
    rows = []
    for (scenario, rate), group in _by_scenario_rate(totals):
        for controller in ordered_controllers(group["controller"]):
            r = group[group["controller"] == controller].iloc[0]
            unknown = bool(uncounted.get((scenario, controller, rate), False))
            rows.append(
                (
                    str(scenario),
                    rate,
                    controller,
                    *(
                        "–" if c == "ped_cut_offs" and unknown else str(int(r[c]))
                        for c in _SAFETY_COUNTS
                    ),
                )
            )
    blocks: list[Block] = [
        Heading(2, "Safety counters (SUMO), totals over seeds"),
        Table(
            (
                "scenario",
                "ped rate",
                "controller",
                "teleports",
                "collisions",
                "moving vehicle hit a pedestrian",
                "pedestrians cut off",
                "signal monitor latches",
                "emergency stops",
                "vehicles unfinished",
                "vehicles never inserted",
            ),
            tuple(rows),
        ),
        Paragraph(
            "Every count is the total over the seeds of the row (not a mean). Vehicles "
            "unfinished were still driving at the end of the measured day; never inserted "
            "ones could not enter the network (its entry lanes were full). Collisions are "
            "SUMO's (--collision.check-junctions). Real conflicts are counted apart: a moving "
            "vehicle hitting a pedestrian, and a signal monitor latch (a conflicting or "
            "yellow-skipping state SUMO showed); most other vehicle–pedestrian records are "
            "pedestrians walking through a vehicle that stands on a crosswalk, after SUMO's "
            "10 s crossing jam time. Pedestrians cut off: the times SUMO showed vehicles a "
            "green across a crossing that people were still on (a vehicle link over the "
            "crossing turned G, or g from yellow or red, while the crossing showed no green), "
            "counted on what SUMO shows for every controller alike; the shield lets it happen "
            "only when a hold for a person on the crossing reaches its cap, SUMO's own "
            "programs whenever a crossing outlasts the vehicle yellow."
        ),
    ]
    teleported = summary[summary["teleports"] > 0]
    if teleported.empty:
        blocks.append(Paragraph("No run teleported a vehicle: no gridlock was hidden."))
    else:
        blocks += [
            Paragraph(
                "Untrustworthy runs: SUMO teleported vehicles (it removes a vehicle stuck for "
                "300 s and puts it further along its route), which hides a gridlock, so their "
                "waiting times understate the real ones."
            ),
            Bullets(
                tuple(
                    f"{r.run_id} ({r.controller}, {r.ped_rate}, seed {r.seed}): "
                    f"{r.teleports} teleport{'' if r.teleports == 1 else 's'}"
                    for r in teleported.itertuples()
                )
            ),
        ]
    return blocks


def _figures_section(
    summary: pd.DataFrame,
    runs: dict[str, StoredRun],
    figures_dir: Path,
    attribution: str,
    drawer: FigureDrawer,
) -> list[Block]:
    blocks: list[Block] = [Heading(2, "Figures")]
    agg = aggregate(summary)
    # the generated rates, by pedestrians per vehicle (the route files' persons have none)
    ratios = {r.value: r.ratio for r in PedRate if r is not PedRate.FILES}
    for scenario, mine in agg.groupby("scenario", observed=True):
        if mine["ped_rate"].nunique() < 2:
            continue
        title = str(scenario)
        path = figures_dir / f"{_slug(title)}_rates.png"
        drawer.draw(rate_figure, mine, ratios, path, title, attribution)
        blocks += [
            Heading(3, f"{title}, across pedestrian rates"),
            Image(
                path, f"Waiting, travel time, CO2 and delay against the pedestrian rate ({title})."
            ),
        ]
    clock = _clock_starts(runs)
    for (scenario, rate), group in _by_scenario_rate(agg):
        title = _rate_title(scenario, rate)
        stem = f"{_scenario_slug(scenario)}_{_slug(rate)}"
        blocks.append(Heading(3, title))
        mine = summary[(summary["scenario"] == scenario) & (summary["ped_rate"] == rate)]
        walks = _anyone_walks(mine)
        for kind, (heading, _) in BAR_FIGURES.items():
            path = figures_dir / f"{stem}_{kind}.png"
            drawer.draw(bar_figure, group, kind, path, title, attribution, pedestrians=walks)
            blocks.append(Image(path, f"{heading} ({title})."))
        queues = _curves(mine, runs, store.TIMESERIES_PARQUET, "time")
        if queues:
            path = figures_dir / f"{stem}_queue_time.png"
            drawer.draw(queue_curve_figure, queues, path, title, attribution,
                        clock_start_s=clock.get(str(scenario)),
                        pedestrians=walks)  # fmt: skip
            blocks.append(Image(path, f"Network queues over time ({title})."))
        learning = _curves(mine, runs, TRAINING_CSV, "day")
        if learning:
            path = figures_dir / f"{stem}_learning.png"
            drawer.draw(learning_curve_figure, learning, path, title, attribution)
            blocks.append(Image(path, f"Learning curves ({title})."))
    return blocks


def _clock_starts(runs: dict[str, StoredRun]) -> dict[str, int]:
    """Per scenario, the clock time of simulation time 0, if every run agrees on one."""
    found: defaultdict[str, set[Any]] = defaultdict(set)
    for run in runs.values():
        found[str(run.info.get("scenario"))].add(run.info.get("clock_start_s"))
    return {s: int(next(iter(v))) for s, v in found.items() if len(v) == 1 and None not in v}


def _definitions_section() -> list[Block]:
    return [
        Heading(2, "Definitions"),
        Bullets(
            (
                "Cumulated queues (veh·s, person·s; the paper's \"total cumulated queue "
                'length"): the sum over every 1 s step and every signalised intersection of '
                "the halting vehicles (speed < 0.1 m/s) on its approaches up to 200 m back, "
                "or of the pedestrians standing at its crosswalk ends waiting to cross.",
                "Vehicle waiting time (s per vehicle): SUMO's waitingTime, the time a vehicle "
                "spent at speed < 0.1 m/s, vehicles still driving at the end included; a "
                "vehicle that was due but never entered the network counts its whole wait to "
                "enter. Mean over all vehicles due in the window.",
                "Vehicle travel time (s per vehicle): time from entering the network to "
                "arriving (to the end of the window for unfinished vehicles), mean over the "
                "vehicles that entered.",
                "Vehicle delay (s per vehicle): time lost against driving at the allowed "
                "speed plus the wait to enter the network (SUMO's timeLoss + departDelay; "
                "the delay metric of the RESCO benchmark), mean over all vehicles due.",
                "Pedestrian waiting and travel time (s per pedestrian): SUMO's waitingTime "
                "(summed over a person's walks) and walk duration, persons still walking at "
                "the end included.",
                "CO2, CO (kg) and fuel (l): totals of SUMO's emissions model (its default "
                "class, a petrol passenger car) over every vehicle; fuel converted at "
                "0.745 kg/l.",
                "Noise (dB(A)): SUMO's Harmonoise level per road edge, energetically averaged "
                "over the edges that carried traffic.",
                "Shield overrides: controller proposals the safety shield replaced (minimum "
                "green, clearance, pedestrian protection); violations: unsafe signal states "
                "that reached SUMO (must be 0).",
                "Teleports, collisions, emergency stops: SUMO's own counts; a moving vehicle "
                "hitting a pedestrian is a collision record with the vehicle at ≥ 0.1 m/s.",
                "95 % CI: mean ± t(0.975, n − 1) · s / √n over the n seeds; a difference is "
                '"n.s." where Welch\'s 95 % interval of the difference includes zero.',
            )
        ),
    ]


TRAINING_CSV = store.TRAINING_CSV


def _training_folder(run: StoredRun) -> Path | None:
    """The training run whose frozen policy ``run`` evaluated (results/training/<id>/)."""
    trained_by = (run.info.get("settings") or {}).get("trained_by")
    if not trained_by:
        return None
    return store.training_folder(run.run_dir.parent.parent, str(trained_by))


def _curves(
    runs_of_group: pd.DataFrame, runs: dict[str, StoredRun], name: str, key: str
) -> dict[str, pd.DataFrame]:
    """Mean curve per controller. Learning curves of a frozen evaluation come from its
    training runs (each counted once, however many seeds evaluated its policy)."""
    per_controller: defaultdict[str, list[pd.DataFrame]] = defaultdict(list)
    seen: set[Path] = set()
    for run_id, controller in zip(
        runs_of_group["run_id"], runs_of_group["controller"], strict=True
    ):
        if run_id not in runs:
            continue
        folder = runs[run_id].run_dir
        training = _training_folder(runs[run_id]) if name == TRAINING_CSV else None
        if training is not None:
            if training in seen:
                continue
            seen.add(training)
            folder = training
        if not (folder / name).is_file():
            continue
        path = folder / name
        if key == "time":
            columns = ["time", "veh_queue", "ped_waiting"]
            per_controller[controller].append(
                network_queue_curve(store.read_parquet(path, columns))
            )
        else:
            per_controller[controller].append(_read_curve_csv(path))
    return {c: mean_curve(curves, key) for c, curves in per_controller.items()}


def _read_curve_csv(path: Path) -> pd.DataFrame:
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError) as exc:
        reason = " ".join(str(exc).split())[:120]
        raise CrosslightError(f"{path} is not a readable CSV ({reason}); rerun the run") from None
    if "day" not in frame.columns:
        raise CrosslightError(f"{path} has no day column; rerun the run")
    return frame


def training_budget(runs: dict[str, StoredRun]) -> list[str]:
    """Per learner: training runs, days, simulated and wall seconds (from train.json)."""
    found: defaultdict[str, dict[Path, dict[str, Any]]] = defaultdict(dict)
    for run in runs.values():
        folder = _training_folder(run)
        if folder is None or folder in found[str(run.info.get("controller"))]:
            continue
        try:
            meta = store.read_training_record(folder).model_dump(mode="json")
        except CrosslightError:
            continue  # the training folder was removed: its runs still report
        found[str(run.info.get("controller"))][folder] = meta
    lines = []
    for controller in ordered_controllers(found):
        metas = list(found[controller].values())
        days = sorted({int(m.get("train_days", 0)) for m in metas})
        simulated = sum(float(m.get("simulated_s", 0)) for m in metas)
        wall = sum(float(m.get("wall_s", 0)) for m in metas)
        lines.append(
            f"{controller}: {len(metas)} training run{'s' if len(metas) != 1 else ''} × "
            f"{'/'.join(map(str, days))} day{'s' if days != [1] else ''} "
            f"= {simulated:,.0f} simulated s in {wall:,.0f} s wall time"
            f"{training_throughput(metas)}; each frozen policy evaluated on every seed "
            "(no learning, no exploration)"
        )
    return lines


def training_throughput(metas: Sequence[Mapping[str, Any]]) -> str:
    """`` (N simulated s per wall s, W workers each)``: the days simulated in the calls the
    wall times measured (a resumed training's earlier days are in neither)."""
    simulated = sum(float(m.get("simulated_s_this_call", m.get("simulated_s", 0))) for m in metas)
    wall = sum(float(m.get("wall_s", 0)) for m in metas)
    if wall <= 0:
        return ""
    workers = sorted({int(m.get("train_workers", 1)) for m in metas})
    noun = "worker" if workers == [1] else "workers"
    return (
        f" ({simulated / wall:,.0f} simulated s per wall s, "
        f"{'/'.join(map(str, workers))} training {noun} each)"
    )


# --- rendering ------------------------------------------------------------------------------


def render_markdown(blocks: Sequence[Block], base_dir: Path) -> str:
    """Markdown; images are referenced relative to ``base_dir`` (``figures/…``)."""
    out: list[str] = []
    for block in blocks:
        if isinstance(block, Heading):
            out.append(f"{'#' * block.level} {block.text}")
        elif isinstance(block, Paragraph):
            out.append(block.text)
        elif isinstance(block, Bullets):
            out.append("\n".join(f"- {item}" for item in block.items))
        elif isinstance(block, Table):
            lines = [_md_row(block.header), _md_row(tuple("---" for _ in block.header))]
            lines += [
                _md_row(tuple(f"**{c}**" if (i, j) in block.bold else c for j, c in enumerate(row)))
                for i, row in enumerate(block.rows)
            ]
            out.append("\n".join(lines))
        else:
            rel = block.path.relative_to(base_dir).as_posix()
            out.append(f"![{block.caption}]({rel})\n\n*{block.caption}*")
    return "\n\n".join(out) + "\n"


def render_html(blocks: Sequence[Block]) -> str:
    """One HTML file with inline CSS and the PNGs as base64 ``data:`` URIs."""
    body: list[str] = []
    for block in blocks:
        if isinstance(block, Heading):
            body.append(f"<h{block.level}>{html.escape(block.text)}</h{block.level}>")
        elif isinstance(block, Paragraph):
            body.append(f"<p>{html.escape(block.text)}</p>")
        elif isinstance(block, Bullets):
            items = "".join(f"<li>{html.escape(i)}</li>" for i in block.items)
            body.append(f"<ul>{items}</ul>")
        elif isinstance(block, Table):
            head = "".join(f"<th>{html.escape(h)}</th>" for h in block.header)
            rows = "".join(
                "<tr>"
                + "".join(
                    f'<td class="best">{html.escape(c)}</td>'
                    if (i, j) in block.bold
                    else f"<td>{html.escape(c)}</td>"
                    for j, c in enumerate(row)
                )
                + "</tr>"
                for i, row in enumerate(block.rows)
            )
            body.append(
                f'<div class="table"><table><thead><tr>{head}</tr></thead>'
                f"<tbody>{rows}</tbody></table></div>"
            )
        else:
            data = base64.b64encode(block.path.read_bytes()).decode("ascii")
            caption = html.escape(block.caption)
            body.append(
                f'<figure><img alt="{caption}" src="data:image/png;base64,{data}">'
                f"<figcaption>{caption}</figcaption></figure>"
            )
    return _HTML_PAGE.format(body="\n".join(body))


_HTML_PAGE: Final = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>crosslight results</title>
<style>
body {{ font-family: sans-serif; max-width: 84rem; margin: 2rem auto; padding: 0 1rem;
       line-height: 1.45; color: #222; }}
div.table {{ overflow-x: auto; margin: 0.5rem 0 1.5rem; }}
table {{ border-collapse: collapse; font-size: 0.85rem; font-variant-numeric: tabular-nums; }}
th, td {{ border: 1px solid #bbb; padding: 0.2rem 0.45rem; text-align: right; }}
td {{ white-space: nowrap; }}
th {{ background: #eee; vertical-align: bottom; }}
td.best {{ font-weight: bold; background: #eef4fb; }}
td:first-child, th:first-child {{ text-align: left; }}
figure {{ margin: 1rem 0 2rem; }}
img {{ max-width: 100%; height: auto; }}
figcaption {{ font-style: italic; font-size: 0.9rem; }}
</style>
</head>
<body>
{body}
</body>
</html>
"""


# --- helpers --------------------------------------------------------------------------------


def _by_scenario_rate(frame: pd.DataFrame) -> list[tuple[tuple[str, str], pd.DataFrame]]:
    groups = {
        (str(s), str(r)): g for (s, r), g in frame.groupby(["scenario", "ped_rate"], observed=True)
    }
    scenarios = sorted({s for s, _ in groups})
    rates = ordered_ped_rates(r for _, r in groups)
    return [((s, r), groups[(s, r)]) for s in scenarios for r in rates if (s, r) in groups]


def _sort_rates(frame: pd.DataFrame) -> pd.DataFrame:
    order = {r: i for i, r in enumerate(ordered_ped_rates(frame["ped_rate"]))}
    return frame.sort_values(
        ["scenario", "ped_rate"], key=lambda c: c.map(order) if c.name == "ped_rate" else c
    )


def _stored_attribution(runs: Iterable[StoredRun]) -> str:
    found: list[str] = []
    for run in runs:
        settings = run.info.get("settings") or {}
        text = run.info.get("attribution") or (
            settings.get("attribution") if isinstance(settings, dict) else None
        )
        if text and str(text) not in found:
            found.append(str(text))
    return "; ".join(found)


class _Precision:
    """One number of decimals per metric in the whole report: three significant digits of
    the metric's typical (median) magnitude, so a column never mixes precisions."""

    def __init__(self, summary: pd.DataFrame) -> None:
        self.decimals: dict[str, int] = {}
        for metric in summary.columns:
            if not pd.api.types.is_numeric_dtype(summary[metric]):
                continue
            values = summary[metric].abs().dropna()
            values = values[values > 0]
            typical = float(values.median()) if not values.empty else 0.0
            digits = 0 if typical <= 0 else SIGNIFICANT_DIGITS - 1 - math.floor(math.log10(typical))
            self.decimals[str(metric)] = max(0, digits)

    def fmt(self, metric: str, value: Any) -> str:
        number = float(value)
        if math.isnan(number):
            return "–"
        return f"{number:,.{self.decimals.get(metric, 1)}f}"

    def mean_ci(self, metric: str, row: pd.Series) -> str:
        mean = float(row[f"{metric}_mean"])
        ci = float(row[f"{metric}_ci95"])
        if math.isnan(mean):
            return "–"
        if math.isnan(ci):
            return self.fmt(metric, mean)
        return f"{self.fmt(metric, mean)} ± {self.fmt(metric, ci)}"

    def diff(self, metric: str, diff: float, half: float) -> str:
        if math.isnan(diff):
            return "–"
        text = self.fmt(metric, diff)
        if math.isnan(half):
            return f"{text} (no interval)"
        return f"{text} ± {self.fmt(metric, half)}" + ("" if abs(diff) > half else " n.s.")


def _natural_id(text: str) -> tuple[str, int, str]:
    """``A2`` before ``A10``: a name's leading letters, then its number."""
    match = re.fullmatch(r"(\D*)(\d+)(.*)", text)
    return (match.group(1), int(match.group(2)), match.group(3)) if match else (text, -1, "")


def _fmt(value: Any) -> str:
    number = float(value)
    if math.isnan(number):
        return "–"
    if abs(number) >= 999.5:  # .3g would print 999.5..999.9 as "1e+03"
        return f"{number:,.0f}"
    return f"{number:.3g}"


def _pct(value: Any) -> str:
    number = float(value)
    return "–" if math.isnan(number) else f"{number:.1f} %"


def _md_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "x"


def _scenario_slug(scenario: object) -> str:
    """A scenario in a figure's file name: a network file by its name (and a short digest of
    its path, so two files of one name stay apart), not its whole path."""
    name = str(scenario)
    if not is_net_file(name):
        return _slug(name)
    digest = hashlib.sha256(name.encode()).hexdigest()[:6]
    return f"{_slug(Path(name).name)}-{digest}"


def _natural(text: str) -> tuple[float, str]:
    try:
        return (float(text), "")
    except ValueError:
        return (math.inf, text)


def _learners(names: Iterable[str]) -> list[str]:
    """The built-in learners among ``names`` (a plugin is not imported to find out)."""
    from crosslight.control.registry import builtin_names, controller_learns

    builtin = set(builtin_names())
    return sorted({n for n in names if n in builtin and controller_learns(n)})
