"""Controllers run by SUMO itself: the network's own static programs (``sumo-static``) and
SUMO's built-in ``actuated`` (gap-based) and ``delay_based`` programs (``sumo-actuated``,
``sumo-delay``) on the same phases.

SUMO's actuated logic (``MSActuatedTrafficLightLogic``) builds its induction loops itself for
programs loaded from additional files, ``detector-gap`` seconds of travel upstream of each
stop line, and extends a green while the time gap between vehicles passing them stays below
``max-gap``; ``delay_based`` (after Oertel & Wagner 2011) builds lane-area detectors over
``detectorRange`` metres and extends while the approaching vehicles' time loss exceeds
``minTimeloss``. Neither detects pedestrians: SUMO's support for crossings in these programs
is netconvert's layout for actuated lights (what ``netconvert --tls.default-type actuated``
writes), which is used here: the green that shows WALK is an actuated phase with a minimum of
at least the WALK time, followed by the fixed crossing-clearance phase with the same vehicle
greens; yellow and all-red phases keep their fixed durations. So WALK comes with every cycle
of its phase (pedestrian recall), never on request. A crosswalk no phase of the program
gives WALK (netconvert's program for some mid-block signals: green, yellow, all-red) gets a
fixed WALK phase of its own after the program's all-red, and its clearance
(:func:`program_with_walks`); ``sumo-static`` runs the program as written.
"""

from __future__ import annotations

import html
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from crosslight.control.base import Observation, SumoProgram
from crosslight.errors import ConfigError
from crosslight.model.topology import Intersection, NetworkModel, ProgramPhase
from crosslight.model.traffic_engineering import ped_clearance_s

if TYPE_CHECKING:
    from crosslight.control.actions import ActionSet


class _RunBySumo:
    """The Controller protocol for programs SUMO runs itself: Python never decides."""

    drives_signals = False

    def reset(self, network: NetworkModel, action_sets: Mapping[str, ActionSet], seed: int) -> None:
        del network, action_sets, seed

    def decide(self, time: float, observations: Mapping[str, Observation]) -> Mapping[str, int]:
        del time, observations
        return {}

    def end_day(self) -> None:
        return None


class SumoStatic(_RunBySumo):
    """The programs netconvert wrote into the network, run as written: no decisions from
    Python. Static on most networks; SUMO's actuated (or NEMA) logic where the network's
    lights are of that type (``netconvert --tls.default-type actuated``)."""

    name = "sumo-static"
    program = SumoProgram()


@dataclass(frozen=True)
class SumoAdaptiveSettings:
    """Phase bounds and detector parameters of SUMO's own adaptive programs.

    ``min_dur_s``/``max_dur_s``: netconvert's defaults (``--tls.min-dur`` 5, ``--tls.max-dur``
    50); a phase with WALK lasts at least ``min_walk_s`` (MUTCD §4E.06). ``max_gap_s``,
    ``detector_gap_s``, ``passing_time_s``: SUMO's actuated defaults (3, 2, 1.9 s).
    ``detector_range_m``, ``min_time_loss_s``: SUMO's delay_based defaults (100 m, 1 s).
    """

    min_dur_s: float = 5.0
    max_dur_s: float = 50.0
    min_walk_s: float = 7.0
    max_gap_s: float = 3.0
    detector_gap_s: float = 2.0
    passing_time_s: float = 1.9
    detector_range_m: float = 100.0
    min_time_loss_s: float = 1.0

    def __post_init__(self) -> None:
        if not 0 < self.min_dur_s <= self.max_dur_s:
            raise ConfigError("SUMO adaptive programs need 0 < min_dur_s <= max_dur_s")


Kind = Literal["actuated", "delay_based"]


def _is_ped(intersection: Intersection, i: int) -> bool:
    return intersection.links[i].is_pedestrian if i < intersection.n_links else False


def _vehicle_part(intersection: Intersection, state: str) -> str:
    return "".join(c for i, c in enumerate(state) if not _is_ped(intersection, i))


def _phase_bounds(
    intersection: Intersection, phases: tuple[ProgramPhase, ...], k: int, s: SumoAdaptiveSettings
) -> tuple[float, float] | None:
    """(minDur, maxDur) for an actuated green phase, None for a fixed one."""
    phase = phases[k]
    if not phase.is_green:
        return None
    prev = phases[k - 1] if k > 0 else phases[-1]
    walk = any(c == "G" and _is_ped(intersection, i) for i, c in enumerate(phase.state))
    prev_walk = any(c == "G" and _is_ped(intersection, i) for i, c in enumerate(prev.state))
    if (
        len(phases) > 1
        and prev.is_green
        and prev_walk
        and not walk
        and _vehicle_part(intersection, prev.state) == _vehicle_part(intersection, phase.state)
    ):
        return None  # the pedestrian clearance after a WALK phase: fixed, as netconvert does
    low = max(s.min_dur_s, s.min_walk_s) if walk else s.min_dur_s
    return low, max(low, s.max_dur_s)


# the red clearance before an added WALK where the program has no all-red phase to follow
ADDED_ALL_RED_S = 2.0


def _vehicles_red(intersection: Intersection, state: str) -> bool:
    return all(c in "rR" for i, c in enumerate(state) if not _is_ped(intersection, i))


def _vehicles_clearing(intersection: Intersection, phase: ProgramPhase) -> bool:
    """A yellow in which no vehicle link is green: all of them yellow or red."""
    vehicle = [c for i, c in enumerate(phase.state) if not _is_ped(intersection, i)]
    return "y" in "".join(vehicle).lower() and all(c in "yYrR" for c in vehicle)


