"""Shared test set-up: a private scenario cache."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest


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
