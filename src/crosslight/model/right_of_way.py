"""SUMO's own right-of-way data for every traffic-light link, read straight from a ``.net.xml``.

The signal monitor must not trust the intersection model it guards, so this module reads the
network file on its own (ElementTree, no sumolib, nothing shared with :mod:`.build`):

- each junction's ``<request index=… response=… foes=…>`` rows: ``foes`` marks the links that
  cross or merge with this one, ``response`` those it must yield to when both may go; both
  strings are read right to left (the last character is link 0);
- which request row a traffic-light link is: the junction's ``intLanes`` list the internal
  lane of each row in order, and a connection names its internal lane in ``via`` (a turn
  with an internal junction continues through a second internal lane, whose ``via`` is
  followed until a listed lane is found; a crossing link leads onto the crossing lane itself);
  in a network without internal links, the rank of the connection by incoming lane
  (``incLanes``' order) and then by its order in the file;
- which links are pedestrian crossings, and the shortest yellow each program shows.

A link no row can be found for is *unknown*: the monitor treats it as conflicting with every
other link (what a hardware monitor does with a channel missing from its compatibility card).
A link index no connection uses at all (RESCO's ingolstadt21 has two) controls nothing.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from crosslight.errors import NetworkError


@dataclass(frozen=True, slots=True)
class JunctionRequest:
    """One junction's request table: per row, the foe and response bit strings."""

    foes: tuple[str, ...]
    response: tuple[str, ...]

    def is_foe(self, i: int, j: int) -> bool:
        return _bit(self.foes, i, j) or _bit(self.foes, j, i)

    def yields(self, i: int, j: int) -> bool:
        """Row ``i`` must give way to row ``j`` (``response``)."""
        return _bit(self.response, i, j)

    def watches(self, i: int, j: int) -> bool:
        """Row ``i`` looks out for row ``j`` where row ``j`` does not look out for it: ``i``
        marks ``j`` as a foe, ``j`` does not mark ``i``, and neither must give way by
        ``response``. SUMO's vehicles on row ``i`` then brake for a vehicle of row ``j``
        inside the junction, while row ``j``'s never see them: ``i`` gives way. netconvert
        writes such pairs for bicycle lanes (a bicycle's left turn from the outer lane
        across the opposing left turn) and shows both in its own programs."""
        return (
            _bit(self.foes, i, j)
            and not _bit(self.foes, j, i)
            and not _bit(self.response, i, j)
            and not _bit(self.response, j, i)
        )


def _bit(rows: tuple[str, ...], i: int, j: int) -> bool:
    if i >= len(rows):
        return False
    row = rows[i]
    return 0 <= j < len(row) and row[len(row) - 1 - j] == "1"


@dataclass(frozen=True, slots=True)
class LinkRow:
    """Where one traffic-light link sits in SUMO's right-of-way data."""

    junction: str
    row: int


@dataclass(frozen=True)
class SignalRightOfWay:
    """One traffic light: per link index, its request rows (empty: unknown), and more."""

    tls_id: str
    n_links: int
    rows: tuple[tuple[LinkRow, ...], ...]  # per link; a link index may carry several connections
    pedestrian: tuple[bool, ...]  # per link: a crossing link (no yellow of its own)
    requests: dict[str, JunctionRequest]  # the junctions its rows are in
    shortest_yellow_s: float | None  # the shortest yellow run of its programs (None: none)
    to_edges: tuple[frozenset[str], ...] = ()  # per link: the roads it leads onto
    unused: tuple[bool, ...] = ()  # per link: no connection at all uses this index

    @property
    def unknown_links(self) -> tuple[int, ...]:
        """Links that control a connection but have no right-of-way row."""
        return tuple(i for i, rows in enumerate(self.rows) if not rows and not self.is_unused(i))

    def is_unused(self, link: int) -> bool:
        return bool(self.unused) and self.unused[link]


@dataclass
class _Connection:
    from_edge: str
    from_lane: str
    to_edge: str
    to_lane: str
    via: str
    tls: str
    link_index: int


