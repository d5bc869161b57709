"""Signal timing: the shield's timing rules and the change intervals between two greens.

:class:`ShieldConfig` holds the rules (minimum and maximum green, WALK, pedestrian clearance,
what to do with an illegal proposal); :func:`signal_timing` turns them into per-link yellow and
red clearance and per-crosswalk clearance for one intersection, under a :class:`TimingProfile`
(ITE/MUTCD from the geometry, or the network program's own intervals); :func:`change_interval`
gives the yellow and all-red states between two greens (docs/safety.md I2, I3). The figures
themselves live in :mod:`crosslight.model.traffic_engineering`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

from crosslight.errors import ConfigError
from crosslight.model.topology import Intersection
from crosslight.model.traffic_engineering import (
    ALL_RED_RANGE_S,
    MAX_PED_CLEARANCE_SPEED_MPS,
    MIN_WALK_FEW_PEDESTRIANS_S,
    MIN_WALK_S,
    PED_CLEARANCE_SPEED_MPS,
    YELLOW_RANGE_S,
    ite_all_red_s,
    ite_yellow_s,
    ped_clearance_s,
)

EPS = 1e-6
GREEN_CHARS = "GgsOo"  # SUMO state letters that let vehicles go


class TimingProfile(StrEnum):
    """Where the change intervals (yellow, all-red) come from.

    ``mutcd``: ITE's kinematic yellow and red clearance from each approach's speed and the
    intersection's width, within MUTCD's limits (the default for real-world use).
    ``program``: the yellow and all-red the network's own static program shows for each link,
    as SUMO runs it, so results compare with peers that switch the same way. Both keep every
    invariant the shield and the monitor check except the durations themselves.
    """

    MUTCD = "mutcd"
    PROGRAM = "program"


DEFAULT_PED_MAX_WAIT_S = 120.0  # ShieldConfig.max_ped_wait_s, --ped-max-wait


def parse_ped_max_wait(text: str | float | None) -> float | None:
    """``--ped-max-wait``: seconds (at least the 5 s minimum green), or ``none`` (no bound)."""
    if text is None or (isinstance(text, str) and text.strip().lower() in ("none", "off")):
        return None
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(
            f"--ped-max-wait must be seconds (e.g. 120) or none, not {text!r}"
        ) from None
    if not math.isfinite(value) or value < 5.0:
        raise ConfigError(
            f"--ped-max-wait must be at least 5 s (the minimum green) or none, not {text!r}"
        )
    return value


def parse_timing(text: str) -> TimingProfile:
    """``--timing``: ``mutcd`` or ``program``."""
    try:
        return TimingProfile(text.strip().lower())
    except ValueError:
        raise ConfigError(
            f"--timing must be one of {', '.join(TimingProfile)}, not {text!r}"
        ) from None


@dataclass(frozen=True)
class ShieldConfig:
    """Signal timing rules of the shield; validated once, here.

    ``min_green_s`` 5 s: netconvert's default minimum duration and the low end of the
    FHWA Signal Timing Manual's minimum greens (a phase without pedestrians); with 1 s
    decisions it keeps a learner from flickering. ``max_green_s`` 60 s (netconvert uses 50,
    actuated controllers 30–60). ``yellow_s`` / ``all_red_s`` ``None`` = from each approach's
    speed and the intersection width (ITE, see module docstring). ``max_ped_hold_s``: how
    long after clearance a person still on a crosswalk may hold a change (a walker at
    1.07 m/s has long finished; whoever is still there is stuck or jammed).
    ``max_ped_wait_s``: the longest a pedestrian request (somebody waiting at a red
    crosswalk) waits before the shield serves it whatever the controller proposes (I4: no
    demand waits forever); ``None``: no bound. A controller that weighs only vehicles never
    picks a green that serves nothing but crosswalks (netconvert's exclusive pedestrian
    phase); SUMO lets a pedestrian who has waited 300 s (``--pedestrian.striping.jamtime``)
    walk on red.
    """

    min_green_s: float = 5.0
    max_green_s: float = 60.0
    yellow_s: float | None = None
    all_red_s: float | None = None
    min_walk_s: float = MIN_WALK_S
    ped_clearance_speed_mps: float = PED_CLEARANCE_SPEED_MPS
    ped_request_green_s: float = 13.0
    ped_recall: bool = True
    ped_recycle: bool = True
    max_ped_hold_s: float = 30.0
    max_ped_wait_s: float | None = DEFAULT_PED_MAX_WAIT_S
    illegal: Literal["repick", "penalise"] = "repick"
    step_length_s: float = 1.0
    timing: TimingProfile = TimingProfile.MUTCD

    def __post_init__(self) -> None:
        def need(ok: bool, what: str) -> None:
            if not ok:
                raise ConfigError(f"shield: {what}")

        need(self.step_length_s > 0, f"step_length_s must be > 0, not {self.step_length_s}")
        need(self.min_green_s >= self.step_length_s, "min_green_s must be at least one step")
        need(self.max_green_s >= self.min_green_s, "max_green_s must be >= min_green_s")
        if self.yellow_s is not None:
            low, high = YELLOW_RANGE_S
            need(low <= self.yellow_s <= high, f"yellow_s must be {low:g}–{high:g} s (MUTCD)")
        if self.all_red_s is not None:
            low, high = ALL_RED_RANGE_S
            need(low <= self.all_red_s <= high, f"all_red_s must be {low:g}–{high:g} s (MUTCD, I3)")
        need(
            self.min_walk_s >= MIN_WALK_FEW_PEDESTRIANS_S,
            f"min_walk_s must be >= {MIN_WALK_FEW_PEDESTRIANS_S:g} s (MUTCD §4E.06)",
        )
        need(
            0 < self.ped_clearance_speed_mps <= MAX_PED_CLEARANCE_SPEED_MPS,
            "ped_clearance_speed_mps must be in (0, 1.22] m/s (MUTCD: 3.5 ft/s, at most 4)",
        )
        need(self.ped_request_green_s >= 0, "ped_request_green_s must be >= 0")
        need(self.max_ped_hold_s >= 0, "max_ped_hold_s must be >= 0")
        need(
            self.max_ped_wait_s is None or self.max_ped_wait_s >= self.min_green_s,
            "max_ped_wait_s must be None or at least min_green_s",
        )
        need(self.illegal in ("repick", "penalise"), "illegal must be 'repick' or 'penalise'")
        need(
            self.timing in tuple(TimingProfile),
            f"timing must be one of {', '.join(TimingProfile)}, not {self.timing!r}",
        )

    def steps(self, seconds: float) -> float:
        """``seconds`` rounded *up* to whole steps: a shown interval is never shorter."""
        k = math.ceil(seconds / self.step_length_s - EPS)
        return max(k, 0) * self.step_length_s


def intersection_width_m(intersection: Intersection) -> float:
    """Distance a vehicle crosses to clear the intersection, from the topology.

    The widest of: two opposite approaches side by side (the crossed road), the longest
    crosswalk (it spans a whole leg), twice the widest approach (a T without an opposite).
    """
    widths: dict[str, float] = {}
    for a in intersection.approaches:
        widths[a.compass] = max(widths.get(a.compass, 0.0), a.width_m)
    pairs = [
        widths[x] + widths[y] for x, y in (("N", "S"), ("E", "W")) if x in widths and y in widths
    ]
    candidates = [*pairs, *(c.length_m for c in intersection.crosswalks)]
    if not pairs and widths:
        candidates.append(2 * max(widths.values()))
    return max(candidates, default=10.0)


@dataclass(frozen=True)
class SignalTiming:
    """Per-link and per-crosswalk intervals of one intersection (unrounded requirements)."""

    yellow_s: tuple[float, ...]  # per link; 0 for crossing links
    all_red_s: tuple[float, ...]  # per link; one step for crossing links
    clearance_s: tuple[float, ...]  # per crosswalk
    width_m: float


def program_change_intervals(
    intersection: Intersection,
) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """Per link, the yellow and the red clearance the network's own program shows.

    Yellow: the longest run of phases in which the link shows 'y'. Red clearance: after such
    a run, how long no vehicle movement at all has green (the program's all-red). A link the
    program never shows yellow takes the program's longest yellow. ``None`` when the program
    has no yellow at all (then nothing can be copied).
    """
    inter = intersection
    phases = [p for p in inter.program if len(p.state) == inter.n_links]
    n, m = inter.n_links, len(phases)
    if not phases:
        return None
    yellow = [0.0] * n
    all_red = [0.0] * n
    vehicle = [j for j in range(n) if not inter.links[j].is_pedestrian]
    for i in range(n):
        if inter.links[i].is_pedestrian:
            continue
        for k in range(m):
            shows = phases[k].state[i] in "yY"
            if not shows or phases[k - 1].state[i] in "yY":
                continue  # not the start of a yellow run
            run, e = 0.0, k
            while phases[e % m].state[i] in "yY" and e < k + m:
                run += phases[e % m].duration_s
                e += 1
            yellow[i] = max(yellow[i], run)
            red = 0.0
            for f in range(e, e + m):
                state = phases[f % m].state
                if state[i] not in "ru" or any(state[j] in GREEN_CHARS for j in vehicle):
                    break
                red += phases[f % m].duration_s
            all_red[i] = max(all_red[i], min(red, ALL_RED_RANGE_S[1]))
    longest = max(yellow)
    if longest <= 0:
        return None
    for i in range(n):
        if not inter.links[i].is_pedestrian and yellow[i] <= 0:
            yellow[i] = longest
    return tuple(yellow), tuple(all_red)


def signal_timing(intersection: Intersection, config: ShieldConfig) -> SignalTiming:
    inter = intersection
    width = intersection_width_m(inter)
    copied = program_change_intervals(inter) if config.timing is TimingProfile.PROGRAM else None
    speeds = [a.speed_mps for a in inter.approaches] or [13.89]
    yellow, all_red = [], []
    for link in inter.links:
        if link.is_pedestrian:
            yellow.append(0.0)
            all_red.append(config.step_length_s)
            continue
        v = inter.approaches[link.approach].speed_mps if link.approach is not None else max(speeds)
        if copied is not None:  # the program's own change intervals
            yellow.append(copied[0][link.index])
            all_red.append(copied[1][link.index])
            continue
        yellow.append(config.yellow_s if config.yellow_s is not None else ite_yellow_s(v))
        all_red.append(
            config.all_red_s if config.all_red_s is not None else ite_all_red_s(width, v)
        )
    clearance = tuple(
        ped_clearance_s(c.length_m, config.ped_clearance_speed_mps) for c in inter.crosswalks
    )
    return SignalTiming(tuple(yellow), tuple(all_red), clearance, width)


@dataclass(frozen=True, slots=True)
class ChangeInterval:
    """How to go from one green state to another (crossing links taken as red before)."""

    yellow: str
    all_red: str
    yellow_s: float  # 0: nothing loses green, the new green can start at once
    all_red_s: float  # 0: no gaining green conflicts with one that ended
    ending: tuple[int, ...]  # links that show yellow (losing green, or losing priority)


def change_interval(
    inter: Intersection, before: str, after: str, timing: SignalTiming, config: ShieldConfig
) -> ChangeInterval:
    """Yellow and all-red states between two greens (I2, I3).

    A vehicle link losing green shows yellow. So does one that keeps a permissive green but
    loses priority to a conflicting link that gains it (a protected left turning permissive:
    MUTCD's yellow arrow), which then goes red and back to 'g'. Links gaining green stay
    red until the new green. A WALK kept in both stays WALK (callers overlay it).

    A change that would be a yellow trap (a permissive green ends while a conflicting priority
    green runs on, :func:`~crosslight.control.actions.is_yellow_trap`) re-clears that priority
    green instead: it shows yellow and red with the ending link, then green again. Action sets
    allow such a change only where an action could not be left otherwise.
    """
    n = inter.n_links
    ped = [link.is_pedestrian for link in inter.links]
    walk_before = [ped[i] and before[i] == "G" for i in range(n)]
    gains_priority = [after[i] == "G" and before[i] != "G" for i in range(n)]
    losing = [not ped[i] and before[i] in "Gg" and after[i] == "r" for i in range(n)]
    demoted = [
        not ped[i]
        and before[i] == "G"
        and after[i] == "g"
        and any(gains_priority[j] and inter.foes[i][j] for j in range(n))
        for i in range(n)
    ]
    trapped = [losing[i] and before[i] == "g" for i in range(n)]
    recleared = [
        not ped[i]
        and before[i] == "G"
        and after[i] == "G"
        and any(trapped[j] and inter.foes[j][i] for j in range(n))
        for i in range(n)
    ]
    demoted = [demoted[i] or recleared[i] for i in range(n)]
    ending = [losing[i] or demoted[i] for i in range(n)]
    gaining = [
        demoted[i]
        or (after[i] in "Gg" and before[i] not in "Gg")
        or (ped[i] and after[i] == "G" and not walk_before[i])
        for i in range(n)
    ]
    yellow, all_red = [], []
    for i in range(n):
        if ped[i]:
            c = "G" if walk_before[i] and after[i] == "G" else "r"
            yellow.append(c)
            all_red.append(c)
        elif ending[i]:
            yellow.append("y")
            all_red.append("r")
        elif before[i] in "Gg" and after[i] in "Gg":
            c = "G" if before[i] == "G" and after[i] == "G" else "g"
            yellow.append(c)
            all_red.append(c)
        else:
            yellow.append("r")
            all_red.append("r")
    cleared = [ending[i] or (walk_before[i] and after[i] != "G") for i in range(n)]
    conflicting = [
        i for i in range(n) if cleared[i] and any(gaining[j] and inter.foes[i][j] for j in range(n))
    ]
    ends = tuple(i for i in range(n) if ending[i])
    y = max((timing.yellow_s[i] for i in ends), default=0.0)
    r = max((timing.all_red_s[i] for i in conflicting), default=0.0)
    return ChangeInterval(
        "".join(yellow),
        "".join(all_red),
        config.steps(y),
        config.steps(r) if conflicting else 0.0,
        ends,
    )
