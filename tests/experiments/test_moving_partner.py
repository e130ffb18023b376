"""The moving partner (issue 20): a draw of an earlier robust partner sweep whose partner
the holder used to push over, held as built and with the two measures that keep it up
switched off (the control): the hold's yield to balance and the arm damping's floor."""

from __future__ import annotations

import copy

import pytest


from topo_nao.scenario import builtin_scenarios, load_yaml, parse_scenario
from topo_nao.sim.simulation import Simulation

FORMER_CROUCH = {"HipPitch": -0.15, "KneePitch": 0.675, "AnklePitch": -0.525}
"""The crouch partner-moves had then (amplitude = bias [rad]; bottom: hips -0.3, knees 1.35,
ankles -1.05): the shins lean 1.05 rad forward and the thighs 0.3 back, so b's trunk moves
6-7.5 cm away from a and 6 cm down. (The built-in squats now: docs/holding.md.)"""

FALLING_DRAW = {
    "legs": {"crouch_left": 0.8162042844753739, "crouch_right": 1.0928024782626242},
    "motion_scale": {"sway_left": 1.0457492987795987, "sway_right": 0.8113461460454084,
                     "arm_left": 1.0876879091306961, "arm_right": 0.8063966918094289},
    "robots.b": {"x": 0.18031804009425711, "y": 0.0005103489304831219, "yaw": 0.08582084415940125},
}
"""Draw 12 of the first sweep-robust-partner spread, which scaled each leg's crouch by its
own factor: there the controller that ignores balance brought both robots down while its
frozen peer stayed up. (That spread is gone from the sweep, since legs crouched apart drag
b's foot; the draw stays the yield's control.)"""


def _draw(hold_yield: bool, inertia_floor: float | None = None) -> dict:
    data = load_yaml(builtin_scenarios()["partner-moves"])
    for motion in data["partner_motion"]["b"]:
        if motion.get("group") == "crouch":
            motion["amplitude"] = motion["bias"] = FORMER_CROUCH[motion["joint"][1:]]
            motion["group"] = "crouch_left" if motion["joint"].startswith("L") else "crouch_right"
    data["motion_scale"] = {"b": {**FALLING_DRAW["legs"], **FALLING_DRAW["motion_scale"]}}
    data["robots"]["b"].update(FALLING_DRAW["robots.b"])
    data["recording"] = {"enabled": False}
    data.pop("comparison")
    data["success"].pop("controlled_writhe_error_max")
    data["success"].pop("frozen_min_writhe_error")
    data.setdefault("controller", {})["hold_yield"] = hold_yield
    sim = Simulation(parse_scenario(data, file="partner-moves.yaml"))
    if inertia_floor is not None:
        sim.controller.objective.inertia_floor = inertia_floor
    return sim.results(*sim.run())


@pytest.mark.slow
def test_without_the_yield_and_the_arm_damping_the_falling_draw_falls_again():
    """The same draw (b's former crouch 0.82 × on the left and 1.09 × on the right, b placed
    18 cm in front and turned 0.09 rad), as built and with both measures off: the hold's
    balance measures (``controller.hold_yield: false``: no yield, force cap, arm admittance,
    slow legs or tilt bound) and the arm damping's floor (``objective.inertia_floor`` 0). As built nobody falls; with neither, both robots do, while in the sweep its
    frozen peer stays up. Measured: either measure alone keeps both up (docs/holding.md)."""
    held, control = _draw(True), _draw(False, inertia_floor=0.0)
    assert not any(r["fell"] for r in held["robots"].values())
    assert control["robots"]["a"]["fell"] and control["robots"]["b"]["fell"]
