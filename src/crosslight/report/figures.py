"""The report's figures, drawn like the seed paper's Figs. 4-15 (section V).

Every function draws one PNG (150 dpi) with matplotlib's object API on the Agg canvas: no
pyplot state, no display needed. Each controller has one colour in every figure, and
controllers appear in their registry entries' order (:func:`ordered_controllers`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import matplotlib as mpl
import numpy as np
import numpy.typing as npt
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.image import imsave
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter, MaxNLocator, MultipleLocator

from crosslight.control.registry import figure_rank, figure_style
from crosslight.experiment import store

PED_RATE_ORDER: Final[tuple[str, ...]] = ("high", "medium", "low", "none", "files")
DPI: Final = 150
ROLLING_WINDOW_S: Final = 60.0

# Each controller's colour, marker and hatch are its registry entry's (control/registry.py);
# controllers without an entry (plugins, "maql-online") hash to a spare colour and marker.
_SPARE_COLOURS: Final = ("#17becf", "#e377c2", "#2ca02c", "#393b79", "#637939", "#843c39")
_SPARE_MARKERS: Final = ("p", "d", "8", "H", "1", "2")
# Level of service A..F: ColorBrewer's colour-blind-safe RdYlBu ramp, blue (good) to red;
# the grade's letter is also written in every marker.
LOS_COLOURS: Final[dict[str, str]] = {
    "A": "#4575b4",
    "B": "#91bfdb",
    "C": "#e0f3f8",
    "D": "#fee090",
    "E": "#fc8d59",
    "F": "#d73027",
    "–": "#ffffff",
}
_STYLE: Final[dict[Any, Any]] = {
    "font.size": 11,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "xtick.labelsize": 10,
    "ytick.labelsize": 10,
    "legend.fontsize": 9,
    "figure.titlesize": 13,
}


@dataclass(frozen=True, slots=True)
class BarPanel:
    """One subplot of a bar figure: a metric of the summary and how to label it."""

    metric: str
    title: str
    ylabel: str


BAR_FIGURES: Final[dict[str, tuple[str, tuple[BarPanel, ...]]]] = {
    "queues": (
        "Total cumulated queue length",
        (
            BarPanel("veh_queue_cum", "Vehicles", "cumulated queue (veh·s)"),
            BarPanel("ped_queue_cum", "Pedestrians", "cumulated queue (person·s)"),
        ),
    ),
    "times": (
        "Waiting and travel time per trip",
        (
            BarPanel("veh_wait_mean_s", "Vehicle waiting time", "mean per vehicle (s)"),
            BarPanel("veh_travel_mean_s", "Vehicle travel time", "mean per vehicle (s)"),
            BarPanel("ped_wait_mean_s", "Pedestrian waiting time", "mean per pedestrian (s)"),
            BarPanel("ped_travel_mean_s", "Pedestrian travel time", "mean per pedestrian (s)"),
        ),
    ),
    "emissions": (
        "Vehicle emissions",
        (
            BarPanel("co2_kg", "CO$_2$", "total emitted (kg)"),
            BarPanel("co_kg", "CO", "total emitted (kg)"),
        ),
    ),
    "fuel_noise": (
        "Fuel consumption and noise",
        (
            BarPanel("fuel_l", "Fuel", "total consumed (l)"),
            BarPanel("noise_db", "Noise (Harmonoise, energetic mean over edges)", "level (dB(A))"),
        ),
    ),
}


# after a controller's name in tables (the report, compare's closing table): its runs had
# intersections the signal monitor latched, which flashed from then on
LATCHED_MARK = "(latched)"


def ordered_controllers(present: Iterable[str]) -> list[str]:
    """The controllers in ``present``, registered ones in their entries' order, others after
    (by name)."""
    return sorted(set(present), key=lambda name: (figure_rank(name), name))


def ordered_ped_rates(present: Iterable[str]) -> list[str]:
    names = set(present)
    return [r for r in PED_RATE_ORDER if r in names] + sorted(names - set(PED_RATE_ORDER))


def controller_colour(controller: str) -> str:
    """The controller's colour, the same in every figure (unknown names hash to a spare one)."""
    style = figure_style(controller)
    if style is not None:
        return style.colour
    return _SPARE_COLOURS[sum(map(ord, controller)) % len(_SPARE_COLOURS)]


