"""OMPL RRT-Connect: the plain planner with a topological goal region, and the constrained
(projected / atlas) planner on the feet-planted manifold."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from topo_nao.bench.timing import stats_ms
from topo_nao.bench.validity import LEG_WORDS, FloatingBaseChecker, HoldWritheProbe, RobotValidityChecker


def topological_goal(si, checker: RobotValidityChecker, probe: HoldWritheProbe, threshold: float,
                     rng: np.random.Generator, deadline: list[float], tries_per_sample: int = 200):
    """An OMPL goal region {q : |w(q)| ≥ threshold} (a GoalSampleableRegion subclass).

    ``distanceGoal`` = max(0, threshold − |w|); ``sampleGoal`` draws configurations
    uniformly in the joint ranges and returns the first of ``tries_per_sample`` that
    passes the threshold (OMPL then discards the invalid ones); if none does, or the
    ``deadline[0]`` (perf_counter) has passed, it returns a state outside the bounds,
    which OMPL skips.
    """
    from ompl import base as ob  # noqa: PLC0415

    class TopologicalGoal(ob.GoalSampleableRegion):
        def __init__(self):
            super().__init__(si)
            self.setThreshold(1e-9)
            self.samples = 0
            self.hits = 0

        def writhe(self, values) -> float:
            return probe(checker.configure(values))

        def distanceGoal(self, state) -> float:  # noqa: N802 - OMPL API
            values = [state[i] for i in range(checker.dimension)]
            return max(0.0, threshold - abs(self.writhe(values)))

        def sampleGoal(self, state) -> None:  # noqa: N802
            for _ in range(tries_per_sample):
                if time.perf_counter() > deadline[0]:
                    break
                values = rng.uniform(checker.lower, checker.upper)
                self.samples += 1
                if abs(self.writhe(values)) >= threshold:
                    self.hits += 1
                    for i, v in enumerate(values):
                        state[i] = float(v)
                    return
            for i in range(checker.dimension):
                state[i] = float(checker.upper[i]) + 1.0

        def maxSampleCount(self) -> int:  # noqa: N802
            return 2**31 - 1

        def couldSample(self) -> bool:  # noqa: N802
            return True

    return TopologicalGoal()


_OMPL_SEED = 2010
_ompl_seeded = False


def ompl_modules():
    """(ob, og, ou) with OMPL's log quieted and its RNG seeded once per process.

    OMPL seeds all its random generators from one global seed that can be set only before
    the first one is made; the trials of this bench are successive draws after it.
    """
    global _ompl_seeded
    from ompl import base as ob, geometric as og, util as ou  # noqa: PLC0415

    ou.setLogLevel(ou.LOG_NONE)
    if not _ompl_seeded:
        ou.RNG.setSeed(_OMPL_SEED)
        _ompl_seeded = True
    return ob, og, ou


def state_space(checker: RobotValidityChecker):
    """OMPL real-vector space over the checker's joints, bounded by their ranges."""
    ob, _, _ = ompl_modules()
    n = checker.dimension
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(checker.lower[i]))
        bounds.setHigh(i, float(checker.upper[i]))
    space.setBounds(bounds)
    return space


def plan_rrtconnect(checker: RobotValidityChecker, start: Sequence[float], goal: Sequence[float] | None,
                    budget_s: float, goal_region: Callable | None = None) -> dict:
    """One RRT-Connect query in the joint box of ``checker`` with it as validity checker.

    Args:
        start: start values (dimension,). goal: goal values, or None with ``goal_region``
            (a callable si → OMPL goal) instead.
        budget_s: planning time budget [s].

    Returns:
        {"solved" (exact solution), "time_ms" (wall time of setup + solve), "status",
        "checks" (validity calls), "waypoints"}.
    """
    ob, og, _ = ompl_modules()
    n = checker.dimension
    space = state_space(checker)
    checks0 = checker.checks
    t0 = time.perf_counter()
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(checker)
    s = space.allocState()
    for i in range(n):
        s[i] = float(start[i])
    keep = []
    if goal is not None:
        g = space.allocState()
        for i in range(n):
            g[i] = float(goal[i])
        ss.setStartAndGoalStates(s, g)
    else:
        ss.setStartState(s)
        region = goal_region(ss.getSpaceInformation())
        keep.append(region)
        ss.setGoal(region)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    status = ss.solve(float(budget_s))
    elapsed = (time.perf_counter() - t0) * 1e3
    solved = bool(ss.haveExactSolutionPath())
    waypoints = int(ss.getSolutionPath().getStateCount()) if solved else 0
    return {"solved": solved, "time_ms": round(elapsed, 3), "status": str(status),
            "checks": checker.checks - checks0, "waypoints": waypoints}


def clip_into(checker: RobotValidityChecker, values: np.ndarray) -> np.ndarray:
    return np.clip(values, checker.lower, checker.upper)


def nearest_valid(checker: RobotValidityChecker, values: np.ndarray, rng: np.random.Generator,
                   radii: Sequence[float] = (0.02, 0.05, 0.1, 0.2), attempts: int = 25) -> np.ndarray | None:
    """A valid configuration near ``values`` (MoveIt's FixStartStateCollision: random
    samples in growing boxes around it); ``values`` itself when valid; None if none found."""
    values = clip_into(checker, values)
    if checker.is_valid(values):
        return values
    for r in radii:
        for _ in range(attempts):
            cand = clip_into(checker, values + rng.uniform(-r, r, len(values)))
            if checker.is_valid(cand):
                return cand
    return None


