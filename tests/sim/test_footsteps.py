"""Scripted footsteps of a controlled Nao (``robots.<r>.steps``) in dynamic runs: robot a
alone (b 1 m away, not controlled) takes two 2 cm steps and stands; the controls — the same
steps planned from the measured base (the project's dynamic planning), or without the gravity
feed-forward — fall or miss (docs/holding.md, "Scripted footsteps")."""

from __future__ import annotations

import numpy as np
import pytest

from topo_nao.scenario import parse_scenario
from topo_nao.sim import footsteps as sim_footsteps
from topo_nao.sim.simulation import Simulation

pytestmark = pytest.mark.slow

TWO_STEPS = [{"foot": "right", "forward": 0.02}, {"foot": "left", "forward": 0.02}]


def alone(steps=TWO_STEPS, duration=9.6, **changes) -> dict:
    """a alone (b 1 m away, not controlled, no contact): the stepping scene."""
    data = {
        "name": "step-alone", "mode": "dynamic", "duration": duration,
        "robots": {"a": {"x": 0.0, "y": 0.0, "yaw": 0.0, "steps": steps},
                   "b": {"x": 1.0, "y": 0.0, "yaw": 0.0, "controlled": False}},
        "pairs": [{"name": "hold", "paths": ["a/l_hand-r_hand", "b/head-l_foot"],
                   "schedule": [{"time": 0.0, "from_current": True}]}],
        "recording": {"enabled": False},
        "success": {"upright": True, "holder_tilt_max_rad": 0.07, "hold_window": [0.0, None],
                    "max_foot_slip_m": 0.004, "no_fallback_after": 0.0},
    }
    data.update(changes)
    return data


def simulate(data) -> Simulation:
    sim = Simulation(parse_scenario(data, file="steps.yaml"))
    status, _ = sim.run()
    assert status == "completed"
    return sim


def run(data) -> dict:
    return simulate(data).finish()


@pytest.fixture(scope="module")
def stepped_sim():
    """The two steps, and the controller's tasks and rows as the scenario made them."""
    sim = Simulation(parse_scenario(alone(), file="steps.yaml"))
    c = sim.controller
    before = ([t.cost.copy() for t in c.objective.upright_tasks], list(c.objective.extra_tasks),
              [(l.sole_geoms[:], l.margin) for l in c.inequalities.balance_limits if hasattr(l, "sole_geoms")])
    status, _ = sim.run()
    assert status == "completed"
    return sim, before


@pytest.fixture(scope="module")
def stepped(stepped_sim):
    return stepped_sim[0].finish()


def test_two_steps_forward_meet_upright_tilt_and_slip_against_the_footholds(stepped):
    m = stepped
    assert m["success"], m["criteria"]
    a = m["robots"]["a"]
    assert not a["fell"] and a["max_tilt_rad"] < 0.07 and m["qp"]["fallback"] == 0
    # the slip is judged from the planned footholds: the 2 cm steps themselves are not slip
    assert a["max_foot_slip_m"] < 0.004  # measured: 2.9 mm, the right foot settling after its landing
    holds = a["footholds"]
    for site in ("l_sole", "r_sole"):
        assert holds[site]["stepped_m"] == pytest.approx(0.02, abs=0.002)   # the plan put it 2 cm on
        assert holds[site]["offset_m"] < 0.004                               # and the foot is there
        assert holds[site]["final_m"][0] == pytest.approx(0.05, abs=0.003)   # both feet ~2 cm forward
        assert 0.0105 < holds[site]["max_lift_m"] < 0.02                     # lifted 1.2 cm (and the sole's tilt)


def test_without_steps_the_same_scene_has_no_footholds_and_stands_still():
    m = run(alone(steps=[], duration=1.0))
    assert "footholds" not in m["robots"]["a"] and m["success"]


def test_the_control_planned_from_the_measured_base_falls_or_misses(monkeypatch):
    monkeypatch.setattr(sim_footsteps.Footsteps, "kinematic_base", False)
    m = run(alone())
    a = m["robots"]["a"]
    assert not m["success"]
    assert a["fell"] or a["max_tilt_rad"] > 0.07 or a["max_foot_slip_m"] > 0.004  # measured: falls (tilt 1.1)


def test_the_control_without_the_gravity_feed_forward_lifts_the_feet_too_little(monkeypatch, stepped):
    monkeypatch.setattr(sim_footsteps.Footsteps, "feed_forward", False)
    m = run(alone())
    low = [m["robots"]["a"]["footholds"][s]["max_lift_m"] for s in ("l_sole", "r_sole")]
    high = [stepped["robots"]["a"]["footholds"][s]["max_lift_m"] for s in ("l_sole", "r_sole")]
    assert max(low) < 0.0100 < min(high), (low, high)  # measured: 8.5 / 7.9 mm against 13.5 / 13.6
    assert not m["success"] and not m["criteria"]["max_foot_slip_m"]["passed"]  # measured: 5.5 mm


def test_after_the_hand_back_the_controller_is_as_the_scenario_made_it(stepped_sim):
    """From 9.0 s a is planned from its measured base again, with the scenario's weights,
    rows and polygon: no task, gain or polygon of the steps is left behind."""
    sim, (upright, extra, polygons) = stepped_sim
    c = sim.controller
    assert not sim.footsteps.steppers[0].active
    for task, cost in zip(c.objective.upright_tasks, upright):
        assert (task.cost == cost).all()
    assert c.objective.extra_tasks == extra == []
    assert not c.equalities.foot_gains
    assert [(l.sole_geoms, l.margin) for l in c.inequalities.balance_limits if hasattr(l, "sole_geoms")] == polygons
    q = sim.planned_configuration()
    np.testing.assert_array_equal(q[:7], sim.data.qpos[:7])  # a's floating base: the measured one


