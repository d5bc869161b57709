"""Controllers by name. A new controller is one module plus one entry here.

An entry (:class:`ControllerEntry`) is the factory plus what the experiment needs to know
without building the controller: whether it learns across days (``compare`` trains it and
evaluates it frozen), which option families change its result (they go into its run id),
whether the default experiment runs it, and its place, colour, marker and hatch in the
report's tables and figures.

Other people's controllers need no entry here. A name resolves, in this order, to

1. a built-in controller (the table below) or one added with :func:`register`;
2. ``module:Name`` (``mypkg.agents:MyController``): ``Name`` in the importable module, a class
   or factory called with the run's :class:`ControllerOptions` (or with nothing, if it takes
   no argument);
3. an entry point of the group ``crosslight.controllers`` declared by an installed package
   (``[project.entry-points."crosslight.controllers"] my-agent = "mypkg.agents:MyController"``).

Forms 2 and 3 are looked up afresh in every process, so they work in the spawned workers of
``crosslight compare``. :func:`register` adds an entry in this process; ``compare`` hands the
registered entries to its workers (:func:`registered_entries`, :func:`restore_registered`),
so the factory must be importable by name (a module-level function or class, not a lambda).
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from importlib.metadata import entry_points
from typing import Any, Final

from crosslight.control.base import Controller, Learner, TimedByCounts
from crosslight.control.options import (
    ControllerOptions,
    LearnerOptions,
    OptionsFamily,
    SignalOptions,
)
from crosslight.errors import ConfigError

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


@dataclass(frozen=True)
class FigureStyle:
    """How a controller is drawn: colour, marker (lines) and hatch (bars)."""

    colour: str
    marker: str
    hatch: str = ""


_LEARNER: Final[tuple[OptionsFamily, ...]] = (SignalOptions, LearnerOptions)
_SIGNAL: Final[tuple[OptionsFamily, ...]] = (SignalOptions,)
PLUGIN_ORDER: Final = 1000  # controllers without an entry come after the built-in ones


@dataclass(frozen=True)
class ControllerEntry:
    """One registered controller: its factory and its traits."""

    factory: Factory
    learns: bool = False  # learns across days: trained, then evaluated frozen (compare)
    options: tuple[OptionsFamily, ...] = ()  # option families that change its result
    default: bool = False  # the default experiment of `compare` runs it
    order: int = PLUGIN_ORDER  # place in tables and figures (lower first)
    style: FigureStyle | None = None  # None: a spare colour and marker
    # its plan is timed from the day's counted demand (fixed-4): the runner counts the day
    # before the run and hands the counts to its TimedByCounts.use_design_flows
    counts_demand: bool = False


# Okabe & Ito's colour-blind-safe palette (plus grey and brown for the last two), each
# controller also with its own marker (lines) and hatch (bars), so no pair depends on colour
# alone. Related controllers get unrelated colours on purpose: they are the ones compared.
# The default experiment runs its controllers in this order.
_ENTRIES: dict[str, ControllerEntry] = {
    "fixed-4": ControllerEntry(_fixed_4, default=True, order=10,
                               style=FigureStyle("#999999", "s"), counts_demand=True),
    "actuated-4": ControllerEntry(_actuated(4), default=True, order=20,
                                  style=FigureStyle("#56B4E9", "v", "//")),
    "actuated-6": ControllerEntry(_actuated(6), default=True, order=30,
                                  style=FigureStyle("#0072B2", "^", "\\\\")),
    "actuated-8": ControllerEntry(_actuated(8), default=True, order=40,
                                  style=FigureStyle("#009E73", "<", "xx")),
    "marl": ControllerEntry(_marl, learns=True, options=_LEARNER, default=True, order=100,
                            style=FigureStyle("#E69F00", "o", "oo")),
    "maql": ControllerEntry(_maql, learns=True, options=_LEARNER, default=True, order=110,
                            style=FigureStyle("#D55E00", "*")),
    "max-pressure": ControllerEntry(_max_pressure, options=_SIGNAL, default=True, order=50,
                                    style=FigureStyle("#CC79A7", "P", "..")),
    "sumo-actuated": ControllerEntry(_sumo_actuated, default=True, order=70,
                                     style=FigureStyle("#F0E442", "X", "--")),
    "max-pressure-ped": ControllerEntry(_max_pressure_ped, options=_SIGNAL, order=60,
                                        style=FigureStyle("#882255", "p", "**")),
    "sumo-delay": ControllerEntry(_sumo_delay, order=80, style=FigureStyle("#000000", "D", "++")),
    "sumo-static": ControllerEntry(_sumo_static, order=90,
                                   style=FigureStyle("#8C510A", "h", "||")),
}  # fmt: skip
_REGISTERED: dict[str, ControllerEntry] = {}  # added by register() in this process


ENTRY_POINT_GROUP = "crosslight.controllers"
_BUILTIN: frozenset[str] = frozenset(_ENTRIES)


def builtin_names() -> frozenset[str]:
    """The controllers that ship with crosslight."""
    return _BUILTIN


def register(name: str, entry: ControllerEntry | Factory) -> None:
    """Add a controller under ``name`` (an entry with its traits, or just a factory: a
    baseline that takes the run's --actions, learns nothing and counts nothing). ``compare``
    passes it on to its workers, so the factory must be importable by name (module-level)."""
    made = entry if isinstance(entry, ControllerEntry) else ControllerEntry(entry, options=_SIGNAL)
    _ENTRIES[name] = made
    _REGISTERED[name] = made


def registered_entries() -> dict[str, ControllerEntry]:
    """The entries :func:`register` added in this process (for spawned workers)."""
    return dict(_REGISTERED)


def restore_registered(entries: dict[str, ControllerEntry]) -> None:
    """In a spawned worker: the parent's :func:`register` calls."""
    for name, made in entries.items():
        register(name, made)


def _entry_points() -> dict[str, Any]:
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def controller_names() -> list[str]:
    """Built-in and registered controllers, then those installed packages declare."""
    return [*_ENTRIES, *(n for n in sorted(_entry_points()) if n not in _ENTRIES)]


def default_controllers() -> tuple[str, ...]:
    """The controllers the default experiment of ``compare`` runs, in run order."""
    return tuple(name for name, found in _ENTRIES.items() if found.default)


def entry(name: str) -> ControllerEntry:
    """The entry of ``name``; a controller from outside crosslight (``module:Name``, an entry
    point) gets one built from what it makes: it learns if it is a :class:`Learner`, its plan
    is timed from counts if it is a :class:`TimedByCounts`, and its result follows the run's
    --actions. A :class:`ConfigError` if it resolves to nothing."""
    found = _ENTRIES.get(name)
    return found if found is not None else _plugin_entry(name)


@cache
def _plugin_entry(name: str) -> ControllerEntry:
    factory = resolve_factory(name)
    made = factory(ControllerOptions())
    return ControllerEntry(
        factory,
        learns=isinstance(made, Learner),
        options=_SIGNAL,
        counts_demand=isinstance(made, TimedByCounts),
    )


def controller_learns(name: str) -> bool:
    """Whether ``name`` learns across days (its entry says so; a plugin: it is a Learner)."""
    return entry(name).learns


def refuse_learner_options(controller: str, named: str) -> None:
    """Refuse learner options (``named`` as the caller names them to the user, "" for none)
    given to a built-in controller that does not learn: they would change nothing, not even
    the run id. A plugin gets every option and reads what it wants."""
    if named and controller in builtin_names() and not controller_learns(controller):
        raise ConfigError(
            f"{named}: learner options, and {controller} does not learn: leave them out "
            "(they apply to maql and marl)"
        )


def result_families(name: str) -> tuple[OptionsFamily, ...]:
    """The option families that change ``name``'s result (its run id names them), without
    building it: a controller without an entry takes the run's --actions."""
    found = _ENTRIES.get(name)
    return found.options if found is not None else _SIGNAL


def counts_demand(name: str) -> bool:
    """Whether ``name``'s plan is timed from the day's counted demand: the runner counts the
    day first, the run id says so and the run simulates one day more (its entry says so; a
    plugin: it is a :class:`TimedByCounts`)."""
    return entry(name).counts_demand


def figure_rank(name: str) -> int:
    """Place of ``name`` in tables and figures (names without an entry: last)."""
    found = _ENTRIES.get(name)
    return found.order if found is not None else PLUGIN_ORDER


def figure_style(name: str) -> FigureStyle | None:
    """Colour, marker and hatch of ``name``; None for names without one."""
    found = _ENTRIES.get(name)
    return found.style if found is not None else None


def _unknown(name: str) -> ConfigError:
    choices = ", ".join(controller_names())
    return ConfigError(
        f"unknown controller {name!r}: choose one of {choices}, or give your own as module:Name"
    )


def _import_here_too(module_name: str) -> Any:
    """``module_name`` imported; one that is nowhere on the path is looked for in the current
    folder as well, as ``python -m`` and a script beside it would find it (the ``crosslight``
    command's path starts at its own install, not at the folder it runs in; a spawned
    ``compare`` worker starts in the same folder and finds it the same way)."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        here = os.getcwd()
        top = module_name.partition(".")[0]
        if exc.name != top or here in sys.path or "" in sys.path:
            raise
        sys.path.append(here)
        try:
            return importlib.import_module(module_name)
        except ImportError:
            sys.path.remove(here)
            raise


def _import_object(spec: str) -> Any:
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ConfigError(f"controller {spec!r}: write module:Name, e.g. mypkg.agents:MyAgent")
    try:
        module = _import_here_too(module_name)
    except ImportError as exc:
        raise ConfigError(
            f"controller {spec!r}: cannot import {module_name!r} ({exc}): give a module in the "
            "current folder, an installed one, or put its folder on PYTHONPATH"
        ) from None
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
    found = _ENTRIES.get(name)
    if found is not None:
        return found.factory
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
