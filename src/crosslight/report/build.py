"""Build ``report.md`` and a self-contained ``report.html`` from stored results only.

Inputs, all under ``results_dir``: ``summary.csv`` (see :mod:`crosslight.experiment.summary`)
and, per run, ``runs/<run_id>/run.json``, ``timeseries.parquet`` and ``training.csv``. The
report is composed once as a list of blocks and rendered twice, so both files say the same.
Controllers or pedestrian rates without runs are simply absent.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import pandas as pd

from crosslight.experiment.summary import aggregate, improvement, read_summary
from crosslight.report.figures import (
    BAR_FIGURES,
    bar_figure,
    learning_curve_figure,
    mean_curve,
    network_queue_curve,
    ordered_controllers,
    ordered_ped_rates,
    queue_curve_figure,
)

SUMMARY_CSV: Final = "summary.csv"
FIGURES_DIR: Final = "figures"
OURS: Final = "maql"
# The seed paper, section V: MAQL's vehicle waiting time is this much lower than MARL's (%).
PAPER_VEH_WAIT_LOWER_THAN_MARL_PCT: Final[dict[str, float]] = {
    "high": 16.7,
    "medium": 12.2,
    "low": 7.0,
}
RESULT_METRICS: Final[tuple[tuple[str, str], ...]] = (
    ("veh_queue_cum", "veh queue cum."),
    ("ped_queue_cum", "ped queue cum."),
    ("veh_wait_mean_s", "veh wait (s)"),
    ("ped_wait_mean_s", "ped wait (s)"),
    ("veh_travel_mean_s", "veh travel (s)"),
    ("ped_travel_mean_s", "ped travel (s)"),
    ("veh_delay_mean_s", "veh delay RESCO (s)"),
    ("co2_kg", "CO2 (kg)"),
    ("co_kg", "CO (kg)"),
    ("fuel_l", "fuel (l)"),
    ("noise_db", "noise (dB(A))"),
)


@dataclass(frozen=True, slots=True)
class Heading:
    level: int
    text: str


@dataclass(frozen=True, slots=True)
class Paragraph:
    text: str


@dataclass(frozen=True, slots=True)
class Bullets:
    items: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


@dataclass(frozen=True, slots=True)
class Image:
    path: Path
    caption: str


Block = Heading | Paragraph | Bullets | Table | Image


@dataclass(frozen=True, slots=True)
class StoredRun:
    """One run folder's ``run.json`` and where the folder is."""

    run_dir: Path
    info: dict[str, Any]


def build_report(results_dir: Path, *, attribution: str | None = None) -> tuple[Path, Path]:
    """Write ``report.md``, ``report.html`` and ``figures/*.png``; return the two reports.

    ``attribution`` is printed small on every figure; by default it is the ``attribution``
    stored in the runs' ``run.json`` (top level or in ``settings``), if any. Raises
    :class:`~crosslight.errors.CrosslightError` if ``summary.csv`` is missing or empty.
    """
    summary = read_summary(results_dir / SUMMARY_CSV)
    runs = load_stored_runs(results_dir / "runs")
    if attribution is None:
        attribution = _stored_attribution(runs.values())
    blocks = [
        Heading(1, "crosslight results"),
        Paragraph(
            f"Built from the stored results in {results_dir.name}/ ({len(summary)} runs). "
            "Means over seeds with the half-width of the 95 % confidence interval "
            "(Student's t); a single run has no interval. Definitions of every metric are in "
            "crosslight.experiment.metrics."
        ),
        *([Paragraph(attribution)] if attribution else []),
        *_setup_section(summary, runs),
        *_results_section(summary),
        *_improvement_section(summary),
        *_shield_section(summary, runs),
        *_safety_section(summary),
        *_figures_section(summary, runs, results_dir / FIGURES_DIR, attribution),
    ]
    md_path = results_dir / "report.md"
    html_path = results_dir / "report.html"
    md_path.write_text(render_markdown(blocks, results_dir), encoding="utf-8")
    html_path.write_text(render_html(blocks), encoding="utf-8")
    return md_path, html_path


