"""Solving a control frame's QP (:class:`FrameProblem`) over the dofs that can move.

The default is a persistent dense ProxQP with the PrimalDualLDLT backend, started every
frame from ProxQP's equality-constrained initial guess, its preconditioner refreshed every
:data:`PRECONDITIONER_REFRESH` frames (``update`` keeps the last one in between). The
problem's size is fixed for a controller (inactive rows carry infinite bounds), so the
solver's workspace is allocated once. Measured on the recorded holding frames (README
"Performance"): the previous call (PrimalLDLT, warm start from the previous frame's
primal-dual result, preconditioner refreshed every 50 frames) took ~2–3× as long and its
Δq ended up to 5e-2 rad from the exact optimum (eps_abs 1e-5 stops a warm start early on
these ill-conditioned problems, cond(H) ~ 1e5); this one stays within 1e-4 of it.

``TOPO_NAO_QP_BACKEND`` chooses another ProxQP backend or DAQP (:func:`qp_backend`).
A failed solve (non-finite data, or not solved even by a fresh solver) gives Δq = 0 (the
caller holds its last targets) and is counted.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
import proxsuite

from topo_nao.compiled import njit
from topo_nao.errors import ControllerError

PRECONDITIONER_REFRESH = 5
"""Frames between recomputations of ProxQP's preconditioner (``update`` reuses it in between)."""

QP_BACKEND_ENV = "TOPO_NAO_QP_BACKEND"
"""Environment variable choosing the frame QP's solver: unset or ``primal_dual`` (the
default: ProxQP, dense, PrimalDualLDLT), ``automatic`` (ProxSuite's own backend choice,
PrimalLDLT for these problems), ``primal`` (PrimalLDLT) or ``daqp`` (DAQP, a dual
active-set solver, cold-started every frame: the exact optimum, a fraction of ProxQP's
time). All give reproducible runs, but not bit-for-bit each other's (README "Performance")."""

QP_BACKENDS = {"automatic": "Automatic", "primal": "PrimalLDLT", "primal_dual": "PrimalDualLDLT", "daqp": "daqp"}
"""Values of :data:`QP_BACKEND_ENV` → ``proxsuite.proxqp.dense.DenseBackend`` members (or DAQP)."""

DEFAULT_QP_BACKEND = "primal_dual"
"""The :data:`QP_BACKENDS` key used when :data:`QP_BACKEND_ENV` is unset."""

DAQP_INFINITY = 1e30
"""DAQP's bound for "no bound" (it takes no inf)."""

QP_EPS_ABS = 1e-7
"""ProxQP's absolute tolerance on the primal and dual residuals. The problems are
ill-conditioned (cond(H) ~ 1e5: the inertia-weighted damping is small on the arms), so
Δq is only as accurate as ~eps / λ_min(H): 1e-5 left up to 7e-3 rad between two backends'
answers; 1e-7 costs about one PrimalDualLDLT iteration more and stays within ~1e-5 of
the exact optimum on the holding frames."""

CLOSEST_FEASIBLE_RETRY = True
"""A frame that ProxQP declares primally infeasible twice (warm, then fresh) is solved once
more in ProxSuite's closest-feasible mode (``primal_infeasibility_solving``), and its answer
taken if it meets every row to :data:`FEASIBILITY_TOLERANCE`. Why: every limit admits Δq = 0,
so only the equalities (the feet's, ~1e-5 m) can make a frame infeasible, and ProxQP's
certificate is not proof on these problems: a stepping Nao's frames with its head 3 mm from
its chest (a self-distance row at its bound) and three arm joints at the ends of their ranges
were declared infeasible (at the certificate tolerance 1e-8 and at 1e-12) while a solution
meeting every row exists — DAQP finds it, and the closest-feasible solve finds the same
optimum (docs/holding.md, "False infeasibility"). False: such frames fall back (the control)."""

FEASIBILITY_TOLERANCE = 1e-6
"""Largest row violation [m, rad] of a closest-feasible answer that is taken (ten times
:data:`QP_EPS_ABS`; the recorded frames' answers meet their rows to 1e-7)."""

MAX_QP_ITERATIONS = 50
"""ProxQP's cap on outer iterations per solve; frames need a handful."""

