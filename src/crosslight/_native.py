"""Which of crosslight's modules run compiled, and a fall-back to their sources when stale.

``make`` compiles the modules that run at every simulated step (the shield, the signal
monitor, the observation, the learner's state, tables and updates) with mypyc, the compiler
of mypy, into C extensions beside their ``.py`` files (``setup.py``; the code is the same
typed Python). The build records a hash of each source it compiled, and of each crosslight
module those import, in ``_compiled.json``.

At import, :func:`use_sources_if_stale` compares those hashes with the sources now: if one
of them was edited since the build (or ``CROSSLIGHT_PURE_PYTHON=1`` is set), every compiled
module is loaded from its source instead, so an edit never runs stale code. All of them,
not only the edited one, because compiled modules call each other directly, past the
Python-level import. ``make compile`` builds them again.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import json
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType

# The modules compiled, by name; setup.py reads this tuple from this file's source.
COMPILED = (
    "crosslight.control.compact_state",
    "crosslight.control.phase_state",
    "crosslight.control.qlearning",
    "crosslight.control.shield",
    "crosslight.control.shield_check",
    "crosslight.control.signal_monitor",
    "crosslight.control.state",
    "crosslight.learn.agent",
    "crosslight.learn.exploration",
    "crosslight.learn.qtable",
    "crosslight.learn.schedules",
    "crosslight.learn.semi_mdp",
    "crosslight.model.observe",
)
# {module name: sha256 of its source}: the compiled modules' and those of the crosslight
# modules they import (mypyc may build an imported value into the code)
MANIFEST = "_compiled.json"
PURE_PYTHON_ENV = "CROSSLIGHT_PURE_PYTHON"  # "1": run every module from its source

_PACKAGE = Path(__file__).resolve().parent


def source_path(module: str, package_dir: Path = _PACKAGE) -> Path:
    """The ``.py`` file of ``crosslight.x.y`` under ``package_dir``."""
    parts = module.split(".")[1:]
    return package_dir.joinpath(*parts).with_suffix(".py")


def source_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_manifest(package_dir: Path = _PACKAGE) -> dict[str, str]:
    """The hashes of the sources the build read (the compiled modules and the crosslight
    modules they import), by module; {} for a pure build."""
    path = package_dir / MANIFEST
    try:
        recorded = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):  # none (a pure build), or unreadable: the sources run
        return {}
    if not isinstance(recorded, dict):
        return {}
    return {str(k): str(v) for k, v in recorded.items()}


def stale_modules(recorded: Mapping[str, str], package_dir: Path = _PACKAGE) -> list[str]:
    """The recorded modules whose source is missing or differs from the one compiled."""
    stale = []
    for module, digest in recorded.items():
        path = source_path(module, package_dir)
        if not path.is_file() or source_hash(path) != digest:
            stale.append(module)
    return stale


class _SourceFinder:
    """A meta path finder that loads the named modules from their ``.py`` files, ahead of
    the compiled extensions beside them."""

    def __init__(self, modules: Sequence[str], package_dir: Path) -> None:
        self._paths = {m: source_path(m, package_dir) for m in modules}

    def find_spec(
        self, name: str, path: object = None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        source = self._paths.get(name)
        if source is None:
            return None
        return importlib.util.spec_from_file_location(name, source)


def use_sources_if_stale(package_dir: Path = _PACKAGE) -> list[str]:
    """Load every module of :data:`COMPILED` from its source unless the last build
    compiled them all from the sources there now (and pure Python is not asked for);
    returns the modules that run compiled. Without a manifest (a pure build, or a build
    that failed) an extension left beside a source is never loaded either."""
    recorded = read_manifest(package_dir)
    pure = os.environ.get(PURE_PYTHON_ENV) == "1"
    if pure or not set(COMPILED) <= set(recorded) or stale_modules(recorded, package_dir):
        sys.meta_path.insert(0, _SourceFinder(COMPILED, package_dir))
        return []
    return list(COMPILED)


def running_compiled() -> list[str]:
    """The crosslight modules imported so far that run as compiled extensions."""
    return sorted(
        name
        for name, module in list(sys.modules.items())
        if name.startswith("crosslight.")
        and isinstance(getattr(module, "__loader__", None), importlib.machinery.ExtensionFileLoader)
    )