def controller_marker(controller: str) -> str:
    """The controller's line marker, the same in every figure."""
    style = figure_style(controller)
    if style is not None:
        return style.marker
    return _SPARE_MARKERS[sum(map(ord, controller)) % len(_SPARE_MARKERS)]


def controller_hatch(controller: str) -> str:
    style = figure_style(controller)
    return style.hatch if style is not None else ""


def bar_figure(
    aggregated: pd.DataFrame,
    kind: str,
    path: Path,
    title: str,
    attribution: str = "",
    pedestrians: bool = True,
) -> Path:
    """Grouped bars per controller: ``<metric>_mean`` with ``<metric>_ci95`` error bars.

    ``aggregated`` is :func:`crosslight.experiment.summary.aggregate`'s output for one
    scenario and pedestrian rate; ``kind`` is a key of :data:`BAR_FIGURES`.
    ``pedestrians=False`` (nobody walked in these runs): the persons' panels say so instead
    of showing bars of nothing on an axis around zero.
    """
    heading, panels = BAR_FIGURES[kind]
    rows = aggregated.set_index("controller")
    controllers = ordered_controllers(rows.index)
    ncols = 2
    nrows = math.ceil(len(panels) / ncols)
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(10, 4.2 * nrows), layout="constrained")
        axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
        for ax, panel in zip(axes, panels, strict=False):
            if not pedestrians and panel.metric.startswith("ped_"):
                _no_pedestrians(ax, panel.title)
            else:
                _draw_bars(ax, rows, controllers, panel)
        for ax in axes[len(panels) :]:
            ax.set_visible(False)
        n_runs = ", ".join(sorted({str(int(n)) for n in rows["n"]}))
        fig.suptitle(f"{heading}, {title}\nmean ± 95 % CI over seeds (n = {n_runs})")
        return _save(fig, path, attribution)


CLOCK_AXIS_LABEL: Final = "time of day (hh:mm)"
SIM_TIME_AXIS_LABEL: Final = "simulation time (s)"


def clock_text(second_of_day: float) -> str:
    """``hh:mm`` of a second of the day (past midnight wraps)."""
    minutes = round(second_of_day / 60)
    return f"{minutes // 60 % 24:02d}:{minutes % 60:02d}"


def _time_axis(ax: Axes, times: Sequence[float], clock_start_s: int | None) -> None:
    """Clock times (hh:mm) on the x axis when the scenario has them, else seconds."""
    if clock_start_s is None:
        ax.set_xlabel(SIM_TIME_AXIS_LABEL)
        return
    span = (max(times) - min(times)) if len(times) else 0.0
    step = next((s for s in (60, 120, 300, 600, 900, 1800, 3600) if span / s <= 8), 7200)
    ax.xaxis.set_major_locator(MultipleLocator(step))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: clock_text(v)))
    ax.set_xlabel(CLOCK_AXIS_LABEL)


