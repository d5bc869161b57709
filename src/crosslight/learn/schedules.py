"""Schedules for the learning rate α, the exploration rate ε and the Boltzmann temperature.

The paper (section V) starts α at 0.5 and lets it "gradually decrease with time" without saying
how; the usual choices are offered here. Every schedule is a small, pure, frozen object, so a
run's settings can be logged and compared (cleanrl style).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from crosslight.errors import ConfigError

Schedule = Callable[[int], float]
"""A value as a function of a step counter (decisions or updates made so far)."""


def linear_schedule(start: float, end: float, duration: int, t: int) -> float:
    """Goes linearly from ``start`` at ``t = 0`` to ``end`` at ``t = duration``, then stays."""
    if duration <= 0 or t >= duration:
        return end
    return start + (end - start) * max(t, 0) / duration


def exponential_schedule(start: float, end: float, half_life: float, t: int) -> float:
    """Approaches ``end`` from ``start``; the distance halves every ``half_life`` steps."""
    if half_life <= 0:
        return end
    return end + (start - end) * math.pow(0.5, max(t, 0) / half_life)


def _check_finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")


@dataclass(frozen=True)
class Constant:
    """The same value at every step."""

    value: float

    def __post_init__(self) -> None:
        _check_finite("schedule value", self.value)

    def __call__(self, t: int) -> float:
        return self.value


@dataclass(frozen=True)
class LinearDecay:
    """:func:`linear_schedule` as an object: ``start`` → ``end`` over ``steps`` steps."""

    start: float
    end: float
    steps: int

    def __post_init__(self) -> None:
        _check_finite("schedule start", self.start)
        _check_finite("schedule end", self.end)
        if self.steps < 1:
            raise ConfigError(f"schedule steps must be at least 1, got {self.steps}")

    def __call__(self, t: int) -> float:
        return linear_schedule(self.start, self.end, self.steps, t)


class LearningRate(Protocol):
    """α for one update, given how often this (s, a) was updated and the agent's update count.

    ``visits`` counts the update being made (1 on the first update of a pair), so every
    schedule starts at its α0.
    """

    def __call__(self, visits: int, step: int) -> float: ...


def _check_alpha0(alpha0: float) -> None:
    if not 0.0 < alpha0 <= 1.0:
        raise ConfigError(f"learning rate α0 must be in (0, 1], got {alpha0!r}")


@dataclass(frozen=True)
class ConstantRate:
    """α = α0 for every update."""

    alpha0: float = 0.5

    def __post_init__(self) -> None:
        _check_alpha0(self.alpha0)

    def __call__(self, visits: int, step: int) -> float:
        return self.alpha0


@dataclass(frozen=True)
class VisitHarmonicRate:
    """α = α0 / (1 + k·(n − 1)) for the n-th update of a pair (Σα diverges, Σα² converges)."""

    alpha0: float = 0.5
    k: float = 1.0

    def __post_init__(self) -> None:
        _check_alpha0(self.alpha0)
        if not (math.isfinite(self.k) and self.k >= 0.0):
            raise ConfigError(f"harmonic decay k must be >= 0, got {self.k!r}")

    def __call__(self, visits: int, step: int) -> float:
        return self.alpha0 / (1.0 + self.k * max(visits - 1, 0))


@dataclass(frozen=True)
class VisitPowerRate:
    """α = α0 · n^(−ω) for the n-th update of a pair; ω in (0.5, 1] meets Robbins–Monro."""

    alpha0: float = 0.5
    omega: float = 0.8

    def __post_init__(self) -> None:
        _check_alpha0(self.alpha0)
        if not 0.0 < self.omega <= 1.0:
            raise ConfigError(f"power decay ω must be in (0, 1], got {self.omega!r}")

    def __call__(self, visits: int, step: int) -> float:
        return self.alpha0 * math.pow(max(visits, 1), -self.omega)


@dataclass(frozen=True)
class TimeDecayRate:
    """α falls linearly from α0 to ``final`` over the agent's first ``steps`` updates."""

    alpha0: float = 0.5
    final: float = 0.05
    steps: int = 100_000

    def __post_init__(self) -> None:
        _check_alpha0(self.alpha0)
        if not 0.0 < self.final <= self.alpha0:
            raise ConfigError(f"final learning rate must be in (0, α0], got {self.final!r}")
        if self.steps < 1:
            raise ConfigError(f"learning-rate decay steps must be at least 1, got {self.steps}")

    def __call__(self, visits: int, step: int) -> float:
        return linear_schedule(self.alpha0, self.final, self.steps, step)


@dataclass(frozen=True)
class FlooredRate:
    """Another schedule, never below ``floor``: α keeps tracking a non-stationary day (the
    demand profile changes hour by hour) instead of freezing once a pair is well visited."""

    inner: LearningRate
    floor: float = 0.05

    def __post_init__(self) -> None:
        if not 0.0 <= self.floor <= 1.0:
            raise ConfigError(f"learning-rate floor must be in [0, 1], got {self.floor!r}")

    def __call__(self, visits: int, step: int) -> float:
        return max(self.floor, self.inner(visits, step))


def day_epsilon(start: float, end: float, decay_days: int, day: int) -> float:
    """ε of training day ``day`` (0-based): linear from ``start`` to ``end`` over
    ``decay_days`` days, then ``end`` (cleanrl's ``linear_schedule``, counted in days)."""
    for label, value in (("ε", start), ("final ε", end)):
        if not 0.0 <= value <= 1.0:
            raise ConfigError(f"{label} must be in [0, 1], got {value!r}")
    return linear_schedule(start, end, decay_days, day)


LEARNING_RATES = ("constant", "visits", "power", "time")


def make_learning_rate(
    name: str,
    *,
    alpha0: float = 0.5,
    k: float = 1.0,
    omega: float = 0.8,
    final: float = 0.05,
    steps: int = 100_000,
    floor: float = 0.0,
) -> LearningRate:
    """The α schedule called ``name``: constant, visits (α0/(1+k·n)), power (α0·n^-ω), time;
    with ``floor`` > 0 it never falls below ``floor``."""
    key = name.strip().lower()
    rate: LearningRate | None
    if key == "constant":
        rate = ConstantRate(alpha0)
    elif key == "visits":
        rate = VisitHarmonicRate(alpha0, k)
    elif key == "power":
        rate = VisitPowerRate(alpha0, omega)
    elif key == "time":
        rate = TimeDecayRate(alpha0, final, steps)
    else:
        rate = None
    if rate is not None:
        return FlooredRate(rate, floor) if floor > 0.0 else rate
    raise ConfigError(
        f"unknown learning-rate schedule {name!r}: use one of {', '.join(LEARNING_RATES)}"
    )
