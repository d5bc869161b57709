"""Shared test set-up: a private scenario cache."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest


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