MAX_QP_INNER_ITERATIONS = 10
"""ProxQP's cap on inner iterations per outer one: a stalled solve gives up after a few
hundred iterations (a few ms) and is retried from a fresh solver."""


def qp_backend(value: str | None = None) -> str:
    """The DenseBackend member name (or ``"daqp"``) for ``value`` (default: the environment's
    :data:`QP_BACKEND_ENV`); raises ControllerError (exit 2) for an unknown name."""
    value = os.environ.get(QP_BACKEND_ENV, DEFAULT_QP_BACKEND) if value is None else value
    key = value.strip().lower() or DEFAULT_QP_BACKEND
    if key not in QP_BACKENDS:
        raise ControllerError(f"{QP_BACKEND_ENV}: unknown ProxQP dense backend {value!r} "
                              f"(one of {', '.join(QP_BACKENDS)})")
    if key == "daqp":
        import importlib.util  # noqa: PLC0415

        if importlib.util.find_spec("daqp") is None:
            raise ControllerError(f"{QP_BACKEND_ENV}: daqp is not installed (pip install daqp)")
    return QP_BACKENDS[key]


class FrameProblem(NamedTuple):
    """The QP of one control frame, over Δq (n,) [rad, m] of the dofs ``columns``::

        min ½ Δqᵀ H Δq + gᵀ Δq   s.t.   A Δq = b,   lower ≤ C Δq ≤ upper,   box_lower ≤ Δq ≤ box_upper

    built by :meth:`TopologyController.build <topo_nao.control.controller.TopologyController.build>`
    over the dofs from the first to the last of the controlled robots (the others' Δq is 0:
    their columns are never formed) and solved by :class:`FrameSolver` (which drops any
    dof in between that cannot move). Its size is fixed for a controller (inactive rows
    have infinite bounds), so the solver's workspace stays valid from frame to frame.

    Attributes:
        H: (n, n). g: (n,). A: (n_eq, n) and b: (n_eq,), or None without equalities.
        C: (n_in, n), lower, upper: (n_in,), or None without inequalities.
        box_lower, box_upper: (n,). pairs: the controlled pairs' states at this frame.
        time: [s]. active_rows: how many σ and distance rows are active (``sigma``,
        ``distance``; the others have infinite bounds).
        columns: (first, end): the dofs first … end − 1 the arrays' columns are (n =
            end − first); None: every dof of the model.
    """

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray | None
    b: np.ndarray | None
    C: np.ndarray | None
    lower: np.ndarray | None
    upper: np.ndarray | None
    box_lower: np.ndarray
    box_upper: np.ndarray
    pairs: tuple
    time: float
    active_rows: Mapping[str, int] = MappingProxyType({})
    columns: tuple[int, int] | None = None

    def column_range(self) -> tuple[int, int]:
        """(first, end) of :attr:`columns`, (0, n) when None."""
        return (0, len(self.g)) if self.columns is None else self.columns

    def over_every_dof(self, nv: int) -> FrameProblem:
        """The same problem over all nv dofs of the model (zero rows and columns and a zero
        box outside :attr:`columns`): the form to compare with a full build."""
        first, end = self.column_range()
        if first == 0 and end == nv:
            return self
        H = np.zeros((nv, nv))
        H[first:end, first:end] = self.H
        g, lo, hi = np.zeros(nv), np.zeros(nv), np.zeros(nv)
        g[first:end], lo[first:end], hi[first:end] = self.g, self.box_lower, self.box_upper

        def widen(M):
            if M is None:
                return None
            out = np.zeros((M.shape[0], nv))
            out[:, first:end] = M
            return out

        return self._replace(H=H, g=g, A=widen(self.A), C=widen(self.C), box_lower=lo, box_upper=hi, columns=None)


class QpSolution(NamedTuple):
    """The outcome of one frame's solve (as qpsolvers' ``Solution`` names its parts).

    Attributes:
        delta_q: Δq (nv,) [rad, m] of every dof (0 for those that cannot move); zeros when
            the solve fell back.
        solved: the QP was solved; otherwise ``status`` says why it fell back.
        status: ProxQP's status name (or DAQP's), or ``"fallback: <why>"``.
        iterations: the solver's iterations.
    """

    delta_q: np.ndarray
    solved: bool
    status: str
    iterations: int


