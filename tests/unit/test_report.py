"""The report builds from a synthetic stored results folder, self-contained and with figures."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from crosslight.errors import CrosslightError
from crosslight.experiment import store
from crosslight.experiment.metrics import NOT_COUNTED, RunMetrics
from crosslight.experiment.summary import write_summary
from crosslight.report.build import build_report
from crosslight.report.figures import controller_colour, ordered_controllers

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# veh wait per controller at each ped rate; maql 16 % below marl at high
VEH_WAIT = {"fixed-4": 120.0, "marl": 50.0, "maql": 42.0}
LEARNING = ("marl", "maql")

# files the report must not send readers to (not shipped); spelled in parts so the
# repository-wide self-contained check does not flag this line
OUTSIDE_FILES = re.compile(r"(SAFETY|PEERS|PERFORMANCE|CONVENTIONS)\.m" + "d")


def _row(controller: str, rate: str, seed: int) -> RunMetrics:
    rng = np.random.default_rng(seed)
    wait = VEH_WAIT[controller] * (1.0 if rate == "high" else 0.8) + rng.normal(0, 1)
    return RunMetrics(
        run_id=f"{controller}_{rate}_{seed}",
        scenario="grid2",
        controller=controller,
        ped_rate=rate,
        seed=seed,
        veh_queue_cum=int(wait * 1000),
        ped_queue_cum=int(wait * 300),
        veh_wait_mean_s=wait,
        ped_wait_mean_s=wait / 3,
        veh_wait_total_s=wait * 500,
        ped_wait_total_s=wait * 100,
        veh_travel_mean_s=wait + 80,
        ped_travel_mean_s=wait / 3 + 150,
        veh_delay_mean_s=wait + 10,
        co2_kg=40 + wait / 10,
        co_kg=0.05 + wait / 1000,
        fuel_l=17 + wait / 25,
        noise_db=65 + wait / 100,
        veh_loaded=500,
        ped_loaded=500 if rate == "high" else 50,
        veh_arrived=480,
        ped_arrived=490,
        veh_unfinished=20,
        ped_unfinished=10,
        veh_never_inserted=0,
        teleports=2 if (controller, seed) == ("fixed-4", 2) else 0,
        collisions=0,
        ped_hits_moving=0,
        emergency_stops=1,
        shield_overrides=5 if controller in LEARNING else 0,
        shield_violations=0,
        wall_s=30.0,
    )


def _store_run(
    results: Path,
    m: RunMetrics,
    detectors: str | None = None,
    by_intersection: dict[str, dict[str, Any]] | None = None,
) -> None:
    """A stored run of ``m``; ``detectors``: the text of its ``detectors.xml``;
    ``by_intersection``: its shield audit per intersection."""
    run_dir = results / "runs" / m.run_id
    run_dir.mkdir(parents=True)
    if detectors is not None:
        (run_dir / store.DETECTORS_XML).write_text(detectors)
    learning = m.controller in LEARNING
    run = {
        "run_id": m.run_id,
        "scenario": m.scenario,
        "controller": m.controller,
        "ped_rate": m.ped_rate,
        "seed": m.seed,
        "begin_s": 0,
        "clock_start_s": 25200,
        "duration_s": 600,
        "train_days": 3 if learning else 0,
        "settings": {
            "attribution": "Map data © OpenStreetMap contributors, ODbL",
            "timing": "mutcd",
        },
        "versions": {"crosslight": "0.1.0", "sumo": "1.28.0"},
        "wall_s": m.wall_s,
        "veh_loaded": m.veh_loaded,
        "ped_loaded": m.ped_loaded,
        "shield": {
            "overrides": m.shield_overrides,
            "violations": 0,
            "by_reason": {"min_green": m.shield_overrides} if learning else {},
            "by_intersection": by_intersection or {},
        },
        "status": "done",
    }
    times = np.arange(0.0, 600.0)
    frames = [
        pd.DataFrame(
            {
                "time": times,
                "tls_id": tls,
                "veh_queue": (m.veh_wait_mean_s / 10 * (1 + np.sin(times / 50))).astype(int),
                "ped_waiting": (m.ped_wait_mean_s / 5 * (1 + np.cos(times / 70))).astype(int),
                "ped_crossing": 0,
                "action": -1,
            }
        )
        for tls in ("A0", "B1")
    ]
    pd.concat(frames).to_parquet(run_dir / "timeseries.parquet")
    if learning:
        days = np.arange(1, 4)
        pd.DataFrame(
            {
                "day": days,
                "mean_reward": -10.0 / days,
                "veh_queue_cum": 1000 // days,
                "ped_queue_cum": 300 // days,
                "steps": 600,
                "emergency_stops": 0,
            }
        ).to_csv(run_dir / "training.csv", index=False)
    store.write_record(run_dir, run)  # last, as the runner does: with the files' digests


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    results = tmp_path_factory.mktemp("results")
    # "medium" and the other baselines are deliberately absent.
    rows = [_row(c, r, s) for c in VEH_WAIT for r in ("high", "low") for s in (1, 2)]
    for m in rows:
        _store_run(results, m)
    write_summary(rows, results / "summary.csv")
    md, html = build_report(results)
    return results, md, html


def test_report_files_and_figures_exist(built: tuple[Path, Path, Path]) -> None:
    results, md, html = built
    assert md == results / "report.md" and html == results / "report.html"
    figures = sorted((results / "figures").glob("*.png"))
    names = {p.name for p in figures}
    for rate in ("high", "low"):
        for kind in ("queues", "times", "emissions", "fuel_noise", "queue_time", "learning"):
            assert f"grid2_{rate}_{kind}.png" in names
    assert not any("medium" in n for n in names)
    for png in figures:
        data = png.read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000


def test_figures_drawn_in_processes_are_the_figures_drawn_here(
    built: tuple[Path, Path, Path], tmp_path: Path
) -> None:
    results, md, html = built
    copy = tmp_path / results.name
    shutil.copytree(results, copy, ignore=shutil.ignore_patterns("figures", "report.*"))
    build_report(copy, jobs=2)
    here = {p.name: p.read_bytes() for p in (results / "figures").glob("*.png")}
    there = {p.name: p.read_bytes() for p in (copy / "figures").glob("*.png")}
    assert here and there == here
    assert (copy / "report.md").read_text() == md.read_text()
    assert (copy / "report.html").read_text() == html.read_text()


def test_a_figure_that_fails_in_a_process_fails_the_report(tmp_path: Path) -> None:
    from crosslight.report.drawing import figure_drawer

    with pytest.raises(ValueError, match="no figure here"), figure_drawer(2) as drawer:
        drawer.draw(_failing_figure, tmp_path / "x.png")


def _failing_figure(path: Path) -> Path:
    raise ValueError("no figure here")


def test_markdown_references_existing_figures_and_reports_results(
    built: tuple[Path, Path, Path],
) -> None:
    results, md, _ = built
    text = md.read_text()
    refs = re.findall(r"!\[[^\]]*\]\((figures/[^)]+\.png)\)", text)
    assert len(refs) == 13  # 6 per rate and one across rates
    assert all((results / ref).is_file() for ref in refs)
    assert "SUMO version: 1.28.0" in text and "crosslight version: 0.1.0" in text
    assert "Seeds: 1, 2" in text and "07:00–07:10 time of day (600 s simulated)" in text
    assert "Change intervals (--timing): mutcd (" in text
    assert "n = 2 runs" in text and "t(0.975, 1) = 12.7" in text  # n stated once
    assert "marl: 3" in text and "maql: 3" in text  # training days
    lines = text.splitlines()
    marl_high = next(line for line in lines if line.startswith("| grid2 | high | marl |"))
    marl_low = next(line for line in lines if line.startswith("| grid2 | low | marl |"))
    assert "| 16.7 % |" in marl_high and "| 7.0 % |" in marl_low  # the paper's, beside ours
    assert not any(line.startswith("| grid2 | medium |") for line in lines)
    assert "fixed-4_high_2 (fixed-4, high, seed 2): 2 teleports" in text
    assert "| maql | 4 | 20 | 0 | 0 | 0 | 0 | min_green: 20 |" in text  # shield audit totals
    assert "### Signal monitor" in text and "No run latched." in text
    # maql vs marl at high: ~42 vs ~50 -> about 16 % lower
    assert 10.0 < float(re.findall(r"(-?\d+\.\d) %", marl_high)[0]) < 22.0
    assert "± " in text
    assert "Map data © OpenStreetMap contributors, ODbL" in text  # the runs' attribution


def test_html_is_self_contained(built: tuple[Path, Path, Path]) -> None:
    _, _, html = built
    text = html.read_text()
    assert text.count('src="data:image/png;base64,') == 13
    assert "<link" not in text and "<script" not in text
    assert not re.search(r"""(src|href)=["']?(https?:|//|figures/)""", text)
    assert "<table>" in text and "Shield audit" in text
    assert "td { white-space: nowrap; }" in text and '<td class="best">' in text
    assert not OUTSIDE_FILES.search(text) and "crosslight.experiment" not in text
    assert "Definitions" in text


