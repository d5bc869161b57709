"""The report's figures, drawn like the seed paper's Figs. 4-15 (section V).

Every function draws one PNG (150 dpi) with matplotlib's object API on the Agg canvas: no
pyplot state, no display needed. Each controller has one colour in every figure, and
controllers appear in :data:`CONTROLLER_ORDER`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.ticker import MaxNLocator

CONTROLLER_ORDER: Final[tuple[str, ...]] = (
    "fixed-4",
    "actuated-4",
    "actuated-6",
    "actuated-8",
    "max-pressure",
    "max-pressure-ped",
    "sumo-actuated",
    "sumo-delay",
    "sumo-static",
    "marl",
    "maql",
)
PED_RATE_ORDER: Final[tuple[str, ...]] = ("high", "medium", "low", "none")
DPI: Final = 150
ROLLING_WINDOW_S: Final = 60.0

_COLOURS: Final[dict[str, str]] = {
    "fixed-4": "#7f7f7f",
    "actuated-4": "#9ecae1",
    "actuated-6": "#4292c6",
    "actuated-8": "#08519c",
    "max-pressure": "#9467bd",
    "max-pressure-ped": "#c5b0d5",
    "sumo-actuated": "#8c564b",
    "sumo-delay": "#c49c94",
    "sumo-static": "#bcbd22",
    "marl": "#ff7f0e",
    "maql": "#d62728",
}
_SPARE_COLOURS: Final = ("#17becf", "#e377c2", "#2ca02c", "#393b79", "#637939", "#843c39")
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
            BarPanel("veh_queue_cum", "Vehicles", "cumulated queue (vehicles × steps)"),
            BarPanel("ped_queue_cum", "Pedestrians", "cumulated queue (persons × steps)"),
        ),
    ),
    "times": (
        "Waiting and travel time per trip",
        (
            BarPanel("veh_wait_mean_s", "Vehicle waiting time", "mean per vehicle (s)"),
            BarPanel("veh_travel_mean_s", "Vehicle travel time", "mean per vehicle (s)"),
            BarPanel("ped_wait_mean_s", "Pedestrian waiting time", "mean per person (s)"),
            BarPanel("ped_travel_mean_s", "Pedestrian travel time", "mean per person (s)"),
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


def ordered_controllers(present: Iterable[str]) -> list[str]:
    """The controllers in ``present``, known ones in :data:`CONTROLLER_ORDER`, others after."""
    names = set(present)
    known = [c for c in CONTROLLER_ORDER if c in names]
    return known + sorted(names - set(CONTROLLER_ORDER))


def ordered_ped_rates(present: Iterable[str]) -> list[str]:
    names = set(present)
    return [r for r in PED_RATE_ORDER if r in names] + sorted(names - set(PED_RATE_ORDER))


def controller_colour(controller: str) -> str:
    """The controller's colour, the same in every figure (unknown names hash to a spare one)."""
    if controller in _COLOURS:
        return _COLOURS[controller]
    return _SPARE_COLOURS[sum(map(ord, controller)) % len(_SPARE_COLOURS)]


def bar_figure(
    aggregated: pd.DataFrame, kind: str, path: Path, title: str, attribution: str = ""
) -> Path:
    """Grouped bars per controller: ``<metric>_mean`` with ``<metric>_ci95`` error bars.

    ``aggregated`` is :func:`crosslight.experiment.summary.aggregate`'s output for one
    scenario and pedestrian rate; ``kind`` is a key of :data:`BAR_FIGURES`.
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
            _draw_bars(ax, rows, controllers, panel)
        for ax in axes[len(panels) :]:
            ax.set_visible(False)
        n_runs = ", ".join(sorted({str(int(n)) for n in rows["n"]}))
        fig.suptitle(f"{heading}, {title}\nmean ± 95 % CI over seeds (n = {n_runs})")
        return _save(fig, path, attribution)


def queue_curve_figure(
    curves: Mapping[str, pd.DataFrame],
    path: Path,
    title: str,
    attribution: str = "",
    window_s: float = ROLLING_WINDOW_S,
) -> Path:
    """Network-total vehicle queue and waiting pedestrians over time, one line per controller.

    Each curve has columns ``time`` (s), ``veh_queue`` and ``ped_waiting`` (network totals per
    step, e.g. from :func:`network_queue_curve`); lines show a ``window_s`` rolling mean.
    """
    panels = (
        ("veh_queue", "Vehicles halting at signalised approaches", "queued vehicles"),
        ("ped_waiting", "Pedestrians waiting at crosswalks", "waiting persons"),
    )
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(10, 4.2), layout="constrained")
        axes = fig.subplots(1, 2, squeeze=False).ravel()
        for ax, (column, subtitle, ylabel) in zip(axes, panels, strict=True):
            for controller in ordered_controllers(curves):
                curve = curves[controller].sort_values("time")
                window = _rolling_steps(curve["time"], window_s)
                smooth = curve[column].rolling(window, min_periods=1).mean()
                ax.plot(
                    curve["time"].to_numpy(),
                    smooth.to_numpy(),
                    color=controller_colour(controller),
                    label=controller,
                    linewidth=1.6,
                )
            ax.set_title(subtitle)
            ax.set_xlabel("simulation time (s)")
            ax.set_ylabel(f"{ylabel} (network total)")
            ax.set_ylim(bottom=0)
            ax.grid(alpha=0.3)
        _figure_legend(fig, axes[0])
        fig.suptitle(f"Queues over time, {title}\n{window_s:g} s rolling mean, mean over seeds")
        return _save(fig, path, attribution)


def learning_curve_figure(
    curves: Mapping[str, pd.DataFrame], path: Path, title: str, attribution: str = ""
) -> Path:
    """Per training day: mean reward and the day's cumulated vehicle / pedestrian queues.

    Each curve has columns ``day``, ``mean_reward``, ``veh_queue_cum``, ``ped_queue_cum``
    (``training.csv``, averaged over seeds); the last day is the measured one. (Training days
    write no SUMO trip outputs, so queues, not trip waiting times, show the progress.)
    """
    panels = (
        ("mean_reward", "Mean reward", "reward per intersection and step (-)"),
        ("veh_queue_cum", "Cumulated vehicle queue", "vehicles halting, summed (veh·s)"),
        ("ped_queue_cum", "Cumulated pedestrian queue", "persons waiting, summed (person·s)"),
    )
    with mpl.rc_context(_STYLE):
        fig = Figure(figsize=(13, 4.2), layout="constrained")
        axes = fig.subplots(1, 3, squeeze=False).ravel()
        for ax, (column, subtitle, ylabel) in zip(axes, panels, strict=True):
            for controller in ordered_controllers(curves):
                curve = curves[controller].sort_values("day")
                if column not in curve:
                    continue
                ax.plot(
                    curve["day"].to_numpy(),
                    curve[column].to_numpy(),
                    marker="o",
                    markersize=3,
                    color=controller_colour(controller),
                    label=controller,
                )
            ax.set_title(subtitle)
            ax.set_xlabel("training day")
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
        _figure_legend(fig, axes[0])
        fig.suptitle(f"Learning curves, {title}\nmean over seeds; the last day is measured")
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
    ax.bar(
        x,
        np.nan_to_num(means),
        yerr=np.nan_to_num(cis),
        capsize=4,
        color=[controller_colour(c) for c in controllers],
        edgecolor="black",
        linewidth=0.5,
        error_kw={"elinewidth": 1.0},
    )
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, format="png")
    return path
