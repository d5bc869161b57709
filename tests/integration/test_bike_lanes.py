"""A network with bicycle lanes: the signal monitor accepts SUMO's own right of way there.

netconvert's right-of-way table marks a bicycle's left turn from the outer lane as a foe of
the opposing left turn on the bicycle's row only, with no ``response`` either way, and its
own programs show both permissive greens together. The monitor read that as two foes with
nobody giving way and latched every signal of such a network at its first green, whoever
drove it (SUMO's own programs too), so every controller ran the same flashing day.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _small_nets import clean_run, netgenerate_grid

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def bike_net(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return netgenerate_grid(
        tmp_path_factory.mktemp("bike") / "bike.net.xml", 2, "--no-turnarounds", "true",
        "--sidewalks.guess", "true", "--crossings.guess", "true", "--bikelanes.guess", "true",
    )  # fmt: skip


def test_the_network_has_the_one_sided_foes(bike_net: Path) -> None:
    from crosslight.model.right_of_way import read_right_of_way

    watched = [
        (tls_id, a.row, b.row)
        for tls_id, row in read_right_of_way(bike_net).items()
        for a_links in row.rows
        for b_links in row.rows
        for a in a_links
        for b in b_links
        if a.junction == b.junction and row.requests[a.junction].watches(a.row, b.row)
    ]
    assert watched  # what this file is about: without them the test below proves nothing


@pytest.mark.parametrize("controller", ["sumo-static", "max-pressure"])
def test_no_signal_latches_on_a_network_with_bicycle_lanes(
    bike_net: Path, tmp_path: Path, controller: str
) -> None:
    clean_run(bike_net, controller, tmp_path, "--duration", "300")
