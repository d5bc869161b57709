"""Shared test set-up: a private scenario cache."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import settings

# No per-example deadline: the suite runs one process per core (make test), and a busy
# machine can slow one example of pure logic past hypothesis's default 200 ms. What a
# property asserts is its outcome, never its speed.
settings.register_profile("crosslight", deadline=None)
settings.load_profile("crosslight")


@pytest.fixture(scope="session", autouse=True)
def _scenario_store(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Scenarios the tests build go to a temporary folder, never the user's scenario list."""
    path = tmp_path_factory.mktemp("crosslight-scenarios")
    previous = os.environ.get("CROSSLIGHT_SCENARIOS")
    os.environ["CROSSLIGHT_SCENARIOS"] = str(path)
    yield path
    if previous is None:
        del os.environ["CROSSLIGHT_SCENARIOS"]
    else:
        os.environ["CROSSLIGHT_SCENARIOS"] = previous


@pytest.fixture(scope="session", autouse=True)
def _scenario_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Generated scenarios go to $CROSSLIGHT_CACHE (CI sets it) or a per-session temp dir."""
    if os.environ.get("CROSSLIGHT_CACHE"):
        yield Path(os.environ["CROSSLIGHT_CACHE"])
        return
    path = tmp_path_factory.mktemp("crosslight-cache")
    os.environ["CROSSLIGHT_CACHE"] = str(path)
    yield path
    del os.environ["CROSSLIGHT_CACHE"]


def pytest_pyfunc_call(pyfuncitem: pytest.Function) -> bool | None:
    """A test marked ``sources`` monkeypatches crosslight's own functions, and compiled
    callers do not see a patch: in a compiled build (crosslight._native) it runs again in a
    fresh pytest process on the sources (CROSSLIGHT_PURE_PYTHON=1), and passes or fails as
    it does there."""
    import crosslight

    if pyfuncitem.get_closest_marker("sources") is None or not crosslight.COMPILED_IN_USE:
        return None
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env["CROSSLIGHT_PURE_PYTHON"] = "1"
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", pyfuncitem.nodeid]
    done = subprocess.run(
        command, cwd=pyfuncitem.config.rootpath, env=env, capture_output=True, text=True,
        check=False, timeout=900,
    )  # fmt: skip
    if done.returncode != 0:
        pytest.fail(f"on the sources (CROSSLIGHT_PURE_PYTHON=1):\n{done.stdout[-4000:]}")
    return True
