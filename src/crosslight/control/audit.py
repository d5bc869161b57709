"""What the shield did at one intersection: why it overrode proposals, and its counters."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import Any


class OverrideReason(StrEnum):
    """Why the shield did not show what the controller proposed."""

    MIN_GREEN = "min_green"
    PED_WALK = "pedestrian_walk_or_clearance"
    PED_OCCUPIED = "pedestrian_on_crosswalk"
    ILLEGAL = "illegal_transition"
    MAX_GREEN = "max_green"
    PED_MAX_WAIT = "pedestrian_max_wait"  # a request waited max_ped_wait_s: served first
    CHANGE = "change_interval"  # yellow or all-red in progress
    FALLBACK = "fallback"


@dataclass
class ShieldAudit:
    """What one shield did: plain data, ``as_dict()`` is JSON-ready."""

    tls_id: str
    action_set: str
    proposals: int = 0
    overrides: dict[str, int] = field(default_factory=dict)  # OverrideReason -> count
    illegal_proposals: int = 0
    switches: int = 0
    forced_by_max_green: int = 0
    forced_by_ped_wait: int = 0  # changes made toward a crosswalk whose request was overdue
    ped_hold_caps: int = 0
    ped_recycles: int = 0
    all_red_extensions: int = 0
    fallback_steps: int = 0
    violations: dict[str, int] = field(default_factory=dict)  # ViolationKind -> count
    latched: bool = False

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def total_overrides(self) -> int:
        return sum(self.overrides.values())
