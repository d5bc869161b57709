"""Per-run metrics from a finished run folder (the seed paper's section V, Figs. 4-15).

Everything is read from the stored outputs of ``RUN_DIR`` (``run.json``, SUMO's
``tripinfo.xml``, ``statistics.xml``, ``collisions.xml``, ``noise.xml`` and our
``timeseries.parquet``); nothing here talks to SUMO. The definitions, precisely:

Queues (the paper's "total cumulated queue length", Fig. 4)
    ``veh_queue_cum`` is the sum over every recorded step and every signalised intersection of
    ``veh_queue`` (halting vehicles on its approaches); ``ped_queue_cum`` the same of
    ``ped_waiting`` (persons waiting at its crosswalk ends). Unit: vehicles × steps.

Vehicle waiting and travel time (Fig. 5)
    A vehicle's waiting time is tripinfo's ``waitingTime`` (time spent at speed < 0.1 m/s).
    Vehicles still running at the end are included with what SUMO wrote for them
    (``--tripinfo-output.write-unfinished``). Vehicles that were due but never inserted have no
    tripinfo; their whole departure delay (end − scheduled depart) counts as waiting: SUMO's
    ``statistics.xml`` gives its sum exactly as ``totalDepartDelay`` minus the tripinfo
    ``departDelay`` sum. ``veh_wait_mean_s`` divides by inserted + never-inserted vehicles.
    Travel time is tripinfo ``duration`` (elapsed time for unfinished vehicles), averaged over
    inserted vehicles only.

Vehicle delay (RESCO's definition, see docs/benchmarks.md)
    Per vehicle ``timeLoss + departDelay``, unfinished included, never-inserted vehicles
    counted with (end − scheduled depart), divided by ``run.json``'s ``veh_loaded``.

Pedestrian waiting and travel time (Fig. 5)
    SUMO 1.28 writes ``waitingTime`` on ``personinfo`` (the sum over its stages, also for
    unfinished persons, whose ``timeLoss`` it leaves at 0): that is a person's waiting time,
    except for a person who also rides (a bus line of the user's routes): then the sum over
    the walks alone (:func:`person_on_foot`), not the wait for the ride.
    Travel time is ``personinfo`` ``duration``, or end − depart for a person still walking
    (SUMO writes ``duration="-1"`` then; its ``pedestrianStatistics`` average includes those -1
    values, so we do not use it). Persons always depart on time, so all are in tripinfo.

Emissions and fuel (Figs. 6-7)
    Sums of the ``emissions`` device's ``*_abs`` values over all vehicles (unfinished ones
    with what they emitted so far). SUMO ≥ 1.14 writes mass in mg, fuel included (unless
    ``--emissions.volumetric-fuel``, which our runner does not use); fuel is converted to
    litres with gasoline's density 0.745 kg/l (the default SUMO class is a petrol car).

Noise (Fig. 7)
    ``noise_db`` is the energetic mean 10·log10(mean 10^(L/10)) of the harmonoise ``noise``
    level L in dB(A) over the edges that carried traffic (``sampledSeconds`` > 0) in the one
    interval of ``noise.xml``: the level of an edge with average sound energy.

Safety counters (docs/safety.md)
    ``teleports``, ``collisions`` and ``emergency_stops`` are statistics.xml's totals; shield
    counts come from ``run.json``, and so does ``monitor_latches``: the intersections the
    signal monitor latched because of what SUMO showed, and ``ped_cut_offs``: the times SUMO
    showed vehicles green across a crossing that people were still on
    (:mod:`crosslight.control.crossing_watch`, every controller; -1 for a run stored before it
    was counted). ``ped_hits_moving`` counts the
    records of ``collisions.xml`` where a vehicle moving at ≥ 0.1 m/s struck a pedestrian; the
    other vehicle–pedestrian records are pedestrians walking through a standing vehicle after
    SUMO's crossing jam time
    (``--pedestrian.striping.jamtime.crossing``, 10 s), a model artefact of a blocked crosswalk.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Final

from crosslight.errors import CrosslightError
from crosslight.experiment import store

GASOLINE_DENSITY_KG_PER_L = 0.745
MG_PER_KG = 1e6

RUN_JSON = store.RUN_JSON
TRIPINFO_XML = store.TRIPINFO_XML
STATISTICS_XML = store.STATISTICS_XML
COLLISIONS_XML = store.COLLISIONS_XML
NOISE_XML = store.NOISE_XML
TIMESERIES_PARQUET = store.TIMESERIES_PARQUET


@dataclass(frozen=True, slots=True)
class RunMetrics:
    """One row of ``summary.csv``: the measured day of one run. Units are in the names."""

    run_id: str
    scenario: str
    controller: str
    ped_rate: str
    seed: int
    veh_queue_cum: int
    ped_queue_cum: int
    veh_wait_mean_s: float
    ped_wait_mean_s: float
    veh_wait_total_s: float
    ped_wait_total_s: float
    veh_travel_mean_s: float
    ped_travel_mean_s: float
    veh_delay_mean_s: float
    co2_kg: float
    co_kg: float
    fuel_l: float
    noise_db: float
    veh_loaded: int
    ped_loaded: int
    veh_arrived: int
    ped_arrived: int
    veh_unfinished: int
    ped_unfinished: int
    veh_never_inserted: int
    teleports: int
    collisions: int
    ped_hits_moving: int
    emergency_stops: int
    shield_overrides: int
    shield_violations: int
    wall_s: float
    monitor_latches: int = 0  # intersections the signal monitor latched (run.json → monitor)
    ped_cut_offs: int = 0  # greens across an occupied crossing SUMO showed (crossing_watch)

    def as_row(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class VehicleTotals:
    """Sums over the ``tripinfo`` elements (inserted vehicles) of one tripinfo file."""

    inserted: int = 0
    arrived: int = 0
    waiting_s: float = 0.0
    duration_s: float = 0.0
    time_loss_s: float = 0.0
    depart_delay_s: float = 0.0
    co2_mg: float = 0.0
    co_mg: float = 0.0
    fuel_mg: float = 0.0

    @property
    def unfinished(self) -> int:
        return self.inserted - self.arrived


@dataclass(frozen=True, slots=True)
class PersonTotals:
    """Sums over the ``personinfo`` elements of one tripinfo file."""

    count: int = 0
    arrived: int = 0
    waiting_s: float = 0.0
    travel_s: float = 0.0

    @property
    def unfinished(self) -> int:
        return self.count - self.arrived


@dataclass(frozen=True, slots=True)
class SumoStatistics:
    """The parts of SUMO's ``--statistic-output`` we report."""

    end_s: float
    veh_loaded: int
    veh_inserted: int
    veh_running: int
    veh_waiting: int
    teleports: int
    collisions: int
    emergency_stops: int
    persons_loaded: int
    total_depart_delay_s: float | None
    depart_delay_waiting_s: float | None


