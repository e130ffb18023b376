"""The squeeze regulator (control.squeeze): the planned depth follows the force band."""

from __future__ import annotations

import numpy as np
import pytest

from topo_nao.control.squeeze import OPEN_DEPTH_M, OVER_FORCE_GAIN, RETREAT_DEPTH_M, SqueezeRegulator, admittance


def test_squeeze_regulator_moves_the_depth_toward_the_force_band():
    reg = SqueezeRegulator((0.5, 3.0), max_depth=0.01, gain=0.002, start=1.0)
    assert reg.update(0.5, 0.0, 0.02) == 0.0 and not reg.active(0.5)  # before the hold closes
    depths = [reg.update(1.0 + 0.02 * k, 0.0, 0.02) for k in range(50)]  # no force: press in
    assert np.all(np.diff(depths) > 0) and depths[-1] == pytest.approx(50 * 0.002 * 1.75 * 0.02)
    high = [reg.update(2.0 + 0.02 * k, 10.0, 0.02) for k in range(50)]  # too much: back off, fast
    assert np.all(np.diff(high) <= 0) and high[-1] == -RETREAT_DEPTH_M  # clipped at the retreat, below 0
    assert high[0] - depths[-1] == pytest.approx(0.002 * OVER_FORCE_GAIN * (1.75 - 10.0) * 0.02)
    opened = [reg.update(3.0 + 0.02 * k, 10.0, 0.02, open_hold=True) for k in range(50)]
    assert opened[-1] == -OPEN_DEPTH_M  # an opening hold plans its geoms 2 cm off the partner
    capped = SqueezeRegulator((0.5, 3.0), max_depth=0.01, gain=0.002, start=0.0)
    assert capped.band(1.0) == (0.5, 1.0) and capped.band(0.4) == (0.2, 0.4)
    assert capped.update(0.0, 1.5, 0.02, cap=1.0) < 0.0  # inside the band, above the cap: back off
    for k in range(10_000):
        reg.update(3.0, 0.0, 0.02)
    assert reg.depth == 0.01  # clipped at max_depth


@pytest.mark.parametrize("top", [0.5, 3.0, 5.0])
def test_the_admittance_brings_a_force_proportional_to_the_servo_error_back_to_the_band_top(top):
    """With f = k_p e (the force is the servo error), moving the targets by β of the error
    leaves (1 − β) f: exactly the band's top for every force above it, nothing below it.
    The share (f − f_top) / f_top (this function before) overshoots: at twice the top it
    takes the whole error, and the force falls to 0, under the band."""
    for force in np.linspace(0.0, 6.0 * top, 61):
        beta = admittance(float(force), top)
        assert 0.0 <= beta < 1.0
        if force <= top:
            assert beta == 0.0
        else:
            assert (1.0 - beta) * force == pytest.approx(top, rel=1e-12)
    assert admittance(1.0, 0.0) == 1.0 and admittance(0.0, 0.0) == 0.0  # a cap of 0: give the arm way fully
