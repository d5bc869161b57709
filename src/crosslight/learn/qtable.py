"""A sparse tabular Q-function: only states that were actually updated take memory.

The paper's state (section IV-B) is a tuple of discretised queues; a large intersection has
far more possible tuples than a day visits, so a dense array over the state space is out of
the question. Each visited state keeps one row of Q values and one row of visit counts
N(s, a); a state never updated reads as all zeros (the paper's initialisation Q⁰ = 0).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

State = tuple[int, ...]
FloatArray = npt.NDArray[np.float64]
CountArray = npt.NDArray[np.int64]


_Row = TypeVar("_Row", bound=np.ndarray[Any, Any])  # a FloatArray or a CountArray


def _read_only(array: _Row) -> _Row:
    view = array.view()
    view.flags.writeable = False
    return view


class QTable:
    """Q(s, a) and N(s, a) for ``n_actions`` actions, keyed by a state tuple of ints."""

    def __init__(self, n_actions: int) -> None:
        if n_actions < 1:
            raise ValueError(f"a Q-table needs at least one action, got {n_actions}")
        self.n_actions = n_actions
        self._q: dict[State, FloatArray] = {}
        self._n: dict[State, CountArray] = {}
        zeros_q: FloatArray = np.zeros(n_actions, dtype=np.float64)
        zeros_n: CountArray = np.zeros(n_actions, dtype=np.int64)
        zeros_q.flags.writeable = False
        zeros_n.flags.writeable = False
        self._unseen_q = zeros_q
        self._unseen_n = zeros_n

    def __len__(self) -> int:
        return len(self._q)

    def __contains__(self, state: object) -> bool:
        return state in self._q

    def states(self) -> Iterator[State]:
        return iter(self._q)

    def values(self, state: State) -> FloatArray:
        """Q(s, ·), read-only; zeros for a state never updated (nothing is stored for it)."""
        row = self._q.get(state)
        return self._unseen_q if row is None else _read_only(row)

    def visits(self, state: State) -> CountArray:
        """N(s, ·), read-only: how often each action was updated in ``state``."""
        row = self._n.get(state)
        return self._unseen_n if row is None else _read_only(row)

    def value(self, state: State, action: int) -> float:
        row = self._q.get(state)  # no read-only view: one number, read at every decision
        return 0.0 if row is None else float(row[action])

    def visit_count(self, state: State, action: int) -> int:
        row = self._n.get(state)
        return 0 if row is None else int(row[action])

    def state_visits(self, state: State) -> int:
        """N(s) = Σ_a N(s, a)."""
        return int(self.visits(state).sum())

    def max_value(self, state: State, legal: Sequence[int] | None = None) -> float:
        """max_a Q(s, a), over ``legal`` actions only when given (and non-empty)."""
        row = self.values(state)
        if legal:
            return float(row[list(legal)].max())
        return float(row.max())

    def update(self, state: State, action: int, target: float, alpha: float) -> float:
        """Q(s,a) ← (1 − α)·Q(s,a) + α·target (section III); counts the visit; returns Q(s,a)."""
        if not 0 <= action < self.n_actions:
            raise ValueError(f"action {action} outside 0..{self.n_actions - 1}")
        q = self._q.get(state)
        if q is None:
            q = self._q[state] = np.zeros(self.n_actions, dtype=np.float64)
            self._n[state] = np.zeros(self.n_actions, dtype=np.int64)
        q[action] = (1.0 - alpha) * q[action] + alpha * target
        self._n[state][action] += 1
        return float(q[action])

    def set_row(self, state: State, values: FloatArray, visits: CountArray) -> None:
        """Store a whole row (for loading a saved policy)."""
        if values.shape != (self.n_actions,) or visits.shape != (self.n_actions,):
            raise ValueError(f"a row must have {self.n_actions} entries")
        self._q[state] = np.array(values, dtype=np.float64)
        self._n[state] = np.array(visits, dtype=np.int64)

    def nbytes(self) -> int:
        """Memory held by the stored rows (arrays only, not the dict or the keys)."""
        return sum(
            q.nbytes + n.nbytes for q, n in zip(self._q.values(), self._n.values(), strict=True)
        )
