"""crosslight: pedestrian-aware distributed multi-agent Q-learning traffic-light control.

Importing the package never starts or requires SUMO; the simulator is located and loaded
only when a simulation or a SUMO tool is actually started (see :mod:`crosslight.sim`). The
public names below are imported on first use (module ``__getattr__``), so ``import
crosslight`` stays light; docs/api.md documents each of them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from crosslight import _native

__version__ = "0.1.0"

# the compiled modules (make compile) run only while they match their sources
COMPILED_IN_USE = tuple(_native.use_sources_if_stale())

# public name -> module that defines it
_EXPORTS: dict[str, str] = {
    # running experiments (crosslight.api)
    "load_scenario": "crosslight.api",
    "scenario_source": "crosslight.api",
    "load_network": "crosslight.api",
    "action_sets": "crosslight.api",
    "run": "crosslight.api",
    "compare": "crosslight.api",
    "RunResult": "crosslight.api",
    "Comparison": "crosslight.api",
    # settings and scenarios
    "ControllerOptions": "crosslight.control.options",
    "PedRate": "crosslight.scenarios.base",
    "Scenario": "crosslight.scenarios.base",
    "UserDemand": "crosslight.scenarios.user_demand",
    # writing a controller
    "Controller": "crosslight.control.base",
    "Observation": "crosslight.control.base",
    "SignalStatus": "crosslight.control.base",
    "Stage": "crosslight.control.base",
    "IntersectionSnapshot": "crosslight.model.snapshot",
    "ActionSet": "crosslight.control.actions",
    "NetworkModel": "crosslight.model.topology",
    "register_controller": "crosslight.control.registry",
    "ControllerEntry": "crosslight.control.registry",
    "make_controller": "crosslight.control.registry",
    "controller_names": "crosslight.control.registry",
    "check_controller": "crosslight.control.conformance",
    # reinforcement learning (the rl extra: PettingZoo, Gymnasium)
    "parallel_env": "crosslight.env",
    "SingleIntersectionEnv": "crosslight.env",
    # errors
    "CrosslightError": "crosslight.errors",
    "ConfigError": "crosslight.errors",
}
_ALIASES = {"register_controller": "register"}

__all__ = [  # the same names as _EXPORTS (a unit test keeps them equal)
    "ActionSet",
    "Comparison",
    "ConfigError",
    "Controller",
    "ControllerEntry",
    "ControllerOptions",
    "CrosslightError",
    "IntersectionSnapshot",
    "NetworkModel",
    "Observation",
    "PedRate",
    "RunResult",
    "Scenario",
    "SignalStatus",
    "SingleIntersectionEnv",
    "Stage",
    "UserDemand",
    "__version__",
    "action_sets",
    "check_controller",
    "compare",
    "controller_names",
    "load_network",
    "load_scenario",
    "make_controller",
    "parallel_env",
    "register_controller",
    "run",
    "scenario_source",
]

if TYPE_CHECKING:
    from crosslight.api import (
        Comparison,
        RunResult,
        action_sets,
        compare,
        load_network,
        load_scenario,
        run,
        scenario_source,
    )
    from crosslight.control.actions import ActionSet
    from crosslight.control.base import Controller, Observation, SignalStatus, Stage
    from crosslight.control.conformance import check_controller
    from crosslight.control.options import ControllerOptions
    from crosslight.control.registry import controller_names, make_controller
    from crosslight.control.registry import register as register_controller
    from crosslight.env import SingleIntersectionEnv, parallel_env
    from crosslight.errors import ConfigError, CrosslightError
    from crosslight.model.snapshot import IntersectionSnapshot
    from crosslight.model.topology import NetworkModel
    from crosslight.scenarios.base import PedRate, Scenario
    from crosslight.scenarios.user_demand import UserDemand


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'crosslight' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), _ALIASES.get(name, name))
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
