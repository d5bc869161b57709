"""Neighbour status messages of Algorithm 1 and the bus that carries them.

Each step intersection j broadcasts T_j = (1/|N_j|) Σ_k q_kj (its mean incoming vehicle
queue) and its action a_j to its neighbours; their rewards use T_j in the middle term of
equation (1). :class:`MessageBus` is the narrow interface (like an httpx transport); the
in-process bus can delay and drop messages to study lossy networks (docs/safety.md: real
controllers survive a lost neighbour link by falling back to local information).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot


def mean_incoming_queue(snapshot: IntersectionSnapshot, degree: int) -> float:
    """T_j = (1/|N_j|) Σ_k q_kj: halting vehicles over all approaches divided by the degree."""
    if degree < 1:
        raise ValueError(f"an intersection's degree |N_j| must be >= 1, got {degree}")
    return snapshot.total_veh_queue / degree


LaneLoads = tuple[tuple[str, float], ...]  # (incoming lane, vehicles), sorted by lane


class LaneLoadSource:
    """A sender's lane loads, worked out from its (immutable) snapshot when read: all of
    them, or only some lanes' (a receiver needs only the lanes it sends vehicles into).
    A plain base class, not an ABC: receivers test for it at every decision."""

    __slots__ = ()

    def all(self) -> LaneLoads:
        """Every incoming lane's load, sorted by lane."""
        raise NotImplementedError

    def some(self, lanes: Iterable[str]) -> dict[str, float]:
        """The entries of :meth:`all` for those of ``lanes`` it has."""
        raise NotImplementedError


@dataclass(frozen=True, slots=True)
class NeighbourMessage:
    """Intersection ``sender``'s status at simulation time ``sent_at`` (Algorithm 1)."""

    sender: str
    sent_at: float
    mean_queue: float  # T_j, already divided by the sender's degree |N_j|
    action: int  # a_j, the sender's current action index
    # Beyond Algorithm 1 (optional): vehicles per lane on the sender's incoming lanes, so a
    # neighbour upstream can take the downstream part of its pressure from the message.
    # Computed from the sender's (immutable) snapshot when first read, which gives the same
    # values as computing them when sent: a receiver reads them only at its decision
    # points, so most messages are replaced unread (a networked bus would read them when
    # it serialises the message).
    loads: LaneLoads | Callable[[], LaneLoads] | LaneLoadSource = field(
        default=(), compare=False, repr=False
    )

    @property
    def lane_loads(self) -> LaneLoads:
        loads = self.loads
        if isinstance(loads, LaneLoadSource):
            loads = loads.all()
            object.__setattr__(self, "loads", loads)  # a memo: the values do not change
        elif callable(loads):
            loads = loads()
            object.__setattr__(self, "loads", loads)
        return loads

    def loads_of(self, lanes: Iterable[str]) -> dict[str, float]:
        """The entries of :attr:`lane_loads` for those of ``lanes`` the sender reports,
        without working out the others where the message carries a :class:`LaneLoadSource`."""
        loads = self.loads
        if isinstance(loads, LaneLoadSource):
            return loads.some(lanes)
        wanted = set(lanes)
        return {lane: value for lane, value in self.lane_loads if lane in wanted}

    @classmethod
    def from_snapshot(
        cls,
        snapshot: IntersectionSnapshot,
        degree: int,
        action: int,
        lane_loads: LaneLoads | Callable[[], LaneLoads] | LaneLoadSource = (),
    ) -> NeighbourMessage:
        return cls(
            snapshot.tls_id,
            snapshot.time,
            mean_incoming_queue(snapshot, degree),
            action,
            lane_loads,
        )


@runtime_checkable
class MessageBus(Protocol):
    """Carries neighbour messages; a networked implementation can replace the in-process one."""

    def publish(self, message: NeighbourMessage, recipients: Iterable[str]) -> None:
        """Send ``message`` to each of ``recipients`` (the sender's neighbours)."""
        ...

    def inbox(self, recipient: str, now: float) -> tuple[NeighbourMessage, ...]:
        """The latest message from each sender delivered to ``recipient`` by ``now``."""
        ...


