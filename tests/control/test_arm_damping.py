"""The inertia-weighted damping's floor (``controller.inertia_floor``, control.objective):
with M(q) alone a Nao's light arm joints are damped far less than the writhe rows ask of
them, and their servo targets swing back and forth from one control frame to the next; a
floor of 0.05 kg m² stops it (docs/holding.md, "Damping the arms")."""

from __future__ import annotations

import numpy as np

from topo_nao import Simulation, parse_scenario
from topo_nao.scenario import builtin_scenarios, load_yaml


def _arm_target_swing_mrad(t0: float, t1: float, inertia_floor: float | None = None) -> float:
    """Mean |c[k+1] − 2 c[k] + c[k−1]| [mrad] of robot a's shoulder and elbow servo targets
    over the frames in [t0, t1] [s] of the built-in holding (a period-2 oscillation of
    amplitude A gives 4 A), with ``controller.inertia_floor`` as built or as given."""
    data = load_yaml(builtin_scenarios()["holding"])
    data.update(duration=t1 + 0.1, recording={"enabled": False})
    if inertia_floor is not None:
        data.setdefault("controller", {})["inertia_floor"] = inertia_floor
    sim = Simulation(parse_scenario(data, file="holding.yaml"))
    assert sim.controller.objective.inertia_floor == (inertia_floor or 0.0)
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


def test_a_floor_on_the_damping_stops_the_arms_targets_swinging():
    swing_as_built = _arm_target_swing_mrad(1.0, 3.0)  # M(q) alone, the default
    swing_with_floor = _arm_target_swing_mrad(1.0, 3.0, inertia_floor=0.05)
    # measured: 1.6 mrad with M alone, 0.13 mrad with the floor (holding, a reaching for b)
    assert swing_as_built > 1.0
    assert swing_with_floor < 0.5
    assert swing_as_built > 5 * swing_with_floor
