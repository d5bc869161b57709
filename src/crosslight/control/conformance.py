"""``check_controller``: the conformance check every controller passes (like PettingZoo's
``parallel_api_test``), shipped in the library so other code and tests can run it.

It drives a controller on synthetic observations (random queues, pedestrians and shield
statuses drawn from a seeded generator, no SUMO) and raises :class:`ConformanceError` on the
first broken promise of the :class:`~crosslight.control.base.Controller` contract.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from crosslight.control.actions import ActionSet
from crosslight.control.base import (
    Controller,
    Observation,
    RunsSumoProgram,
    ShapesShield,
    SignalStatus,
    Stage,
    SumoProgram,
)
from crosslight.errors import CrosslightError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection, NetworkModel


class ConformanceError(AssertionError):
    """A controller breaks the controller contract."""


def _need(ok: bool, what: str) -> None:
    if not ok:
        raise ConformanceError(what)


def synthetic_observation(
    intersection: Intersection,
    action_set: ActionSet,
    rng: np.random.Generator,
    time: float,
) -> Observation:
    """A random but well-formed observation of one intersection."""
    inter = intersection
    n_ap, n_cw = len(inter.approaches), len(inter.crosswalks)
    queue = tuple(int(x) for x in rng.integers(0, 12, n_ap))
    approaching = tuple(q + int(x) for q, x in zip(queue, rng.integers(0, 6, n_ap), strict=True))
    by_link = tuple(
        0 if link.is_pedestrian else int(rng.integers(0, 6)) * int(rng.random() < 0.6)
        for link in inter.links
    )
    ends = rng.integers(0, 3, (n_cw, 2)) * (rng.random((n_cw, 1)) < 0.3)
    waiting = tuple((int(a), int(b)) for a, b in ends)
    crossing = tuple(int(x) for x in rng.integers(0, 2, n_cw) * (rng.random(n_cw) < 0.2))
    current = int(rng.integers(0, len(action_set)))
    stage = Stage(rng.choice([Stage.GREEN.value] * 4 + [Stage.YELLOW.value, Stage.ALL_RED.value]))
    if stage is Stage.GREEN:
        elapsed = float(rng.integers(0, 90))
        may = bool(rng.random() < 0.7) and elapsed >= 5
        legal = action_set.successors(current)
    else:
        elapsed, may, legal = 0.0, False, (current,)
    shown = action_set.actions[current].green if stage is Stage.GREEN else "r" * inter.n_links
    snapshot = IntersectionSnapshot(
        time=time,
        tls_id=inter.id,
        veh_queue=queue,
        veh_approaching=approaching,
        veh_queue_by_link=by_link,
        ped_waiting=waiting,
        ped_crossing=crossing,
        signal_state=shown,
        downstream_queue=tuple(int(x) for x in rng.integers(0, 8, len(inter.outgoing_lanes))),
    )
    return Observation(snapshot, SignalStatus(current, stage, elapsed, may, legal))


def _episode(
    controller: Controller,
    network: NetworkModel,
    action_sets: Mapping[str, ActionSet],
    seed: int,
    steps: int,
) -> list[dict[str, int]]:
    controller.reset(network, action_sets, seed)
    rng = np.random.default_rng(seed)
    trace: list[dict[str, int]] = []
    for t in range(1, steps + 1):
        obs = {
            tls: synthetic_observation(network[tls], aset, rng, float(t))
            for tls, aset in action_sets.items()
        }
        if t % 7 == 0 and obs:  # some steps leave an intersection out
            obs.pop(next(iter(obs)))
        out = controller.decide(float(t), obs)
        _need(isinstance(out, Mapping), f"decide() must return a mapping, got {type(out)}")
        got = dict(out)
        for tls, action in got.items():
            _need(tls in obs, f"decide() proposed for {tls!r}, which was not observed")
            _need(
                isinstance(action, (int, np.integer)) and not isinstance(action, bool),
                f"{tls}: action {action!r} is not an int",
            )
            signal = obs[tls].signal
            _need(
                0 <= action < len(action_sets[tls]),
                f"{tls}: action {action} outside its action set of {len(action_sets[tls])}",
            )
            _need(
                action in signal.legal_next or action == signal.action,
                f"{tls}: action {action} not in legal_next {signal.legal_next}",
            )
            _need(
                signal.may_switch or action == signal.action,
                f"{tls}: proposed {action} while may_switch is False (current {signal.action})",
            )
        trace.append({k: int(v) for k, v in got.items()})
    controller.end_day()
    return trace


def check_controller(
    controller: Controller,
    network: NetworkModel,
    action_sets: Mapping[str, ActionSet],
    *,
    steps: int = 200,
    seed: int = 7,
    twin: Controller | None = None,
) -> None:
    """Raise :class:`ConformanceError` if ``controller`` breaks the controller contract.

    Checks: protocol attributes; for controllers SUMO runs, ``decide`` returns ``{}`` and a
    :class:`SumoProgram` is set; for the others, after ``reset`` every proposal names an
    observed intersection and an action of its set within ``signal.legal_next``, none is made
    while ``may_switch`` is False unless it is the current action, and a deep copy of the
    controller run with the same seed gives the same proposals; ``end_day`` is callable.

    ``twin``: a controller in the same state to compare with instead of the deep copy, for
    one that cannot be deep-copied (a compiled one: crosslight's learners when built with
    ``make compile``; a fresh one from the same factory is the twin of a fresh one).
    """
    _need(isinstance(controller, Controller), "not a Controller (name, drives_signals, ...)")
    _need(isinstance(controller.name, str) and controller.name != "", "name must be a string")
    _need(isinstance(controller.drives_signals, bool), "drives_signals must be a bool")
    for method in ("reset", "decide", "end_day"):
        _need(callable(getattr(controller, method, None)), f"{method} must be callable")
    options: Mapping[str, Any] = {}
    if isinstance(controller, ShapesShield):  # the capability protocols of control/base.py
        n_actions = controller.n_actions
        _need(n_actions is None or isinstance(n_actions, int), "n_actions must be an int or None")
        options = controller.shield_options
        _need(isinstance(options, Mapping), "shield_options must be a mapping")
    if options:
        from crosslight.control.timing import ShieldConfig

        try:
            replace(ShieldConfig(), **dict(options))
        except (TypeError, ValueError, CrosslightError) as exc:
            raise ConformanceError(f"shield_options not accepted by ShieldConfig: {exc}") from exc
    if not controller.drives_signals:
        _need(
            isinstance(controller, RunsSumoProgram) and isinstance(controller.program, SumoProgram),
            "needs a program",
        )
        controller.reset(network, action_sets, seed)
        rng = np.random.default_rng(seed)
        obs = {
            tls: synthetic_observation(network[tls], aset, rng, 1.0)
            for tls, aset in action_sets.items()
        }
        _need(dict(controller.decide(1.0, obs)) == {}, "a SUMO-run controller must decide {}")
        controller.end_day()
        return
    # a twin in the controller's present state: a learning controller keeps what it learned
    # across reset(), so determinism means "same state + same seed -> same proposals"
    if twin is None:
        try:
            twin = copy.deepcopy(controller)
        except TypeError as exc:  # e.g. a compiled class: it copies only through its __init__
            raise ConformanceError(
                f"cannot deep-copy the controller ({exc}); pass twin= a controller in the "
                "same state, e.g. a fresh one from the same factory"
            ) from exc
    first = _episode(controller, network, action_sets, seed, steps)
    second = _episode(twin, network, action_sets, seed, steps)
    _need(first == second, "two runs with the same seed from the same state differ")
