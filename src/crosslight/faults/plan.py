"""Which faults a run injects: a :class:`FaultPlan`, from flags or from a TOML/JSON file.

Flags (``--fault``, repeatable; ``crosslight faults`` uses the same spellings as its matrix
rows) are ``KIND`` or ``KIND:key=value,key=value``; a single number may stand for the
kind's main parameter (``message-loss:0.3``, ``message-delay:5``):

- ``stuck-on``: the detector reads full (20 vehicles per lane), always;
- ``stuck-off``: the detector reads nothing;
- ``dropout``: each step, with probability ``rate`` (0.5), the whole reading is lost (0);
- ``noise``: Poisson(``rate``) vehicles added and Poisson(``rate``) removed per reading
  (``rate`` 1.0);
- the four detector kinds take ``share`` (0.3), ``at``, ``start``, ``duration``;
- ``message-loss``: each neighbour message lost with probability ``p`` (0.3);
- ``message-delay``: every neighbour message arrives ``s`` (5) seconds late; both take
  ``at`` (the senders);
- ``agent-exception``: the agent throws at every ``every``-th (100) step it is asked;
- ``agent-hang``: the agent spins ``seconds`` (0.5) of CPU time at every ``every``-th; both
  take ``agents`` (how many, 1) and ``at``.

``share`` is the fraction of the network's approaches (or of the ``at`` intersections'
approaches; ``at`` is a ``+``-separated list of traffic light ids), drawn with the run's
seed; ``start`` and ``duration`` are seconds from the start of the day (default: all day).
A file holds the same as TOML (``[[fault]]`` tables with ``kind`` and the keys above,
optional top-level ``seed``), or the JSON that ``run.json`` records under ``faults``.
"""

from __future__ import annotations

import json
import tomllib
from enum import StrEnum
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from crosslight.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


class FaultKind(StrEnum):
    STUCK_ON = "stuck-on"
    STUCK_OFF = "stuck-off"
    DROPOUT = "dropout"
    NOISE = "noise"
    MESSAGE_LOSS = "message-loss"
    MESSAGE_DELAY = "message-delay"
    AGENT_EXCEPTION = "agent-exception"
    AGENT_HANG = "agent-hang"

    @property
    def target(self) -> str:
        """What the fault acts on: detectors, messages or agents."""
        if self in (FaultKind.MESSAGE_LOSS, FaultKind.MESSAGE_DELAY):
            return "messages"
        if self in (FaultKind.AGENT_EXCEPTION, FaultKind.AGENT_HANG):
            return "agents"
        return "detectors"


_MAIN_KEY = {
    FaultKind.DROPOUT: "rate",
    FaultKind.NOISE: "rate",
    FaultKind.MESSAGE_LOSS: "p",
    FaultKind.MESSAGE_DELAY: "s",
    FaultKind.AGENT_EXCEPTION: "every",
    FaultKind.AGENT_HANG: "every",
    FaultKind.STUCK_ON: "share",
    FaultKind.STUCK_OFF: "share",
}
_KEYS = {
    "detectors": {"share", "at", "start", "duration", "rate"},
    "messages": {"p", "s", "at"},
    "agents": {"every", "agents", "seconds", "at"},
}
_DEFAULT_RATE = {FaultKind.DROPOUT: 0.5, FaultKind.NOISE: 1.0}