def test_two_robots_step_at_once_each_along_its_own_heading():
    """b controlled too, turned to face a (yaw π), stepping left then right: each robot's
    steps go along its own feet's x axis, b's toward −x (measured: tilts 0.050 / 0.054,
    slips 2.8 / 2.0 mm)."""
    data = alone()
    data["robots"]["b"] = {"x": 1.0, "y": 0.0, "yaw": 3.14159,
                           "steps": [{"foot": "left", "forward": 0.02}, {"foot": "right", "forward": 0.02}]}
    m = run(data)
    assert m["success"], m["criteria"]
    for robot, x in (("a", 0.05), ("b", 0.95)):
        holds = m["robots"][robot]["footholds"]
        for site in ("l_sole", "r_sole"):
            assert holds[site]["planned_m"][0] == pytest.approx(x, abs=0.002), (robot, site)
            assert holds[site]["offset_m"] < 0.004


def test_a_stepping_run_exports_inside_the_velocity_limits(tmp_path):
    """examples/partner-steps.yaml's run could not be exported: the plan keeps to the velocity
    limits, but the gravity feed-forward added to it moved a's RKneePitch target 6.416 rad/s
    (limit 6.402) at 1.68 s. The commanded targets are rate-limited: every commanded leg
    target of the run keeps to the limit (the export's tolerance), and the export passes its checks (measured: tilt,
    slip and lift of the tests above move by 0.01 mm at most)."""
    from pathlib import Path

    from cli_inputs import call
    from topo_nao.export.trajectory import TOLERANCE_RAD
    from topo_nao.robots.nao_limits import JOINT_VMAX, NAO_LEG_JOINTS

    file = Path(__file__).resolve().parents[2] / "examples" / "partner-steps.yaml"
    out = tmp_path / "run"
    code, _, err = call("run", str(file), "--no-recording", "--quiet", "--out", str(out))
    assert code == 0, err
    header = (out / "joints.csv").read_text().splitlines()[0].split(",")
    rows = np.loadtxt(out / "joints.csv", delimiter=",", skiprows=1)
    dt = float(np.median(np.diff(rows[:, 0])))
    for k, column in enumerate(header):
        joint = column.split("/")[1] if column.startswith("a/") and column.endswith("/cmd") else None
        if joint in NAO_LEG_JOINTS:  # the legs' targets are the steps' (the others the controller's)
            step = np.abs(np.diff(rows[:, k])).max()
            assert step <= JOINT_VMAX[joint] * dt + TOLERANCE_RAD, (joint, step / dt)
    code, out_text, err = call("export", str(out), "--robot", "a", "--out", str(tmp_path / "a.json"))
    assert code == 0 and "inside every Nao V3.3 limit" in out_text, err


def test_a_robot_that_falls_stops_stepping_and_the_report_says_so():
    """a pushed 15 N sideways at 2.0 s, its right foot in the air, falls: the plan went on
    stepping the fallen robot, and the report gave ``stepped_m`` 0.020 for both feet and the
    left foot's ``max_lift_m`` 0.049 for its step due at 5.5-6.9 s, never taken. The steps
    stop when the fall is seen: the right foot never landed and the left never lifted, so
    nothing stepped, and ``stopped_s`` says when (measured: 2.3 s)."""
    data = alone(duration=9.5, disturbances=[{"body": "a/torso", "force": [0.0, 15.0, 0.0], "start": 2.0,
                                              "duration": 0.2}])
    sim = simulate(data)
    m = sim.finish()
    a = m["robots"]["a"]
    assert a["fell"]
    assert not sim.footsteps.steppers[0].active and sim.controller.objective.extra_tasks == []
    holds = a["footholds"]
    for site in ("l_sole", "r_sole"):
        assert holds[site]["stepped_m"] < 1e-9 and 2.0 < holds[site]["stopped_s"] < 3.0, (site, holds[site])
    assert holds["l_sole"]["max_lift_m"] == 0.0, holds  # its step was due at 5.5 s
    assert "stopped_s" not in run(alone())["robots"]["a"]["footholds"]["l_sole"]  # standing: not stopped


def test_a_held_soles_clearance_rows_are_left_out_so_a_step_near_the_partners_heels_is_feasible(monkeypatch):
    """partner-approach with b where a's approach to 17 cm brings a's toes within the 5 mm
    clearance of b's heels (an approach sweep's draw: b 17.26 cm in front, 5 mm to the side,
    turned 0.085 rad). With the held soles' clearance rows to b left out, the first second of
    the steps (the lead and the weight shift from 0.2 s) solves every frame; the control, the
    rows kept, makes the weight shift's frames infeasible (the stance foot's equality against
    "not closer" to b's sole) and they fall back (measured: every frame from 0.2 s; a falls)."""
    import yaml
    from topo_nao.scenario import builtin_scenarios

    data = yaml.safe_load(builtin_scenarios()["partner-approach"].read_text())
    data["robots"]["b"].update(x=0.17264, y=0.00516, yaw=0.08543)
    data["recording"] = {"enabled": False}
    fallbacks = {}
    for leave_out in (True, False):
        monkeypatch.setattr(sim_footsteps.Footsteps, "leave_out_held_soles", leave_out)
        sim = Simulation(parse_scenario(data, file="ap.yaml"))
        assert [s.forward for s in sim.scenario.robot("a").steps] == [pytest.approx(0.00264, abs=1e-5)] * 2
        fallbacks[leave_out] = sum(not sim.step().solved for _ in range(50))
    assert fallbacks[True] == 0 and fallbacks[False] >= 30, fallbacks