def queue_curve_figure(
    curves: Mapping[str, pd.DataFrame],
    path: Path,
    title: str,
    attribution: str = "",
    window_s: float = ROLLING_WINDOW_S,
    clock_start_s: int | None = None,
    pedestrians: bool = True,
) -> Path:
    """Network-total vehicle queue and waiting pedestrians over time, one line per controller.

    Each curve has columns ``time`` (simulation s), ``veh_queue`` and ``ped_waiting`` (network
    totals per step, e.g. from :func:`network_queue_curve`); lines show a ``window_s`` rolling
    mean. With ``clock_start_s`` (the clock time of simulation time 0) the axis shows hh:mm.
    ``pedestrians=False`` (nobody walked in these runs): the pedestrians' panel says so.
    """
    panels = (
        ("veh_queue", "Vehicles halting at signalised approaches", "halting vehicles (count)"),
        ("ped_waiting", "Pedestrians waiting at crosswalks", "waiting pedestrians (count)"),
    )
    offset = float(clock_start_s or 0)
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(10, 4.2), layout="constrained")
        axes = fig.subplots(1, 2, squeeze=False).ravel()
        for ax, (column, subtitle, ylabel) in zip(axes, panels, strict=True):
            if column == "ped_waiting" and not pedestrians:
                _no_pedestrians(ax, subtitle)
                continue
            all_times: list[float] = []
            for controller in ordered_controllers(curves):
                curve = curves[controller].sort_values("time")
                window = _rolling_steps(curve["time"], window_s)
                smooth = curve[column].rolling(window, min_periods=1).mean()
                times = curve["time"].to_numpy(dtype=float) + offset
                all_times += [float(times[0]), float(times[-1])] if times.size else []
                ax.plot(
                    times,
                    smooth.to_numpy(),
                    color=controller_colour(controller),
                    marker=controller_marker(controller),
                    markevery=max(1, len(times) // 8),
                    markersize=6,
                    label=controller,
                    linewidth=1.6,
                )
            ax.set_title(subtitle)
            _time_axis(ax, all_times, clock_start_s)
            ax.set_ylabel(f"{ylabel}, network total")
            ax.set_ylim(bottom=0)
            ax.grid(alpha=0.3)
        _figure_legend(fig, axes[0])
        fig.suptitle(f"Queues over time, {title}\n{window_s:g} s rolling mean, mean over seeds")
        return _save(fig, path, attribution)


def learning_curve_figure(
    curves: Mapping[str, pd.DataFrame], path: Path, title: str, attribution: str = ""
) -> Path:
    """Per training day: each learner's mean reward, and the day's cumulated queues.

    Each curve has columns ``day``, ``mean_reward``, ``veh_queue_cum``, ``ped_queue_cum``
    (``training.csv``, averaged over seeds); the last day is the measured one. (Training days
    write no SUMO trip outputs, so queues, not trip waiting times, show the progress.) The
    learners' rewards are defined differently (maql's includes pedestrians and neighbours),
    so each has its own panel and axis; the queues are comparable and share one.
    """
    learners = [c for c in ordered_controllers(curves) if "mean_reward" in curves[c]]
    queue_panels = (
        ("veh_queue_cum", "Cumulated vehicle queue", "halting vehicles, summed (veh·s)"),
        ("ped_queue_cum", "Cumulated pedestrian queue", "waiting pedestrians, summed (person·s)"),
    )
    ncols = max(2, len(learners))
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(5 * ncols, 8.4), layout="constrained")
        grid = fig.add_gridspec(2, 2 * ncols)
        top = [fig.add_subplot(grid[0, 2 * k : 2 * k + 2]) for k in range(len(learners))]
        half = ncols  # the bottom row: two panels, each half the width
        bottom = [fig.add_subplot(grid[1, :half]), fig.add_subplot(grid[1, half:])]
        for ax, controller in zip(top, learners, strict=True):
            curve = curves[controller].sort_values("day")
            ax.plot(
                curve["day"].to_numpy(),
                curve["mean_reward"].to_numpy(),
                marker=controller_marker(controller),
                color=controller_colour(controller),
                label=controller,
            )
            ax.set_title(f"Mean reward of {controller} (its own definition)")
            ax.set_ylabel("reward per intersection and step (-)")
        for ax, (column, subtitle, ylabel) in zip(bottom, queue_panels, strict=True):
            for controller in ordered_controllers(curves):
                curve = curves[controller].sort_values("day")
                if column not in curve:
                    continue
                ax.plot(
                    curve["day"].to_numpy(),
                    curve[column].to_numpy(),
                    marker=controller_marker(controller),
                    markersize=6,
                    color=controller_colour(controller),
                    label=controller,
                )
            ax.set_title(subtitle)
            ax.set_ylabel(ylabel)
        for ax in (*top, *bottom):
            ax.set_xlabel("day (frozen: training days; online: the last is measured)")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.grid(alpha=0.3)
        _figure_legend(fig, bottom[0])
        fig.suptitle(
            f"Learning curves, {title}\nmean over training runs (frozen) or seeds (online)"
        )
        return _save(fig, path, attribution)


RATE_PANELS: Final[tuple[BarPanel, ...]] = (
    BarPanel("veh_wait_mean_s", "Vehicle waiting time", "mean per vehicle (s)"),
    BarPanel("ped_wait_mean_s", "Pedestrian waiting time", "mean per pedestrian (s)"),
    BarPanel("veh_travel_mean_s", "Vehicle travel time", "mean per vehicle (s)"),
    BarPanel("ped_travel_mean_s", "Pedestrian travel time", "mean per pedestrian (s)"),
    BarPanel("co2_kg", "CO$_2$ emitted", "total (kg)"),
    BarPanel("veh_delay_mean_s", "Vehicle delay (time loss)", "mean per vehicle (s)"),
)
RATE_AXIS_LABEL: Final = "pedestrian rate (pedestrians per vehicle)"


