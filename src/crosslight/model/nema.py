"""A NEMA dual-ring program (``<tlLogic type="NEMA">``) as the cycle of states it shows.

SUMO's NEMA logic (``netconvert --tls.default-type NEMA``, or a program written by hand)
lists ring phases, not signal states: each ``<phase name="N">`` greens the movements of one
NEMA phase (1-8), two rings (``ring1``, ``ring2``) run at once, and a barrier
(``barrier2Phases``, ``barrierPhases``) ends each half of the cycle in both rings together.
What the intersection shows is one phase of each ring, joined. Everything in crosslight that
reads the network's own program as a cycle (the phases an action set takes, SUMO's actuated
program on the same phases, the report) needs that cycle:

- in each half of the cycle (before and after the first barrier) the k-th phase of ring 1
  runs with the k-th phase of ring 2 (a ring with fewer phases in that half keeps its last:
  phase 2 with 5 and then with 6 where ring 1 has no phase 1);
- a joined state shows a link green when either ring's phase does;
- between two joined greens, the crosswalks whose WALK ends turn red first for 5 s while the
  vehicles keep their green (netconvert's crossing clearance), then the links that stop show
  yellow for the longest ``yellow`` of the phases that end and red for their longest
  ``red`` (SUMO's NEMA attributes); links green in both keep their green, except a
  protected turn that becomes permissive, which clears like a stop (its foes start).

Pure functions: nothing here reads a file or knows SUMO.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from crosslight.model.topology import ProgramPhase

DEFAULT_YELLOW_S = 3.0  # netconvert's --tls.nema.yellow
DEFAULT_RED_S = 2.0  # netconvert's --tls.nema.red
CROSSING_CLEARANCE_S = 5.0  # netconvert's --tls.crossing-clearance.time
_GREEN = "Gg"
_RANK = {"G": 3, "g": 2, "s": 1}  # which ring's letter a joined state shows


@dataclass(frozen=True)
class RingPhase:
    """One ``<phase>`` of a NEMA program."""

    name: int
    state: str
    duration_s: float  # what the phase runs for at most (SUMO's maxDur, else its duration)
    yellow_s: float = DEFAULT_YELLOW_S
    red_s: float = DEFAULT_RED_S


def _ring(text: str | None) -> list[int]:
    return [n for n in (int(x) for x in (text or "").split(",") if x.strip()) if n > 0]


def _halves(ring: list[int], barrier: set[int]) -> list[list[int]]:
    """The ring's phases before and after its first barrier phase."""
    for k, name in enumerate(ring):
        if name in barrier:
            return [ring[: k + 1], ring[k + 1 :]]
    return [ring, []]


def _joined(a: str, b: str) -> str:
    return "".join(
        x if _RANK.get(x, 0) >= _RANK.get(y, 0) else y for x, y in zip(a, b, strict=True)
    )


def nema_cycle(
    phases: Sequence[RingPhase], params: Mapping[str, str], pedestrian: frozenset[int] = frozenset()
) -> tuple[ProgramPhase, ...] | None:
    """The cycle of states a NEMA program shows (module docstring); ``None`` where its rings
    cannot be read (no ``ring1``/``ring2``, a phase they name missing, states of different
    lengths): the caller keeps the phases as listed. ``pedestrian``: the crossing links,
    which go to red at once where their WALK ends (a crosswalk has no yellow)."""
    by_name = {p.name: p for p in phases}
    try:
        rings = [_ring(params.get("ring1")), _ring(params.get("ring2"))]
        barrier = set(_ring(params.get("barrier2Phases")))
    except ValueError:
        return None
    names = {n for ring in rings for n in ring}
    if not all(rings) or not names <= by_name.keys():
        return None
    if len({len(p.state) for p in phases}) != 1:
        return None
    greens: list[tuple[RingPhase, ...]] = []
    halves = [_halves(ring, barrier) for ring in rings]
    for half in (0, 1):
        parts = [h[half] for h in halves if h[half]]
        for k in range(max((len(p) for p in parts), default=0)):
            pair = tuple(by_name[p[min(k, len(p) - 1)]] for p in parts)
            if not greens or greens[-1] != pair:
                greens.append(pair)
    if len(greens) < 2:
        return tuple(ProgramPhase(_state(g), _duration(g)) for g in greens) or None
    cycle: list[ProgramPhase] = []
    for k, now in enumerate(greens):
        after = greens[(k + 1) % len(greens)]
        state, next_state = _state(now), _state(after)
        cycle.append(ProgramPhase(state, _duration(now)))
        ending = [p for p in now if p not in after]
        walk_ends = {i for i in pedestrian if state[i] in _GREEN and next_state[i] not in _GREEN}
        if walk_ends:  # the crossings clear while the vehicles keep their green
            state = "".join("r" if i in walk_ends else c for i, c in enumerate(state))
            cycle.append(ProgramPhase(state, CROSSING_CLEARANCE_S))
        yellow = "".join(
            c if _continues(c, n) else ("y" if c in _GREEN else "r")
            for c, n in zip(state, next_state, strict=True)
        )
        if yellow == state:  # nothing stops: one green runs into the next
            continue
        cycle.append(ProgramPhase(yellow, max((p.yellow_s for p in ending), default=0.0)))
        red = max((p.red_s for p in ending), default=0.0)
        if red > 0:
            cycle.append(ProgramPhase(yellow.replace("y", "r"), red))
    return tuple(cycle)


def _continues(now: str, then: str) -> bool:
    """A green that runs on into the next green without a yellow: not one that loses its
    priority (a protected turn becoming permissive must clear first, as its foes start)."""
    return now in _GREEN and then in _GREEN and not (now == "G" and then == "g")


def _state(pair: tuple[RingPhase, ...]) -> str:
    state = pair[0].state
    for phase in pair[1:]:
        state = _joined(state, phase.state)
    return state


def _duration(pair: tuple[RingPhase, ...]) -> float:
    return max(p.duration_s for p in pair)
