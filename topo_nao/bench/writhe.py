"""The writhe-matrix kernels (topo_nao.topology) on two polylines, against ``topoly.gln``."""

from __future__ import annotations

import math
import platform
import time

import numba
import numpy as np

from topo_nao import topology
from topo_nao.bench.timing import time_us


def _bench_chains(n_points: int, seed: int = 2010) -> tuple[np.ndarray, np.ndarray]:
    """Two smooth interleaved 20-point chains (a loose double helix plus noise)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n_points)
    chains = []
    for phase in (0.0, math.pi):
        theta = 3.0 * math.pi * t + phase
        pts = np.stack([0.1 * np.cos(theta), 0.1 * np.sin(theta), t], axis=1)
        chains.append(np.ascontiguousarray(pts + 0.01 * rng.normal(size=pts.shape)))
    return chains[0], chains[1]


def bench_topology(quick: bool = False) -> dict:
    """Time the writhe-matrix kernels on two 20-point polylines (19×19 segment pairs).

    Compares the vectorised numpy reference (:func:`topology.gli`,
    :func:`topology.gli_gradient`) with the numba kernels (:func:`topology.writhe_matrix`,
    :func:`topology.writhe_matrix_and_gradient`) and, if importable, ``topoly.gln`` on the
    same chains (it returns only the sum). Also times :func:`topology.desired_writhe_matrix`
    for an 8×6 matrix whose (c, d) change slightly every call (the controller's 50 Hz
    interpolation case) and :func:`topology.topology_coordinates`. Kernels are compiled
    by :func:`topology.warm_up` and every function is called before timing.

    Args:
        quick: fewer repetitions (a smoke run, for tests).

    Returns:
        JSON-able dict; each timing is ``{"median_us", "p95_us", "n"}``; ``"topoly"`` is
        ``{"skipped": reason}`` when topoly cannot be imported, and
        ``"ratio_numba_writhe_over_topoly"`` (median over median) is then None.
    """
    t0 = time.perf_counter()
    topology.warm_up()
    warm_up_s = time.perf_counter() - t0
    n_fast, n_slow, warm = (200, 30, 20) if quick else (5000, 500, 200)

    P, Q = _bench_chains(20)
    p1, p2, p3, p4 = P[:-1, None], P[1:, None], Q[None, :-1], Q[None, 1:]
    result: dict = {
        "chains": {"points": [int(P.shape[0]), int(Q.shape[0])], "segments": [19, 19]},
        "numba": numba.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "warm_up_s": round(warm_up_s, 3),
    }

    T_numba = topology.writhe_matrix(P, Q)
    T_numpy = topology.gli(p1, p2, p3, p4)
    _, dP, dQ = topology.writhe_matrix_and_gradient(P, Q)
    G_numpy = topology.gli_gradient(p1, p2, p3, p4)
    result["max_abs_diff_numba_vs_numpy"] = {
        "writhe": float(np.abs(T_numba - T_numpy).max()),
        "gradient": float(
            max(np.abs(dP - G_numpy[:, :, :2]).max(), np.abs(dQ - G_numpy[:, :, 2:]).max())
        ),
    }
    result["writhe_sum"] = float(T_numba.sum())

    result["writhe_numpy"] = time_us(lambda: topology.gli(p1, p2, p3, p4), n_slow, warm // 10)
    result["writhe_gradient_numpy"] = time_us(
        lambda: topology.gli_gradient(p1, p2, p3, p4), n_slow, warm // 10
    )
    result["writhe_numba"] = time_us(lambda: topology.writhe_matrix(P, Q), n_fast, warm)
    result["writhe_gradient_numba"] = time_us(
        lambda: topology.writhe_matrix_and_gradient(P, Q), n_fast, warm
    )
    sa, ea, sb, eb = P[:-1], P[1:], Q[:-1], Q[1:]
    result["gli_matrix_numba"] = time_us(lambda: topology.gli_matrix(sa, ea, sb, eb), n_fast, warm)
    result["gli_matrix_gradient_numba"] = time_us(
        lambda: topology.gli_matrix_and_gradient(sa, ea, sb, eb), n_fast, warm
    )

    try:
        import topoly  # noqa: PLC0415 - optional (`bench` extra)
    except Exception as exc:  # ImportError, or a broken compiled extension
        result["topoly"] = {"skipped": f"topoly not importable: {exc!r}"}
        result["ratio_numba_writhe_over_topoly"] = None
    else:
        P_list, Q_list = P.tolist(), Q.tolist()
        gln = float(topoly.gln(P_list, Q_list, precision_output=12))
        timing = time_us(
            lambda: topoly.gln(P_list, Q_list, precision_output=12), n_slow, warm // 10
        )
        timing["gln"] = gln
        timing["abs_diff_to_writhe_sum"] = abs(gln - result["writhe_sum"])
        timing["version"] = getattr(topoly, "__version__", "unknown")
        result["topoly"] = timing
        result["ratio_numba_writhe_over_topoly"] = round(
            result["writhe_numba"]["median_us"] / timing["median_us"], 5
        )

    result["desired_writhe_8x6"] = _bench_desired(n_fast)
    T = np.ascontiguousarray(topology.desired_writhe_matrix(8, 6, 1.5, (0.5, 0.5), 0.3))
    result["topology_coordinates_8x6"] = time_us(
        lambda: topology.topology_coordinates(T), n_fast, warm
    )
    return result


def _bench_desired(calls: int) -> dict:
    """desired_writhe_matrix(8, 6, ...) with (c, d) moving slightly every call (cache
    misses, warm-started fixed point), like interpolating coordinates at 50 Hz."""
    topology._normalised_desired.cache_clear()  # noqa: SLF001 - measure misses, not hits
    c1 = np.linspace(0.40, 0.60, calls)
    c2 = np.linspace(0.60, 0.45, calls)
    d = np.linspace(-0.6, 0.6, calls)
    samples = np.empty(calls)
    iterations = np.empty(calls)
    clock = time.perf_counter_ns
    topology.desired_writhe_matrix_info(8, 6, 2.0, (c1[0], c2[0]), d[0])
    for k in range(calls):
        t0 = clock()
        info = topology.desired_writhe_matrix_info(8, 6, 2.0, (c1[k], c2[k]), d[k])
        samples[k] = clock() - t0
        iterations[k] = info.iterations
    samples *= 1e-3
    return {
        "median_us": round(float(np.median(samples)), 3),
        "p95_us": round(float(np.percentile(samples, 95)), 3),
        "n": int(calls),
        "mean_iterations": round(float(iterations.mean()), 2),
        "max_iterations": int(iterations.max()),
    }
