"""The controllers' options: one validated settings model per controller family.

Each family is a pydantic dataclass whose fields are at once the defaults, the help text
(``description``) and the validation of its options, in the manner of cleanrl's one
settings dataclass per algorithm. ``crosslight run``, ``crosslight compare``, experiment
files and the Python API all build :class:`ControllerOptions` from them (the command-line
options are generated from these fields, ``crosslight/cli_options.py``), so a bad value
fails once, at the edge, before any network or demand is built.

- :class:`SignalOptions`: the action set of the controllers the shield drives and that
  take the run's choice (max-pressure, the learners, plugins).
- :class:`LearnerOptions`: the learners' (``maql``, ``marl``) state, reward, exploration
  and learning machinery (``control/qlearning.py``).

:class:`ControllerOptions` is what one run carries: every family's fields (each controller
reads those of the families its registry entry names, and only those change its run id).
Text-valued options (``weights``, bin edges) keep the text as given, which is the form run
ids and ``run.json`` record; they are checked here and read through the typed properties.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, Final

from pydantic import Field, ValidationError, field_validator
from pydantic.dataclasses import dataclass
from pydantic.fields import FieldInfo

from crosslight.control.reward import RewardWeights
from crosslight.control.state import parse_bin_edges
from crosslight.errors import ConfigError, CrosslightError

STATE_KINDS: Final = ("phase", "compact", "queues")
EXPLORATIONS: Final = ("eps", "boltzmann", "ucb", "greedy")
MAX_TRAIN_WORKERS: Final = 64


def _option(default: Any, help_text: str, **cli: str | bool) -> Any:
    """A field with its help text; ``cli`` holds how the command line shows it: ``flag``
    (the option's name when it differs from the field's), ``switch_only`` (a flag with no
    ``--no-`` form) and ``text`` (typed as text on the command line)."""
    return Field(default, description=help_text, json_schema_extra=dict(cli) or None)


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


def parse_number_edges(text: str) -> tuple[float, ...]:
    """Bin edges of the pressure difference, e.g. ``-4,0,4,10``."""
    try:
        return tuple(float(part) for part in text.split(","))
    except ValueError:
        raise ConfigError(f"pressure edges {text!r}: give numbers like -4,0,4,10") from None


def _as_value_error(check: Any, value: Any) -> None:
    """Run a parser that raises :class:`ConfigError`; pydantic wants a ``ValueError``."""
    try:
        check(value)
    except CrosslightError as exc:
        raise ValueError(str(exc)) from None


@dataclass(frozen=True)
class SignalOptions:
    """The action set a shield-driven controller that takes the run's choice uses."""

    actions: int | None = _option(
        4,
        "Action set of + intersections: 4, 6, 8 (NEMA, lane-aware) or program.",
        text=True,
    )

    @field_validator("actions", mode="before")
    @classmethod
    def _actions(cls, value: Any) -> int | None:
        try:
            return parse_actions(value)
        except ConfigError as exc:
            raise ValueError(str(exc).removeprefix("--actions ")) from None


