"""Traffic-engineering figures every signal timing in crosslight uses (docs/safety.md).

One place for them, below both the scenarios (which write SUMO programs with these timings)
and the controllers (whose shield and monitor enforce them):

- ITE kinematic yellow ``Y = t + v/(2a)`` (no grade), t = 1 s, a = 3.05 m/s² (10 ft/s²),
  kept within MUTCD's 3–6 s (I2);
- ITE red clearance ``R = (W + L)/v``, L = 6.1 m (20 ft), kept within 1–6 s (MUTCD: ≤ 6 s, I3);
- MUTCD 2009 §4E.06 pedestrian intervals: WALK ≥ 7 s (≥ 4 s where few walk), clearance at
  1.07 m/s (3.5 ft/s; at most 1.22 m/s, 4 ft/s) (I5);
- the NEMA TS2 MMU's short-yellow floor, 2.7 s.
"""

from __future__ import annotations

PERCEPTION_REACTION_S = 1.0  # ITE kinematic yellow: t
DECELERATION_MPS2 = 3.05  # ITE kinematic yellow: a (10 ft/s²)
VEHICLE_LENGTH_M = 6.1  # ITE all-red: L (20 ft)
YELLOW_RANGE_S = (3.0, 6.0)  # MUTCD yellow change interval
ALL_RED_RANGE_S = (1.0, 6.0)  # MUTCD: red clearance at most 6 s; at least one second here
MMU_MIN_YELLOW_S = 2.7  # NEMA TS2 MMU short-yellow check
MIN_WALK_S = 7.0  # MUTCD §4E.06 WALK
MIN_WALK_FEW_PEDESTRIANS_S = 4.0  # MUTCD §4E.06: allowed where pedestrian volumes are low
PED_CLEARANCE_SPEED_MPS = 1.07  # MUTCD §4E.06: 3.5 ft/s
MAX_PED_CLEARANCE_SPEED_MPS = 1.22  # MUTCD: 4 ft/s at most


def _clamp(value: float, bounds: tuple[float, float]) -> float:
    return min(bounds[1], max(bounds[0], value))


def ite_yellow_s(speed_mps: float) -> float:
    """ITE kinematic change interval ``Y = t + v/(2a)`` (no grade), clamped to 3–6 s."""
    return _clamp(PERCEPTION_REACTION_S + speed_mps / (2 * DECELERATION_MPS2), YELLOW_RANGE_S)


def ite_all_red_s(width_m: float, speed_mps: float) -> float:
    """ITE red clearance ``R = (W + L)/v``, clamped to [1, 6] s (MUTCD ≤ 6 s)."""
    return _clamp(red_clearance_ratio_s(width_m, speed_mps), ALL_RED_RANGE_S)


def red_clearance_ratio_s(width_m: float, speed_mps: float) -> float:
    """``(W + L)/v`` unclamped: the time a vehicle needs to clear a junction of width W."""
    return (width_m + VEHICLE_LENGTH_M) / max(speed_mps, 0.1)


def ped_clearance_s(crossing_m: float, speed_mps: float = PED_CLEARANCE_SPEED_MPS) -> float:
    """Pedestrian clearance interval: the crossing's length at the MUTCD walking speed."""
    return crossing_m / speed_mps
