"""Snapshots measured through the adapter agree with SUMO's own view of the same step."""

from __future__ import annotations

import math

import pytest

from crosslight.model.observe import Observer
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import Scenario
from crosslight.sim.simulation import Backend, SimConfig, Simulation

pytestmark = pytest.mark.integration


def _config(scenario: Scenario, end_s: int, backend: Backend = Backend.LIBSUMO) -> SimConfig:
    return SimConfig(scenario.net_file, scenario.route_files, end_s=end_s, seed=3, backend=backend)


def test_vehicle_queues_agree_with_vehicle_speeds(
    grid_model: NetworkModel, grid_short: Scenario
) -> None:
    seen_queue = 0
    with Simulation(_config(grid_short, 400)) as sim:
        observer = Observer(sim, grid_model)
        conn = sim.conn
        while sim.time < 400:
            sim.step()
            snaps = observer.observe()
            for tls_id in grid_model.ids:
                for approach, measured in zip(
                    grid_model[tls_id].approaches, snaps[tls_id].veh_queue, strict=True
                ):
                    halted = sum(
                        1
                        for lane in approach.detector_lanes
                        for veh in conn.lane.getLastStepVehicleIDs(lane)
                        if conn.vehicle.getSpeed(veh) < 0.1
                    )
                    assert measured == halted
                    seen_queue += measured
    assert seen_queue > 100  # the test saw real queues, not an empty network


def _left_of_leg(
    centre: tuple[float, float], mid: tuple[float, float], p: tuple[float, float]
) -> bool:
    lx, ly = mid[0] - centre[0], mid[1] - centre[1]
    return lx * (p[1] - mid[1]) - ly * (p[0] - mid[0]) > 0


def test_pedestrians_waiting_at_red_are_counted_at_their_end(
    grid_model: NetworkModel, grid_short: Scenario
) -> None:
    checked = at_red = 0
    with Simulation(_config(grid_short, 500)) as sim:
        observer = Observer(sim, grid_model)
        conn = sim.conn
        while sim.time < 500:
            sim.step()
            snaps = observer.observe()
            for tls_id in grid_model.ids:
                inter = grid_model[tls_id]
                snap = snaps[tls_id]
                for cw, (left, right) in zip(inter.crosswalks, snap.ped_waiting, strict=True):
                    if left + right == 0:
                        continue
                    shape = conn.lane.getShape(cw.edge + "_0")
                    mid = ((shape[0][0] + shape[-1][0]) / 2, (shape[0][1] + shape[-1][1]) / 2)
                    persons = {
                        area: [
                            p
                            for p in conn.edge.getLastStepPersonIDs(area)
                            if conn.person.getNextEdge(p) == cw.edge
                            and conn.person.getSpeed(p) < 0.1
                        ]
                        for area in (cw.left_area, cw.right_area)
                    }
                    assert len(persons[cw.left_area]) == left
                    assert len(persons[cw.right_area]) == right
                    for area, is_left in ((cw.left_area, True), (cw.right_area, False)):
                        for p in persons[area]:
                            pos = conn.person.getPosition(p)
                            assert _left_of_leg((inter.x, inter.y), mid, pos) is is_left
                            # standing at the end of the crossing, not somewhere else: in the
                            # corner walking area (about 8 m across with the grid's 8 m
                            # radius), well nearer this end than the other, 16 m away
                            end = min(shape, key=lambda q: math.dist(q, pos))
                            assert math.dist(end, pos) < 0.75 * cw.length_m
                            checked += 1
                            at_red += all(snap.signal_state[i] in "rs" for i in cw.links)
    assert checked > 20
    assert at_red > 0.8 * checked  # standing persons wait at red crosswalks, not at green


def test_traci_backend_measures_the_same_as_libsumo(
    grid_model: NetworkModel, grid_short: Scenario
) -> None:
    """traci (subscriptions) and libsumo (getters) see identical snapshots for one seed."""

    def trace(backend: Backend) -> list[tuple[int, int, int]]:
        rows = []
        with Simulation(_config(grid_short, 200, backend)) as sim:
            observer = Observer(sim, grid_model)
            while sim.time < 200:
                sim.step()
                snaps = observer.observe()
                rows.append(
                    (
                        sum(s.total_veh_queue for s in snaps.values()),
                        sum(s.total_ped_waiting for s in snaps.values()),
                        sum(sum(s.ped_crossing) for s in snaps.values()),
                    )
                )
        return rows

    libsumo_rows = trace(Backend.LIBSUMO)
    assert trace(Backend.TRACI) == libsumo_rows
    assert sum(r[0] for r in libsumo_rows) > 0


def test_per_link_counts_read_late_are_those_of_their_step(
    grid_model: NetworkModel, grid_short: Scenario
) -> None:
    from dataclasses import fields, replace

    from crosslight.model.snapshot import LINK_FIELDS, IntersectionSnapshot

    def every_7th_step(read_now: str) -> list[IntersectionSnapshot]:
        """A0's snapshot every 7th step; the one named reads its per-link counts then."""
        kept = []
        with Simulation(_config(grid_short, 300)) as sim:
            observer = Observer(sim, grid_model)
            while sim.time < 300:
                sim.step()
                snaps = observer.observe()
                if int(sim.time) % 7 == 0:
                    assert len(snaps[read_now].veh_present_by_link) == grid_model[read_now].n_links
                    kept.append(snaps["A0"])
        return kept

    late = every_7th_step(read_now="B1")  # A0's counts are read only after the run
    during = every_7th_step(read_now="A0")  # the same run, A0's counts read in their step
    assert [[getattr(s, f) for f in LINK_FIELDS] for s in late] == [
        [getattr(s, f) for f in LINK_FIELDS] for s in during
    ]
    assert sum(sum(s.veh_present_by_link) for s in late) > 0  # there was traffic to count
    for snap in late:
        eager = IntersectionSnapshot(**{f.name: getattr(snap, f.name) for f in fields(snap)})
        assert eager == snap and hash(eager) == hash(snap) and repr(eager) == repr(snap)
        assert replace(snap, signal_state="r") == replace(eager, signal_state="r")