@dataclass(frozen=True)
class LearnerOptions:
    """The learners' options (``maql``, ``marl``); defaults beyond the paper's literal
    settings where measured better (docs/results.md, "A learner that wins")."""

    exploration: str = _option(
        "eps", "eps, boltzmann, ucb or greedy (no exploration, still learning; see --greedy)."
    )
    weights: str = _option("1/3,1/3,1/3", "Reward weights w1,w2,w3 of eq. (1).")
    decision_interval_s: int = _option(5, "Seconds between decisions.", flag="--decision-interval")
    # Read by nothing today, kept because run ids hash the learner options (old results
    # folders stay resumable).
    learning: bool = _option(True, "Learn (off: act on the table as it is).", hidden=True)
    greedy: bool = _option(False, "Learners act greedily and do not learn.", switch_only=True)
    # The learners' state bins. Coarse by default: on the grid, the paper's finer state left
    # nearly every state seen once after days of training (docs/results.md); the literal
    # S_i is --state-bins 0,1,3,6,10 --ped-bins 0,1,3,6,10 --ped-ends.
    state_bins: str = _option(  # bins 0, 1-2, 3-7, 8+
        "0,3,8", "Vehicle queue bin edges of the learners' state."
    )
    ped_bins: str = _option("0,1", "Pedestrian queue bin edges.")  # nobody / somebody waits
    ped_ends: bool = _option(  # off: m_L + m_R summed per crosswalk
        False, "Pedestrians at both crosswalk ends apart (the paper's S_i)."
    )
    epsilon: float = _option(0.3, "ε of ε-greedy exploration.")
    backoff_visits: int = _option(
        0, "maql: act on a vehicle-only table until a state was seen N times.", flag="--backoff"
    )
    # The learners' machinery beyond the paper's literal settings (issue 12; control/
    # qlearning.py, control/compact_state.py, docs/results.md "A learner that wins").
    paper_literal: bool = _option(  # the paper's own S_i, γ, ε, α: the fields below ignored
        False, "Learners: the paper's own settings (sec. V).", switch_only=True
    )
    learner_state: str = _option(
        "phase", "Learners' state: phase (per candidate), compact or queues (S_i)."
    )
    # measured on validation seeds: the pressure and elapsed-green features hurt, so off
    pressure_state: bool = _option(False, "Compact state: the binned pressure difference.")
    pressure_edges: str = _option(  # bins (-inf,-4], (-4,0], (0,4], ...
        "-4,0,4,10", "Compact state: bin edges of the pressure difference."
    )
    elapsed_state: bool = _option(False, "Compact state: elapsed green.")
    long_wait_s: float = _option(
        60.0, "Compact state: long-wait flag after S s red (0: off).", flag="--long-wait"
    )
    share: bool = _option(True, "One Q-table per intersection shape and action set.")
    semi_mdp: bool = _option(True, "Rewards summed over the committed interval, γ per second.")
    gamma: float | None = _option(None, "Discount (default 0.95/s semi-MDP, 0.5/decision).")
    alpha_floor: float = _option(0.05, "Lowest learning rate α.")
    epsilon_final: float | None = _option(0.05, "ε at the end of its decay (negative: ε constant).")
    epsilon_decay_days: int = _option(3, "Days ε decays over.")
    scaled_exploration: bool = _option(
        True, "Boltzmann τ / UCB c relative to the spread of Q-values."
    )
    temperature: float = _option(0.25, "Boltzmann temperature τ.")
    ucb_c: float = _option(0.5, "UCB constant c.")
    fallback_visits: int = _option(3, "Act as max-pressure in states seen fewer times (0: off).")
    per_person: bool = _option(
        False, "Eq. (1): a waiting person weighs a queued vehicle, not half."
    )
    ped_pressure: float = _option(
        0.0, "maql: pressure feature and fallback count each waiting person so."
    )
    # a fail-safe (docs/safety.md): a silent neighbour drops out of eq. (1), counted
    message_max_age: int = _option(
        3, "Learners: decision intervals before a neighbour message ages out (0: never)."
    )
    # compare's training runs (docs/results.md, "What the frozen learners do")
    average_days: int = _option(
        3, "Frozen policy: the mean Q-table of the last N training days (1: the last day's)."
    )
    # parallel experience (experiment/training_pool.py): W processes simulate W training days
    # at once from the same tables, merged at the day's end (learn/policy.py)
    train_workers: int = _option(
        1, "Processes one training run simulates its days in (W days per round, merged)."
    )

    @field_validator("exploration", "learner_state", mode="before")
    @classmethod
    def _choice(cls, value: Any, info: Any) -> str:
        choices = EXPLORATIONS if info.field_name == "exploration" else STATE_KINDS
        text = str(value).strip().lower()
        if text not in choices:
            raise ValueError(f"use one of {', '.join(choices)}, not {value!r}")
        return text

    @field_validator("weights")
    @classmethod
    def _weights(cls, value: str) -> str:
        _as_value_error(RewardWeights.parse, value)
        return value

    @field_validator("state_bins", "ped_bins")
    @classmethod
    def _bins(cls, value: str) -> str:
        _as_value_error(parse_bin_edges, value)
        return value

    @field_validator("pressure_edges")
    @classmethod
    def _edges(cls, value: str) -> str:
        _as_value_error(parse_number_edges, value)
        return value

    @field_validator("epsilon_final", mode="before")
    @classmethod
    def _epsilon_final(cls, value: Any) -> Any:
        if value is not None and not isinstance(value, str) and float(value) < 0:
            return None  # the command line's "negative: ε constant"
        return value

    @field_validator("decision_interval_s", "average_days")
    @classmethod
    def _at_least_one(cls, value: int, info: Any) -> int:
        if value < 1:
            unit = "s" if info.field_name == "decision_interval_s" else "day"
            raise ValueError(f"must be at least 1 {unit}, not {value}")
        return value

    @field_validator("train_workers")
    @classmethod
    def _workers(cls, value: int) -> int:
        if not 1 <= value <= MAX_TRAIN_WORKERS:
            raise ValueError(f"must be 1 to {MAX_TRAIN_WORKERS} processes, not {value}")
        return value

    @field_validator("epsilon", "epsilon_final", "alpha_floor")
    @classmethod
    def _probability(cls, value: float | None) -> float | None:
        if value is not None and not 0.0 <= value <= 1.0:
            raise ValueError(f"must be in [0, 1], not {value:g}")
        return value

    @field_validator("gamma")
    @classmethod
    def _gamma(cls, value: float | None) -> float | None:
        if value is not None and not 0.0 <= value < 1.0:
            raise ValueError(f"must be in [0, 1), not {value:g}")
        return value

    @field_validator(
        "backoff_visits", "fallback_visits", "epsilon_decay_days", "long_wait_s", "ucb_c",
        "ped_pressure", "message_max_age",
    )  # fmt: skip
    @classmethod
    def _not_negative(cls, value: float) -> float:
        if value < 0:
            raise ValueError(f"must be 0 or more, not {value:g}")
        return value

    @field_validator("temperature")
    @classmethod
    def _positive(cls, value: float) -> float:
        if value <= 0:
            raise ValueError(f"must be more than 0, not {value:g}")
        return value

    @property
    def reward_weights(self) -> RewardWeights:
        """``weights`` as the weights of eq. (1)."""
        return RewardWeights.parse(self.weights)

    @property
    def vehicle_bins(self) -> tuple[float, ...]:
        return parse_bin_edges(self.state_bins)

    @property
    def pedestrian_bins(self) -> tuple[float, ...]:
        return parse_bin_edges(self.ped_bins)

    @property
    def pressure_bin_edges(self) -> tuple[float, ...]:
        return parse_number_edges(self.pressure_edges)


