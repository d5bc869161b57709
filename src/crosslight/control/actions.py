"""Action sets: the green signal states a controller may choose, and which may follow which.

An :class:`Action` is one green signal state over all links of an intersection ('G' priority
green, 'g' permissive green that must yield, 'r' red; crossing links 'G' = WALK). An
:class:`ActionSet` adds the transition table (docs/safety.md I7, the paper's section IV-E.1).

- ``+`` intersections get the dual-ring NEMA structure of the paper's Fig. 2 with 4, 6 or 8
  actions (numbering and transition tables in ``docs/transitions.md``).
- Any other shape (or ``n_actions=None``) uses the green phases of the intersection's own
  SUMO program: "our solution can be applied to any shape of intersections" (section IV-C).

Every set is *lane-aware*: a phase greens either all movements of an approach lane or none
(:func:`partial_lanes`). A lane carrying left and through traffic discharges only when the
movement of its head vehicle is green, so a protected-left phase over a shared lane moves
nothing whenever the head vehicle goes straight. Traffic engineering runs protected-only
lefts only from exclusive left lanes; on a shared lane the left runs permissive inside the
through phase. So NEMA sets drop their protected-left phases on an axis with a shared left
lane, and program phases that green part of a lane are completed (the rest of the lane made
permissive where nothing conflicting is green) or trimmed (that lane's greens made red); an
approach left with no full-lane green gets a split phase of its own.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass

from crosslight.errors import ConfigError
from crosslight.model.topology import Intersection, Shape, Turn

GREEN = "Gg"

# NEMA names and legal successors (0-based, excluding "extend"); docs/transitions.md is the
# same table in the paper's 1-based a1..a8 numbering, and a unit test keeps them equal.
NEMA_NAMES: dict[int, tuple[str, ...]] = {
    4: ("NS-lefts", "NS-through", "EW-lefts", "EW-through"),
    6: (
        "N-left+through",
        "S-left+through",
        "NS-through",
        "E-left+through",
        "W-left+through",
        "EW-through",
    ),
    8: (
        "NS-lefts",
        "N-left+through",
        "S-left+through",
        "NS-through",
        "EW-lefts",
        "E-left+through",
        "W-left+through",
        "EW-through",
    ),
}
NEMA_SUCCESSORS: dict[int, tuple[tuple[int, ...], ...]] = {
    4: ((1,), (2, 3), (3,), (0, 1)),
    6: ((2, 3, 4, 5), (2, 3, 4, 5), (3, 4, 5), (5, 0, 1, 2), (5, 0, 1, 2), (0, 1, 2)),
    8: (
        (1, 2, 3),
        (3, 5, 6, 7),
        (3, 5, 6, 7),
        (4, 5, 6, 7),
        (5, 6, 7),
        (7, 1, 2, 3),
        (7, 1, 2, 3),
        (0, 1, 2, 3),
    ),
}

# Movements of each NEMA action: (approach compass, "L" protected left | "T" through+right).
_MOVES: dict[str, tuple[tuple[str, str], ...]] = {
    "NS-lefts": (("N", "L"), ("S", "L")),
    "NS-through": (("N", "T"), ("S", "T")),
    "N-left+through": (("N", "L"), ("N", "T")),
    "S-left+through": (("S", "L"), ("S", "T")),
    "EW-lefts": (("E", "L"), ("W", "L")),
    "EW-through": (("E", "T"), ("W", "T")),
    "E-left+through": (("E", "L"), ("E", "T")),
    "W-left+through": (("W", "L"), ("W", "T")),
}
_OPPOSITE = {"N": "S", "S": "N", "E": "W", "W": "E"}


@dataclass(frozen=True, slots=True)
class Action:
    """One green: the signal state shown while this action is served."""

    name: str
    green: str

    def __post_init__(self) -> None:
        bad = set(self.green) - set("Ggr")
        if bad:
            raise ConfigError(f"action {self.name!r}: state {self.green!r} has {sorted(bad)}")


@dataclass(frozen=True)
class ActionSet:
    """The actions of one intersection and which may directly follow which (I7).

    ``allowed[a][b]``: action ``b`` may follow ``a``; ``allowed[a][a]`` is always true and
    means "extend the current green". ``note`` says why a requested NEMA set fell back to the
    program's phases, or which priority greens of the program were made permissive.
    """

    name: str
    actions: tuple[Action, ...]
    allowed: tuple[tuple[bool, ...], ...]
    note: str = ""

    def __post_init__(self) -> None:
        n = len(self.actions)
        if n == 0:
            raise ConfigError(f"action set {self.name!r} is empty")
        if len(self.allowed) != n or any(len(row) != n for row in self.allowed):
            raise ConfigError(f"action set {self.name!r}: transition table is not {n}x{n}")
        if not all(self.allowed[a][a] for a in range(n)):
            raise ConfigError(f"action set {self.name!r}: extending an action must be allowed")
        if len({len(a.green) for a in self.actions}) != 1:
            raise ConfigError(f"action set {self.name!r}: states of different lengths")

    def __len__(self) -> int:
        return len(self.actions)

    def successors(self, a: int) -> tuple[int, ...]:
        """Actions that may follow ``a``, including ``a`` itself (extend)."""
        return tuple(b for b, ok in enumerate(self.allowed[a]) if ok)

    def index(self, name: str) -> int:
        for i, action in enumerate(self.actions):
            if action.name == name:
                return i
        raise KeyError(name)


def build_action_set(intersection: Intersection, n_actions: int | None) -> ActionSet:
    """The action set of one intersection: NEMA 4/6/8 for a ``+``, else its own program."""
    if n_actions is None:
        return program_action_set(intersection)
    if n_actions not in NEMA_NAMES:
        raise ConfigError(f"n_actions must be 4, 6, 8 or None, not {n_actions}")
    if intersection.shape is not Shape.PLUS:
        return program_action_set(
            intersection,
            note=f"nema-{n_actions} needs a '+' intersection, this is {intersection.shape.value!r}",
        )
    nema, why = _nema_action_set(intersection, n_actions)
    if nema is not None:
        nema = _drop_unusable_lefts(intersection, nema)
    if nema is None:
        return program_action_set(intersection, note=f"nema-{n_actions} not applicable: {why}")
    problems = check_action_set(intersection, nema)
    if problems:
        return program_action_set(
            intersection, note=f"nema-{n_actions} not applicable: {'; '.join(problems[:3])}"
        )
    return nema


def _nema_action_set(inter: Intersection, n: int) -> tuple[ActionSet | None, str]:
    by_compass: dict[str, int] = {}
    for approach in inter.approaches:
        if approach.compass in by_compass:
            return None, f"two approaches come from {approach.compass}"
        by_compass[approach.compass] = approach.index
    if set(by_compass) != set("NESW"):
        return None, f"approaches from {''.join(sorted(by_compass))}, need N, E, S and W"
    links: dict[tuple[str, str], list[int]] = {}  # (compass, "S"|"R"|"L") -> link indices
    for link in inter.links:
        if link.turn is None or link.approach is None:
            continue
        compass = inter.approaches[link.approach].compass
        # "L": the turn across the oncoming traffic (a right turn in left-hand traffic),
        # U-turns with it; "R": the kerb-side turn
        kind = {Turn.STRAIGHT: "S", inter.near_turn: "R"}.get(link.turn, "L")
        links.setdefault((compass, kind), []).append(link.index)
    actions = []
    for name in NEMA_NAMES[n]:
        chars = ["r"] * inter.n_links
        moves = _MOVES[name]
        for compass, move in moves:
            if move == "L":
                for i in links.get((compass, "L"), []):
                    chars[i] = "G"
            else:
                for i in links.get((compass, "S"), []):
                    chars[i] = "G"
                for i in links.get((compass, "R"), []):
                    chars[i] = "g"  # right turns yield to the parallel WALK
                # both throughs of an axis: the lefts run permissive, yielding (Fig. 2)
                if (_OPPOSITE[compass], "T") in moves and (compass, "L") not in moves:
                    for i in links.get((compass, "L"), []):
                        chars[i] = "g"
        _add_walks(inter, chars)
        actions.append(Action(name, "".join(chars)))
    # an action with nothing to serve (no turn to protect on its axis) is dropped later
    serving = [a.green for a in actions if _vehicle_green(inter, a.green)]
    if len(set(serving)) != len(serving):
        return None, "some NEMA actions coincide (missing movements)"
    allowed = tuple(tuple(b == a or b in NEMA_SUCCESSORS[n][a] for b in range(n)) for a in range(n))
    return ActionSet(f"nema-{n}", tuple(actions), allowed), ""


def lane_links(intersection: Intersection) -> dict[str, tuple[int, ...]]:
    """Vehicle signal links by the approach lane they leave from, in link order."""
    lanes: dict[str, list[int]] = {}
    for link in intersection.links:
        if not link.is_pedestrian:
            lanes.setdefault(link.from_lane, []).append(link.index)
    return {lane: tuple(links) for lane, links in lanes.items()}


def partial_lanes(intersection: Intersection, green: str) -> list[str]:
    """Lanes some but not all of whose movements ``green`` shows green.

    Such a lane is blocked whenever its head vehicle wants a movement that is red: the phase
    cannot be relied on to discharge it.
    """
    found = []
    for lane, links in lane_links(intersection).items():
        lit = [green[i] in GREEN for i in links]
        if any(lit) and not all(lit):
            found.append(lane)
    return found


def _is_left(inter: Intersection, turn: Turn | None) -> bool:
    """A turn across the oncoming traffic (or a U-turn): what a protected "left" serves."""
    return turn is not None and turn in (inter.far_turn, Turn.UTURN)


def shared_left_lanes(intersection: Intersection) -> dict[int, list[str]]:
    """Per approach index: its lanes carrying a left (or U) turn *and* a through or right."""
    shared: dict[int, list[str]] = {}
    for lane, links in lane_links(intersection).items():
        turns = [intersection.links[i].turn for i in links]
        if any(_is_left(intersection, t) for t in turns) and not all(
            _is_left(intersection, t) for t in turns
        ):
            approach = intersection.links[links[0]].approach
            if approach is not None:
                shared.setdefault(approach, []).append(lane)
    return shared


def _drop_unusable_lefts(inter: Intersection, nema: ActionSet) -> ActionSet | None:
    """The NEMA set without its protected-left phases over shared lanes, and without those
    that green no vehicle at all (an axis with no left turn: banned, or every turn of a
    left-hand network's approach is a kerb-side one). Before, such a phase showed all red.

    A removed action's place in the cycle is bridged: a transition a -> r -> b (through any
    chain of removed actions) becomes a -> b, unless that is a yellow trap.
    """
    shared_lane = [k for k, a in enumerate(nema.actions) if partial_lanes(inter, a.green)]
    empty = [k for k, a in enumerate(nema.actions) if not _vehicle_green(inter, a.green)]
    removed = sorted({*shared_lane, *empty})
    if not removed:
        return nema
    keep = [k for k in range(len(nema)) if k not in removed]
    if len(keep) < 2:
        return None
    n = len(nema)

    def reachable(a: int) -> set[int]:
        seen: set[int] = set()
        todo = [b for b in range(n) if nema.allowed[a][b] and b != a]
        while todo:
            b = todo.pop()
            if b in seen:
                continue
            seen.add(b)
            if b in removed:
                todo.extend(c for c in range(n) if nema.allowed[b][c] and c != b)
        return seen

    greens = [nema.actions[k].green for k in keep]
    allowed = tuple(
        tuple(
            a == b
            or (keep[b] in reachable(keep[a]) and not is_yellow_trap(inter, greens[a], greens[b]))
            for b in range(len(keep))
        )
        for a in range(len(keep))
    )
    turns = "right turns (left-hand traffic)" if inter.lefthand else "left turns"
    notes = []
    if shared_lane:
        shared = shared_left_lanes(inter)
        sides = sorted({inter.approaches[ap].compass for ap in shared})
        dropped = ", ".join(nema.actions[k].name for k in shared_lane)
        notes.append(
            f"{turns} share a lane with the through on {''.join(sides)}: "
            f"{dropped} dropped, {turns.split(maxsplit=1)[0]}s permissive in the through phase"
        )
    if empty:
        dropped = ", ".join(nema.actions[k].name for k in empty)
        notes.append(f"{dropped} dropped: no {turns.split(maxsplit=1)[0]} turn to protect")
    note = "; ".join(notes)
    return ActionSet(nema.name, tuple(nema.actions[k] for k in keep), allowed, note)


def _add_walks(inter: Intersection, chars: list[str]) -> None:
    """WALK on every crosswalk no priority green crosses, if some through movement runs.

    That is the crosswalk parallel to the green throughs: people crossing the north leg walk
    east-west beside the EW throughs; turning vehicles into it are permissive ('g').
    """
    priority = [i for i, c in enumerate(chars) if c == "G"]
    if not any(inter.links[i].turn is Turn.STRAIGHT for i in priority):
        return
    for crosswalk in inter.crosswalks:
        if all(not inter.foes[p][v] for p in crosswalk.links for v in priority):
            for p in crosswalk.links:
                chars[p] = "G"


def program_action_set(intersection: Intersection, note: str = "") -> ActionSet:
    """The distinct green phases of the network's own static program (section IV-C).

    Phases with the same vehicle state (netconvert's WALK and crossing-clearance phases) are
    one action with the union of their WALKs. A priority green the program gives against a
    conflicting priority green or WALK is made permissive ('g'): SUMO's junction logic then
    decides who yields, and I1 holds. Transitions: all, except "yellow traps" (I7).
    """
    inter = intersection
    notes = [note] if note else []
    merged: dict[str, list[str]] = {}
    order: list[str] = []
    stopped: set[int] = set()
    for phase in inter.program:
        if not phase.is_green or len(phase.state) != inter.n_links:
            continue
        chars = [_normalise(c) for c in phase.state]
        for i in _stops_without_priority(inter, phase.state):
            chars[i] = "r"  # served as a plain green it would not stop first: red here
            stopped.add(i)
        for i, link in enumerate(inter.links):
            if link.is_pedestrian and chars[i] == "g":
                chars[i] = "G"
        vehicle_key = "".join(
            c for c, link in zip(chars, inter.links, strict=True) if not link.is_pedestrian
        )
        if vehicle_key not in merged:
            merged[vehicle_key] = chars
            order.append(vehicle_key)
        else:
            kept = merged[vehicle_key]
            for i, c in enumerate(chars):
                if c == "G" and inter.links[i].is_pedestrian:
                    kept[i] = "G"
    greens: list[str] = []
    completed: list[int] = []
    trimmed: list[int] = []
    for key in order:
        chars = merged[key]
        demoted = _demote_conflicts(inter, chars)
        if demoted:
            notes.append(f"program priority greens made permissive: links {demoted}")
        had_vehicle_green = _vehicle_green(inter, chars)
        done, cut = _complete_lanes(inter, chars)
        completed += done
        trimmed += cut
        if had_vehicle_green and not _vehicle_green(inter, chars):
            continue  # a phase for part of a shared lane only (e.g. a left-turn clearance)
        state = "".join(chars)
        if state not in greens:
            greens.append(state)
    if not any(phase.is_green for phase in inter.program):
        raise ConfigError(
            f"traffic light {inter.id!r} has no green phase in its program: no action set"
        )
    if stopped:
        notes.append(
            f"turns after a stop ('s') left red where they and a green each give way to the "
            f"other: links {sorted(stopped)}"
        )
    greens = _drop_redundant_walk_only(inter, greens)
    for approach, state in _split_phases(inter, greens):
        greens.append(state)
        notes.append(f"split phase added for approach {approach}")
    walk_only = _cover_crosswalks(inter, greens)
    if walk_only:
        notes.append(f"pedestrian-only phase added for crosswalks {walk_only}")
    if completed:
        notes.append(f"lanes completed: links {sorted(set(completed))} made permissive")
    if trimmed:
        notes.append(f"part-lane greens removed: links {sorted(set(trimmed))}")
    if not greens:
        raise ConfigError(
            f"traffic light {inter.id!r} has no green phase in its program: no action set"
        )
    actions = tuple(Action(f"phase-{k}", g) for k, g in enumerate(greens))  # k: dedup order
    allowed = tuple(
        tuple(a == b or not is_yellow_trap(inter, greens[a], greens[b]) for b in range(len(greens)))
        for a in range(len(greens))
    )
    if not _strongly_connected(allowed):
        # Some phase could not be left (or reached) without a yellow trap: every change is
        # allowed, a trap's priority green re-cleared (timing.change_interval).
        allowed = tuple(tuple(True for _ in greens) for _ in greens)
        notes.append(
            "some phase cannot be left without a yellow trap: every change allowed, the "
            "priority green that would run on is re-cleared (yellow, red, green again)"
        )
    return ActionSet("program", actions, allowed, "; ".join(notes))


def _vehicle_green(inter: Intersection, chars: Sequence[str]) -> bool:
    return any(
        c in GREEN and not link.is_pedestrian for c, link in zip(chars, inter.links, strict=True)
    )


def _complete_lanes(inter: Intersection, chars: list[str]) -> tuple[list[int], list[int]]:
    """Make every lane of ``chars`` all green or all red (module docstring).

    A red movement of a partly green lane turns permissive green ('g') when no green vehicle
    movement conflicts with it (yielding to a WALK is SUMO's crossing rule); otherwise the
    lane's greens turn red. Returns the links completed and the links trimmed.
    """
    completed: list[int] = []
    trimmed: list[int] = []
    by_lane = lane_links(inter)
    for lane in partial_lanes(inter, "".join(chars)):
        links = by_lane[lane]
        red = [i for i in links if chars[i] not in GREEN]
        ok = all(
            not (inter.foes[i][j] and chars[j] in GREEN and not inter.links[j].is_pedestrian)
            for i in red
            for j in range(inter.n_links)
        )
        if ok:
            for i in red:
                chars[i] = "g"
            completed += red
        else:
            for i in links:
                if chars[i] in GREEN:
                    chars[i] = "r"
                    trimmed.append(i)
    return completed, trimmed


def _drop_redundant_walk_only(inter: Intersection, greens: list[str]) -> list[str]:
    """Drop a phase that lost its vehicle greens to trimming when other phases serve its WALKs."""
    kept = list(greens)
    for state in greens:
        if _vehicle_green(inter, state):
            continue
        walks = [i for i, c in enumerate(state) if c == "G"]
        others = [g for g in kept if g != state]
        if others and all(any(g[i] == "G" for g in others) for i in walks):
            kept.remove(state)
    return kept


def _split_phases(inter: Intersection, greens: list[str]) -> list[tuple[str, str]]:
    """A phase per approach whose links no full-lane phase serves: all its lanes green.
    Returns (approach edge, state) pairs."""
    named: list[tuple[str, str]] = []
    for approach in inter.approaches:
        links = [
            link.index
            for link in inter.links
            if link.approach == approach.index and not link.is_pedestrian
        ]
        served = greens + [state for _edge, state in named]
        if not links or all(any(g[i] in GREEN for g in served) for i in links):
            continue
        chars = ["r"] * inter.n_links
        for i in links:
            chars[i] = "G"
        _demote_conflicts(inter, chars)
        _add_walks(inter, chars)
        for i, c in enumerate(chars):  # turning vehicles yield to the WALK they cross
            crossed = any(chars[j] == "G" and inter.foes[i][j] for j in range(inter.n_links))
            if c == "G" and not inter.links[i].is_pedestrian and crossed:
                chars[i] = "g"
        named.append((approach.edge, "".join(chars)))
    return named


def _cover_crosswalks(inter: Intersection, greens: list[str]) -> list[int]:
    """Give every crosswalk a WALK somewhere (in place): in the first phase where no priority
    vehicle green crosses it, else in a pedestrian-only phase. Returns the crosswalks that
    needed the pedestrian-only phase."""
    exclusive: list[int] = []
    for cw in inter.crosswalks:
        if any(g[p] == "G" for g in greens for p in cw.links):
            continue
        for k, g in enumerate(greens):
            if all(
                not (inter.foes[p][v] and g[v] == "G" and not inter.links[v].is_pedestrian)
                for p in cw.links
                for v in range(inter.n_links)
            ):
                chars = list(g)
                for p in cw.links:
                    chars[p] = "G"
                greens[k] = "".join(chars)
                break
        else:
            exclusive.append(cw.index)
    if exclusive:
        chars = ["r"] * inter.n_links
        for c in exclusive:
            for p in inter.crosswalks[c].links:
                chars[p] = "G"
        greens.append("".join(chars))
    return exclusive


def _stops_without_priority(inter: Intersection, state: str) -> list[int]:
    """The links a program shows 's' (go after stopping) together with an active foe that
    each gives way to the other. A stop sorts them out in SUMO, but an action set serves
    's' as a green without the stop ('g'), and two such greens both go (check_action_set)."""
    active = [i for i, c in enumerate(state) if c in "GgsoO"]
    return [
        i
        for i in active
        if state[i] == "s" and any(j != i and inter.neither_has_priority(i, j) for j in active)
    ]


def _normalise(c: str) -> str:
    # s = green after stopping, o/O = signal off (yield / priority): served as greens so the
    # shield never shows a dark signal (I8); u = red-yellow (about to go) is still red.
    return {"G": "G", "g": "g", "s": "g", "o": "g", "O": "G"}.get(c, "r")


def _demote_conflicts(inter: Intersection, chars: list[str]) -> list[int]:
    demoted = []
    for i in range(len(chars)):
        for j in range(i + 1, len(chars)):
            if chars[i] == "G" and chars[j] == "G" and inter.foes[i][j]:
                # the vehicle link yields (never the WALK); between vehicles the later one
                loser = i if inter.links[j].is_pedestrian else j
                if inter.links[loser].is_pedestrian:
                    continue  # two crossings never conflict in SUMO; leave it to the check
                chars[loser] = "g"
                demoted.append(loser)
    return demoted


def is_yellow_trap(inter: Intersection, before: str, after: str) -> bool:
    """A permissive green ends while a conflicting priority green goes on (I7, NTCIP 1202).

    The permissive left turner sees yellow and assumes the opposing through is stopping too,
    but it is not: the "yellow trap". Such transitions are never allowed.
    """
    for i, link in enumerate(inter.links):
        if link.is_pedestrian or before[i] != "g" or after[i] != "r":
            continue
        for j, other in enumerate(inter.links):
            if (
                not other.is_pedestrian
                and before[j] == "G"
                and after[j] == "G"
                and inter.foes[i][j]
            ):
                return True
    return False


def check_action_set(intersection: Intersection, action_set: ActionSet) -> list[str]:
    """Problems of an action set on an intersection; [] when it is safe and complete.

    Every action: the right length, no two conflicting priority greens (WALK counts as one;
    I1), no two conflicting greens of which neither has priority by the junction's right of
    way (each gives way to the other: SUMO then lets both go, and they collide), every lane
    all green or all red (lane-aware). Together: every vehicle link and every
    crossing link green in some action; no yellow-trap transition (I7); every action
    reachable from every other (I4: no phase with demand waits forever).
    """
    inter = intersection
    problems: list[str] = []
    n = inter.n_links
    for k, action in enumerate(action_set.actions):
        label = f"a{k + 1} {action.name!r}"
        if len(action.green) != n:
            problems.append(f"{label}: {len(action.green)} signals for {n} links")
            continue
        g = action.green
        for i in range(n):
            for j in range(i + 1, n):
                if g[i] == "G" and g[j] == "G" and inter.foes[i][j]:
                    problems.append(f"{label}: conflicting priority greens on links {i} and {j}")
                elif g[i] in GREEN and g[j] in GREEN and inter.neither_has_priority(i, j):
                    problems.append(
                        f"{label}: links {i} and {j} conflict and each gives way to the other "
                        "(the network never greens them together)"
                    )
        for lane in partial_lanes(inter, g):
            problems.append(f"{label}: greens only part of lane {lane}'s movements")
    if problems:
        return problems
    for link in inter.links:
        wanted = "G" if link.is_pedestrian else GREEN
        if not any(a.green[link.index] in wanted for a in action_set.actions):
            kind = "crossing" if link.is_pedestrian else "vehicle"
            problems.append(f"{kind} link {link.index} is green in no action")
    greens = [a.green for a in action_set.actions]
    for a in range(len(greens)):
        for b in range(len(greens)):
            if a != b and action_set.allowed[a][b] and is_yellow_trap(inter, greens[a], greens[b]):
                problems.append(f"a{a + 1} -> a{b + 1} is a yellow trap")
    if not _strongly_connected(action_set.allowed):
        problems.append("some action cannot be reached from some other")
    return problems


def _strongly_connected(allowed: Sequence[Sequence[bool]]) -> bool:
    n = len(allowed)

    def reach(forward: bool) -> set[int]:
        seen, todo = {0}, [0]
        while todo:
            a = todo.pop()
            for b in range(n):
                edge = allowed[a][b] if forward else allowed[b][a]
                if edge and b not in seen:
                    seen.add(b)
                    todo.append(b)
        return seen

    return len(reach(True)) == n and len(reach(False)) == n


def network_signature(intersection: Intersection, action_set: ActionSet) -> str:
    """A digest of what an agent's values at this intersection mean: its signal links
    (turn, approach, crosswalk of each), its driving side and its action set (the greens and
    the transitions). A saved policy is refused where the digest differs."""
    inter = intersection
    links = [
        (k.turn.value if k.turn is not None else "", k.approach, k.crosswalk) for k in inter.links
    ]
    content = [
        inter.lefthand,
        links,
        action_set.name,
        [a.green for a in action_set.actions],
        [list(row) for row in action_set.allowed],
    ]
    return hashlib.sha256(json.dumps(content).encode()).hexdigest()[:16]
