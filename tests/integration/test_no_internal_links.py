"""A network built without internal links (``netconvert --no-internal-links``).

Its junctions list no internal lanes, so the signal monitor cannot find a link's row in the
right-of-way table by the lane the link runs through: every link was unknown, and every
signal latched at t = 0 under every controller (SUMO's own programs too). There SUMO numbers
a junction's rows by incoming lane, then by the order of the lane's connections; the rows
found that way are those of the same network built with internal links.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _small_nets import clean_run, netgenerate_grid

from crosslight.control.signal_monitor import MonitorConfig, MonitorKind, SignalHeadMonitor
from crosslight.model.right_of_way import read_right_of_way

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def nets(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    folder = tmp_path_factory.mktemp("noint")
    grid = ("--no-turnarounds", "true")
    without = netgenerate_grid(folder / "without.net.xml", 3, *grid, "--no-internal-links", "true")
    return without, netgenerate_grid(folder / "with.net.xml", 3, *grid)


def test_the_rows_are_those_of_the_network_with_internal_links(nets: tuple[Path, Path]) -> None:
    without, with_internal = (read_right_of_way(net) for net in nets)
    assert without.keys() == with_internal.keys() and len(without) == 9
    for tls_id, row in without.items():
        assert row.unknown_links == ()
        assert row.rows == with_internal[tls_id].rows, tls_id


def test_the_monitor_still_catches_a_conflict_there(nets: tuple[Path, Path]) -> None:
    row = read_right_of_way(nets[0])["B1"]
    head = SignalHeadMonitor(row, MonitorConfig())
    assert head.check(0.0, "r" * row.n_links) == []
    events = head.check(1.0, "G" * row.n_links)
    assert [e.kind for e in events] == [MonitorKind.CONFLICT] and head.latched


@pytest.mark.parametrize("controller", ["sumo-static", "max-pressure"])
def test_no_signal_latches_without_internal_links(
    nets: tuple[Path, Path], tmp_path: Path, controller: str
) -> None:
    clean_run(nets[0], controller, tmp_path, "--duration", "300")
