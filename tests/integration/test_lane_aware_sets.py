"""Lane-aware action sets on real maps: no phase greens part of a lane, and every phase
discharges every lane it greens (real SUMO, scripted cycle through each set)."""

from __future__ import annotations

import importlib.util
from collections import Counter
from pathlib import Path

import pytest

from crosslight.control.actions import (
    ActionSet,
    _nema_action_set,
    build_action_set,
    check_action_set,
    lane_links,
    partial_lanes,
)
from crosslight.control.base import Stage
from crosslight.control.shield import Shield
from crosslight.model.build import build_network_model
from crosslight.model.observe import Observer
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import DemandSpec, PedRate
from crosslight.scenarios.registry import get_source
from crosslight.scenarios.resco import RESCO_MAPS
from crosslight.sim.simulation import SimConfig, Simulation

pytestmark = pytest.mark.integration

HAS_SUMO_RL = importlib.util.find_spec("sumo_rl") is not None
RESCO = tuple(f"resco:{name}" for name in RESCO_MAPS)
needs_resco = pytest.mark.skipif(not HAS_SUMO_RL, reason="needs the resco extra (sumo-rl)")
SHIPPED = [
    "grid",
    "sunnyvale",
    *(pytest.param(name, marks=needs_resco) for name in RESCO),
]


def _model(name: str) -> NetworkModel:
    return build_network_model(Path(get_source(name).network()))


@pytest.mark.parametrize("name", SHIPPED)
def test_no_action_set_greens_part_of_a_lane(name: str) -> None:
    model = _model(name)
    checked = 0
    for tls_id in model.ids:
        inter = model[tls_id]
        for n in (4, 6, 8, None):
            action_set = build_action_set(inter, n)
            assert check_action_set(inter, action_set) == [], (tls_id, n, action_set.note)
            for action in action_set.actions:
                assert partial_lanes(inter, action.green) == [], (tls_id, n, action.name)
                checked += 1
    assert checked >= 4 * len(model)


def test_links_that_each_give_way_to_the_other_never_share_a_green_on_sunnyvale() -> None:
    """Duane Ave / Lawrence Expy: netconvert runs its two one-lane approaches in split phases
    and makes each through give way to the opposing left (and the left to the through).
    NEMA-4's shared through phase greened them together and cars collided at up to 61 km/h;
    the program's split phases are used there instead."""
    model = _model("sunnyvale")
    (tls_id,) = [t for t in model.ids if t.startswith("cluster_1925610909_")]
    inter = model[tls_id]
    assert inter.neither_has_priority(0, 10) and inter.neither_has_priority(9, 1)
    assert not inter.neither_has_priority(13, 8)  # a through over its opposing left
    for n in (4, 6, 8):
        action_set = build_action_set(inter, n)
        assert action_set.name == "program", action_set.note
        assert "each gives way to the other" in action_set.note


def _lanes_greened(model: NetworkModel, sets: dict[str, ActionSet]) -> dict[str, list[list[str]]]:
    """Per intersection and action: the lanes it greens (whole lanes, as checked above)."""
    return {
        t: [
            [
                lane
                for lane, links in lane_links(model[t]).items()
                if any(a.green[i] in "Gg" for i in links)
            ]
            for a in sets[t].actions
        ]
        for t in model.ids
    }


def _cycle_discharges(
    model: NetworkModel, sets: dict[str, ActionSet], config: SimConfig, hold_s: float
) -> tuple[Counter[tuple[str, int, str]], Counter[tuple[str, int, str]]]:
    """Cycle every intersection through its actions (each green held ``hold_s``, then the
    next legal one). Counts per (tls, action, lane): the greens that began with the lane's
    head vehicle halting, and those of them in which that vehicle crossed the stop line (was
    next seen inside the junction or beyond it) before the green ended."""
    shields = {t: Shield(model[t], sets[t]) for t in model.ids}
    greened = _lanes_greened(model, sets)
    queued: Counter[tuple[str, int, str]] = Counter()
    moved: Counter[tuple[str, int, str]] = Counter()
    waiting: dict[tuple[str, int, str], str] = {}  # the head vehicle when the green began
    done: set[tuple[str, int, str]] = set()
    green_of: dict[str, int | None] = {}
    with Simulation(config) as sim:
        observer = Observer(sim, model)
        conn = sim.conn
        lane_edge = {
            ln: conn.lane.getEdgeID(ln) for lanes in greened.values() for g in lanes for ln in g
        }
        while sim.time < config.end_s - 1:
            sim.step()
            now = sim.time
            snaps = observer.observe()
            present = set(conn.vehicle.getIDList())
            for tls_id, shield in shields.items():
                status = shield.status(now, snaps[tls_id])
                proposal = None
                if status.stage is Stage.GREEN and status.green_elapsed_s >= hold_s:
                    n = len(sets[tls_id])
                    later = [b for b in status.legal_next if b != status.action]
                    if later:
                        proposal = min(later, key=lambda b: (b - status.action) % n)
                sim.set_signal_state(tls_id, shield.step(now, proposal, snaps[tls_id]))
                after = shield.status(now, snaps[tls_id])
                green = after.action if after.stage is Stage.GREEN else None
                if green is not None and green_of.get(tls_id) != green:  # a green begins
                    for lane in greened[tls_id][green]:
                        ids = conn.lane.getLastStepVehicleIDs(lane)
                        combo = (tls_id, green, lane)
                        done.discard(combo)
                        waiting.pop(combo, None)
                        if ids:
                            head = max(ids, key=conn.vehicle.getLanePosition)
                            if conn.vehicle.getSpeed(head) < 0.1:
                                queued[combo] += 1
                                waiting[combo] = head
                green_of[tls_id] = green
                if green is None:
                    continue
                for lane in greened[tls_id][green]:
                    combo = (tls_id, green, lane)
                    if combo in done or combo not in waiting:
                        continue
                    head = waiting[combo]
                    if head not in present or conn.vehicle.getRoadID(head) != lane_edge[lane]:
                        moved[combo] += 1
                        done.add(combo)
    return queued, moved


def _cologne8_cycle(lane_aware: bool) -> dict[tuple[str, int, str], float]:
    """Share of greens that discharged the lane's head vehicle, per (tls, action, lane)."""
    scenario = get_source("resco:cologne8").materialise(DemandSpec(PedRate.NONE, seed=1))
    model = build_network_model(scenario.net_file)
    sets = {}
    for tls_id in model.ids:
        raw = None if lane_aware else _nema_action_set(model[tls_id], 4)[0]
        sets[tls_id] = raw if raw is not None else build_action_set(model[tls_id], 4)
    config = SimConfig(
        scenario.net_file,
        scenario.route_files,
        begin_s=scenario.begin_s,
        end_s=scenario.begin_s + 1800,
        seed=1,
        time_to_teleport_s=-1,
    )
    queued, moved = _cycle_discharges(model, sets, config, hold_s=15.0)
    return {combo: moved[combo] / n for combo, n in queued.items()}


@needs_resco
def test_every_phase_discharges_every_lane_it_greens_on_cologne8() -> None:
    shares = _cologne8_cycle(lane_aware=True)
    assert len(shares) >= 20  # the check saw real queues at most greens
    assert {c: s for c, s in shares.items() if s < 0.9} == {}


@needs_resco
def test_the_discharge_check_catches_protected_lefts_over_shared_lanes() -> None:
    # the plain NEMA-4 set: its NS/EW-lefts phases green only the left of L+T+R lanes
    shares = _cologne8_cycle(lane_aware=False)
    assert sum(1 for s in shares.values() if s < 0.9) >= 4
