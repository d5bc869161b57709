"""``check_controller`` for every registered controller, and that it catches bad ones."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest
from _shield_fixtures import plus, tee

from crosslight.control.actions import ActionSet, build_action_set
from crosslight.control.base import Observation
from crosslight.control.conformance import ConformanceError, check_controller
from crosslight.control.options import ControllerOptions
from crosslight.control.registry import controller_names, make_controller
from crosslight.model.topology import NetworkModel


def _network() -> NetworkModel:
    a, t = plus(), tee()
    return NetworkModel("hand", {a.id: a, t.id: t})


def _action_sets(network: NetworkModel, n: int | None) -> dict[str, ActionSet]:
    return {tls: build_action_set(network[tls], n) for tls in network.ids}


@pytest.mark.parametrize("name", controller_names())
def test_every_registered_controller_conforms(name: str) -> None:
    controller = make_controller(name, ControllerOptions())
    network = _network()
    n = getattr(controller, "n_actions", None) or ControllerOptions().actions
    # a fresh one from the factory is a fresh one's twin (compiled learners do not deep-copy)
    twin = make_controller(name, ControllerOptions())
    check_controller(controller, network, _action_sets(network, n), steps=150, twin=twin)


def test_a_controller_that_cannot_be_copied_is_told_to_pass_a_twin() -> None:
    class Uncopyable(_Rogue):
        def __deepcopy__(self, memo: object) -> Uncopyable:
            raise TypeError("__init__() missing required argument 'name' (pos 1)")

    network = _network()
    with pytest.raises(ConformanceError, match="twin="):
        check_controller(Uncopyable("fine"), network, _action_sets(network, 4), steps=20)


_UNSEEDED = np.random.default_rng()  # shared, never reseeded: a controller that ignores seeds


class _Rogue:
    name = "rogue"
    drives_signals = True

    def __init__(self, mode: str) -> None:
        self.mode = mode
        self.calls = 0

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        self.calls = 0

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        self.calls += 1
        out = {}
        for tls, obs in observations.items():
            s = obs.signal
            if self.mode == "ignores-may-switch":
                others = [b for b in s.legal_next if b != s.action]
                if not s.may_switch and others:
                    out[tls] = others[0]
            elif self.mode == "illegal":
                illegal = [b for b in range(8) if b not in s.legal_next]
                if illegal:
                    out[tls] = illegal[0]
            elif self.mode == "unknown-id":
                out["nowhere"] = 0
            elif self.mode == "nondeterministic" and s.may_switch:
                others = [b for b in s.legal_next if b != s.action]
                if others:
                    out[tls] = others[_UNSEEDED.integers(len(others))]
        return out

    def end_day(self) -> None:
        return None


@pytest.mark.parametrize(
    "mode", ["ignores-may-switch", "illegal", "unknown-id", "nondeterministic"]
)
def test_broken_controllers_are_caught(mode: str) -> None:
    network = _network()
    with pytest.raises(ConformanceError):
        check_controller(_Rogue(mode), network, _action_sets(network, 4), steps=100)


def test_sumo_run_controller_needs_a_program() -> None:
    class NoProgram:
        name = "np"
        drives_signals = False

        def reset(self, *args: object) -> None: ...
        def decide(self, *args: object) -> Mapping[str, int]:
            return {}

        def end_day(self) -> None: ...

    network = _network()
    with pytest.raises(ConformanceError, match="program"):
        check_controller(NoProgram(), network, _action_sets(network, 4))
