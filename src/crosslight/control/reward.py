"""Rewards: equation (1) of the paper and the vehicle-only reward of the MARL baseline [8].

Pure functions of numbers, snapshots and received neighbour messages; nothing here talks to
the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction

from crosslight.comm.bus import NeighbourMessage
from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection

_WEIGHT_SUM_TOLERANCE = 1e-6


@dataclass(frozen=True)
class RewardWeights:
    """W = {w1, w2, w3} of equation (1): local vehicles, neighbours' vehicles, pedestrians.

    Non-negative and summing to 1 (section IV-D); section V uses 1/3 each.
    """

    w1: float = 1.0 / 3.0
    w2: float = 1.0 / 3.0
    w3: float = 1.0 / 3.0

    def __post_init__(self) -> None:
        weights = (self.w1, self.w2, self.w3)
        if not all(math.isfinite(w) and w >= 0.0 for w in weights):
            raise ConfigError(f"reward weights must be non-negative numbers, got {weights}")
        if abs(sum(weights) - 1.0) > _WEIGHT_SUM_TOLERANCE:
            raise ConfigError(f"reward weights must sum to 1, got {weights} (sum {sum(weights)})")

    @classmethod
    def parse(cls, text: str) -> RewardWeights:
        """From ``"w1,w2,w3"``; each may be a decimal or a fraction (``"1/3,1/3,1/3"``)."""
        parts = [p.strip() for p in text.split(",")]
        try:
            if len(parts) != 3:
                raise ValueError
            values = [Fraction(p) for p in parts]
        except (ValueError, ZeroDivisionError):
            raise ConfigError(
                f"reward weights {text!r}: give three numbers w1,w2,w3 summing to 1, "
                "e.g. 0.5,0.25,0.25 or 1/3,1/3,1/3"
            ) from None
        return cls(float(values[0]), float(values[1]), float(values[2]))


def equation_1(
    degree: int,
    approach_queues: Sequence[float],
    neighbour_mean_queues: Iterable[float],
    ped_waiting: Sequence[tuple[float, float]],
    weights: RewardWeights | None = None,
    *,
    per_person: bool = False,
) -> float:
    """R_i of equation (1), from plain numbers.

    R_i = −( w1/|N_i| · Σ_j q_ji + w2/(|N_i||N_j|) · Σ_j Σ_k q_kj + w3/(2|N_i|) · Σ_j (m_L + m_R) )

    - ``degree`` is |N_i|, the intersection's number of legs (4 for +, 3 for T);
    - ``approach_queues`` are q_ji, halting vehicles per incoming approach;
    - ``neighbour_mean_queues`` are the received T_j = (1/|N_j|) Σ_k q_kj. Each neighbour
      divides by its own degree before broadcasting (Algorithm 1), so the middle term is
      w2/|N_i| · Σ_j T_j; a neighbour whose message did not arrive contributes 0;
    - ``ped_waiting`` are (m_ji,L, m_ji,R), pedestrians waiting at both ends of each crosswalk.

    In eq. (1) a waiting pedestrian weighs half a queued vehicle (w3/(2|N_i|) against
    w1/|N_i|). ``per_person`` (beyond the paper) drops the 2: each waiting person counts as
    much as a queued vehicle, i.e. as the one person in it.
    """
    if degree < 1:
        raise ValueError(f"|N_i| must be >= 1, got {degree}")
    w = weights or RewardWeights()
    local = sum(approach_queues)
    neighbours = sum(neighbour_mean_queues)
    pedestrians = sum(left + right for left, right in ped_waiting)
    ped_divisor = degree if per_person else 2 * degree
    return -(w.w1 * local / degree + w.w2 * neighbours / degree + w.w3 * pedestrians / ped_divisor)


def pedestrian_aware_reward(
    intersection: Intersection,
    snapshot: IntersectionSnapshot,
    messages: Iterable[NeighbourMessage],
    weights: RewardWeights | None = None,
    *,
    per_person: bool = False,
) -> float:
    """Equation (1) for ``intersection`` from its snapshot and the neighbour messages received.

    Only messages from the intersection's own neighbours count (at most one per neighbour, the
    latest), whatever else the bus returned.
    """
    latest: dict[str, NeighbourMessage] = {}
    for message in messages:
        known = latest.get(message.sender)
        if message.sender in intersection.neighbours and (
            known is None or message.sent_at > known.sent_at
        ):
            latest[message.sender] = message
    return equation_1(
        intersection.degree,
        snapshot.veh_queue,
        (m.mean_queue for m in latest.values()),
        snapshot.ped_waiting,
        weights,
        per_person=per_person,
    )


def vehicle_queue_reward(intersection: Intersection, snapshot: IntersectionSnapshot) -> float:
    """The MARL baseline's [8] reward: −Σ_j q_ji / |N_i| (no pedestrians, no neighbours)."""
    return -snapshot.total_veh_queue / intersection.degree