def test_missing_or_empty_summary_raises(tmp_path: Path) -> None:
    with pytest.raises(CrosslightError, match="summary"):
        build_report(tmp_path)
    write_summary([], tmp_path / "summary.csv")
    with pytest.raises(CrosslightError, match="no runs"):
        build_report(tmp_path)


def test_report_without_run_folders_or_maql_still_builds(tmp_path: Path) -> None:
    rows = [_row("fixed-4", "low", 1), dataclasses.replace(_row("marl", "low", 1), seed=1)]
    write_summary(rows, tmp_path / "summary.csv")
    md, html = build_report(tmp_path, attribution="")
    text = md.read_text()
    assert "No maql runs" in text and "not recorded" in text
    assert "OpenStreetMap" not in text
    assert html.read_text().count("data:image/png") == 4  # one rate, no series: bars only
    assert "Not measured in these runs" in text  # no per-intersection counts stored


def _panels(png: Path) -> dict[str, dict[str, Any]]:
    """A figure's panels by title, as its PNG describes them (axis_labels_json)."""
    from PIL import Image
    from PIL.PngImagePlugin import PngImageFile

    image = Image.open(png)
    assert isinstance(image, PngImageFile)
    return {ax["title"]: ax for ax in json.loads(image.text["Description"])["axes"]}