def load_stored_runs(runs_dir: Path) -> dict[str, StoredRun]:
    """``run.json`` of every run folder, by run id; unreadable files are skipped."""
    runs: dict[str, StoredRun] = {}
    if not runs_dir.is_dir():
        return runs
    for path in sorted(runs_dir.glob("*/run.json")):
        try:
            info = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            continue
        if isinstance(info, dict):
            runs[str(info.get("run_id", path.parent.name))] = StoredRun(path.parent, info)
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
    blocks: list[Block] = [
        Heading(2, "Setup"),
        Bullets(
            (
                f"Scenarios: {', '.join(sorted(summary['scenario'].unique()))}",
                f"Controllers: {', '.join(ordered_controllers(summary['controller']))}",
                f"Pedestrian rates: {', '.join(ordered_ped_rates(summary['ped_rate']))}",
                f"Seeds: {', '.join(sorted(map(str, summary['seed'].unique()), key=_natural))}",
                f"Window begin (s): {values('begin_s')}; duration (s): {values('duration_s')}",
                "Training days before the measured day: "
                + (", ".join(train_days) if train_days else "none (no learning controllers)"),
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
    blocks += [
        Paragraph("Demand: vehicles and persons in the route files, departing in the window."),
        Table(("scenario", "ped rate", "vehicles", "persons"), tuple(rows)),
    ]
    return blocks


def _results_section(summary: pd.DataFrame) -> list[Block]:
    agg = aggregate(summary, [m for m, _ in RESULT_METRICS])
    blocks: list[Block] = [Heading(2, "Results (mean ± 95 % CI over seeds)")]
    for (scenario, rate), group in _by_scenario_rate(agg):
        rows = []
        for controller in ordered_controllers(group["controller"]):
            row = group[group["controller"] == controller].iloc[0]
            cells = [_mean_ci(row, metric) for metric, _ in RESULT_METRICS]
            rows.append((controller, str(int(row["n"])), *cells))
        header = ("controller", "n", *(label for _, label in RESULT_METRICS))
        blocks += [Heading(3, f"{scenario}, {rate} pedestrian rate"), Table(header, tuple(rows))]
    return blocks


def _improvement_section(summary: pd.DataFrame) -> list[Block]:
    blocks: list[Block] = [Heading(2, f"Improvement of {OURS} over each baseline")]
    if OURS not in set(summary["controller"]):
        return [*blocks, Paragraph(f"No {OURS} runs in these results.")]
    blocks.append(
        Paragraph(
            f"Percent lower mean waiting time of {OURS} than the baseline (positive: {OURS} "
            "waits less). The seed paper reports 16.7 %, 12.2 % and 7.0 % lower vehicle waiting "
            "time than MARL at high, medium and low pedestrian rates (shown for reference; its "
            "map, demand and simulator version differ)."
        )
    )
    veh = improvement(summary, of=OURS, metric="veh_wait_mean_s")
    ped = improvement(summary, of=OURS, metric="ped_wait_mean_s")
    merged = veh.merge(
        ped, on=["scenario", "ped_rate", "baseline"], how="left", suffixes=("_veh", "_ped")
    )
    rows = []
    for (_, rate), group in _by_scenario_rate(merged):
        for baseline in ordered_controllers(group["baseline"]):
            r = group[group["baseline"] == baseline].iloc[0]
            paper = PAPER_VEH_WAIT_LOWER_THAN_MARL_PCT.get(rate) if baseline == "marl" else None
            rows.append(
                (
                    str(r["scenario"]),
                    rate,
                    baseline,
                    f"{_fmt(r['of_mean_veh'])} vs {_fmt(r['baseline_mean_veh'])}",
                    _pct(r["improvement_pct_veh"]),
                    "–" if paper is None else f"{paper:.1f} %",
                    f"{_fmt(r['of_mean_ped'])} vs {_fmt(r['baseline_mean_ped'])}",
                    _pct(r["improvement_pct_ped"]),
                )
            )
    header = (
        "scenario",
        "ped rate",
        "baseline",
        f"veh wait (s), {OURS} vs baseline",
        "veh wait lower by",
        "paper (vs MARL)",
        f"ped wait (s), {OURS} vs baseline",
        "ped wait lower by",
    )
    return [*blocks, Table(header, tuple(rows))]


def _shield_section(summary: pd.DataFrame, runs: dict[str, StoredRun]) -> list[Block]:
    rows = []
    for controller in ordered_controllers(summary["controller"]):
        mine = summary[summary["controller"] == controller]
        reasons: Counter[str] = Counter()
        for run_id in mine["run_id"]:
            shield = runs[run_id].info.get("shield") or {} if run_id in runs else {}
            reasons.update({str(k): int(v) for k, v in (shield.get("by_reason") or {}).items()})
        by_reason = ", ".join(f"{k}: {v}" for k, v in reasons.most_common()) or "–"
        rows.append(
            (
                controller,
                str(len(mine)),
                str(int(mine["shield_overrides"].sum())),
                str(int(mine["shield_violations"].sum())),
                by_reason,
            )
        )
    return [
        Heading(2, "Shield audit"),
        Paragraph(
            "Totals over all runs: proposals the safety shield replaced (overrides) and unsafe "
            "signal states that reached SUMO (violations, must be 0)."
        ),
        Table(
            ("controller", "runs", "overrides", "violations", "overrides by reason"), tuple(rows)
        ),
    ]


_SAFETY_COUNTS = (
    "teleports",
    "collisions",
    "ped_hits_moving",
    "emergency_stops",
    "veh_unfinished",
    "veh_never_inserted",
)


def _safety_section(summary: pd.DataFrame) -> list[Block]:
    totals = (
        summary.groupby(["scenario", "controller", "ped_rate"], observed=True)[list(_SAFETY_COUNTS)]
        .sum()
        .reset_index()
    )
    rows = []
    for (scenario, rate), group in _by_scenario_rate(totals):
        for controller in ordered_controllers(group["controller"]):
            r = group[group["controller"] == controller].iloc[0]
            rows.append(
                (
                    str(scenario),
                    rate,
                    controller,
                    *(str(int(r[c])) for c in _SAFETY_COUNTS),
                )
            )
    blocks: list[Block] = [
        Heading(2, "Safety counters (SUMO)"),
        Table(
            (
                "scenario",
                "ped rate",
                "controller",
                "teleports",
                "collisions",
                "moving vehicle hit a pedestrian",
                "emergency stops",
                "vehicles unfinished",
                "never inserted",
            ),
            tuple(rows),
        ),
        Paragraph(
            "Collisions are SUMO's (--collision.check-junctions). A moving vehicle hitting a "
            "pedestrian is a real conflict; most other vehicle–pedestrian records are "
            "pedestrians walking through a vehicle that stands on a crosswalk, after SUMO's "
            "10 s crossing jam time."
        ),
    ]
    teleported = summary[summary["teleports"] > 0]
    if teleported.empty:
        blocks.append(Paragraph("No run teleported a vehicle: no gridlock was hidden."))
    else:
        blocks += [
            Paragraph(
                "Untrustworthy runs: SUMO teleported vehicles, which hides a gridlock, so their "
                "waiting times understate the real ones (docs/safety.md)."
            ),
            Bullets(
                tuple(
                    f"{r.run_id} ({r.controller}, {r.ped_rate}, seed {r.seed}): "
                    f"{r.teleports} teleports"
                    for r in teleported.itertuples()
                )
            ),
        ]
    return blocks


def _figures_section(
    summary: pd.DataFrame, runs: dict[str, StoredRun], figures_dir: Path, attribution: str
) -> list[Block]:
    blocks: list[Block] = [Heading(2, "Figures")]
    agg = aggregate(summary)
    for (scenario, rate), group in _by_scenario_rate(agg):
        title = f"{scenario}, {rate} pedestrian rate"
        stem = f"{_slug(scenario)}_{_slug(rate)}"
        blocks.append(Heading(3, title))
        for kind, (heading, _) in BAR_FIGURES.items():
            path = figures_dir / f"{stem}_{kind}.png"
            bar_figure(group, kind, path, title, attribution)
            blocks.append(Image(path, f"{heading} ({title})."))
        mine = summary[(summary["scenario"] == scenario) & (summary["ped_rate"] == rate)]
        queues = _curves(mine, runs, "timeseries.parquet", "time")
        if queues:
            path = queue_curve_figure(
                queues, figures_dir / f"{stem}_queue_time.png", title, attribution
            )
            blocks.append(Image(path, f"Network queues over time ({title})."))
        learning = _curves(mine, runs, "training.csv", "day")
        if learning:
            path = learning_curve_figure(
                learning, figures_dir / f"{stem}_learning.png", title, attribution
            )
            blocks.append(Image(path, f"Learning curves ({title})."))
    return blocks


def _curves(
    runs_of_group: pd.DataFrame, runs: dict[str, StoredRun], name: str, key: str
) -> dict[str, pd.DataFrame]:
    per_controller: defaultdict[str, list[pd.DataFrame]] = defaultdict(list)
    for run_id, controller in zip(
        runs_of_group["run_id"], runs_of_group["controller"], strict=True
    ):
        if run_id not in runs or not (runs[run_id].run_dir / name).is_file():
            continue
        path = runs[run_id].run_dir / name
        if key == "time":
            columns = ["time", "veh_queue", "ped_waiting"]
            per_controller[controller].append(
                network_queue_curve(pd.read_parquet(path, columns=columns))
            )
        else:
            per_controller[controller].append(pd.read_csv(path))
    return {c: mean_curve(curves, key) for c, curves in per_controller.items()}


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
            lines += [_md_row(row) for row in block.rows]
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
                "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>"
                for row in block.rows
            )
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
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
body {{ font-family: sans-serif; max-width: 75rem; margin: 2rem auto; padding: 0 1rem;
       line-height: 1.45; color: #222; }}
table {{ border-collapse: collapse; margin: 0.5rem 0 1.5rem; font-size: 0.9rem; }}
th, td {{ border: 1px solid #bbb; padding: 0.25rem 0.5rem; text-align: right; }}
th {{ background: #eee; }}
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


def _mean_ci(row: pd.Series, metric: str) -> str:
    mean = float(row[f"{metric}_mean"])
    ci = float(row[f"{metric}_ci95"])
    if math.isnan(mean):
        return "–"
    return _fmt(mean) if math.isnan(ci) else f"{_fmt(mean)} ± {_fmt(ci)}"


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


def _natural(text: str) -> tuple[float, str]:
    try:
        return (float(text), "")
    except ValueError:
        return (math.inf, text)
