"""Neighbour-message faults: a bus that loses and delays messages of chosen senders.

:class:`FaultyBus` wraps any :class:`~crosslight.comm.bus.MessageBus`. A message from an
affected sender is lost for each recipient with probability ``p`` (drawn independently, as
the in-process bus draws its own loss), and is handed to the inner bus ``s`` seconds after
it was sent, keeping its send time, so the recipient sees a message ``s`` seconds old.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from crosslight.comm.bus import MessageBus, NeighbourMessage
from crosslight.faults.plan import Fault, FaultKind


class FaultyBus:
    """A :class:`MessageBus` that applies message faults before the inner bus."""

    def __init__(self, inner: MessageBus, faults: Sequence[Fault], seed: np.random.SeedSequence):
        self.inner = inner
        self._loss = [f for f in faults if f.kind is FaultKind.MESSAGE_LOSS]
        self._delay = [f for f in faults if f.kind is FaultKind.MESSAGE_DELAY]
        self._rng = np.random.default_rng(seed)
        self._held: list[tuple[float, NeighbourMessage, tuple[str, ...]]] = []
        self.sent = 0
        self.lost = 0
        self.delayed = 0

    @staticmethod
    def _hits(fault: Fault, sender: str) -> bool:
        return not fault.at or sender in fault.at

    def publish(self, message: NeighbourMessage, recipients: Iterable[str]) -> None:
        kept: list[str] = []
        for recipient in recipients:
            if recipient == message.sender:
                continue
            self.sent += 1
            p_lost = 1.0
            for fault in self._loss:
                if self._hits(fault, message.sender):
                    p_lost *= 1.0 - fault.p
            if p_lost < 1.0 and self._rng.random() >= p_lost:
                self.lost += 1
                continue
            kept.append(recipient)
        if not kept:
            return
        delay = sum(f.s for f in self._delay if self._hits(f, message.sender))
        if delay > 0:
            self.delayed += len(kept)
            self._held.append((message.sent_at + delay, message, tuple(kept)))
        else:
            self.inner.publish(message, kept)

    def inbox(self, recipient: str, now: float) -> tuple[NeighbourMessage, ...]:
        if self._held:
            due = [h for h in self._held if h[0] <= now + 1e-9]
            if due:
                self._held = [h for h in self._held if h[0] > now + 1e-9]
                for _at, message, recipients in due:
                    self.inner.publish(message, recipients)
        return self.inner.inbox(recipient, now)

    def summary(self) -> dict[str, Any]:
        return {"sent": self.sent, "lost": self.lost, "delayed": self.delayed}