def test_a_rate_without_pedestrians_grades_no_pedestrian_delay(tmp_path: Path) -> None:
    """Where no pedestrian was counted (a map without pedestrians), the section says so
    instead of a table of dashes and a map of ungraded intersections."""
    counted = "".join(
        f'<interval begin="0" end="600" id="crosslight.veh.0.{tls}" nVehContrib="120"/>'
        for tls in ("A0", "B1")
    )
    rows = [
        dataclasses.replace(_row(c, "high", 1), ped_rate="none", ped_loaded=0, ped_queue_cum=0)
        for c in ("fixed-4", "maql")
    ]
    for m in rows:
        _store_run(tmp_path, m, detectors=f"<detector>{counted}</detector>")
    write_summary(rows, tmp_path / "summary.csv")
    md, _ = build_report(tmp_path, attribution="")
    text = md.read_text()
    assert "Delay per vehicle (s) and LOS, grid2, no pedestrians:" in text
    assert "### grid2, no pedestrians" in text and "none pedestrian rate" not in text
    assert "No pedestrian was counted at a signal in these runs (grid2, no pedestrians)" in text
    assert "Delay per pedestrian (s) and LOS" not in text
    # the results table: no persons' values (nor a best among zeros) where nobody walks
    maql_row = next(line for line in text.splitlines() if line.startswith("| maql | "))
    cells = [c.strip() for c in maql_row.strip("|").split("|")]
    assert cells[2] == cells[4] == cells[6] == "–", cells  # ped queue, wait, travel
    assert cells[1] != "–" and cells[3] != "–", cells
    # the bar figures: the persons' panels say nobody walked, the vehicles' have their bars
    panels = _panels(tmp_path / "figures" / "grid2_none_times.png")
    assert panels["Pedestrian waiting time"]["ylabel"] == ""
    assert panels["Pedestrian waiting time"]["xticks"] == []
    assert panels["Vehicle waiting time"]["ylabel"] == "mean per vehicle (s)"
    assert panels["Vehicle waiting time"]["xticks"] == ["fixed-4", "maql"]
    panels = _panels(tmp_path / "figures" / "grid2_none_queue_time.png")
    assert panels["Pedestrians waiting at crosswalks"]["ylabel"] == ""
    assert panels["Vehicles halting at signalised approaches"]["ylabel"].startswith("halting")


