"""``max-pressure-ped``: max-pressure where waiting pedestrians add to the pressure.

The honest baseline for a pedestrian-aware learner: if ``maql`` beats ``max-pressure`` only
because max-pressure ignores pedestrians, this controller shows it. The pressure of an action
is max-pressure's vehicle pressure (:func:`crosslight.control.maxpressure.pressure`) plus
``ped_weight`` per person waiting (either end) at every crosswalk the action shows WALK on.

Weighting: ``ped_weight = 1.0`` by default, one waiting person as much as one vehicle in the
queue — per person, since a queued car carries about one (the grid's demand has one
occupant per vehicle). Pedestrians have no downstream term: a crosswalk never spills back.
With 0.5 it matches eq. (1)'s relative weight of a pedestrian (w3/(2|N_i|) against w1/|N_i|).
"""

from __future__ import annotations

from crosslight.control.actions import Action
from crosslight.control.maxpressure import MaxPressure, MaxPressureSettings
from crosslight.errors import ConfigError
from crosslight.model.snapshot import IntersectionSnapshot
from crosslight.model.topology import Intersection


def pedestrian_pressure(
    intersection: Intersection, snapshot: IntersectionSnapshot, action: Action
) -> int:
    """Persons waiting at the crosswalks ``action`` shows WALK on."""
    waiting = snapshot.ped_waiting
    total = 0
    for c in intersection.movements(action.green).walk_crosswalks:
        if c < len(waiting):
            total += sum(waiting[c])
    return total


class MaxPressurePed(MaxPressure):
    """Max-pressure over vehicles plus ``ped_weight`` per waiting person served."""

    name = "max-pressure-ped"

    def __init__(
        self,
        settings: MaxPressureSettings | None = None,
        n_actions: int | None = None,
        ped_weight: float = 1.0,
    ) -> None:
        super().__init__(settings, n_actions)
        if not ped_weight >= 0.0:
            raise ConfigError(f"max-pressure-ped: ped_weight must be >= 0, got {ped_weight}")
        self.ped_weight = ped_weight

    def action_pressure(
        self, intersection: Intersection, snapshot: IntersectionSnapshot, action: Action
    ) -> float:
        vehicles = super().action_pressure(intersection, snapshot, action)
        return vehicles + self.ped_weight * pedestrian_pressure(intersection, snapshot, action)
