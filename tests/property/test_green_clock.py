"""GreenClock writes the greens lazily: what it reports equals the definition, every step."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from crosslight.control.compact_state import GreenClock

N_LINKS = 4
states = st.text(alphabet="GgyrRs", min_size=N_LINKS, max_size=N_LINKS)


@given(st.lists(st.tuples(states, st.booleans()), min_size=1, max_size=40))
def test_last_green_is_the_last_time_each_link_was_seen_green(
    steps: list[tuple[str, bool]],
) -> None:
    clock = GreenClock(N_LINKS)
    expected: list[float] = []
    for t, (state, read) in enumerate(steps):
        time = 10.0 + t
        clock.update(time, state)
        if not expected:
            expected = [time] * N_LINKS  # a day starts with every link "just served"
        expected = [time if c in "Gg" else e for c, e in zip(state, expected, strict=True)]
        if read or t == len(steps) - 1:
            assert clock.last_green == expected