def compute_run_metrics(run_dir: Path) -> RunMetrics:
    """Measure one finished run folder; raises :class:`CrosslightError` if it is incomplete."""
    run = store.read_record(run_dir).as_dict()
    stats = read_statistics(_required(run_dir, STATISTICS_XML))
    end_s = float(run.get("begin_s", 0.0)) + float(run.get("duration_s", stats.end_s))
    vehicles, persons = read_tripinfo(_required(run_dir, TRIPINFO_XML), end_s)
    veh_queue_cum, ped_queue_cum = read_queue_totals(_required(run_dir, TIMESERIES_PARQUET))
    noise_path = run_dir / NOISE_XML
    noise_db = read_noise_db(noise_path) if noise_path.exists() else math.nan
    collisions_path = run_dir / COLLISIONS_XML
    ped_hits_moving = read_pedestrian_hits(collisions_path) if collisions_path.exists() else 0

    never_inserted = stats.veh_waiting
    never_inserted_delay_s = _never_inserted_delay(stats, vehicles)
    veh_due = vehicles.inserted + never_inserted
    veh_wait_total_s = vehicles.waiting_s + never_inserted_delay_s
    veh_loaded = int(run.get("veh_loaded", veh_due))
    shield = run.get("shield") or {}

    return RunMetrics(
        run_id=str(run.get("run_id", run_dir.name)),
        scenario=str(run["scenario"]),
        controller=str(run["controller"]),
        ped_rate=str(run["ped_rate"]),
        seed=int(run["seed"]),
        veh_queue_cum=veh_queue_cum,
        ped_queue_cum=ped_queue_cum,
        veh_wait_mean_s=_ratio(veh_wait_total_s, veh_due),
        ped_wait_mean_s=_ratio(persons.waiting_s, persons.count),
        veh_wait_total_s=veh_wait_total_s,
        ped_wait_total_s=persons.waiting_s,
        veh_travel_mean_s=_ratio(vehicles.duration_s, vehicles.inserted),
        ped_travel_mean_s=_ratio(persons.travel_s, persons.count),
        veh_delay_mean_s=_ratio(
            vehicles.time_loss_s + vehicles.depart_delay_s + never_inserted_delay_s, veh_loaded
        ),
        co2_kg=vehicles.co2_mg / MG_PER_KG,
        co_kg=vehicles.co_mg / MG_PER_KG,
        fuel_l=vehicles.fuel_mg / MG_PER_KG / GASOLINE_DENSITY_KG_PER_L,
        noise_db=noise_db,
        veh_loaded=veh_loaded,
        ped_loaded=int(run.get("ped_loaded", persons.count)),
        veh_arrived=vehicles.arrived,
        ped_arrived=persons.arrived,
        veh_unfinished=vehicles.unfinished,
        ped_unfinished=persons.unfinished,
        veh_never_inserted=never_inserted,
        teleports=stats.teleports,
        collisions=stats.collisions,
        ped_hits_moving=ped_hits_moving,
        emergency_stops=stats.emergency_stops,
        shield_overrides=int(shield.get("overrides", 0)),
        shield_violations=int(shield.get("violations", 0)),
        wall_s=float(run.get("wall_s", math.nan)),
        monitor_latches=len((run.get("monitor") or {}).get("latches") or ()),
        ped_cut_offs=_cut_offs(run),
    )