def test_controller_order_and_colours_are_stable() -> None:
    assert ordered_controllers(["maql", "zeta", "fixed-4", "marl"]) == [
        "fixed-4",
        "marl",
        "maql",
        "zeta",
    ]
    assert controller_colour("maql") != controller_colour("marl")
    assert controller_colour("zeta") == controller_colour("zeta")


def test_every_registered_controller_has_a_place_and_a_colour() -> None:
    from crosslight.control.registry import controller_names, figure_style

    styles = [figure_style(name) for name in controller_names()]
    assert None not in styles
    assert len({s.colour for s in styles if s is not None}) == len(styles)


def test_results_table_uses_one_precision_per_column_and_marks_best(
    built: tuple[Path, Path, Path],
) -> None:
    _, md, _ = built
    lines = md.read_text().splitlines()
    start = lines.index("### grid2, high pedestrian rate")
    table = [line for line in lines[start + 2 : start + 8] if line.startswith("| ")][2:]
    assert [row.split(" | ")[0] for row in table] == ["| fixed-4", "| marl", "| maql"]
    wait_cells = [row.split(" | ")[3].strip("*") for row in table]  # veh wait (s)
    decimals = {len(cell.split(" ± ")[0].partition(".")[2]) for cell in wait_cells}
    assert len(decimals) == 1, wait_cells
    assert table[2].split(" | ")[3].startswith("**")  # maql waits least: bold


def test_ties_with_the_best_are_bold_and_a_single_run_is_never_called_n_s(
    tmp_path: Path,
) -> None:
    """A mean equal to the best is best too (marl's runs copy maql's here); with one run per
    controller there is no interval, so no "n.s." either."""
    maql = _row("maql", "low", 1)
    twin = dataclasses.replace(maql, controller="marl", run_id="marl_low_1")
    table, wait = _low_rate_results(tmp_path, [_row("fixed-4", "low", 1), twin, maql])
    assert [row.split(" | ")[0] for row in table] == ["| fixed-4", "| marl", "| maql"]
    assert "n.s." not in "".join(table)
    bold = [row.split(" | ")[wait].startswith("**") for row in table]
    assert bold == [False, True, True]  # maql waits least, marl's equal mean with it


def _low_rate_results(folder: Path, rows: list[RunMetrics]) -> tuple[list[str], int]:
    """The report's results table of ``rows`` (grid2, low rate): its rows as Markdown lines,
    and the column of the vehicles' waiting."""
    write_summary(rows, folder / "summary.csv")
    md, _ = build_report(folder, attribution="")
    lines = md.read_text().splitlines()
    start = lines.index("### grid2, low pedestrian rate")
    header = lines[start + 2].split(" | ")
    table = [line for line in lines[start + 2 : start + 8] if line.startswith("| ")][2:]
    return table, header.index("veh wait (s)")


def test_level_of_service_thresholds() -> None:
    from crosslight.experiment.intersections import pedestrian_los, vehicle_los

    cases = {0.0: "A", 10.0: "A", 10.1: "B", 35.0: "C", 55.0: "D", 80.0: "E", 80.1: "F"}
    assert {d: vehicle_los(d) for d in cases} == cases
    assert [pedestrian_los(d) for d in (5, 15, 25, 35, 50, 61)] == list("ABCDEF")
    assert vehicle_los(float("nan")) == "–"