def read_right_of_way(net_file: Path) -> dict[str, SignalRightOfWay]:
    """Every traffic light of ``net_file``, keyed by its id."""
    junction_rows: dict[str, tuple[str, int]] = {}  # internal lane -> (junction, row)
    requests: dict[str, JunctionRequest] = {}
    incoming: dict[str, tuple[str, ...]] = {}  # junction -> its incLanes (no internal lanes)
    edge_to: dict[str, str] = {}  # a road -> the junction it leads into
    plain: list[tuple[str, str]] = []  # every road-to-road connection: (from lane, to lane)
    edge_function: dict[str, str] = {}
    continuations: dict[str, str] = {}  # internal lane -> the next internal lane (via)
    connections: list[_Connection] = []
    programs: dict[str, list[list[tuple[float, str]]]] = {}
    try:
        for elem in _elements(net_file):
            tag = elem.tag
            if tag == "edge":
                edge_function[elem.get("id", "")] = elem.get("function", "normal")
                if elem.get("to"):
                    edge_to[elem.get("id", "")] = elem.get("to", "")
            elif tag == "junction" and elem.get("type") != "internal":
                jid = elem.get("id", "")
                internal = (elem.get("intLanes") or "").split()
                for row, lane in enumerate(internal):
                    junction_rows[lane] = (jid, row)
                if not internal:
                    incoming[jid] = tuple((elem.get("incLanes") or "").split())
                table = sorted(
                    ((int(r.get("index", "0")), r) for r in elem.iter("request")),
                    key=lambda pair: pair[0],
                )
                requests[jid] = JunctionRequest(
                    tuple(r.get("foes", "") for _, r in table),
                    tuple(r.get("response", "") for _, r in table),
                )
            elif tag == "connection":
                frm, via = elem.get("from", ""), elem.get("via", "")
                from_lane = f"{frm}_{elem.get('fromLane', '0')}"
                if frm.startswith(":") and via:
                    continuations[from_lane] = via
                to = elem.get("to", "")
                if not frm.startswith(":") and not to.startswith(":"):
                    plain.append((from_lane, f"{to}_{elem.get('toLane', '0')}"))
                tls = elem.get("tl")
                if tls is not None:
                    connections.append(
                        _Connection(
                            frm, from_lane, elem.get("to", ""),
                            f"{elem.get('to', '')}_{elem.get('toLane', '0')}", via, tls,
                            int(elem.get("linkIndex", "-1")),
                        )
                    )  # fmt: skip
            elif tag == "tlLogic":
                phases = [
                    (float(p.get("duration", "0")), p.get("state", "")) for p in elem.iter("phase")
                ]
                programs.setdefault(elem.get("id", ""), []).append(phases)
            if tag in ("edge", "junction", "tlLogic"):
                elem.clear()
    except (ET.ParseError, OSError, ValueError) as exc:
        raise NetworkError(f"cannot read the right-of-way data of {net_file}: {exc}") from None

    # A network without internal links (netconvert --no-internal-links) has no lane to find
    # a row by: there SUMO numbers a junction's rows as netconvert writes them, by incoming
    # lane (in incLanes' order), then in the order of the lane's connections in the file.
    # (The same rule reproduces every row found by internal lane on cologne8, ingolstadt7,
    # ingolstadt21, grid4x4, sunnyvale and small networks with bicycle lanes, trams, a
    # railway and a mid-block crossing: 4,011 connections.)
    ranked: dict[tuple[str, str], tuple[str, int]] = {}  # (from lane, to lane) -> row
    by_junction: dict[str, list[tuple[int, int, tuple[str, str]]]] = {}
    for order, (from_lane, to_lane) in enumerate(plain):
        jid = edge_to.get(from_lane.rsplit("_", 1)[0], "")
        lanes = incoming.get(jid)
        if lanes is not None and from_lane in lanes:
            by_junction.setdefault(jid, []).append(
                (lanes.index(from_lane), order, (from_lane, to_lane))
            )
    for jid, items in by_junction.items():
        for row, (_, _, key) in enumerate(sorted(items)):
            ranked.setdefault(key, (jid, row))

    by_tls: dict[str, list[_Connection]] = {}
    for c in connections:
        by_tls.setdefault(c.tls, []).append(c)
    out: dict[str, SignalRightOfWay] = {}
    for tls_id in sorted(set(by_tls) | set(programs)):
        conns = by_tls.get(tls_id, [])
        sizes = [c.link_index + 1 for c in conns]
        sizes += [len(phases[0][1]) for phases in programs.get(tls_id, []) if phases]
        n = max(sizes, default=0)
        rows: list[list[LinkRow]] = [[] for _ in range(n)]
        pedestrian = [False] * n
        to_edges: list[set[str]] = [set() for _ in range(n)]
        for c in conns:
            if not 0 <= c.link_index < n:
                continue
            to_edges[c.link_index].add(c.to_edge)
            if edge_function.get(c.to_edge) == "crossing":
                pedestrian[c.link_index] = True
            found = _row_of(c, junction_rows, continuations)
            if found is None and not c.via:
                found = ranked.get((c.from_lane, c.to_lane))
            if found is not None:
                rows[c.link_index].append(LinkRow(*found))
        used = {r.junction for link in rows for r in link}
        out[tls_id] = SignalRightOfWay(
            tls_id,
            n,
            tuple(tuple(link) for link in rows),
            tuple(pedestrian),
            {j: requests[j] for j in used if j in requests},
            _shortest_yellow(programs.get(tls_id, [])),
            tuple(frozenset(e) for e in to_edges),
            tuple(not e for e in to_edges),
        )
    return out


def _elements(net_file: Path) -> Iterator[ET.Element]:
    for _event, elem in ET.iterparse(net_file, events=("end",)):
        yield elem


def _row_of(
    c: _Connection, junction_rows: dict[str, tuple[str, int]], continuations: dict[str, str]
) -> tuple[str, int] | None:
    lane = c.via or (c.to_lane if c.to_edge.startswith(":") else "")
    seen: set[str] = set()
    while lane and lane not in junction_rows and lane not in seen:
        seen.add(lane)
        lane = continuations.get(lane, "")
    return junction_rows.get(lane) if lane else None


def _shortest_yellow(programs: list[list[tuple[float, str]]]) -> float | None:
    """The shortest run of consecutive phases (cyclic) in which some link shows yellow."""
    best: float | None = None
    for phases in programs:
        m = len(phases)
        if not m:
            continue
        width = min(len(s) for _, s in phases)
        for i in range(width):
            shows = [s[i] in "yY" for _, s in phases]
            if all(shows):
                continue
            for k in range(m):
                if shows[k] and not shows[k - 1]:  # a yellow run starts at phase k
                    run, e = 0.0, k
                    while shows[e % m]:
                        run += phases[e % m][0]
                        e += 1
                    best = run if best is None else min(best, run)
    return best