class Fault(BaseModel):
    """One injected fault (module docstring for the kinds and keys)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: FaultKind
    at: tuple[str, ...] = ()  # traffic light ids; empty: network-wide
    share: float = Field(default=0.3, gt=0.0, le=1.0)
    start: float = Field(default=0.0, ge=0.0)
    duration: float | None = Field(default=None, gt=0.0)
    rate: float | None = Field(default=None, ge=0.0)
    p: float = Field(default=0.3, ge=0.0, le=1.0)
    s: float = Field(default=5.0, ge=0.0)
    every: int = Field(default=100, ge=1)
    agents: int = Field(default=1, ge=1)
    seconds: float = Field(default=0.5, gt=0.0)

    @property
    def detector_rate(self) -> float:
        """Dropout probability per step, or noise vehicles per reading."""
        return self.rate if self.rate is not None else _DEFAULT_RATE.get(self.kind, 0.0)

    def active(self, t_in_day: float) -> bool:
        if t_in_day < self.start:
            return False
        return self.duration is None or t_in_day < self.start + self.duration

    @property
    def label(self) -> str:
        """The flag spelling (``stuck-on:share=0.3``): a row name of the fault matrix."""
        main = _MAIN_KEY[self.kind]
        defaults = Fault(kind=self.kind)
        keys = [main, *sorted(
            k for k in _KEYS[self.kind.target] - {main}
            if getattr(self, k) != getattr(defaults, k)
        )]  # fmt: skip
        if self.kind.target == "detectors" and "share" not in keys:
            keys.insert(0, "share")
        if self.kind in _DEFAULT_RATE and "rate" not in keys:
            keys.append("rate")
        return f"{self.kind.value}:{','.join(f'{k}={self._shown(k)}' for k in keys)}"

    def _shown(self, key: str) -> str:
        if key == "at":
            return "+".join(self.at)
        value = self.detector_rate if key == "rate" else getattr(self, key)
        return f"{value:g}" if isinstance(value, float) else str(value)


class FaultPlan(BaseModel):
    """Every fault of a run; ``seed`` is mixed with the run's seed (numpy SeedSequence)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    faults: tuple[Fault, ...] = ()
    seed: int = Field(default=0, ge=0)

    def of(self, target: str) -> tuple[Fault, ...]:
        return tuple(f for f in self.faults if f.kind.target == target)

    @property
    def label(self) -> str:
        return " + ".join(f.label for f in self.faults) or "none"

    def describe(self) -> dict[str, Any]:
        return self.model_dump(mode="json")

    def check_intersections(self, ids: tuple[str, ...]) -> None:
        """Every ``at`` names a traffic light of the network (one error line otherwise)."""
        known = set(ids)
        for fault in self.faults:
            unknown = [t for t in fault.at if t not in known]
            if unknown:
                raise ConfigError(
                    f"fault {fault.kind.value}: no traffic light {', '.join(unknown)} in this "
                    f"network; use one of {', '.join(ids[:12])}{' ...' if len(ids) > 12 else ''}"
                )


def parse_fault(text: str) -> Fault:
    """``KIND`` or ``KIND:key=value,...`` (or ``KIND:number`` for its main parameter)."""
    name, _, rest = text.strip().partition(":")
    try:
        kind = FaultKind(name.strip().lower())
    except ValueError:
        raise ConfigError(
            f"unknown fault {name!r}: use one of {', '.join(k.value for k in FaultKind)}"
        ) from None
    values: dict[str, Any] = {}
    keys = _KEYS[kind.target]
    for item in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            key, value = _MAIN_KEY[kind], item
        key = key.strip()
        if key not in keys:
            raise ConfigError(
                f"fault {kind.value}: unknown key {key!r}; use {', '.join(sorted(keys))}"
            )
        values[key] = tuple(v for v in value.split("+") if v) if key == "at" else value.strip()
    return _validated(Fault, {"kind": kind, **values}, f"fault {text!r}")


def plan_from_flags(flags: list[str], seed: int = 0) -> FaultPlan | None:
    if not flags:
        return None
    return FaultPlan(faults=tuple(parse_fault(f) for f in flags), seed=seed)


def load_fault_file(path: Path) -> FaultPlan:
    """A TOML file of ``[[fault]]`` tables (or ``run.json``'s ``faults`` JSON)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read fault file {path}: {exc.strerror or exc}") from None
    try:
        data: Any = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        kind = "JSON" if path.suffix.lower() == ".json" else "TOML"
        raise ConfigError(f"fault file {path} is not valid {kind}: {exc}") from None
    if isinstance(data, dict) and "fault" in data:  # TOML: [[fault]] tables
        data = {"faults": data.pop("fault"), **data}
    return _validated(FaultPlan, data, f"fault file {path}")


def _validated(model: type[M], data: Any, what: str) -> M:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ()))
        raise ConfigError(f"{what}: {where + ': ' if where else ''}{first['msg']}") from None
