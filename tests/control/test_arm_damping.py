"""The inertia-weighted damping's floor (control.objective.INERTIA_FLOOR): without it a
Nao's light arm joints are damped far less than the writhe rows ask of them, and their
servo targets swing back and forth from one control frame to the next."""

from __future__ import annotations

import numpy as np
from topo_nao import Simulation, load_scenario


def _arm_target_swing_mrad(t0: float, t1: float, inertia_floor: float | None = None) -> float:
    """Mean |c[k+1] − 2 c[k] + c[k−1]| [mrad] of robot a's shoulder and elbow servo targets
    over the frames in [t0, t1] [s] of the built-in holding (a period-2 oscillation of
    amplitude A gives 4 A), with the damping's least inertia as built or ``inertia_floor``."""
    sim = Simulation(load_scenario("holding", {"duration": t1 + 0.1, "recording": {"enabled": False}}))
    if inertia_floor is not None:
        sim.controller.objective.inertia_floor = inertia_floor
    m = sim.model
    arm = [i for i in range(m.nu) if (n := m.joint(m.actuator_trnid[i, 0]).name).startswith("a/")
           and ("Shoulder" in n or "Elbow" in n)]
    targets = []
    while sim.time < t1:
        sim.step()
        if sim.time >= t0:
            targets.append(sim.data.ctrl[arm].copy())
    c = np.array(targets)
    return float(np.abs(c[2:] - 2 * c[1:-1] + c[:-2]).mean() * 1000)


def test_the_arms_targets_do_not_swing_from_frame_to_frame():
    swing = _arm_target_swing_mrad(1.0, 3.0)
    swing_without_floor = _arm_target_swing_mrad(1.0, 3.0, inertia_floor=0.0)  # the control: M(q) alone
    # measured: 0.13 mrad with the floor, 1.6 mrad without (holding, a reaching for b)
    assert swing < 0.5
    assert swing_without_floor > 1.0
    assert swing_without_floor > 5 * swing