_ABSENT = np.zeros(0)


def _finite_problem(H, g, A, b, C, lower, upper, box_lo, box_hi) -> bool:
    """No NaN in any of a problem's arrays (None: absent) and H finite (bounds may be ±inf):
    one compiled pass (:func:`_finite_arrays`) instead of a NumPy reduction per array."""
    absent = _ABSENT
    return _finite_arrays(H.reshape(-1), g, absent if A is None else A.reshape(-1), absent if b is None else b,
                          absent if C is None else C.reshape(-1), absent if lower is None else lower,
                          absent if upper is None else upper, box_lo, box_hi)


@njit(cache=True)
def _finite_arrays(H, g, A, b, C, lower, upper, box_lo, box_hi):  # pragma: no cover - compiled
    return (_all_finite(H) and _no_nan(g) and _no_nan(A) and _no_nan(b) and _no_nan(C) and _no_nan(lower)
            and _no_nan(upper) and _no_nan(box_lo) and _no_nan(box_hi))


@njit(cache=True)
def _no_nan(a):  # pragma: no cover - compiled
    for i in range(a.shape[0]):
        if np.isnan(a[i]):
            return False
    return True


@njit(cache=True)
def _all_finite(a):  # pragma: no cover - compiled
    for i in range(a.shape[0]):
        if not np.isfinite(a[i]):
            return False
    return True


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """Ascending indices as a slice when they are contiguous (the same elements, no fancy
    indexing), else the indices."""
    if len(indices) and int(indices[-1]) - int(indices[0]) + 1 == len(indices):
        return slice(int(indices[0]), int(indices[-1]) + 1)
    return indices


_PROXQP_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
"""ProxQP's status of a solved problem, looked up once (proxsuite's module ``__getattr__``
costs about a microsecond a frame)."""

_PROXQP_PRIMAL_INFEASIBLE = proxsuite.proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE
"""ProxQP's status of a problem it declares primally infeasible (:data:`CLOSEST_FEASIBLE_RETRY`)."""


def _largest_violation(x: np.ndarray, A, b, C, lower, upper, box_lo, box_hi) -> float:
    """The largest amount by which ``x`` misses a row of A x = b, lower ≤ C x ≤ upper and
    box_lo ≤ x ≤ box_hi (0 when it meets them all; absent rows: None)."""
    worst = max(float(np.max(box_lo - x, initial=0.0)), float(np.max(x - box_hi, initial=0.0)))
    if A is not None and len(b):
        worst = max(worst, float(np.max(np.abs(A @ x - b))))
    if C is not None and len(lower):
        Cx = C @ x
        worst = max(worst, float(np.max(lower - Cx)), float(np.max(Cx - upper)))
    return worst


def _solved(info, x: np.ndarray) -> bool:
    return info.status == _PROXQP_SOLVED and _all_finite(x)


