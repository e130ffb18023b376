"""The writhe matrix of two curves of your own (topology functions alone, no simulator).

    python examples/writhe_of_two_curves.py

Two closed rings, sampled as polylines: when they are linked (a Hopf link) the sum of
their writhe matrix, the Gauss linking integral, is +-1; pulled apart it is 0. Then two
open chains twisted half a turn around each other, with their topology coordinates
(writhe, center, density), and the desired writhe matrix of the paper's eqs. 3-4 for
coordinates of your choice.
"""

import sys

import numpy as np

import topo_nao


def ring(center, normal_axis: int, n: int = 64, radius: float = 1.0) -> np.ndarray:
    """A closed polyline (n + 1, 3): a circle about ``center`` in the plane normal to an axis."""
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    pts = np.zeros((n + 1, 3))
    u, v = [k for k in range(3) if k != normal_axis]
    pts[:, u], pts[:, v] = radius * np.cos(a), radius * np.sin(a)
    return pts + np.asarray(center, dtype=float)


def main() -> int:
    linked = topo_nao.writhe_matrix(ring((0, 0, 0), 2), ring((1, 0, 0), 1))
    apart = topo_nao.writhe_matrix(ring((0, 0, 0), 2), ring((3, 0, 0), 1))
    print(f"linked rings: writhe matrix {linked.shape}, linking number {linked.sum():+.4f}")
    print(f"rings apart:  linking number {apart.sum():+.4f}")

    s = np.linspace(0.0, 1.0, 9)  # two 8-segment chains twisted half a turn about the z axis
    chain_a = np.column_stack([0.1 * np.cos(np.pi * s), 0.1 * np.sin(np.pi * s), s])
    chain_b = np.column_stack([-0.1 * np.cos(np.pi * s), -0.1 * np.sin(np.pi * s), s])
    T = topo_nao.writhe_matrix(chain_a, chain_b)
    c = topo_nao.topology_coordinates(T)
    print(f"half-twisted chains: writhe {c.writhe:+.3f}, center ({c.center[0]:.2f}, {c.center[1]:.2f}), "
          f"density {c.density:+.3f} rad")
    Td = topo_nao.desired_writhe_matrix(8, 8, writhe=0.8, center=(0.5, 0.5), density=0.0)
    back = topo_nao.topology_coordinates(Td)
    print(f"desired matrix for (0.8, (0.5, 0.5), 0): measures back as writhe {back.writhe:.3f}, "
          f"center ({back.center[0]:.2f}, {back.center[1]:.2f}), density {back.density:+.3f}")
    ok = abs(abs(linked.sum()) - 1) < 0.01 and abs(apart.sum()) < 0.01 and abs(back.writhe - 0.8) < 0.01
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