@dataclass(frozen=True)
class ControllerOptions(LearnerOptions, SignalOptions):
    """Every family's options, as one run carries them (each controller reads its own)."""


OptionsFamily = type[SignalOptions] | type[LearnerOptions]
FAMILIES: Final[tuple[OptionsFamily, ...]] = (SignalOptions, LearnerOptions)


@dataclasses.dataclass(frozen=True)
class OptionSpec:
    """One option as the command line and experiment files show it."""

    field: str  # the field of ControllerOptions
    flag: str  # "--decision-interval"
    help: str
    default: Any
    annotation: Any  # the field's type
    switch_only: bool = False  # a bool flag without a "--no-" form
    text: bool = False  # given as text on the command line (parsed by the model)
    hidden: bool = False  # programmatic only (not on the command line)

    @property
    def key(self) -> str:
        """The experiment-file key: the flag with underscores (``decision_interval``)."""
        return self.flag.removeprefix("--").replace("-", "_")


def learner_fields() -> tuple[str, ...]:
    """The fields of :class:`LearnerOptions` (those a learner's run id depends on)."""
    return tuple(f.name for f in dataclasses.fields(LearnerOptions))


def option_specs() -> tuple[OptionSpec, ...]:
    """Every controller option, in the order of :class:`ControllerOptions`' fields."""
    specs = []
    infos: dict[str, FieldInfo] = ControllerOptions.__pydantic_fields__  # type: ignore[attr-defined]
    for name, info in infos.items():
        extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
        specs.append(
            OptionSpec(
                field=name,
                flag=str(extra.get("flag") or "--" + name.replace("_", "-")),
                help=info.description or "",
                default=info.default,
                annotation=info.annotation,
                switch_only=bool(extra.get("switch_only")),
                text=bool(extra.get("text")),
                hidden=bool(extra.get("hidden")),
            )
        )
    return tuple(specs)


def build_options(values: Mapping[str, Any] | None = None, **given: Any) -> ControllerOptions:
    """:class:`ControllerOptions` from ``values`` (field names or experiment-file keys),
    or one :class:`ConfigError` naming the option and the fix."""
    by_key = {s.key: s.field for s in option_specs()}
    flags = {s.field: s.flag for s in option_specs()}
    fields: dict[str, Any] = {}
    for key, value in {**(values or {}), **given}.items():
        name = key if key in flags else by_key.get(key)
        if name is None:
            raise ConfigError(f"unknown controller option {key!r}: use {', '.join(by_key)}")
        fields[name] = value
    try:
        return ControllerOptions(**fields)
    except ValidationError as exc:
        first = exc.errors()[0]
        name = str(first["loc"][0]) if first["loc"] else ""
        message = str(first["msg"]).removeprefix("Value error, ")
        if first["type"] != "value_error":
            message = f"{message} (got {first.get('input')!r})"
        raise ConfigError(f"{flags.get(name, name)}: {message}") from None


DEFAULT_OPTIONS: Final = ControllerOptions()