class FrameSolver:
    """Solves a controller's frame problems over its moving dofs.

    Args:
        nv: dofs of the model. active_dofs: the dofs that may move (ascending).
        n_eq, n_in: the problems' fixed equality and inequality row counts.
        backend: a :func:`qp_backend` value (default: the environment's choice).
        columns: (first, end), the dofs the problems' arrays are over (:class:`FrameProblem`);
            default every dof.
    """

    def __init__(self, nv: int, active_dofs: np.ndarray, n_eq: int, n_in: int, backend: str | None = None,
                 columns: tuple[int, int] | None = None):
        self.nv = int(nv)
        self.active_dofs = np.asarray(active_dofs, dtype=np.int64)
        self.columns = (0, self.nv) if columns is None else (int(columns[0]), int(columns[1]))
        self.local_active = self.active_dofs - self.columns[0]
        """The active dofs as indices into the problems' columns."""
        self.active_slice = _as_slice(self.local_active)
        """The active dofs as a slice of the problems' columns when they are contiguous
        (same values, no fancy indexing), else their indices."""
        self._width = self.columns[1] - self.columns[0]
        self._scatter = _as_slice(self.active_dofs)
        """Where Δq of the active dofs goes in Δq (nv,): a slice when they are contiguous."""
        self.n_eq, self.n_in = int(n_eq), int(n_in)
        self.backend = qp_backend(backend)
        """ProxQP's DenseBackend member name, or ``"daqp"``."""
        self.solved_count = 0
        self.fallback_count = 0
        _finite_problem(np.zeros((1, 1)), np.zeros(1), None, None, None, None, None, np.zeros(1), np.zeros(1))  # compile
        # no moving dof (every robot driven from outside, topo_nao.naoqi): nothing to solve
        self._qp = self._new_solver() if len(self.active_dofs) else None

    def _new_solver(self) -> proxsuite.proxqp.dense.QP:
        """A dense ProxQP object of the problems' fixed size (see the module)."""
        dense = proxsuite.proxqp.dense
        backend = "Automatic" if self.backend == "daqp" else self.backend  # unused with DAQP
        qp = dense.QP(len(self.active_dofs), self.n_eq, self.n_in, True, dense.HessianType.Dense,
                      getattr(dense.DenseBackend, backend))
        s = qp.settings
        s.eps_abs = QP_EPS_ABS
        s.eps_rel = 0.0
        s.eps_primal_inf = 1e-8  # the default 1e-4 declares solvable IK problems infeasible
        s.eps_dual_inf = 1e-8
        s.max_iter = MAX_QP_ITERATIONS
        s.max_iter_in = MAX_QP_INNER_ITERATIONS  # a stalled solve fails fast, then retries fresh
        s.initial_guess = proxsuite.proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        s.verbose = False
        self._initialised = False
        self._updates = 0
        return qp

    def reduce(self, problem: FrameProblem) -> tuple:
        """The problem's arrays (H, g, A, b, C, lower, upper, box_lower, box_upper) over the
        active dofs (the arrays themselves when every dof of its columns moves). A problem
        over every dof of the model (``columns`` None, e.g. widened by
        :meth:`FrameProblem.over_every_dof`) is reduced as well."""
        H, g, A, b, C, lower, upper, box_lo, box_hi = problem[:9]
        if len(g) == self._width:
            act, moving = self.active_slice, self.local_active
        else:  # over every dof of the model
            act, moving = _as_slice(self.active_dofs), self.active_dofs
        if len(moving) < len(g):
            H, g = (H[act, act] if isinstance(act, slice) else H[np.ix_(act, act)]), g[act]
            A = A[:, act] if A is not None else None
            C = C[:, act] if C is not None else None
            box_lo, box_hi = box_lo[act], box_hi[act]
        return H, g, A, b, C, lower, upper, box_lo, box_hi

    def solve(self, problem: FrameProblem) -> QpSolution:
        """The :class:`QpSolution` of a frame problem; Δq = 0 (counted as a fallback) when
        its data are not finite or no solve succeeds."""
        if self._qp is None:  # no moving dof: Δq = 0 is the solution
            self.solved_count += 1
            return QpSolution(np.zeros(self.nv), True, "NO_MOVING_DOF", 0)
        if not _finite_problem(*problem[:9]):  # bounds may be ±inf
            self.fallback_count += 1
            return QpSolution(np.zeros(self.nv), False, "fallback: non-finite problem data", 0)
        arrays = self.reduce(problem)
        if self.backend == "daqp":
            return self._solve_daqp(arrays)
        info, x = self._run_solver(arrays)
        solved = _solved(info, x)
        if not solved and self._updates > 0:
            # A solve from a stale preconditioner can stall or report infeasibility; every
            # limit admits Δq = 0, so try once more from a fresh solver.
            self._qp = self._new_solver()
            info, x = self._run_solver(arrays)
            solved = _solved(info, x)
        status = None
        if not solved and info.status == _PROXQP_PRIMAL_INFEASIBLE and CLOSEST_FEASIBLE_RETRY:
            closest = self._closest_feasible(arrays)
            if closest is not None:
                (info, x), solved = closest, True
                status = f"{info.status.name} (closest-feasible retry)"
                self._qp = self._new_solver()  # the next frame starts from a fresh solver
        if not solved:
            self.fallback_count += 1
            self._qp = self._new_solver()  # the next frame starts from a fresh solver
            return QpSolution(np.zeros(self.nv), False, f"fallback: {info.status.name}", int(info.iter))
        self.solved_count += 1
        delta_q = np.zeros(self.nv)
        delta_q[self._scatter] = x
        return QpSolution(delta_q, True, status or info.status.name, int(info.iter))

    def _closest_feasible(self, arrays: tuple) -> tuple | None:
        """(info, x) of the problem solved in ProxSuite's closest-feasible mode when its
        answer meets every row (equalities, inequalities, box) to :data:`FEASIBILITY_TOLERANCE`;
        None otherwise (:data:`CLOSEST_FEASIBLE_RETRY`). The caller replaces its solver after
        this (``_new_solver`` resets the warm-start bookkeeping)."""
        qp = self._new_solver()
        qp.settings.primal_infeasibility_solving = True
        qp.init(*arrays)
        qp.solve()
        info, x = qp.results.info, qp.results.x
        if info.status != _PROXQP_SOLVED or not _all_finite(x):
            return None
        return (info, x) if _largest_violation(x, *arrays[2:]) <= FEASIBILITY_TOLERANCE else None

    def _run_solver(self, arrays: tuple) -> tuple:
        """(info, x) of one ProxQP solve: ``init`` on a fresh solver, else ``update``
        (the preconditioner refreshed every :data:`PRECONDITIONER_REFRESH` frames)."""
        qp = self._qp
        if not self._initialised:
            qp.init(*arrays)
            self._initialised = True
        else:
            self._updates += 1
            qp.update(*arrays, update_preconditioner=self._updates % PRECONDITIONER_REFRESH == 0)
        qp.solve()
        return qp.results.info, qp.results.x

    def _solve_daqp(self, arrays: tuple) -> QpSolution:
        """:meth:`solve` with DAQP (``TOPO_NAO_QP_BACKEND=daqp``): one cold solve of the
        reduced problem, box bounds as DAQP's simple bounds, then the double-sided rows,
        then the equalities; a failed solve falls back to Δq = 0 (counted)."""
        from ctypes import c_int  # noqa: PLC0415

        import daqp  # noqa: PLC0415 - only with this option

        H, g, A, b, C, lower, upper, box_lo, box_hi = arrays
        n = len(g)
        n_in = 0 if C is None else len(C)
        n_eq = 0 if A is None else len(A)
        rows = np.zeros((n_in + n_eq, n))
        upper_all = np.empty(n + n_in + n_eq)
        lower_all = np.empty(n + n_in + n_eq)
        upper_all[:n], lower_all[:n] = box_hi, box_lo
        if n_in:
            rows[:n_in] = C
            upper_all[n:n + n_in], lower_all[n:n + n_in] = upper, lower
        if n_eq:
            rows[n_in:] = A
            upper_all[n + n_in:] = lower_all[n + n_in:] = b
        np.clip(upper_all, -DAQP_INFINITY, DAQP_INFINITY, out=upper_all)
        np.clip(lower_all, -DAQP_INFINITY, DAQP_INFINITY, out=lower_all)
        sense = np.zeros(n + n_in + n_eq, dtype=c_int)
        sense[n + n_in:] = 5  # equality rows (DAQP's IMMUTABLE | ACTIVE)
        x, _, exitflag, info = daqp.solve(np.ascontiguousarray(H), np.ascontiguousarray(g), rows,
                                          upper_all, lower_all, sense)
        iterations = int(info.get("iterations", 0)) if isinstance(info, dict) else 0
        if exitflag <= 0 or not np.all(np.isfinite(x)):
            self.fallback_count += 1
            return QpSolution(np.zeros(self.nv), False, f"fallback: DAQP exit flag {exitflag}", iterations)
        self.solved_count += 1
        delta_q = np.zeros(self.nv)
        delta_q[self.active_dofs] = x
        return QpSolution(delta_q, True, "DAQP_SOLVED" if exitflag == 1 else f"DAQP_EXIT_{exitflag}", iterations)


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`_finite_arrays` and :func:`_all_finite`
    with the argument types a frame passes (1-d float64 arrays; an absent block as the
    empty :data:`_ABSENT`)."""
    a = np.zeros(2)
    _finite_problem(np.eye(2), a, None, None, np.zeros((1, 2)), a[:1], a[:1], a, a)
    _finite_problem(np.eye(2), a, np.zeros((1, 2)), a[:1], None, None, None, a, a)
    _all_finite(a)
