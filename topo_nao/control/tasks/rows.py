"""Double-sided QP rows and the slots that keep a selected item in the same row."""

from __future__ import annotations

from typing import NamedTuple

import mink
import numpy as np

from topo_nao.compiled import njit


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
    belong to the rows they were computed for; new items take the rows that came free.

    The state is :attr:`slot_keys` (num_rows,), the item (an int ≥ 0) in each row or −1
    for none; compiled kernels update it in place with :func:`assign_slots`."""

    def __init__(self, num_rows: int):
        self.slot_keys = np.full(num_rows, -1, dtype=np.int64)

    @property
    def keys(self) -> list[int | None]:
        """The item of each row (None: free)."""
        return [None if k < 0 else k for k in self.slot_keys.tolist()]

    def assign(self, keys) -> list[int]:
        """Row of each key (keys: at most num_rows distinct items ≥ 0 selected this frame)."""
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        rows = np.empty(len(keys), dtype=np.int64)
        assign_slots(self.slot_keys, keys, rows)
        return rows.tolist()


@njit(cache=True)
def clear_rows(C, lower, upper):  # pragma: no cover - compiled
    """C (num_rows, nv) to 0, lower to −inf and upper to +inf, in place: a limit's rows
    before a frame fills them (element loops: no array-wide assignment, for the cold-start
    compile)."""
    for r in range(C.shape[0]):
        for v in range(C.shape[1]):
            C[r, v] = 0.0
    for r in range(lower.shape[0]):
        lower[r] = -np.inf
    for r in range(upper.shape[0]):
        upper[r] = np.inf


@njit(cache=True)
def assign_slots(slot_keys, keys, rows):  # pragma: no cover - compiled
    """:meth:`RowSlots.assign` in place: rows[j] is the row of keys[j] (k,); a key already
    in a row keeps it, new keys take the free rows (unused ones, or rows whose key was not
    selected again) in ascending order; then slot_keys (num_rows,) holds the new keys."""
    n, k = slot_keys.shape[0], keys.shape[0]
    kept = np.empty(n, dtype=np.bool_)
    for j in range(n):
        kept[j] = False
    for j in range(k):
        rows[j] = -1
    for i in range(n):
        key = slot_keys[i]
        if key < 0:
            continue
        for j in range(k):
            if keys[j] == key:
                kept[i] = True
                rows[j] = i
                break
    free = 0
    for j in range(k):
        if rows[j] >= 0:
            continue
        while kept[free]:
            free += 1
        rows[j] = free
        free += 1
    for i in range(n):
        slot_keys[i] = -1
    for j in range(k):
        slot_keys[rows[j]] = keys[j]


class DoubleSidedLimit(mink.Limit):
    """A mink Limit defined by double-sided rows (a fixed number k of them).

    Subclasses implement :meth:`fill_rows`, which writes a frame's rows into arrays it is
    given (the controller's preallocated problem) and returns how many of them are active,
    and get :meth:`compute_rows` (fresh arrays) and mink's one-sided form from it.

    :attr:`columns` (first, end) are the dofs the rows are written over: C of
    :meth:`fill_rows` is (num_rows, end − first), the columns of the dofs that can move
    (the controller's; the other dofs' Δq is 0, their columns are never formed). None:
    every dof. :meth:`compute_rows` always returns rows over every dof (zero outside)."""

    num_rows: int
    columns: tuple[int, int] | None = None

    def column_range(self, nv: int) -> tuple[int, int]:
        """(first, end) of :attr:`columns`, (0, nv) when None."""
        return (0, nv) if self.columns is None else self.columns

    def fill_rows(self, configuration: mink.Configuration, dt: float, C: np.ndarray,
                  lower: np.ndarray, upper: np.ndarray) -> int:
        """Write every entry of this frame's rows: C (num_rows, end − first) over
        :attr:`columns`, lower, upper (num_rows,); returns the number of active rows (the
        others have infinite bounds)."""
        raise NotImplementedError

    def compute_rows(self, configuration: mink.Configuration, dt: float) -> Rows:
        """This frame's rows over every dof (nv) in fresh arrays (zero outside :attr:`columns`)."""
        nv = configuration.model.nv
        first, end = self.column_range(nv)
        C = np.empty((self.num_rows, end - first))
        lower, upper = np.empty(self.num_rows), np.empty(self.num_rows)
        self.fill_rows(configuration, dt, C, lower, upper)
        if end - first != nv:
            full = np.zeros((self.num_rows, nv))
            full[:, first:end] = C
            C = full
        return Rows(C, lower, upper)

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        """mink's form G Δq ≤ h: the rows ``[C; −C] Δq ≤ [upper; −lower]``."""
        C, lower, upper = self.compute_rows(configuration, dt)
        return mink.Constraint(G=np.vstack([C, -C]), h=np.concatenate([upper, -lower]))