def rate_figure(
    aggregated: pd.DataFrame,
    ratios: Mapping[str, float],
    path: Path,
    title: str,
    attribution: str = "",
) -> Path:
    """Each metric against the pedestrian rate, one line per controller, 95 % CI bars.

    ``aggregated`` is :func:`crosslight.experiment.summary.aggregate`'s output for one
    scenario (every rate); ``ratios`` maps a rate name to pedestrians per vehicle (x axis).
    """
    rates = [r for r in ordered_ped_rates(aggregated["ped_rate"]) if r in ratios]
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(13, 8.4), layout="constrained")
        axes = fig.subplots(2, 3, squeeze=False).ravel()
        for ax, panel in zip(axes, RATE_PANELS, strict=True):
            for controller in ordered_controllers(aggregated["controller"]):
                mine = aggregated[aggregated["controller"] == controller].set_index("ped_rate")
                present = [r for r in rates if r in mine.index]
                x = np.array([ratios[r] for r in present])
                y = np.array([_value(mine, r, f"{panel.metric}_mean") for r in present])
                err = np.array([_value(mine, r, f"{panel.metric}_ci95") for r in present])
                ax.errorbar(
                    x,
                    y,
                    yerr=np.nan_to_num(err),
                    color=controller_colour(controller),
                    marker=controller_marker(controller),
                    markersize=7,
                    capsize=3,
                    label=controller,
                )
            ax.set_xticks(
                [ratios[r] for r in rates], [f"{r}\n{_ratio_text(ratios[r])}" for r in rates]
            )
            ax.set_title(panel.title)
            ax.set_xlabel(RATE_AXIS_LABEL)
            ax.set_ylabel(panel.ylabel)
            ax.grid(alpha=0.3)
        _figure_legend(fig, axes[0])
        n_runs = ", ".join(sorted({str(int(n)) for n in aggregated["n"]}))
        fig.suptitle(
            f"Results against the pedestrian rate, {title}\nmean ± 95 % CI over seeds "
            f"(n = {n_runs})"
        )
        return _save(fig, path, attribution)


def _ratio_text(ratio: float) -> str:
    known = {1.0: "1:1", 0.6: "3:5", 0.1: "1:10", 0.0: "0"}
    return known.get(round(ratio, 3), f"{ratio:g}")


@dataclass(frozen=True, slots=True)
class NetworkDrawing:
    """What a map needs: road centre lines (x, y arrays) and the intersections' positions."""

    roads: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]
    positions: Mapping[str, tuple[float, float]]


def read_network_drawing(
    net_file: Path, positions: Mapping[str, tuple[float, float]]
) -> NetworkDrawing:
    """The network's road edges (no internal or walking-only edges) from its own geometry."""
    import sumolib

    net = sumolib.net.readNet(str(net_file), withInternal=False, withPedestrianConnections=False)
    roads = []
    for edge in net.getEdges(withInternal=False):
        if not any(lane.allows("passenger") for lane in edge.getLanes()):
            continue
        shape = edge.getShape()
        roads.append((tuple(p[0] for p in shape), tuple(p[1] for p in shape)))
    return NetworkDrawing(tuple(roads), dict(positions))