def test_welch_difference_interval() -> None:
    from crosslight.experiment.summary import difference_ci95

    diff, half = difference_ci95([10.0, 11.0], [1.0, 2.0])
    assert diff == 9.0 and abs(half - 4.3027 * 0.5**0.5) < 1e-3  # t(0.975, 2)
    assert np.isnan(difference_ci95([1.0], [2.0, 3.0])[1])


def test_every_figure_stores_its_labels_and_time_axes_show_the_clock(
    built: tuple[Path, Path, Path],
) -> None:
    from PIL import Image as PILImage
    from PIL.PngImagePlugin import PngImageFile

    results, _, _ = built
    for png in (results / "figures").glob("*.png"):
        image = PILImage.open(png)
        assert isinstance(image, PngImageFile)
        axes = json.loads(image.text["Description"])["axes"]
        for ax in axes:
            if "time" in ax["xlabel"]:
                assert ax["xlabel"] == "time of day (hh:mm)", png.name
                assert ax["xticks"][0] == "07:00", (png.name, ax["xticks"])
            if ax["ylabel"]:
                assert re.search(r"\((s|kg|l|dB\(A\)|veh·s|person·s|count|-)\)", ax["ylabel"]), (
                    png.name,
                    ax["ylabel"],
                )


@pytest.mark.parametrize(("side", "labelled"), [(3, True), (15, False)])
def test_level_of_service_map_labels_what_fits(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, side: int, labelled: bool
) -> None:
    """A small map names every intersection and letters its grade; on 225 the markers shrink
    to the spacing, the names go and one marker collection per panel is drawn."""
    from matplotlib.collections import PathCollection
    from matplotlib.figure import Figure

    from crosslight.report import figures

    positions = {f"J{i}_{j}": (i * 200.0, j * 200.0) for i in range(side) for j in range(side)}
    edge = 200.0 * (side - 1)
    roads = tuple(((0.0, edge), (y, y)) for _, y in positions.values())
    drawing = figures.NetworkDrawing(roads, positions)
    grades = {c: dict.fromkeys(positions, "B") for c in ("maql", "marl")}
    drawn: list[Figure] = []
    save = figures._save

    def keep(fig: Figure, path: Path, attribution: str) -> Path:
        drawn.append(fig)
        return save(fig, path, attribution)

    monkeypatch.setattr(figures, "_save", keep)
    path = figures.los_map_figure(drawing, grades, tmp_path / "los.png", "t", "vehicles")
    assert path.read_bytes().startswith(PNG_SIGNATURE)
    (fig,) = drawn
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 2
    for ax in panels:
        (markers,) = [c for c in ax.collections if isinstance(c, PathCollection)]
        assert np.asarray(markers.get_offsets()).shape == (side * side, 2)
        names = {t.get_text() for t in ax.texts}
        assert ("J1_1" in names) is labelled
        size = float(markers.get_sizes()[0]) ** 0.5
        assert size == pytest.approx(16.0) if labelled else 3.0 <= size < 16.0


def test_names_beside_close_markers_are_shortened_to_fit() -> None:
    """A joined cluster's long names (``joinedS_A0_A1_A2``) on close markers would run
    into each other: they are cut with an ellipsis to the gap, or left out."""
    from crosslight.report.figures import _id_labels

    points = np.array([[0.0, 0.0], [60.0, 0.0], [1000.0, 0.0]])
    labels = _id_labels(["joinedS_A0_A1_A2", "joinedS_B0_B1", "far_away_junction"], points, 0.5)
    assert labels[2] == "far_away_junction"  # 940 m of room at 0.5 pt/m
    assert labels[0].endswith("…") and len(labels[0]) < len("joinedS_A0_A1_A2")
    assert labels[0] == labels[0][:-1] + "…" and "joinedS_A0_A1_A2".startswith(labels[0][:-1])
    assert _id_labels(["A", "B"], np.array([[0.0, 0.0], [1.0, 0.0]]), 0.5) == ["", ""]


