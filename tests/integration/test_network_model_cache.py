"""The pickled intersection model a run reads instead of parsing the network again."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from crosslight.errors import NetworkError
from crosslight.model.build import build_network_model, cached_network_model
from crosslight.model.topology import NetworkModel

pytestmark = pytest.mark.integration


def test_the_cached_model_is_the_built_one_and_is_read_back(
    grid_net: Path, grid_model: NetworkModel, tmp_path: Path
) -> None:
    first = cached_network_model(grid_net, tmp_path / "models")
    (pickled,) = (tmp_path / "models").glob("*.pickle")
    assert first == grid_model
    pickled.write_bytes(pickled.read_bytes())  # the same pickle: read, not rebuilt
    stamp = pickled.stat().st_mtime_ns
    second = cached_network_model(grid_net, tmp_path / "models")
    assert second == grid_model and second is not first
    assert pickled.stat().st_mtime_ns == stamp and len(list(pickled.parent.iterdir())) == 1


def test_an_edited_network_or_a_damaged_cache_is_built_again(
    grid_net: Path, tmp_path: Path
) -> None:
    net = tmp_path / "grid.net.xml"
    shutil.copyfile(grid_net, net)
    cache = tmp_path / "models"
    cached_network_model(net, cache)
    (pickled,) = cache.glob("*.pickle")
    pickled.write_bytes(b"not a pickle")
    assert cached_network_model(net, cache) == build_network_model(net)  # damaged: rebuilt
    os.utime(net, ns=(net.stat().st_atime_ns, net.stat().st_mtime_ns + 10**9))  # "edited"
    cached_network_model(net, cache)
    assert len(list(cache.glob("*.pickle"))) == 2  # a new key for the edited file


def test_a_missing_network_is_the_builder_s_clear_error(tmp_path: Path) -> None:
    with pytest.raises(NetworkError, match="not found"):
        cached_network_model(tmp_path / "none.net.xml", tmp_path / "models")
    assert not (tmp_path / "models").exists()


def test_a_network_files_demand_is_made_from_the_cached_model(
    grid_net: Path, tmp_path: Path
) -> None:
    """A network file's scenario sizes its random demand from the model the run reads too:
    once cached, a run's start neither parses the network again nor imports sumolib
    (0.26 s of a 120 s run on a 36-signal network, docs/benchmarks.md)."""
    import subprocess
    import sys

    net = tmp_path / "mine.net.xml"
    shutil.copyfile(grid_net, net)
    script = (
        "import sys\n"
        "from crosslight.scenarios.base import DemandSpec\n"
        "from crosslight.scenarios.registry import get_source\n"
        f"get_source({str(net)!r}).materialise(DemandSpec(duration_s=300))\n"
        "print('sumolib' in sys.modules)\n"
    )
    env = {**os.environ, "CROSSLIGHT_CACHE": str(tmp_path / "cache")}
    imported = [
        subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
        ).stdout.split()[-1]
        for _ in range(2)
    ]
    assert imported == ["True", "False"]  # built once, then read from the cache
    assert len(list((tmp_path / "cache" / "network-models").glob("*.pickle"))) == 1