class InProcessBus:
    """Delivers a message ``delay_s`` after it was sent, or drops it with probability ``loss``.

    Loss is drawn independently per recipient at publishing time. Messages older than
    ``max_age_s`` are no longer returned, so a silent neighbour stops counting instead of
    freezing its last queue into the reward forever. The recipient's inbox must be read
    regularly (every step): undelivered messages are held until then.
    """

    def __init__(
        self,
        delay_s: float = 0.0,
        loss: float = 0.0,
        rng: np.random.Generator | None = None,
        max_age_s: float = math.inf,
    ) -> None:
        if not (math.isfinite(delay_s) and delay_s >= 0.0):
            raise ConfigError(f"message delay must be a number of seconds >= 0, got {delay_s!r}")
        if not 0.0 <= loss <= 1.0:
            raise ConfigError(f"message loss must be a probability in [0, 1], got {loss!r}")
        if not max_age_s > 0.0:
            raise ConfigError(f"message max age must be > 0 s, got {max_age_s!r}")
        if 0.0 < loss < 1.0 and rng is None:
            raise ValueError("a lossy bus needs an explicit numpy Generator for reproducibility")
        self.delay_s = delay_s
        self.loss = loss
        self.max_age_s = max_age_s
        self._rng = rng
        self._pending: dict[str, list[NeighbourMessage]] = {}
        self._latest: dict[str, dict[str, NeighbourMessage]] = {}
        self._senders: dict[str, tuple[str, ...]] = {}  # sorted senders per recipient
        self.sent = 0
        self.dropped = 0

    def _lost(self) -> bool:
        if self.loss <= 0.0:
            return False
        if self.loss >= 1.0 or self._rng is None:
            return True
        return bool(self._rng.random() < self.loss)

    def publish(self, message: NeighbourMessage, recipients: Iterable[str]) -> None:
        if self.delay_s == 0.0 and self.loss <= 0.0:
            self._deliver(message, recipients)
            return
        for recipient in recipients:
            if recipient == message.sender:
                continue
            self.sent += 1
            if self._lost():
                self.dropped += 1
                continue
            self._pending.setdefault(recipient, []).append(message)

    def _deliver(self, message: NeighbourMessage, recipients: Iterable[str]) -> None:
        """No delay and no loss: straight into each recipient's latest messages (what
        :meth:`inbox` would do with it when read, without holding it until then)."""
        sender = message.sender
        for recipient in recipients:
            if recipient == sender:
                continue
            self.sent += 1
            latest = self._latest.get(recipient)
            if latest is None:
                latest = self._latest[recipient] = {}
            known = latest.get(sender)
            if known is None:
                latest[sender] = message
                self._senders.pop(recipient, None)  # a new sender: sort again
            elif message.sent_at >= known.sent_at:
                latest[sender] = message

    def inbox(self, recipient: str, now: float) -> tuple[NeighbourMessage, ...]:
        if self.delay_s == 0.0 and self.loss <= 0.0:
            return self._inbox_now(recipient, now)
        pending = self._pending.get(recipient, [])
        latest = self._latest.setdefault(recipient, {})
        still_pending: list[NeighbourMessage] = []
        for message in pending:
            if now >= message.sent_at + self.delay_s:
                known = latest.get(message.sender)
                # Keep only the newest per sender, even if an older one arrives later.
                if known is None or message.sent_at >= known.sent_at:
                    latest[message.sender] = message
            else:
                still_pending.append(message)
        self._pending[recipient] = still_pending
        return tuple(
            latest[sender]
            for sender in sorted(latest)
            if now - latest[sender].sent_at <= self.max_age_s
        )

    def _inbox_now(self, recipient: str, now: float) -> tuple[NeighbourMessage, ...]:
        latest = self._latest.get(recipient)
        if not latest:
            return ()
        senders = self._senders.get(recipient)
        if senders is None:
            senders = self._senders[recipient] = tuple(sorted(latest))
        max_age = self.max_age_s
        return tuple(
            message for sender in senders if now - (message := latest[sender]).sent_at <= max_age
        )

    def reset(self) -> None:
        """Forget every message (a new simulated day)."""
        self._pending.clear()
        self._latest.clear()
        self._senders.clear()
        self.sent = 0
        self.dropped = 0
