"""The report's network level of service leaves out signals with a single green phase."""

from __future__ import annotations

from pathlib import Path

import pytest

from crosslight.report.build import _always_green_of
from crosslight.scenarios.registry import get_source

pytestmark = pytest.mark.integration


def test_sunnyvale_ramp_signals_have_one_green_and_the_junctions_more() -> None:
    one_green = _always_green_of(str(Path(get_source("sunnyvale").network())))
    assert len(one_green) == 8  # the single-approach ramp signals
    assert "65424250" not in one_green  # a four-way signal
    assert _always_green_of(str(Path(get_source("grid").network()))) == frozenset()