def _marker_diameter(points: npt.NDArray[np.float64], per_unit: float) -> float:
    """An intersection's marker on a level-of-service map, in points: 16 (a grade letter
    inside), smaller where intersections lie closer than that on the panel (to 4/5 of
    the median distance to the nearest other one), at least 3."""
    if len(points) < 2 or not math.isfinite(per_unit):
        return 16.0
    gaps = np.sqrt(((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=-1))
    np.fill_diagonal(gaps, np.inf)
    nearest = float(np.median(gaps.min(axis=1)))
    return float(min(16.0, max(3.0, 0.8 * nearest * per_unit)))


_ID_FONT_PT = 7.0
_CHAR_WIDTH = 0.6  # a character's width in the font size, roughly (DejaVu Sans)


def _id_labels(ids: Sequence[str], points: npt.NDArray[np.float64], per_unit: float) -> list[str]:
    """The name written beside each marker: whole where it fits in the gap to the nearest
    other intersection on the panel, else shortened with an ellipsis ("joinedS_A0…"), and
    none ("") where not even three characters fit."""
    if len(points) < 2 or not math.isfinite(per_unit):
        return list(ids)
    gaps = np.sqrt(((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=-1))
    np.fill_diagonal(gaps, np.inf)
    labels = []
    for name, nearest in zip(ids, gaps.min(axis=1), strict=True):
        room_pt = float(nearest) * per_unit - 8.0  # the label starts 8 pt from its point
        fits = int(room_pt / (_CHAR_WIDTH * _ID_FONT_PT))
        labels.append(name if len(name) <= fits else f"{name[: fits - 1]}…" if fits >= 3 else "")
    return labels


def los_map_figure(
    drawing: NetworkDrawing,
    grades: Mapping[str, Mapping[str, str]],
    path: Path,
    title: str,
    who: str,
    attribution: str = "",
) -> Path:
    """Small multiples, one map per controller: every intersection coloured by its grade.

    ``grades[controller][tls_id]`` is a level of service A-F (or "–" if not measured).
    """
    controllers = ordered_controllers(grades)
    ncols = min(4, max(1, len(controllers)))
    nrows = math.ceil(len(controllers) / ncols)
    xs = [x for road in drawing.roads for x in road[0]]
    ys = [y for road in drawing.roads for y in road[1]]
    width = max(xs) - min(xs) if xs else 0.0  # the map's extent, m
    height = max(ys) - min(ys) if ys else 0.0
    aspect = height / width if width > 0 else 1.0
    size = 3.6  # a panel's width, in
    panel_height = size * min(1.6, max(0.5, aspect))
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(size * ncols + 1.6, panel_height * nrows + 1.2), layout="constrained")
        axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
        ids = list(drawing.positions)
        points = np.array([drawing.positions[t] for t in ids], dtype=float).reshape(-1, 2)
        per_unit = min(  # points (1/72 in) per metre of the map, roughly, on one panel
            0.9 * 72 * size / max(1e-9, width) if xs else math.inf,
            0.9 * 72 * panel_height / max(1e-9, height) if ys else math.inf,
        )
        marker = _marker_diameter(points, per_unit)
        show_grades = marker >= 11  # a letter fits in the marker
        labels = _id_labels(ids, points, per_unit) if len(ids) <= 40 else []  # else: cover
        roads = [np.column_stack(road) for road in drawing.roads]
        for ax, controller in zip(axes, controllers, strict=False):
            ax.add_collection(LineCollection(roads, colors="0.6", linewidths=0.8, zorder=1))
            shown = [grades[controller].get(t, "–") for t in ids]
            ax.scatter(
                points[:, 0], points[:, 1], s=marker**2,
                color=[LOS_COLOURS.get(g, "#ffffff") for g in shown],
                edgecolors="black", linewidths=0.8 if marker >= 8 else 0.4, zorder=2,
            )  # fmt: skip
            for k, ((x, y), grade) in enumerate(zip(points, shown, strict=True)):
                if show_grades:
                    ax.text(x, y, grade, ha="center", va="center", fontsize=9, weight="bold",
                            zorder=3)  # fmt: skip
                if labels and labels[k]:
                    ax.annotate(labels[k], (x, y), xytext=(8, 8), textcoords="offset points",
                                fontsize=_ID_FONT_PT, color="0.3", zorder=3,
                                annotation_clip=True, clip_on=True)  # fmt: skip
            ax.autoscale_view()
            ax.set_title(controller)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
        for ax in axes[len(controllers) :]:
            ax.set_visible(False)
        handles = [
            Line2D(
                [],
                [],
                linestyle="none",
                marker="o",
                markersize=11,
                markeredgecolor="black",
                color=LOS_COLOURS[g],
                label=g,
            )
            for g in ("A", "B", "C", "D", "E", "F")
        ]
        fig.legend(handles=handles, loc="outside right upper", title="LOS")
        fig.suptitle(f"Level of service per intersection, {who}, {title}\nmean over seeds")
        return _save(fig, path, attribution)


def network_queue_curve(timeseries: pd.DataFrame) -> pd.DataFrame:
    """Sum ``veh_queue`` and ``ped_waiting`` over intersections per step: ``time`` + totals."""
    totals = timeseries.groupby("time", sort=True)[["veh_queue", "ped_waiting"]].sum()
    return totals.reset_index()


def mean_curve(curves: Sequence[pd.DataFrame], key: str) -> pd.DataFrame:
    """Mean over runs (seeds) of curves sharing the ``key`` column (``time`` or ``day``)."""
    stacked = pd.concat(curves, ignore_index=True)
    return stacked.groupby(key, sort=True).mean(numeric_only=True).reset_index()


def _draw_bars(ax: Axes, rows: pd.DataFrame, controllers: list[str], panel: BarPanel) -> None:
    mean_col, ci_col = f"{panel.metric}_mean", f"{panel.metric}_ci95"
    means = np.array([_value(rows, c, mean_col) for c in controllers])
    cis = np.array([_value(rows, c, ci_col) for c in controllers])
    x = np.arange(len(controllers))
    bars = ax.bar(
        x,
        np.nan_to_num(means),
        yerr=np.nan_to_num(cis),
        capsize=4,
        color=[controller_colour(c) for c in controllers],
        edgecolor="black",
        linewidth=0.5,
        error_kw={"elinewidth": 1.0},
    )
    for patch, controller in zip(bars, controllers, strict=True):
        patch.set_hatch(controller_hatch(controller))  # per bar: a hatch list needs mpl 3.10
    ax.set_xticks(x, controllers, rotation=30, ha="right")
    ax.set_title(panel.title)
    ax.set_ylabel(panel.ylabel)
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    finite = means[np.isfinite(means)]
    if panel.metric == "noise_db" and finite.size:
        # Levels are logarithmic: a bar from 0 dB would hide differences of a few dB.
        top = float(np.nanmax(means + np.nan_to_num(cis)))
        ax.set_ylim(max(0.0, float(finite.min()) - 10.0), top + 2.0)
        ax.set_ylabel(f"{panel.ylabel}, axis not from 0")


def _no_pedestrians(ax: Axes, title: str) -> None:
    ax.set_title(title)
    ax.text(0.5, 0.5, "no pedestrians in these runs", ha="center", va="center",
            transform=ax.transAxes, color="0.35")  # fmt: skip
    ax.set_xticks([])
    ax.set_yticks([])


def _value(rows: pd.DataFrame, controller: str, column: str) -> float:
    if column not in rows.columns:
        return math.nan
    value: Any = rows.at[controller, column]
    return float(value)


def _rolling_steps(times: pd.Series, window_s: float) -> int:
    steps = np.diff(times.to_numpy(dtype=float))
    step = float(np.median(steps)) if steps.size else 1.0
    return max(1, round(window_s / step)) if step > 0 else 1


def _figure_legend(fig: Figure, ax: Axes) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside right upper", title="controller")


def _save(fig: Figure, path: Path, attribution: str) -> Path:
    if attribution:
        engine = fig.get_layout_engine()
        if isinstance(engine, ConstrainedLayoutEngine):
            engine.set(rect=(0.0, 0.035, 1.0, 0.965))
        fig.text(0.995, 0.005, attribution, ha="right", va="bottom", fontsize=7, color="0.35")
    # Drawn once, at the file's resolution: the drawing gives both the tick labels the
    # description lists and the pixels written (``savefig`` would draw it again).
    fig.set_dpi(DPI)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # type: ignore[no-untyped-call]  # (matplotlib's stubs leave it untyped)
    description = axis_labels_json(fig)
    pixels = canvas.buffer_rgba()  # type: ignore[no-untyped-call]
    with store.atomic_path(path) as tmp:
        imsave(tmp, pixels, format="png", origin="upper", dpi=DPI,
               metadata={"Description": description})  # fmt: skip
    return path


def _visible_ticks(ax: Axes) -> list[str]:
    low, high = sorted(ax.get_xlim())
    return [
        t.get_text()
        for t in ax.get_xticklabels()
        if t.get_text() and low - 1e-9 <= t.get_position()[0] <= high + 1e-9
    ]


def axis_labels_json(fig: Figure) -> str:
    """The visible axes' titles, labels and x tick texts of a figure already drawn (tick
    labels exist only once it is), as JSON.

    Stored in every PNG (its ``Description`` text chunk) so tests and readers can check
    units and time axes without looking at pixels.
    """
    axes = [
        {
            "title": ax.get_title(),
            "xlabel": ax.get_xlabel(),
            "ylabel": ax.get_ylabel(),
            "xticks": _visible_ticks(ax),
        }
        for ax in fig.get_axes()
        if ax.get_visible()
    ]
    return json.dumps({"axes": axes}, ensure_ascii=False)