NOT_COUNTED: Final = -1  # ``ped_cut_offs`` of a run stored before the crossing watch existed


def _cut_offs(run: Mapping[str, Any]) -> int:
    """``run.json`` → ``crossing_watch``'s count, or :data:`NOT_COUNTED` for a run stored
    before it was counted (not a zero: nobody looked)."""
    watch = run.get("crossing_watch")
    if not isinstance(watch, Mapping):
        return NOT_COUNTED
    return int(watch.get("pedestrian_cut_offs", 0))


def read_tripinfo(path: Path, end_s: float) -> tuple[VehicleTotals, PersonTotals]:
    """Sum vehicle and person trip data; ``end_s`` closes the trips of unfinished persons."""
    veh: dict[str, float] = dict.fromkeys(
        ("inserted", "arrived", "wait", "dur", "loss", "delay", "co2", "co", "fuel"), 0.0
    )
    ped: dict[str, float] = dict.fromkeys(("count", "arrived", "wait", "travel"), 0.0)
    for elem in _iter_elements(path, {"tripinfo", "personinfo"}):
        if elem.tag == "tripinfo":
            veh["inserted"] += 1
            veh["arrived"] += _attr(elem, "arrival") >= 0
            veh["wait"] += _attr(elem, "waitingTime")
            veh["dur"] += _attr(elem, "duration")
            veh["loss"] += _attr(elem, "timeLoss")
            veh["delay"] += _attr(elem, "departDelay")
            emissions = elem.find("emissions")
            if emissions is not None:
                veh["co2"] += _attr(emissions, "CO2_abs")
                veh["co"] += _attr(emissions, "CO_abs")
                veh["fuel"] += _attr(emissions, "fuel_abs")
        else:
            duration = _attr(elem, "duration")
            ped["count"] += 1
            ped["arrived"] += duration >= 0
            ped["wait"] += person_on_foot(elem, "waitingTime", _attr(elem, "waitingTime"))
            ped["travel"] += duration if duration >= 0 else end_s - _attr(elem, "depart")
    vehicles = VehicleTotals(
        inserted=int(veh["inserted"]),
        arrived=int(veh["arrived"]),
        waiting_s=veh["wait"],
        duration_s=veh["dur"],
        time_loss_s=veh["loss"],
        depart_delay_s=veh["delay"],
        co2_mg=veh["co2"],
        co_mg=veh["co"],
        fuel_mg=veh["fuel"],
    )
    persons = PersonTotals(
        count=int(ped["count"]),
        arrived=int(ped["arrived"]),
        waiting_s=ped["wait"],
        travel_s=ped["travel"],
    )
    return vehicles, persons


def read_statistics(path: Path) -> SumoStatistics:
    """The counters of SUMO's ``--statistic-output`` file."""
    root = _parse_small(path)

    def section(tag: str) -> Mapping[str, str]:
        elem = root.find(tag)
        return elem.attrib if elem is not None else {}

    vehicles = section("vehicles")
    trips = section("vehicleTripStatistics")
    return SumoStatistics(
        end_s=float(section("performance").get("end", "nan")),
        veh_loaded=int(vehicles.get("loaded", 0)),
        veh_inserted=int(vehicles.get("inserted", 0)),
        veh_running=int(vehicles.get("running", 0)),
        veh_waiting=int(vehicles.get("waiting", 0)),
        teleports=int(section("teleports").get("total", 0)),
        collisions=int(section("safety").get("collisions", 0)),
        emergency_stops=int(section("safety").get("emergencyStops", 0)),
        persons_loaded=int(section("persons").get("loaded", 0)),
        total_depart_delay_s=_optional_float(trips.get("totalDepartDelay")),
        depart_delay_waiting_s=_optional_float(trips.get("departDelayWaiting")),
    )


