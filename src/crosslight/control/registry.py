"""Controllers by name. A new controller is one module plus one entry here.

Other people's controllers need no entry here. A name resolves, in this order, to

1. a built-in controller (the table below) or one added with :func:`register`;
2. ``module:Name`` (``mypkg.agents:MyController``): ``Name`` in the importable module, a class
   or factory called with the run's :class:`ControllerOptions` (or with nothing, if it takes
   no argument);
3. an entry point of the group ``crosslight.controllers`` declared by an installed package
   (``[project.entry-points."crosslight.controllers"] my-agent = "mypkg.agents:MyController"``).

Forms 2 and 3 are looked up afresh in every process, so they work in the spawned workers of
``crosslight compare``; :func:`register` only changes the current process.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

from crosslight.control.base import Controller
from crosslight.errors import ConfigError


@dataclass(frozen=True)
class ControllerOptions:
    """Options shared by all controllers (each uses the ones that apply to it)."""

    actions: int | None = 4  # NEMA 4/6/8 on "+" intersections; None: the program's phases
    exploration: str = "eps"
    weights: str = "1/3,1/3,1/3"
    decision_interval_s: int = 5
    learning: bool = True
    greedy: bool = False
    # The learners' state bins. Coarse by default: on the grid, the paper's finer state left
    # nearly every state seen once after days of training (docs/results.md); the literal
    # S_i is --state-bins 0,1,3,6,10 --ped-bins 0,1,3,6,10 --ped-ends.
    state_bins: str = "0,3,8"  # vehicle queue bin edges: 0, 1-2, 3-7, 8+
    ped_bins: str = "0,1"  # pedestrian bin edges: nobody / somebody waiting
    ped_ends: bool = False  # m_L + m_R summed per crosswalk (True: both ends apart)
    epsilon: float = 0.3
    backoff_visits: int = 0  # maql: act on a vehicle-only table until a state is this familiar
    # The learners' machinery beyond the paper's literal settings (issue 12; control/
    # qlearning.py, control/compact_state.py, docs/results.md "A learner that wins").
    paper_literal: bool = False  # the paper's own S_i, γ, ε, α: everything below ignored
    learner_state: str = "compact"  # compact (phase-relative) or queues (S_i of IV-B)
    pressure_state: bool = False  # the pressure-difference feature (measured: it hurts)
    pressure_edges: str = "-4,0,4,10"  # its bin edges: bins (-inf,-4], (-4,0], (0,4], ...
    elapsed_state: bool = False  # the elapsed-green feature (measured: it hurts)
    long_wait_s: float = 60.0  # long-wait flag threshold; 0 = no flag
    share: bool = True  # one table per intersection shape and action set
    semi_mdp: bool = True  # rewards summed over the committed interval, γ per second
    gamma: float | None = None  # None: 0.95 per second (semi-MDP) or 0.5 per decision
    alpha_floor: float = 0.05
    epsilon_final: float | None = 0.05  # None: ε constant
    epsilon_decay_days: int = 3
    scaled_exploration: bool = True  # Boltzmann τ and UCB c relative to the Q spread
    temperature: float = 0.25
    ucb_c: float = 0.5
    fallback_visits: int = 3  # act as max-pressure in states seen fewer times; 0 = off
    per_person: bool = False  # eq. (1): a waiting person weighs one queued vehicle, not half
    ped_pressure: float = 0.0  # maql: persons waiting add this to a phase's pressure feature
    # compare's training runs: the frozen policy is the mean of the Q tables at the end of the
    # last this many training days (1: the last day's table alone)
    average_days: int = 3


Factory = Callable[[ControllerOptions], Controller]


def _sumo_static(options: ControllerOptions) -> Controller:
    from crosslight.control.native import SumoStatic

    del options
    return SumoStatic()


def _maql(options: ControllerOptions) -> Controller:
    from crosslight.control.qlearning import maql

    return maql(options)


def _marl(options: ControllerOptions) -> Controller:
    from crosslight.control.qlearning import marl

    return marl(options)


def _fixed_4(options: ControllerOptions) -> Controller:
    from crosslight.control.fixed import FixedTime

    del options
    return FixedTime(n_actions=4)


def _actuated(n_actions: int) -> Factory:
    def factory(options: ControllerOptions) -> Controller:
        from crosslight.control.actuated import Actuated

        del options
        return Actuated(n_actions)

    return factory


def _max_pressure(options: ControllerOptions) -> Controller:
    from crosslight.control.maxpressure import MaxPressure

    return MaxPressure(n_actions=options.actions)


def _max_pressure_ped(options: ControllerOptions) -> Controller:
    from crosslight.control.maxpressure_ped import MaxPressurePed

    return MaxPressurePed(n_actions=options.actions)


def _sumo_actuated(options: ControllerOptions) -> Controller:
    from crosslight.control.native import SumoAdaptive

    del options
    return SumoAdaptive("actuated")


def _sumo_delay(options: ControllerOptions) -> Controller:
    from crosslight.control.native import SumoAdaptive

    del options
    return SumoAdaptive("delay_based")


_FACTORIES: dict[str, Factory] = {
    "sumo-static": _sumo_static,
    "maql": _maql,
    "marl": _marl,
    "fixed-4": _fixed_4,
    "actuated-4": _actuated(4),
    "actuated-6": _actuated(6),
    "actuated-8": _actuated(8),
    "max-pressure": _max_pressure,
    "max-pressure-ped": _max_pressure_ped,
    "sumo-actuated": _sumo_actuated,
    "sumo-delay": _sumo_delay,
}


def parse_actions(text: str | int | None) -> int | None:
    """``--actions``: 4, 6 or 8 (lane-aware NEMA sets) or ``program`` (the program's greens)."""
    if text is None:
        return None
    value = str(text).strip().lower()
    if value == "program":
        return None
    if value in ("4", "6", "8"):
        return int(value)
    raise ConfigError(f"--actions must be 4, 6, 8 or program, not {text!r}")


ENTRY_POINT_GROUP = "crosslight.controllers"
_BUILTIN: frozenset[str] = frozenset(_FACTORIES)


def builtin_names() -> frozenset[str]:
    """The controllers that ship with crosslight."""
    return _BUILTIN


def register(name: str, factory: Factory) -> None:
    """Add a controller under ``name`` in this process (spawned workers do not see it: use
    ``module:Name`` or an entry point there)."""
    _FACTORIES[name] = factory


def _entry_points() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def controller_names() -> list[str]:
    """Built-in and registered controllers, then those installed packages declare."""
    return [*_FACTORIES, *(n for n in sorted(_entry_points()) if n not in _FACTORIES)]


def _unknown(name: str) -> ConfigError:
    choices = ", ".join(controller_names())
    return ConfigError(
        f"unknown controller {name!r}: choose one of {choices}, or give your own as module:Name"
    )


def _import_object(spec: str) -> Any:
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ConfigError(f"controller {spec!r}: write module:Name, e.g. mypkg.agents:MyAgent")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(f"controller {spec!r}: cannot import {module_name!r} ({exc})") from None
    target: Any = module
    for part in attr.split("."):
        try:
            target = getattr(target, part)
        except AttributeError:
            raise ConfigError(f"controller {spec!r}: {module_name!r} has no {attr!r}") from None
    return target


def resolve_factory(name: str) -> Factory:
    """The factory behind a controller name (module docstring: built-in, ``module:Name``,
    entry point), or a :class:`ConfigError` naming the choices."""
    factory = _FACTORIES.get(name)
    if factory is not None:
        return factory
    if ":" in name:
        target = _import_object(name)
    else:
        ep = _entry_points().get(name)
        if ep is None:
            raise _unknown(name)
        try:
            target = ep.load()
        except Exception as exc:
            raise ConfigError(f"controller {name!r} ({ep.value}) failed to load: {exc}") from None
    if not callable(target):
        raise ConfigError(f"controller {name!r} is not a class or a function")
    return _as_factory(name, target)


def _as_factory(name: str, target: Callable[..., Any]) -> Factory:
    try:
        takes_options = bool(inspect.signature(target).parameters)
    except (TypeError, ValueError):  # builtins without a signature: try with options
        takes_options = True

    def factory(options: ControllerOptions) -> Controller:
        made = target(options) if takes_options else target()
        if not isinstance(made, Controller):
            raise ConfigError(
                f"controller {name!r} made a {type(made).__name__}, which lacks the Controller "
                "protocol (name, drives_signals, reset, decide, end_day)"
            )
        return made

    return factory


def is_controller(name: str) -> bool:
    """Whether ``name`` resolves to a controller (importing a ``module:Name`` to check)."""
    try:
        resolve_factory(name)
    except ConfigError:
        return False
    return True


def make_controller(name: str, options: ControllerOptions | None = None) -> Controller:
    """A fresh controller called ``name`` with ``options`` (defaults if ``None``)."""
    return resolve_factory(name)(options or ControllerOptions())