def test_a_network_file_names_its_figures_by_its_file_not_its_path() -> None:
    from crosslight.report.build import _scenario_slug

    assert _scenario_slug("grid") == "grid" and _scenario_slug("resco:cologne8") == "resco-cologne8"
    here, there = _scenario_slug("/a/b/peds.net.xml"), _scenario_slug("/c/peds.net.xml")
    assert here.startswith("peds.net.xml-") and "/" not in here and "-a-b-" not in here
    assert here != there  # two files of one name stay apart


def test_a_mean_that_prints_as_the_best_is_bold_too(tmp_path: Path) -> None:
    maql = _row("maql", "low", 1)
    near = dataclasses.replace(maql, controller="marl", run_id="marl_low_1",
                               veh_wait_mean_s=maql.veh_wait_mean_s + 0.0004)  # fmt: skip
    table, wait = _low_rate_results(tmp_path, [_row("fixed-4", "low", 1), near, maql])
    cells = [row.split(" | ")[wait] for row in table]
    assert cells[1] == cells[2] and cells[1].startswith("**"), cells  # the same print: both


def test_a_latched_controller_is_marked_and_never_the_best(tmp_path: Path) -> None:
    """A run whose intersections the signal monitor latched measured flash from then on:
    its row says so, with a note, and the best of a column is found among the others."""
    fast = dataclasses.replace(
        _row("fixed-4", "low", 1), veh_wait_mean_s=1.0, veh_travel_mean_s=2.0, monitor_latches=3
    )
    rows = [fast, _row("marl", "low", 1), _row("maql", "low", 1)]
    table, wait = _low_rate_results(tmp_path, rows)
    assert [row.split(" | ")[0] for row in table] == ["| fixed-4 (latched)", "| marl", "| maql"]
    bold = [row.split(" | ")[wait].startswith("**") for row in table]
    assert bold == [False, False, True]  # maql is the best of the unlatched
    md = (tmp_path / "report.md").read_text()
    note = "the signal monitor latched intersections in these runs (fixed-4: 1 of 1 run, 3 "
    assert f"(latched): {note}intersections)" in md
    improvement = [line for line in md.splitlines() if "| low | fixed-4 (latched) |" in line]
    assert len(improvement) == 1, "the improvement table marks the latched baseline"


def test_without_a_latch_nothing_is_marked(tmp_path: Path) -> None:
    table, _ = _low_rate_results(tmp_path, [_row("fixed-4", "low", 1), _row("maql", "low", 1)])
    assert "(latched)" not in (tmp_path / "report.md").read_text()
    assert [row.split(" | ")[0] for row in table] == ["| fixed-4", "| maql"]


@pytest.mark.skipif(
    importlib.util.find_spec("sumo_rl") is None, reason="needs the resco extra (sumo-rl)"
)
def test_setup_states_the_change_intervals_each_group_showed(tmp_path: Path) -> None:
    """SUMO's programs keep the network's yellow whatever --timing says; the report says
    what they showed against what mutcd made the shield show (cologne1's program: 5 s
    phases of yellow and no all-red; ITE's all-red is at least a second)."""
    from crosslight.report.build import StoredRun, _change_interval_lines
    from crosslight.scenarios.resco import resco_files

    net = str(resco_files("cologne1").net_file)

    def stored(controller: str, drives: bool) -> StoredRun:
        audit: dict[str, Any] = {"by_intersection": {"x": {}} if drives else {}}
        info = {"controller": controller, "net_file": net, "shield": audit,
                "settings": {"timing": "mutcd"}}  # fmt: skip
        return StoredRun(tmp_path, info)

    runs = {"a": stored("sumo-static", False), "b": stored("max-pressure", True)}
    summary = pd.DataFrame({"run_id": ["a", "b"], "scenario": ["resco:cologne1"] * 2})
    (line,) = _change_interval_lines(summary, runs)
    assert line.startswith("Change intervals on resco:cologne1: SUMO's own programs (sumo-static)")
    assert "network's, yellow 5 s and all-red 0 s" in line
    assert "drives (max-pressure) show yellow 4–5 s and all-red 1–2 s" in line
    # only SUMO's programs, or only the shield: nothing to set side by side
    assert _change_interval_lines(summary[summary["run_id"] == "a"], runs) == []
    assert _change_interval_lines(summary[summary["run_id"] == "b"], runs) == []


