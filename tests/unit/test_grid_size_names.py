"""Grid sizes by name (``grid:5x5``): parsing, bad names, the demand's scaling, and the 3x3
grid's identity, which must never move (its cache key decides every grid run id)."""

from __future__ import annotations

import pytest

from crosslight.errors import ScenarioError
from crosslight.scenarios.grid import GridParams, GridSource, grid_demand_scales, parse_grid_size
from crosslight.scenarios.registry import get_source

SIZES = [("grid:5x5", 5, 5), ("grid:2x4", 2, 4), ("grid:15x15", 15, 15), ("grid:26x3", 26, 3)]


@pytest.mark.parametrize(("name", "rows", "cols"), SIZES)
def test_size_names_parse(name: str, rows: int, cols: int) -> None:
    params = parse_grid_size(name)
    assert (params.rows, params.cols) == (rows, cols)
    assert params.signals == rows * cols
    source = get_source(name)
    assert isinstance(source, GridSource)
    assert source.name == name and source.params == params
    assert f"{rows}x{cols} grid" in source.description


@pytest.mark.parametrize(
    ("name", "words"),
    [
        ("grid:5by5", ["'grid:5by5'", "grid:ROWSxCOLS", "grid:5x5"]),
        ("grid:5", ["'grid:5'", "grid:ROWSxCOLS"]),
        ("grid:", ["'grid:'", "grid:ROWSxCOLS"]),
        ("grid:5x5x5", ["'grid:5x5x5'", "grid:ROWSxCOLS"]),
        ("grid:-3x3", ["'grid:-3x3'"]),
        ("grid:1x5", ["'grid:1x5'", "between 2 and 26"]),
        ("grid:27x2", ["'grid:27x2'", "between 2 and 26"]),
        ("grid:100x100", ["'grid:100x100'"]),
    ],
)
def test_bad_size_names_are_one_clear_error(name: str, words: list[str]) -> None:
    with pytest.raises(ScenarioError) as caught:
        get_source(name)
    message = str(caught.value)
    assert "\n" not in message
    for word in words:
        assert word in message


def test_the_3x3_grid_keeps_its_name_key_and_demand() -> None:
    # The key every `grid` run id and cache folder was made with before sizes existed.
    for name in ("grid", "grid:3x3"):
        source = get_source(name)
        assert isinstance(source, GridSource)
        assert source.name == "grid"
        assert source.content_key() == "41b6aae86577"
        assert source.folder.name == "c3b6ed44e2bb"
    assert grid_demand_scales(GridParams()) == (1.0, 1.0)


def test_demand_scales_with_border_and_crosswalks() -> None:
    small, big = grid_demand_scales(GridParams(5, 5)), grid_demand_scales(GridParams(15, 15))
    assert big[1] == 25.0  # pedestrians: 225 crosswalk groups / 9
    assert small[1] == pytest.approx(25 / 9)
    # vehicles: more than the border's growth (15x15: 60 entries / 12 = 5), less than the area's
    assert 5 < big[0] < 25
    assert small[0] < big[0]
    assert grid_demand_scales(GridParams(2, 4))[0] == 1.0  # 12 entries, like 3x3


def test_other_sizes_have_their_own_keys() -> None:
    keys = {GridSource(GridParams(r, c)).content_key() for r, c in [(3, 3), (5, 5), (3, 5), (5, 3)]}
    assert len(keys) == 4