def unserved_crosswalks(intersection: Intersection) -> tuple[int, ...]:
    """The crosswalks no phase of the network's own program gives WALK (netconvert writes
    such programs for some mid-block signals: green, yellow, all-red, and again)."""
    phases = intersection.program
    return tuple(
        c.index
        for c in intersection.crosswalks
        if c.links and not any(all(p.state[i] == "G" for i in c.links) for p in phases)
    )


def program_with_walks(
    intersection: Intersection, settings: SumoAdaptiveSettings
) -> tuple[tuple[ProgramPhase, int | None], ...]:
    """The program's phases, each with its index in the program (None: added, and fixed, as
    no detector would extend it), with a pedestrian phase added for the crosswalks none of
    them gives WALK: after the first phase that holds every vehicle red (else after a
    yellow that ends every vehicle green, with an all-red of :data:`ADDED_ALL_RED_S`; else
    nowhere), WALK on those crosswalks for the WALK time, then their clearance (the
    crossing's length at the MUTCD walking speed) with everything red."""
    phases = intersection.program
    marked: list[tuple[ProgramPhase, int | None]] = [(p, k) for k, p in enumerate(phases)]
    unserved = unserved_crosswalks(intersection)
    if not unserved:
        return tuple(marked)
    at = next((k for k, p in enumerate(phases) if _vehicles_red(intersection, p.state)), None)
    own_all_red = at is None  # then after a yellow that ends every vehicle green
    if at is None:
        at = next((k for k, p in enumerate(phases) if _vehicles_clearing(intersection, p)), None)
    if at is None:  # nowhere to stop every vehicle safely: the program as it is
        return tuple(marked)
    red = "r" * len(phases[at].state)
    added: list[tuple[ProgramPhase, int | None]] = (
        [(ProgramPhase(red, ADDED_ALL_RED_S), None)] if own_all_red else []
    )
    walk = list(red)
    crosswalks = [intersection.crosswalks[c] for c in unserved]
    for crosswalk in crosswalks:
        for i in crosswalk.links:
            walk[i] = "G"
    clearance = max(ped_clearance_s(c.length_m) for c in crosswalks)
    added += [
        (ProgramPhase("".join(walk), settings.min_walk_s), None),
        (ProgramPhase(red, round(clearance)), None),
    ]
    return (*marked[: at + 1], *added, *marked[at + 1 :])


def _quoteattr(text: str) -> str:
    """An XML attribute value in double quotes (html.escape: no urllib/ssl import on start)."""
    return '"' + html.escape(text, quote=True) + '"'


def tl_logic_xml(
    intersection: Intersection, kind: Kind, program_id: str, settings: SumoAdaptiveSettings
) -> str:
    """One ``<tlLogic>`` of ``kind`` with the intersection's own phases (module docstring)."""
    phases = intersection.program
    if not phases:
        raise ConfigError(f"traffic light {intersection.id!r} has no program to adapt")
    s = settings
    if kind == "actuated":
        params = {
            "max-gap": s.max_gap_s,
            "detector-gap": s.detector_gap_s,
            "passing-time": s.passing_time_s,
        }
    else:
        params = {"detectorRange": s.detector_range_m, "minTimeloss": s.min_time_loss_s}
    q = _quoteattr
    lines = [
        f'    <tlLogic id={q(intersection.id)} type={q(kind)} programID={q(program_id)} offset="0">'
    ]
    for key, value in params.items():
        lines.append(f'        <param key={q(key)} value="{value:g}"/>')
    for phase, k in program_with_walks(intersection, s):
        bounds = None if k is None else _phase_bounds(intersection, phases, k, s)
        if bounds is None:
            lines.append(f'        <phase duration="{phase.duration_s:g}" state={q(phase.state)}/>')
        else:
            low, high = bounds
            duration = min(high, max(low, phase.duration_s))
            lines.append(
                f'        <phase duration="{duration:g}" state={q(phase.state)}'
                f' minDur="{low:g}" maxDur="{high:g}"/>'
            )
    lines.append("    </tlLogic>")
    return "\n".join(lines)


class SumoAdaptive(_RunBySumo):
    """SUMO's own ``actuated`` or ``delay_based`` programs on every traffic light.

    ``prepare(network, out_dir)`` writes the additional file (it depends on the network) and
    sets ``program``; the runner calls it before starting SUMO.
    """

    def __init__(self, kind: Kind, settings: SumoAdaptiveSettings | None = None) -> None:
        if kind not in ("actuated", "delay_based"):
            raise ConfigError(f"unknown SUMO program type {kind!r}")
        self.kind: Kind = kind
        self.name = "sumo-actuated" if kind == "actuated" else "sumo-delay"
        self.program_id = f"crosslight-{'actuated' if kind == 'actuated' else 'delay'}"
        self.settings = settings or SumoAdaptiveSettings()
        self.program = SumoProgram(program_id=self.program_id)

    def additional_xml(self, network: NetworkModel) -> str:
        body = "\n".join(
            tl_logic_xml(network[tls], self.kind, self.program_id, self.settings)
            for tls in network.ids
        )
        return f"<additional>\n{body}\n</additional>\n"

    def prepare(self, network: NetworkModel, out_dir: Path) -> SumoProgram:
        out_dir.mkdir(parents=True, exist_ok=True)
        path = out_dir / f"{self.name}.add.xml"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(self.additional_xml(network))
        tmp.replace(path)
        self.program = SumoProgram(additional=(path,), program_id=self.program_id)
        return self.program
