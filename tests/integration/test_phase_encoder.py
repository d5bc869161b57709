"""maql's phase-state encoder, worked out once per intersection, makes at every decision of a
real run the choices :func:`choices_with_loads` (encode_choices given the neighbours' loads)
makes from scratch, float for float."""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from crosslight.control import phase_state
from crosslight.control.base import SignalStatus, Stage
from crosslight.control.phase_state import PhaseChoices, PhaseEncoder, choices_with_loads
from crosslight.experiment.runner import RunSettings, train
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import NetworkModel
from crosslight.scenarios.base import PedRate

pytestmark = pytest.mark.integration

needs_resco = pytest.mark.skipif(
    importlib.util.find_spec("sumo_rl") is None, reason="needs the resco extra (sumo-rl)"
)


@pytest.mark.sources
@pytest.mark.parametrize(
    ("scenario", "ped_rate"),
    [("grid", PedRate.HIGH), pytest.param("resco:cologne8", PedRate.NONE, marks=needs_resco)],
)
def test_the_encoder_chooses_what_encode_choices_does(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, scenario: str, ped_rate: PedRate
) -> None:
    compared: list[PhaseChoices] = []
    encode = PhaseEncoder.encode

    def checked(
        self: PhaseEncoder,
        snapshot: IntersectionSnapshot,
        signal: SignalStatus,
        *,
        downstream: tuple[int, ...] | None,
        last_green: Any = (),
    ) -> PhaseChoices:
        got = encode(self, snapshot, signal, downstream=downstream, last_green=last_green)
        expected = choices_with_loads(
            self.settings, self.intersection, self.action_set, snapshot, signal,
            downstream=downstream if self.settings.neighbour_downstream else None,
            last_green=last_green,
        )  # fmt: skip
        assert got == expected
        compared.append(got)
        return got

    monkeypatch.setattr(PhaseEncoder, "encode", checked)
    settings = RunSettings(
        scenario=scenario, controller="maql", ped_rate=ped_rate, seed=3, duration_s=600,
        train_days=1, role="train",
    )  # fmt: skip
    train(settings, tmp_path)
    assert len(compared) > 100
    # the decisions were not all alike: several candidates, keys, pressures and fallbacks
    assert len({c.keys for c in compared}) > 10
    assert any(len(c.candidates) > 1 and c.fallback != c.candidates[0] for c in compared)
    assert any(any(p != 0.0 for p in c.pressures) for c in compared)


@pytest.mark.sources
def test_a_snapshot_it_was_not_made_for_goes_to_choices_with_loads(
    grid_model: NetworkModel, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Counts of other lengths than the intersection's links (a scripted or faulty source)
    are encoded by choices_with_loads itself."""
    from crosslight.control.actions import build_action_set

    inter = grid_model[grid_model.ids[0]]
    action_set = build_action_set(inter, 4)
    encoder = PhaseEncoder(phase_state.PhaseStateSettings(), inter, action_set)
    snap = IntersectionSnapshot(
        time=100.0, tls_id=inter.id, veh_queue=(2,) * len(inter.approaches),
        veh_approaching=(3,) * len(inter.approaches), veh_queue_by_link=(1,),
        ped_waiting=((1, 0),) * len(inter.crosswalks), ped_crossing=(0,) * len(inter.crosswalks),
        signal_state=action_set.actions[0].green,
    )  # fmt: skip
    signal = SignalStatus(0, Stage.GREEN, 20.0, True, (0, 1, 2))
    calls: list[int] = []
    real = phase_state.choices_with_loads

    def counted(*args: Any, **kwargs: Any) -> PhaseChoices:
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(phase_state, "choices_with_loads", counted)
    got = encoder.encode(snap, signal, downstream=None)
    assert calls == [1]
    assert got == real(
        phase_state.PhaseStateSettings(), inter, action_set, snap, signal, downstream=None
    )
    full = replace(
        snap, veh_queue_by_link=(1,) * inter.n_links, veh_present_by_link=(2,) * inter.n_links,
        veh_upstream_by_link=(0,) * inter.n_links,
    )  # fmt: skip
    assert encoder.encode(full, signal, downstream=None) == real(
        phase_state.PhaseStateSettings(), inter, action_set, full, signal, downstream=None
    )
    assert calls == [1]  # the whole counts: encoded here
