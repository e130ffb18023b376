"""Double-sided QP rows and the slots that keep a selected item in the same row."""

from __future__ import annotations

from typing import NamedTuple

import mink
import numpy as np


class Rows(NamedTuple):
    """Double-sided linear rows ``lower ≤ C Δq ≤ upper``; inactive rows have ±inf bounds.

    Attributes:
        C: shape (k, nv). lower, upper: shape (k,).
    """

    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class RowSlots:
    """Keeps each selected item (a geom pair, a segment pair) in the same QP row from frame
    to frame while it stays selected, so that a warm-started solver's multipliers still
    belong to the rows they were computed for; new items take the rows that came free."""

    def __init__(self, num_rows: int):
        self.keys: list[int | None] = [None] * num_rows

    def assign(self, keys: list[int]) -> list[int]:
        """Row of each key (keys: at most num_rows distinct items selected this frame)."""
        wanted = set(keys)
        slot_of = {k: i for i, k in enumerate(self.keys) if k in wanted}
        free = [i for i, k in enumerate(self.keys) if k not in slot_of]
        for k in keys:
            if k not in slot_of:
                slot = free.pop(0)
                slot_of[k] = slot
        self.keys = [None] * len(self.keys)
        for k, slot in slot_of.items():
            self.keys[slot] = k
        return [slot_of[k] for k in keys]


class DoubleSidedLimit(mink.Limit):
    """A mink Limit defined by double-sided rows (a fixed number k of them)."""

    num_rows: int

    def compute_rows(self, configuration: mink.Configuration, dt: float) -> Rows:
        raise NotImplementedError

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        """mink's form G Δq ≤ h: the rows ``[C; −C] Δq ≤ [upper; −lower]``."""
        C, lower, upper = self.compute_rows(configuration, dt)
        return mink.Constraint(G=np.vstack([C, -C]), h=np.concatenate([upper, -lower]))
