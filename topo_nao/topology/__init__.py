r"""Topology coordinates: Gauss linking integrals, writhe matrices, (w, c, d).

Pure mathematics on arrays (imports numpy, numba and the standard library only).
Every formula is the one of ``docs/topology-math.md`` (cited below as "ref §n"),
which reads Ho, Komura, Ramamoorthy & Vijayakumar, "Controlling Humanoid Robots in
Topology Coordinates", IROS 2010, section II.

Conventions
-----------
* Points are float64 arrays ``(..., 3)`` in any length unit (results are dimensionless and
  invariant to rigid motions and uniform scaling).
* ``GLI(seg1, seg2)`` is paper eq. (1),
  ``1/(4π) ∫∫ (dγ1 × dγ2) · (γ1 − γ2) / |γ1 − γ2|³``, the standard Gauss linking-number
  sign: for two closed polygons it sums to the number of times γ2 passes through a disk
  spanning γ1 along γ1's right-hand normal (counted −1 against it).
  Reversing either segment negates it; swapping the two segments leaves it unchanged.
* The writhe matrix of chains ``P (n1+1, 3)`` and ``Q (n2+1, 3)`` is
  ``T[i, j] = GLI(P_i→P_{i+1}, Q_j→Q_{j+1})``, shape ``(n1, n2)``, rows = chain P
  (paper eq. 2); the writhe is ``w = T.sum()``.

Two implementations are kept: :func:`gli` / :func:`gli_gradient` are vectorised numpy
(broadcasting) and serve as the reference; the matrix functions (:func:`gli_matrix`,
:func:`writhe_matrix`, ...) run numba kernels (``@njit(cache=True, fastmath=False)``)
that the tests compare against the reference to ~1e-13. Call :func:`warm_up` once at
start-up so that compilation (or loading the on-disk cache) never lands in a control frame.

References: Van Oosterom & Strackee, IEEE TBME 30 (1983) 125 (solid angle of a triangle);
Klenin & Langowski, Biopolymers 54 (2000) 307 (GLI of two segments); Ho & Komura,
"Character motion synthesis by topology coordinates", CGF 28(2), 2009 (topology
coordinates; its equations for center and density were not available, see ref §3).

Modules, each importing only those before it: ``numerics`` (tolerances, the kernels'
compiler settings), ``reference`` (numpy GLI and gradient), ``kernels`` (numba),
``matrices`` (GLI and writhe matrices, their gradients), ``paths`` (path pairs cut out of
a tree matrix), ``coordinates`` ((w, c, d)) and ``desired`` (T_d). Import every name
from the package: ``from topo_nao.topology import writhe_matrix``.
"""

from __future__ import annotations

import numpy as np

from topo_nao.topology.coordinates import (
    TopologyCoordinates,
    block_coordinates,
    density_error,
    interaction_mass,
    interpolate_coordinates,
    topology_coordinates,
)
from topo_nao.topology.desired import (
    DesiredWrithe,
    _desired_kernel,
    _normalised_desired,  # noqa: F401 - its cache_clear() measures misses (bench, tests)
    desired_writhe_matrix,
    desired_writhe_matrix_info,
)
from topo_nao.topology.kernels import tree_gli_matrix_into, tree_pair_gradient
from topo_nao.topology.matrices import (
    accumulate_point_gradient,
    accumulate_segment_gradient,
    gli_matrix,
    gli_matrix_and_gradient,
    tree_gli_matrix,
    writhe_matrix,
    writhe_matrix_and_gradient,
)
from topo_nao.topology.numerics import DEGENERACY_TOLERANCE, INTERACTION_MASS_EPS, TOUCH_TOLERANCE
from topo_nao.topology.paths import path_writhe_matrix, path_writhe_matrix_and_gradient
from topo_nao.topology.reference import gli, gli_gradient

__all__ = [
    "DEGENERACY_TOLERANCE",
    "INTERACTION_MASS_EPS",
    "TOUCH_TOLERANCE",
    "DesiredWrithe",
    "TopologyCoordinates",
    "accumulate_point_gradient",
    "accumulate_segment_gradient",
    "block_coordinates",
    "density_error",
    "desired_writhe_matrix",
    "desired_writhe_matrix_info",
    "gli",
    "gli_gradient",
    "gli_matrix",
    "gli_matrix_and_gradient",
    "interaction_mass",
    "interpolate_coordinates",
    "path_writhe_matrix",
    "path_writhe_matrix_and_gradient",
    "topology_coordinates",
    "tree_gli_matrix",
    "tree_gli_matrix_into",
    "tree_pair_gradient",
    "warm_up",
    "writhe_matrix",
    "writhe_matrix_and_gradient",
]


def warm_up(run_only: bool = False) -> None:
    """Compile (or load from numba's on-disk cache) every kernel once, so that the first
    control frame does not pay for it. Cheap to call again. ``run_only``: only the kernels
    a run uses (the tree matrices, the coordinates, the desired matrix; not the polyline
    functions of the public API, ~10 % of a cold start's compile)."""
    if run_only:
        p = np.arange(9.0).reshape(3, 3) ** 1.5
        edges = np.array([[0, 1], [1, 2]], dtype=np.int64)
        G = tree_gli_matrix(p, edges, edges)
        topology_coordinates(G)
        block_coordinates(G, np.array([0, 1]), np.array([1, 0]), np.ones((2, 2)), np.empty((2, 2)))
        _desired_kernel(3, 2, 0.5, 0.5, 0.1, 0.5, 0.5, 0.1, 1e-12, 5)
        return
    rng = np.random.default_rng(0)
    p = rng.normal(size=(3, 3))
    q = rng.normal(size=(4, 3))
    T = writhe_matrix(p, q)
    T, dp, dq = writhe_matrix_and_gradient(p, q)
    accumulate_point_gradient(T, dp, dq)
    gli_matrix(p[:-1], p[1:], q[:-1], q[1:])
    gli_matrix_and_gradient(p[:-1], p[1:], q[:-1], q[1:])
    edges = np.array([[0, 1], [1, 2]], dtype=np.int64)
    tree_gli_matrix(p, edges, edges)
    topology_coordinates(T)
    block_coordinates(T, np.array([0, 1]), np.array([1, 0]), np.ones((2, 2)), np.empty((2, 2)))
    _desired_kernel(3, 2, 0.5, 0.5, 0.1, 0.5, 0.5, 0.1, 1e-12, 5)
