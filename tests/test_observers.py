"""The per-frame observers' fast paths give the numbers of their reference computations,
frame by frame, on a dynamic holding run (contacts, penetration, a neck meter's arms)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from topo_nao import topology
from topo_nao.metrics import NeckHoldMeter, _support_margins
from topo_nao.scenario import load_scenario
from topo_nao.simulation import Simulation
from topo_nao.tasks import point_polygon_margin, support_polygon


def _zmp_reference(meter, data):
    """The ZMP as the meter computed it before (a loop over data.contact)."""
    total, moment, force = 0.0, np.zeros(2), np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        mine = c.geom1 in meter.geoms or c.geom2 in meter.geoms
        other = c.geom2 if c.geom1 in meter.geoms else c.geom1
        if not mine or meter.model.geom_bodyid[other] != 0:
            continue
        mujoco.mj_contactForce(meter.model, data, i, force)
        fz = abs((c.frame[:3] * force[0])[2])
        total += fz
        moment += fz * c.pos[:2]
    return None if total < 1e-6 else moment / total


@pytest.fixture(scope="module")
def frames():
    """Per frame of 3 s of dynamic holding (the arms close on b from 2 s): the fast and
    the reference value of every observer."""
    sim = Simulation(load_scenario("holding", {"duration": 3.0}))
    neck = NeckHoldMeter(sim.model, "a", "b")
    out = []
    for _ in sim.iter_frames():
        d = sim.data
        row = {"depth": [(m.depth(d), m.measure(d)[0]) for m in [*sim.penetration, *sim.self_penetration.values()]]}
        for meter in sim.balance.values():
            hull = support_polygon(sim.model, d, meter.soles)
            com = d.subtree_com[meter.torso, :2]
            zmp, ref = meter.zmp_point(d), _zmp_reference(meter, d)
            row.setdefault("zmp", []).append((zmp, ref))
            pts = np.array([com, zmp if zmp is not None else com])
            fast = _support_margins(d.geom_xpos[meter.soles], d.geom_xmat[meter.soles], meter._half, pts)
            row.setdefault("margins", []).append((fast, [point_polygon_margin(p, hull) for p in pts]))
        row["neck"] = (neck.measure(d), neck.measure_numpy(d))
        out.append(row)
    return sim, out


def test_penetration_depth_is_the_scan_s_depth(frames):
    sim, rows = frames
    pairs = [p for r in rows for p in r["depth"]]
    assert all(fast == ref for fast, ref in pairs)
    assert max(ref for _, ref in pairs) > 0  # some frames do penetrate (the squeeze, self contacts)


def test_zmp_and_support_margins_match_the_reference(frames):
    _, rows = frames
    zmps = [z for r in rows for z in r["zmp"]]
    assert sum(ref is not None for _, ref in zmps) > 0.9 * len(zmps)  # standing: feet on the floor
    for fast, ref in zmps:
        assert (fast is None) == (ref is None)
        if ref is not None:
            assert np.array_equal(fast, ref)
    for fast, ref in (m for r in rows for m in r["margins"]):
        assert np.allclose(fast, ref, rtol=0, atol=1e-15)


def test_neck_kernel_matches_numpy(frames):
    _, rows = frames
    for fast, ref in (r["neck"] for r in rows):
        for key in ref:
            assert np.allclose(fast[key], ref[key], rtol=0, atol=1e-15), key


def test_observed_writhe_values_are_the_gradient_kernel_s(frames):
    """The observer's value-only GLI kernel: the same numbers as the value the gradient
    kernel returns, on the observed (measured) skeleton."""
    sim, _ = frames
    ow = sim.observed
    assert not ow.gli_grad  # the observer computes no gradients
    sk = ow.skeleton
    e1, e2 = ow._edges["a"], ow._edges["b"]
    pts = sk.points
    T, _grad = topology.gli_matrix_and_gradient(pts[sk.edge_starts[e1]], pts[sk.edge_ends[e1]],
                                                pts[sk.edge_starts[e2]], pts[sk.edge_ends[e2]])
    assert np.array_equal(ow.gli[("a", "b")], T)
    assert math.isfinite(float(np.sum(T))) and np.max(np.abs(T)) > 0


def test_compiled_convex_hull_is_the_python_hull():
    """tasks.balance._convex_hull_2d (compiled) returns exactly the Python monotone chain's hull:
    rotated sole rectangles (collinear corners), integer grids (duplicates), random points."""
    from topo_nao.tasks.balance import _convex_hull_2d, _convex_hull_2d_py

    rng = np.random.default_rng(3)
    for t in range(600):
        if t % 3 == 0:
            a = rng.uniform(-np.pi, np.pi)
            R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
            c = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * rng.uniform(0.01, 0.1, 2)
            P = np.vstack([c @ R.T, c @ R.T + rng.normal(0, 0.05, 2) * (t % 2)])
        elif t % 3 == 1:
            P = rng.integers(-3, 4, (int(rng.integers(3, 12)), 2)).astype(float) * 0.01
        else:
            P = rng.normal(0, 0.1, (int(rng.integers(3, 12)), 2))
        fast, ref = _convex_hull_2d(P), _convex_hull_2d_py(P)
        assert fast.shape == ref.shape and np.array_equal(fast, ref), P
