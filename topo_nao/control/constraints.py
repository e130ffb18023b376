"""The hard rows of a frame's QP: equalities A Δq = b, inequalities lower ≤ C Δq ≤ upper,
and the box bounds on Δq.

- :class:`Equalities`: the feet rows (6 per foot, mink FrameTasks) and the coupled joints
  (the Nao's HipYawPitch) of the controlled Naos.
- :class:`Inequalities`: the limits in their fixed row blocks: σ bounds of the writhe
  (eq. 7), balance (support polygon, angular momentum, ZMP), robot–robot and self
  distances. The distance limits return the soft rows of the same distances
  (:class:`~topo_nao.control.tasks.ClearanceRows`), which the objective weighs in.
- :class:`JointBox`: joint ranges and velocity limits as bounds on Δq, frozen dofs, and
  the Nao's HeadPitch(HeadYaw) range tightening the head's bounds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import mink
import mujoco
import numpy as np

from topo_nao.control.head_limit import HeadPitchBox
from topo_nao.control.tasks import (
    ClearanceRows,
    DoubleSidedLimit,
    HoldDepth,
    RobotDistanceLimit,
    WritheBoundLimit,
    joint_box,
)
from topo_nao.control.tasks.frames import FrameRows
from topo_nao.control.tasks.joints import coupling_addresses, coupling_rows_into

try:  # the ufunc behind ``np.clip`` (numpy's ``_methods._clip`` calls it with the same arguments)
    from numpy._core.umath import clip as _clip  # numpy 2
except ImportError:  # numpy 1.26 (pyproject allows it): the same ufunc under its old module
    from numpy.core.umath import clip as _clip


def _contiguous(indices: np.ndarray) -> slice | np.ndarray:
    """Ascending consecutive indices as the slice of the same elements, else the indices."""
    indices = np.asarray(indices)
    if indices.ndim == 1 and len(indices) and indices.dtype.kind in "iu" and bool(np.all(np.diff(indices) == 1)):
        return slice(int(indices[0]), int(indices[-1]) + 1)
    return indices


@dataclass
class Equalities:
    """The equality rows: 6 per foot task (its pose error kept at 0, or corrected with
    ``feet_feedback``), then one per coupled joint pair (joint ids, follower = leader).

    Attributes:
        feet_tasks: mink FrameTasks of the controlled Naos' sole sites (targets set once).
        couplings: (leader, follower) joint ids.
        frame_rows: the compact rows of the feet tasks, by id(task).
        columns: (first, end), the dofs the rows are formed over (the moving robots');
            None: every dof.
    """

    feet_tasks: list[mink.FrameTask]
    couplings: list[tuple[int, int]]
    frame_rows: dict[int, FrameRows]
    columns: tuple[int, int] | None = None
    foot_gains: dict[int, float | None] | None = None
    """Per foot task (by id), how its rows are formed instead of the default: a gain k asks
    J Δq = −k e (its pose error fed back by k), None drops its rows (A = 0, b = 0: the foot is
    left to the objective, a stepping Nao's swing foot; :mod:`topo_nao.sim.footsteps`)."""

    @property
    def num_rows(self) -> int:
        return 6 * len(self.feet_tasks) + len(self.couplings)

    def rows(self, model: mujoco.MjModel, configuration: mink.Configuration,
             feet_feedback: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(A (n_eq, n), b (n_eq,)) at the configuration's kinematics over the n dofs of
        :attr:`columns` (every dof without), or (None, None)."""
        n_eq = self.num_rows
        if n_eq == 0:
            return None, None
        cfg = configuration
        first, end = (0, model.nv) if self.columns is None else self.columns
        columns = None if end - first == model.nv else (first, end)
        A, b = np.empty((n_eq, end - first)), np.empty(n_eq)
        gains = self.foot_gains
        for k, task in enumerate(self.feet_tasks):
            error = self.frame_rows[id(task)].error_and_jacobian_into(cfg, A[6 * k:6 * k + 6], columns)
            if gains and id(task) in gains:
                gain = gains[id(task)]
                if gain is None:
                    A[6 * k:6 * k + 6] = 0.0
                    b[6 * k:6 * k + 6] = 0.0
                else:
                    b[6 * k:6 * k + 6] = -gain * error
                continue
            b[6 * k:6 * k + 6] = -error if feet_feedback else 0.0
        if self.couplings:
            n = 6 * len(self.feet_tasks)
            self._coupling_rows(model, cfg.data.qpos, A[n:], b[n:], first)
        return A, b

    _addresses = None  # (model, couplings, their coupling_addresses), of _coupling_rows

    def _coupling_rows(self, model: mujoco.MjModel, q: np.ndarray, A: np.ndarray, b: np.ndarray,
                       first: int) -> None:
        """:func:`~topo_nao.control.tasks.joints.coupling_rows_into`, the joints' addresses
        looked up once per model and coupling list."""
        found = self._addresses
        if found is None or found[0] is not model or found[1] != self.couplings:
            found = self._addresses = (model, list(self.couplings), coupling_addresses(model, self.couplings))
        coupling_rows_into(found[2], q, A, b, first)


class InequalityRows(NamedTuple):
    """One frame's inequality rows and what the limits measured while filling them (a
    NamedTuple: immutable, and a fraction of a frozen dataclass's construction time).

    Attributes:
        C: (n_in, n) over the n dofs of the limits' columns, lower, upper: (n_in,); None
            without inequalities.
        clearances: per distance limit (in order), the soft rows of its distances.
        active_sigma, active_distance: how many σ and distance rows are active.
    """

    C: np.ndarray | None
    lower: np.ndarray | None
    upper: np.ndarray | None
    clearances: tuple[ClearanceRows, ...]
    active_sigma: int
    active_distance: int


@dataclass
class Inequalities:
    """The inequality limits, each in its fixed block of rows, in this order.

    Attributes:
        bound_limits: σ bounds of the writhe (eq. 7). balance_limits: support polygon,
            angular momentum, ZMP. robot_distance_limits: robot–robot distances (one per
            robot pair, in scenario order). self_distance_limits: each controlled Nao's.
        holds: robot pair → the index in ``robot_distance_limits`` of the limit whose
            contact hold closes between them.
    """

    bound_limits: list[WritheBoundLimit]
    balance_limits: list[DoubleSidedLimit]
    robot_distance_limits: list[RobotDistanceLimit]
    self_distance_limits: list[RobotDistanceLimit]
    holds: dict[tuple[str, str], int]
    columns: tuple[int, int] | None = None
    """(first, end), the dofs every limit's rows are formed over (each limit's ``columns``);
    None: every dof."""

    def __post_init__(self) -> None:
        ends = np.cumsum([0] + [limit.num_rows for limit in self.limits]).tolist()
        self.blocks = list(zip(ends[:-1], ends[1:]))
        """(first, end) row of each limit in the problem's C."""
        for limit in self.limits:
            limit.columns = self.columns

    @property
    def distance_limits(self) -> list[RobotDistanceLimit]:
        """The robot–robot distance limits, then the self-distance ones (their row order)."""
        return [*self.robot_distance_limits, *self.self_distance_limits]

    @property
    def limits(self) -> list[DoubleSidedLimit]:
        """Every limit, in the order of its rows."""
        return [*self.bound_limits, *self.balance_limits, *self.distance_limits]

    @property
    def num_rows(self) -> int:
        return self.blocks[-1][1] if self.blocks else 0

    def rows(self, configuration: mink.Configuration, dt: float,
             hold_depths: Mapping[tuple[str, str], HoldDepth | None]) -> InequalityRows:
        """Every limit's rows at the configuration, the distance limits' holds closing to
        ``hold_depths`` (robot pair → this frame's depth, None before the hold closes)."""
        n_in = self.num_rows
        if n_in == 0:
            return InequalityRows(None, None, None, (), 0, 0)
        first, end = (0, configuration.model.nv) if self.columns is None else self.columns
        C, lower, upper = np.empty((n_in, end - first)), np.empty(n_in), np.empty(n_in)
        depth_of = {k: hold_depths.get(pair) for pair, k in self.holds.items()}
        sigma = distance = 0
        clearances = []
        blocks = iter(self.blocks)
        for limit in self.bound_limits:
            a, b = next(blocks)
            sigma += limit.fill_rows(configuration, dt, C[a:b], lower[a:b], upper[a:b])
        for limit in self.balance_limits:
            a, b = next(blocks)
            limit.fill_rows(configuration, dt, C[a:b], lower[a:b], upper[a:b])
        for k, limit in enumerate(self.distance_limits):
            a, b = next(blocks)
            rows = limit.fill_clearance_rows(configuration, dt, C[a:b], lower[a:b], upper[a:b], depth_of.get(k))
            clearances.append(rows)
            distance += rows.active
        return InequalityRows(C, lower, upper, tuple(clearances), sigma, distance)


@dataclass
class JointBox:
    """Bounds on Δq per dof: joint ranges and velocity limits, frozen dofs at 0, and the
    Nao's HeadPitch(HeadYaw) range (:mod:`topo_nao.control.head_limit`).

    Attributes:
        vmax: velocity limit per dof [rad/s] (nv,) (inf where none). dof_limited: bool
        (nv,), the dof's joint has a range; dof_range: (nv, 2) [rad]. frozen: bool (nv,),
        dofs that cannot move (robots not controlled). head_limits: one per controlled Nao.
        stances: (leg dofs, from time [s]) of each holder Nao; from then on its legs move at
        most ``stance_speed`` [rad/s] (the controller's ``hold_leg_speed``).
    """

    vmax: np.ndarray
    dof_limited: np.ndarray
    dof_range: np.ndarray
    frozen: np.ndarray
    head_limits: list[HeadPitchBox]
    stances: list[tuple[np.ndarray, float]] = field(default_factory=list)
    stance_speed: float = np.inf

    def bounds(self, model: mujoco.MjModel, q: np.ndarray, dt: float, t: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) (nv,) at configuration q (nq,) for a step of dt [s] at time t [s]."""
        if self._model is not model:  # constants of the model, looked up once
            self._model, self._dof_qpos = model, model.jnt_qposadr[model.dof_jntid]
        lower, upper = joint_box(model, q, dt, self.vmax, self.dof_limited, self.dof_range, self.frozen,
                                 self._dof_qpos)
        for head in self.head_limits:
            head.tighten(q, lower, upper)
        step = self.stance_speed * dt
        for legs, start in self._stance_slices():
            if t >= start - 1e-9:
                # np.clip's own ufunc (np.clip calls it after three Python layers; the same
                # bits), in place on a slice where the legs' dofs are contiguous
                if type(legs) is slice:
                    _clip(lower[legs], -step, 0.0, out=lower[legs])
                    _clip(upper[legs], 0.0, step, out=upper[legs])
                else:
                    lower[legs] = _clip(lower[legs], -step, 0.0)
                    upper[legs] = _clip(upper[legs], 0.0, step)
        return lower, upper

    _model = None
    _dof_qpos = None
    _stances_seen = None
    _stances_sliced = ()

    def _stance_slices(self) -> list[tuple[slice | np.ndarray, float]]:
        """:attr:`stances` with each leg dof index array as a slice when contiguous (same
        elements, no fancy indexing); redone when the leg arrays (by identity) or their
        start times change (assembly sets them once; a leg array changed in place is not
        seen)."""
        seen = [(id(legs), start) for legs, start in self.stances] if self.stances else []
        if seen != self._stances_seen:
            self._stances_seen = seen
            self._stances_sliced = [(_contiguous(legs), start) for legs, start in self.stances]
        return self._stances_sliced
