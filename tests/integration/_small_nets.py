"""Small networks built for one feature each, and a run on them that must stay clean."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def netgenerate_grid(out: Path, size: int, *extra: str) -> Path:
    """netgenerate's ``size`` x ``size`` signalised grid with 100 m of road beyond its edge."""
    netgenerate = Path(sys.executable).with_name("netgenerate")
    subprocess.run(
        [str(netgenerate), "--grid", "--grid.number", str(size), "--grid.attach-length", "100",
         "-j", "traffic_light", *extra, "-o", str(out)],
        check=True, capture_output=True,
    )  # fmt: skip
    return out


def clean_run(net: Path, controller: str, out: Path, *options: str) -> str:
    """``crosslight run`` of ``controller`` on ``net``: it must finish with no monitor latch
    and no shield violation. Its ``result:`` line."""
    done = subprocess.run(
        [sys.executable, "-m", "crosslight.cli", "run", "--scenario", str(net),
         "--controller", controller, "--out", str(out), *options],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    (line,) = [x for x in done.stdout.splitlines() if x.startswith("result:")]
    assert "monitor latches 0" in line and "shield violations 0" in line, line
    assert "latched" not in done.stderr  # the monitor's warning of a latch
    return line