def summarise_trials(trials: list[dict], budget_s: float) -> dict:
    ok = [t["time_ms"] for t in trials if t["solved"]]
    return {"trials": len(trials), "success_rate": round(len(ok) / len(trials), 4) if trials else None,
            "median_ms": stats_ms(ok)["median"], "p95_ms": stats_ms(ok)["p95"],
            "median_ms_all": stats_ms([t["time_ms"] for t in trials])["median"],
            "budget_s": budget_s}


def feet_constraint(checker: FloatingBaseChecker):
    """An ``ompl.base.Constraint`` F(x) = feet residual (12 rows) on the checker's values."""
    ob, _, _ = ompl_modules()

    class FeetPlanted(ob.Constraint):
        def __init__(self):
            super().__init__(checker.dimension, 12)

        def function(self, x, out):
            out[:] = checker.feet_residual(x)

        def jacobian(self, x, out):
            out[:, :] = checker.feet_jacobian(x)

    return FeetPlanted()


def plan_constrained_rrtconnect(checker: FloatingBaseChecker, start: Sequence[float], budget_s: float,
                                probe: HoldWritheProbe, threshold: float, rng: np.random.Generator,
                                tries_per_sample: int = 200, goal_sigma: float = 0.1,
                                prefilter_margin: float = 0.1, atlas: bool = False) -> dict:
    """RRT-Connect on OMPL's ProjectedStateSpace of the feet-planted manifold.

    Ambient space: the checker's values (floating base offsets and joints) in their bounds;
    constraint: both soles at their reference poses (:func:`feet_constraint`, 12 rows,
    analytic Jacobian, OMPL's projection tolerance 1e-4); validity: the checker (collisions,
    feet tolerance, CoM margin). Goal: |w| ≥ ``threshold``, a GoalSampleableRegion that
    draws ambient configurations (arm and head joints uniform in their ranges; base and leg
    values from N(start, ``goal_sigma``²), clipped: uniform legs project mostly out of
    bounds or off balance), projects them onto the manifold and returns the first of
    ``tries_per_sample`` in bounds that passes (OMPL discards the invalid ones). Draws
    whose writhe before projection is below ``threshold − prefilter_margin`` are not
    projected (the projection moves base and legs, the writhe is mostly the arms').

    Returns:
        as :func:`plan_rrtconnect`, plus "goal_samples" and "goal_hits".
    """
    ob, og, _ = ompl_modules()
    n = checker.dimension
    start = np.asarray(start, dtype=float)
    near = np.array([True] * 6 + [any(w in j for w in LEG_WORDS) for j in checker.joints])
    ambient = state_space(checker)
    constraint = feet_constraint(checker)
    checks0 = checker.checks
    t0 = time.perf_counter()
    deadline = t0 + budget_s
    space = ob.AtlasStateSpace(ambient, constraint) if atlas else ob.ProjectedStateSpace(ambient, constraint)
    si = ob.ConstrainedSpaceInformation(space)
    ss = og.SimpleSetup(si)
    ss.setStateValidityChecker(checker)
    s = space.allocState()
    s.copy([float(v) for v in start])
    if atlas:
        space.anchorChart(s)
    ss.setStartState(s)
    counts = {"samples": 0, "hits": 0}

    class TopologicalGoal(ob.GoalSampleableRegion):
        def __init__(self):
            super().__init__(si)
            self.setThreshold(1e-9)

        def distanceGoal(self, state) -> float:  # noqa: N802 - OMPL API
            return max(0.0, threshold - abs(probe(checker.configure([state[i] for i in range(n)]))))

        def sampleGoal(self, state) -> None:  # noqa: N802
            for _ in range(tries_per_sample):
                if time.perf_counter() > deadline:
                    break
                x = rng.uniform(checker.lower, checker.upper)
                x[near] = start[near] + rng.normal(0.0, goal_sigma, int(near.sum()))
                x = np.ascontiguousarray(np.clip(x, checker.lower, checker.upper))
                counts["samples"] += 1
                # the writhe is mostly the arms': filter before the (20x dearer) projection
                if abs(probe(checker.configure(x))) < threshold - prefilter_margin:
                    continue
                if not constraint.project(x) or np.any(x < checker.lower) or np.any(x > checker.upper):
                    continue
                if abs(probe(checker.configure(x))) >= threshold:
                    counts["hits"] += 1
                    state.copy([float(v) for v in x])
                    return
            state.copy([float(u) + 1.0 for u in checker.upper])

        def maxSampleCount(self) -> int:  # noqa: N802
            return 2**31 - 1

        def couldSample(self) -> bool:  # noqa: N802
            return True

    goal = TopologicalGoal()
    ss.setGoal(goal)
    ss.setPlanner(og.RRTConnect(si))
    status = ss.solve(float(budget_s))
    elapsed = (time.perf_counter() - t0) * 1e3
    solved = bool(ss.haveExactSolutionPath())
    out = {"solved": solved, "time_ms": round(elapsed, 3), "status": str(status),
           "checks": checker.checks - checks0, "waypoints": 0,
           "goal_samples": counts["samples"], "goal_hits": counts["hits"]}
    if solved:  # check the answer independently of OMPL: on the manifold, valid, at the goal
        path = ss.getSolutionPath()
        states = [[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())]
        checks = checker.checks
        out["waypoints"] = len(states)
        out["path_max_feet_residual"] = float(max(np.abs(checker.feet_residual(x)).max() for x in states))
        out["path_states_valid"] = bool(all(checker.is_valid(x) for x in states))
        out["path_final_writhe"] = round(probe(checker.configure(states[-1])), 4)
        checker.checks = checks
    return out