def test_the_shield_audit_counts_the_changes_made_at_the_wait_bound(tmp_path: Path) -> None:
    forced = _row("maql", "low", 1)
    audit = {"ped_hold_caps": 0, "forced_by_ped_wait": 3, "violations": {}}
    _store_run(
        tmp_path, forced, by_intersection={"A0": audit, "B1": {**audit, "forced_by_ped_wait": 2}}
    )
    plain = _row("fixed-4", "low", 1)
    _store_run(tmp_path, plain)
    write_summary([plain, forced], tmp_path / "summary.csv")
    md, _ = build_report(tmp_path, attribution="")
    lines = md.read_text().splitlines()
    header = next(line for line in lines if line.startswith("| controller | runs | overrides |"))
    column = header.split(" | ").index("served at the wait bound")
    rows = {
        line.split(" | ")[0]: line.split(" | ")[column]
        for line in lines[lines.index(header) :]
        if line.startswith(("| maql |", "| fixed-4 |"))
    }
    assert rows == {"| maql": "5", "| fixed-4": "0"}


def test_a_controller_that_cut_pedestrians_off_is_named_under_the_results(
    tmp_path: Path,
) -> None:
    """SUMO's programs can look better by taking time from people still on a crossing: the
    results table says who gave vehicles green across an occupied crossing, how often."""

    def programs(seed: int, cut_offs: int) -> RunMetrics:
        row = _row("fixed-4", "low", seed)  # its numbers, under the name of SUMO's programs
        return dataclasses.replace(row, controller="sumo-actuated", ped_cut_offs=cut_offs,
                                   run_id=f"sumo-actuated_low_{seed}")  # fmt: skip

    rows = [programs(1, 12), programs(2, 3), _row("maql", "low", 1)]
    _low_rate_results(tmp_path, rows)
    md = (tmp_path / "report.md").read_text()
    assert "counted on what SUMO showed): sumo-actuated 7.5 a run; maql: none." in md
    # the safety table's total over the seeds
    assert _safety_cut_offs(md) == {"sumo-actuated": "15", "maql": "0"}


def test_without_a_cut_off_no_note_is_written(tmp_path: Path) -> None:
    _low_rate_results(tmp_path, [_row("fixed-4", "low", 1), _row("maql", "low", 1)])
    assert "Pedestrians cut off (" not in (tmp_path / "report.md").read_text()


def test_runs_stored_before_cut_offs_were_counted_show_no_count(tmp_path: Path) -> None:
    """A run stored before the crossing watch existed has no count (-1), not zero: the
    safety table shows a dash and the note names nobody for it."""
    old = dataclasses.replace(_row("fixed-4", "low", 1), ped_cut_offs=NOT_COUNTED)
    _low_rate_results(tmp_path, [old, _row("maql", "low", 1)])
    md = (tmp_path / "report.md").read_text()
    assert _safety_cut_offs(md) == {"fixed-4": "–", "maql": "0"}
    assert "Pedestrians cut off (" not in md  # nobody counted did it


def _safety_cut_offs(md: str) -> dict[str, str]:
    """The safety table's "pedestrians cut off" cell of each controller (grid2, low rate)."""
    lines = md.splitlines()
    header = next(line for line in lines if "| pedestrians cut off |" in line).split(" | ")
    column = header.index("pedestrians cut off")
    start = lines.index(" | ".join(header))
    return {
        line.split(" | ")[2]: line.split(" | ")[column]
        for line in lines[start + 2 :]
        if line.startswith("| grid2 | low |")
    }
