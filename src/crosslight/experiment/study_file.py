"""Experiment files: ``crosslight compare --config study.toml``.

A TOML file names what ``compare``'s options name, so a study can be kept, reviewed and
rerun as one file; options given on the command line override it::

    scenario = "grid"
    controllers = ["fixed-4", "max-pressure", "my_agents:LongestQueuePolicy"]
    ped_rates = ["high", "low"]
    seeds = 3
    duration = 1800
    train_days = 2
    jobs = 2
    out = "results"          # relative paths are relative to the file
    routes = ["mine.rou.xml"]  # or counts = "counts.csv"
    exploration = "ucb"      # any controller option of `compare --help`, e.g.
    decision_interval = 10   # (the option's name with underscores)

Keys: those of :data:`STUDY_KEYS` and the controller options
(:func:`crosslight.control.options.option_specs`, checked by their model); an unknown key
or a wrong type is one :class:`~crosslight.errors.ConfigError`.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any, Final

from crosslight.control.options import option_specs
from crosslight.errors import ConfigError
from crosslight.experiment.plan import PlanRequest
from crosslight.scenarios.registry import is_net_file

# key -> accepted types (lists are lists of strings)
STUDY_KEYS: Final[dict[str, tuple[type, ...]]] = {
    "scenario": (str,),
    "controllers": (list, str),
    "ped_rates": (list, str),
    "seeds": (int,),
    "duration": (int,),
    "train_days": (int,),
    "jobs": (int,),
    "preset": (str,),
    "timing": (str,),
    "ped_max_wait": (str, int, float),  # seconds, or "none"
    "eval": (list, str),
    "train_runs": (int,),
    "out": (str,),
    "routes": (list, str),
    "counts": (str,),
}
_PATH_KEYS: Final = ("out", "counts")


def read_study(path: Path) -> dict[str, Any]:
    """The file's settings, checked, with paths made relative to the file's folder and
    comma-separated strings accepted where lists are."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))  # a BOM (Notepad) skipped
    except FileNotFoundError:
        raise ConfigError(f"experiment file {path} not found: check the --config path") from None
    except OSError as exc:
        raise ConfigError(
            f"experiment file {path}: {exc.strerror or exc} (check it is a readable file)"
        ) from None
    except UnicodeDecodeError:
        raise ConfigError(f"experiment file {path}: not a text file (a TOML file)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"experiment file {path}: not valid TOML ({exc})") from None
    return check_study(data, path)


def check_study(data: Mapping[str, Any], path: Path) -> dict[str, Any]:
    """Validate ``data`` as read from ``path`` (see the module docstring)."""
    options = _option_keys()
    unknown = sorted(set(data) - set(STUDY_KEYS) - set(options))
    if unknown:
        raise ConfigError(
            f"experiment file {path}: unknown key(s) {', '.join(unknown)}; "
            f"use {', '.join([*STUDY_KEYS, *options])}"
        )
    base = path.parent
    study: dict[str, Any] = {}
    for key, value in data.items():
        if key in options:  # a controller option: its model checks it (make_plan)
            if not isinstance(value, str | int | float | bool):
                raise ConfigError(f"experiment file {path}: {key} must be a single value")
            study[key] = value
            continue
        types = STUDY_KEYS[key]
        if isinstance(value, bool) or not isinstance(value, types):
            names = " or ".join("a list of strings" if t is list else t.__name__ for t in types)
            raise ConfigError(f"experiment file {path}: {key} must be {names}")
        if isinstance(value, list):
            if not all(isinstance(v, str) for v in value):
                raise ConfigError(f"experiment file {path}: {key} must be a list of strings")
            items = [str(v) for v in value]
        elif list in types:
            items = [v.strip() for v in str(value).split(",") if v.strip()]
        else:
            items = []
        if key == "routes":
            study[key] = [str(base / v) for v in items]
        elif list in types:
            study[key] = items
        elif key in _PATH_KEYS:
            study[key] = base / str(value)
        elif key == "scenario" and is_net_file(str(value)):  # a network file's path
            study[key] = str(base / str(value))
        else:
            study[key] = value
    return study


def _option_keys() -> dict[str, str]:
    """Experiment-file key -> field of the controller options."""
    return {spec.key: spec.field for spec in option_specs() if not spec.hidden}


# file key -> PlanRequest field (the CLI's option names, as in `compare --help`)
_FIELDS: Final = {"duration": "duration_s", "eval": "evals"}


def apply_study(request: PlanRequest, study: Mapping[str, Any], explicit: set[str]) -> PlanRequest:
    """``request`` with the file's values, except for the options given on the command line
    (``explicit``: their parameter names, e.g. ``{"seeds", "duration"}``)."""
    options = _option_keys()
    changes = {
        _FIELDS.get(key, key): value
        for key, value in study.items()
        if key not in options and key not in explicit and _FIELDS.get(key, key) not in explicit
    }
    from_file = {
        options[key]: value
        for key, value in study.items()
        if key in options and options[key] not in explicit
    }
    if from_file:
        changes["options"] = {**request.options, **from_file}
    if "evals" in changes:
        changes["evals"] = ",".join(changes["evals"])
    if "out" in changes:
        changes["out"] = Path(changes["out"])
    return replace(request, **changes)