def read_collision_count(path: Path) -> int:
    """Number of ``collision`` records in a ``--collision-output`` file."""
    return sum(1 for _ in _iter_elements(path, {"collision"}))


MOVING_MPS = 0.1  # SUMO's halting threshold


def read_pedestrian_hits(path: Path) -> int:
    """Vehicle–pedestrian records of a ``--collision-output`` file with the vehicle moving."""
    return sum(
        1
        for record in _iter_elements(path, {"collision"})
        if record.get("type") in PEDESTRIAN_COLLISION_TYPES
        and _attr(record, "colliderSpeed") >= MOVING_MPS
    )


# SUMO's collision types where the collider is a vehicle and the victim a person: on a
# crossing, on a walking area, on a lane both share, and anywhere else inside a junction
# ("junctionPedestrian": e.g. a person walking a road without a sidewalk through it).
PEDESTRIAN_COLLISION_TYPES: frozenset[str | None] = frozenset(
    {"crossing", "walkingarea", "sharedLane", "junctionPedestrian"}
)


def read_noise_db(path: Path) -> float:
    """Energetic mean harmonoise level over edges with traffic, dB(A); NaN if none had any."""
    levels = [
        _attr(edge, "noise")
        for edge in _iter_elements(path, {"edge"})
        if "noise" in edge.attrib and _attr(edge, "sampledSeconds") > 0
    ]
    return energetic_mean_db(levels)


def energetic_mean_db(levels_db: list[float]) -> float:
    """10·log10 of the mean sound energy 10^(L/10); NaN for no levels."""
    if not levels_db:
        return math.nan
    energy = sum(10.0 ** (level / 10.0) for level in levels_db) / len(levels_db)
    return 10.0 * math.log10(energy)


def read_queue_totals(path: Path) -> tuple[int, int]:
    """Cumulated vehicle and pedestrian queues: sums over all steps and intersections."""
    veh, ped = store.sum_parquet_columns(path, ["veh_queue", "ped_waiting"])
    return veh, ped


def _never_inserted_delay(stats: SumoStatistics, vehicles: VehicleTotals) -> float:
    # totalDepartDelay counts the vehicles still waiting for insertion with (end − depart);
    # the inserted ones' share is in their tripinfo. departDelayWaiting (a rounded mean, -1 when
    # none wait) is the fallback if an older statistics file lacks totalDepartDelay.
    if stats.veh_waiting == 0:
        return 0.0
    if stats.total_depart_delay_s is not None:
        return max(0.0, stats.total_depart_delay_s - vehicles.depart_delay_s)
    if stats.depart_delay_waiting_s is not None and stats.depart_delay_waiting_s >= 0:
        return stats.depart_delay_waiting_s * stats.veh_waiting
    return 0.0


def person_on_foot(personinfo: ET.Element, name: str, total: float) -> float:
    """A person's ``waitingTime`` or ``timeLoss`` on foot, where the signals act: ``total``
    (the caller's reading of the ``personinfo`` value, the sum over its stages) for a person
    who only walks; for one who also rides (a bus, a taxi) or stops, the sum over the walks
    alone, not the wait for the ride (a walk not begun by the end has none)."""
    walks = personinfo.findall("walk")
    if len(walks) == len(personinfo):
        return total
    return sum(_attr(walk, name) for walk in walks)


def _iter_elements(path: Path, tags: set[str]) -> Iterator[ET.Element]:
    try:
        for _, elem in ET.iterparse(path, events=("end",)):
            if elem.tag in tags:
                yield elem
                elem.clear()
    except (ET.ParseError, OSError) as exc:
        raise CrosslightError(f"{path} is not complete XML ({exc}); rerun the run") from None


def _parse_small(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise CrosslightError(f"{path} is not complete XML ({exc}); rerun the run") from None


def _required(run_dir: Path, name: str) -> Path:
    path = run_dir / name
    if not path.is_file():
        raise CrosslightError(f"run folder {run_dir} lacks {name}; the run did not finish")
    return path


def _attr(elem: ET.Element, name: str) -> float:
    value = elem.get(name)
    return float(value) if value not in (None, "") else 0.0


def _optional_float(value: str | None) -> float | None:
    return float(value) if value not in (None, "") else None


def _ratio(total: float, count: int) -> float:
    return total / count if count > 0 else math.nan
