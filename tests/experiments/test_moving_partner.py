"""The moving partner (issue 20): a draw of the robust partner sweep whose partner the
holder used to push over, held with the yield and without it (the control)."""

from __future__ import annotations

import copy

import pytest

from topo_nao.scenario import builtin_scenarios, load_yaml, parse_scenario
from topo_nao.sim.simulation import Simulation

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


def _draw(hold_yield: bool) -> dict:
    data = load_yaml(builtin_scenarios()["partner-moves"])
    for motion in data["partner_motion"]["b"]:
        if motion.get("group") == "crouch":
            motion["group"] = "crouch_left" if motion["joint"].startswith("L") else "crouch_right"
    data["motion_scale"] = {"b": {**FALLING_DRAW["legs"], **FALLING_DRAW["motion_scale"]}}
    data["robots"]["b"].update(FALLING_DRAW["robots.b"])
    data["recording"] = {"enabled": False}
    data.pop("comparison")
    data["success"].pop("controlled_writhe_error_max")
    data["success"].pop("frozen_min_writhe_error")
    data.setdefault("controller", {})["hold_yield"] = hold_yield
    sim = Simulation(parse_scenario(data, file="partner-moves.yaml"))
    return sim.results(*sim.run())


@pytest.mark.slow
def test_with_the_yield_off_the_falling_draw_falls_again():
    """The same draw (b's crouch 0.82 × on the left and 1.09 × on the right, b placed 18 cm
    in front and turned 0.09 rad), with the hold's balance measures (yield, force cap, arm admittance, slow
    legs, tilt bound) on and off: on, nobody falls; off (``controller.hold_yield: false``),
    both robots do (measured: p95 contact force 34 N), while in the sweep its frozen peer
    stays up."""
    held, control = _draw(True), _draw(False)
    assert not any(r["fell"] for r in held["robots"].values())
    assert control["robots"]["a"]["fell"] and control["robots"]["b"]["fell"]
