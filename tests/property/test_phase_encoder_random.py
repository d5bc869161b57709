"""A PhaseEncoder makes choices_with_loads' (encode_choices') choices for any counts, signal,
neighbours' loads and settings variant (pedestrians, person pressure, long waits, elapsed
bins), float for float."""

from __future__ import annotations

import sys
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))
from _hand_made import plus_intersection, shared_lane_plus

from crosslight.control.actions import build_action_set
from crosslight.control.base import SignalStatus, Stage
from crosslight.control.phase_state import PhaseEncoder, PhaseStateSettings, choices_with_loads
from crosslight.model.snapshot import IntersectionSnapshot

# each with the action-set sizes it has: NEMA phases, and one lane each carrying every turn
INTERSECTIONS = {"plus": plus_intersection(), "shared": shared_lane_plus()}
SIZES = {"plus": (4, 6, 8), "shared": (4, 6)}
SETTINGS = {
    "default": PhaseStateSettings(),
    "no pedestrians": PhaseStateSettings(pedestrians=False),
    "person pressure": PhaseStateSettings(ped_pressure=0.5),  # choices_with_loads itself
    "no long wait, no elapsed": PhaseStateSettings(long_wait_s=0.0, elapsed_bins=()),
    "no neighbours": PhaseStateSettings(neighbour_downstream=False),
}


# (intersection, action-set size, settings, snapshot, signal, neighbours' loads, last greens)
Case = tuple[str, int, str, IntersectionSnapshot, SignalStatus, tuple[int, ...] | None, list[float]]


@st.composite
def cases(draw: st.DrawFn) -> Case:
    kind = draw(st.sampled_from(sorted(INTERSECTIONS)))
    size = draw(st.sampled_from(SIZES[kind]))
    variant = draw(st.sampled_from(sorted(SETTINGS)))
    inter = INTERSECTIONS[kind]
    n, n_ap, n_out, n_cw = (
        inter.n_links, len(inter.approaches), len(inter.outgoing_lanes), len(inter.crosswalks)
    )  # fmt: skip
    counts = st.integers(0, 30)  # past every bin edge
    few = st.integers(0, 2)

    def ints(size: int) -> tuple[int, ...]:
        return tuple(draw(st.lists(counts, min_size=size, max_size=size)))

    whole = draw(st.integers(0, 4)) > 0  # mostly counts of the intersection's lengths
    # at times no vehicle waits and nothing was green for long: a long wait then comes from
    # the people at the crosswalks alone
    quiet = draw(st.booleans())
    snap = IntersectionSnapshot(
        time=200.0 if quiet else draw(st.sampled_from([30.0, 75.0, 200.0])), tls_id=inter.id,
        veh_queue=ints(n_ap), veh_approaching=ints(n_ap),
        veh_queue_by_link=(0,) * n if quiet else ints(n if whole else n - 1),
        # a few people: the sums cross the pedestrian bins' edges (1, 6)
        ped_waiting=tuple(
            draw(st.lists(st.tuples(few, few), min_size=n_cw, max_size=n_cw))
        ),
        ped_crossing=ints(n_cw), signal_state="r" * n,
        downstream_queue=ints(n_out), veh_present_by_link=ints(n),
        downstream_present=ints(n_out), veh_upstream_by_link=ints(n),
    )  # fmt: skip
    n_actions = len(build_action_set(inter, size))
    current = draw(st.integers(0, n_actions - 1))
    legal = tuple(sorted(set(draw(st.lists(st.integers(0, n_actions - 1), max_size=n_actions)))))
    signal = SignalStatus(current, Stage.GREEN, draw(st.sampled_from([4.0, 12.0, 40.0])),
                          True, legal)  # fmt: skip
    downstream = draw(st.one_of(st.none(), st.just(ints(n_out))))
    last_green = (
        [0.0] * n
        if quiet
        else draw(
            st.one_of(
                st.just([]),
                st.lists(st.sampled_from([0.0, 20.0, 150.0]), min_size=n, max_size=n),
            )
        )
    )
    return kind, size, variant, snap, signal, downstream, last_green


@settings(max_examples=400, deadline=None)
@given(cases())
def test_the_encoder_is_choices_with_loads(case: Case) -> None:
    kind, size, variant, snap, signal, downstream, last_green = case
    inter, phase = INTERSECTIONS[kind], SETTINGS[variant]
    action_set = build_action_set(inter, size)
    loads = downstream if phase.neighbour_downstream else None  # as maql passes them
    got = PhaseEncoder(phase, inter, action_set).encode(
        snap, signal, downstream=loads, last_green=last_green
    )
    expected = choices_with_loads(
        phase, inter, action_set, snap, signal, downstream=loads, last_green=last_green
    )
    assert got == expected
