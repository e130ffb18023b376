"""The paper's remaining experiments and claims, measured (interpolation, moving partner,
different bodies, mutual hold)."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml

from topo_nao.observe.criteria import Judged, evaluate
from topo_nao.robots.nao_limits import JOINT_VMAX
from topo_nao.scenario import builtin_scenarios, load_scenario
from topo_nao.app.peers import run_variants
from topo_nao.sim.drives import FrozenRobot
from topo_nao.sim.simulation import Simulation


def _run(scenario):
    sim = Simulation(scenario)
    status, wall = sim.run()
    return sim, sim.results(status, wall)


@pytest.mark.slow
def test_interpolation_four_routes_between_the_same_keyframes(builtin_run):
    """Fig. 8 with its controls, all four routes in one run (metrics.json comparison):

    - joint_space, the raw line: penetrates (> 1 cm) and passes through (a jump ≈ 1);
    - joint_space_constrained, the line tracked through the QP with the distance rows and
      balance but no writhe objective or σ rows: nothing penetrates or passes through, but
      it stops far from the second keyframe and loses the hold;
    - topology_paper, σ on the controlled pair only, no distance rows: no pass-through,
      but the volumes penetrate (the σ rows bound skeleton segments, not geoms);
    - topology, the full route: neither, and it reaches the neck hold.
    """
    metrics = builtin_run("interpolation").metrics  # the CLI's run, with its peers
    comparison = metrics["comparison"]
    assert list(comparison) == ["joint_space", "joint_space_constrained", "topology_paper", "topology"]
    for entry in comparison.values():
        assert {"max_penetration_m", "pass_through_frames", "max_tangle_jump", "final_joint_distance",
                "final"} <= set(entry), entry
        assert set(entry["final"]) == {"hold"} and entry["status"] == "completed"
    js, tracked, paper, topo = (comparison[k] for k in comparison)
    assert js["max_penetration_m"] > 0.01 and js["max_tangle_jump"] > 0.5 and js["pass_through_frames"] >= 1
    assert js["final_joint_distance"] < 1e-9  # the raw line ends on the second keyframe
    assert tracked["max_penetration_m"] <= 0.005 and tracked["pass_through_frames"] == 0
    assert tracked["final_joint_distance"] > 0.5  # stops about halfway (the keyframes are 1.44 rad apart)
    assert abs(tracked["final"]["hold"]["writhe"]) < 0.35
    assert paper["pass_through_frames"] == 0 and paper["max_tangle_jump"] < 0.5
    assert paper["max_penetration_m"] > 0.01
    assert topo["max_penetration_m"] <= 0.005 and topo["max_tangle_jump"] < 0.5 and topo["pass_through_frames"] == 0
    # and the topology route does arrive: the center moved up b's trunk to the neck
    final = metrics["pairs"][0]["final"]
    assert final["center"][1] < 0.25 and abs(final["writhe"]) > 0.4
    assert metrics["pairs"][0]["neck"]["held"]  # forearms around b's neck (closed onto it: not keyframe 2)
    assert topo["final"]["hold"] == final


@pytest.mark.slow
def test_partner_moves_a_frozen_hold_loses_while_the_controlled_one_keeps_it(builtin_run):
    """b, scripted, crouches forward and nods, sways and swings its arms with its feet
    planted; a keeps the hold in contact (the scenario's criteria, the issue's bar: within
    0.1 of the target writhe from the freeze on), and the same run with a's targets frozen
    from 3.5 s loses it (writhe error >= 0.19): the run's own hold criteria would fail on it."""
    run = builtin_run("partner-moves")
    metrics = run.metrics
    assert metrics["success"], metrics["criteria"]
    series = list(csv.DictReader((run.out / "timeseries.csv").open()))
    heights = [float(r["b/torso_height_m"]) for r in series]
    assert max(heights) - min(heights) > 0.05  # b really crouched and rose
    assert max(float(r["b/tilt_rad"]) for r in series) < 0.2  # with its trunk upright
    joints = list(csv.DictReader((run.out / "joints.csv").open()))
    for joint, low, high in (("LAnklePitch", -1.0, None), ("HeadPitch", None, 0.3)):  # shins forward, a nod
        angles = [float(r[f"b/{joint}/meas"]) for r in joints]
        assert (low is None or min(angles) < low) and (high is None or max(angles) > high), joint
    for joint in ("LShoulderPitch", "RShoulderRoll"):  # and swung its arms
        angles = [float(r[f"b/{joint}/meas"]) for r in joints]
        assert max(angles) - min(angles) > 0.4, joint
    assert metrics["robots"]["b"]["max_foot_slip_m"] < 0.005  # with its feet planted
    frozen, controlled = metrics["comparison"]["frozen"], metrics["comparison"]["controlled"]
    assert frozen["status"] == "completed" and frozen["from_s"] == controlled["from_s"] == 3.5
    assert frozen["max_writhe_error"] >= 0.19 and not frozen["fell"]  # lost by the writhe alone (measured 0.198)
    assert not controlled["fell"] and controlled["max_writhe_error"] <= 0.1
    assert frozen["contact_fraction"]["a-b"] < 0.8 <= controlled["contact_fraction"]["a-b"]  # b leaves the frozen arms
    success = yaml.safe_load(builtin_scenarios()["partner-moves"].read_text())["success"]
    assert frozen["min_abs_writhe"] < success["writhe_min_abs"] <= controlled["min_abs_writhe"]
    # the run's comparison criterion, judged on the frozen peer's figures, fails
    as_frozen = {**metrics, "comparison": {"controlled": frozen}}
    judged = evaluate({"controlled_writhe_error_max": success["controlled_writhe_error_max"]},
                      Judged(as_frozen, success, None))
    assert not judged["controlled_writhe_error_max"]["passed"]


def test_frozen_peer_holds_its_robots_targets_from_its_start():
    """The frozen peer's mechanism: from the freeze on, the robot's servo targets do not move."""
    sc = load_scenario("partner-moves", {"duration": 4.0})
    sim = Simulation(sc, drives=[FrozenRobot(sc.frozen)])
    a = sim.servos.of_robots({sc.frozen.robot})
    assert a.any() and not (a & ~sim.servos.controlled).any()  # exactly a's actuators
    targets = []

    class Targets:
        def start(self, scene):
            pass

        def log_frame(self, frame):
            targets.append((frame.time, sim.data.ctrl[a].copy()))

        def close(self):
            pass

    sim.run([Targets()])
    after = [c for t, c in targets if t > 3.5 + 0.021]
    before = [c for t, c in targets if 3.0 <= t <= 3.5]
    assert len(after) > 10 and all(np.array_equal(c, after[0]) for c in after)
    assert not all(np.array_equal(c, before[0]) for c in before)  # it was moving before the freeze


@pytest.mark.slow
def test_same_targets_work_for_other_bodies(tmp_path):
    """morphology.yaml's variants: the holding targets, no retuning, on b x0.8, a
    long-armed short-legged holder and a holder with twice the skeleton segments; each
    holds (its own criteria, which are holding's). The main case, a x1.25, runs in
    tests/test_runs.py with the variants folded into its success."""
    sc = load_scenario("morphology")
    holding = yaml.safe_load(builtin_scenarios()["holding"].read_text())
    data = yaml.safe_load(builtin_scenarios()["morphology"].read_text())
    assert data["pairs"] == holding["pairs"] and data["success"] == holding["success"]
    assert "controller" not in data and "constraints" not in data  # nothing retuned
    variants = {v.name: v for v in sc.variants}
    assert set(variants) == {"b-small", "long-arms", "subdivided"}
    for v in variants.values():  # a variant changes the bodies and placements only
        assert v.scenario.pairs == sc.pairs and v.scenario.success == sc.success
        assert v.scenario.controller == sc.controller and v.scenario.constraints == sc.constraints
    assert variants["long-arms"].scenario.robot("a").proportions == {"arms": 1.3, "legs": 0.85}
    assert variants["subdivided"].scenario.robot("a").skeleton_tree().path("l_hand-r_hand").num_segments == 16
    sims = [(v, Simulation(v.scenario)) for v in sc.variants]
    long_arms = dict((v.name, sim) for v, sim in sims)["long-arms"]
    m, vmax = long_arms.model, long_arms.controller.box.vmax
    for joint, factor in (("LElbowRoll", 1.3), ("RKneePitch", 0.85), ("HeadYaw", 1.0)):
        # Froude: each part's joints move 1/sqrt(its factor) as fast
        assert vmax[m.joint(f"a/{joint}").dofadr[0]] == pytest.approx(JOINT_VMAX[joint] / factor**0.5)
    results = run_variants(sims, tmp_path)
    for name, m in results.items():
        assert m["status"] == "completed" and m["success"], (name, m["criteria"])
        assert not any(r["fell"] for r in m["robots"].values())
        assert m["pairs"][0]["writhe_error"] <= 0.1
        rows = list(csv.DictReader((tmp_path / name / "timeseries.csv").open()))
        window = [abs(float(r["hold/w"]) - float(r["hold/target_w"])) for r in rows if float(r["time"]) >= 3.0]
        assert max(window) <= 0.1, name  # over the whole hold, not only at the end
    # and one failing variant fails the run (success is decided once, with the variants)
    _, vsim = sims[0]
    ok = {"success": True, "status": "completed"}
    assert vsim.results("completed", 1.0, variants={"ok": ok})["success"] is True
    metrics = vsim.results("completed", 1.0, variants={"ok": ok, "bad": {"success": False, "status": "completed"}})
    assert metrics["success"] is False and metrics["criteria"]["variant bad"]["passed"] is False


@pytest.mark.slow
def test_mutual_hold_both_pairs_reach_their_targets(builtin_run):
    metrics = builtin_run("mutual-hold").metrics
    assert metrics["success"], metrics["criteria"]
    assert len(metrics["pairs"]) == 2 and all(abs(p["final"]["writhe"]) > 0.3 for p in metrics["pairs"])


@pytest.mark.slow
def test_self_distance_rows_keep_limbs_out_of_the_own_body(monkeypatch):
    """Self-collisions are off in the physics; without the controller's self-distance rows
    the mutual hold pitches each head into its own chest (~9 mm), with them it does not."""
    import topo_nao.control.assembly as assembly

    sc = load_scenario("mutual-hold", {"duration": 4.0})
    _, with_rows = _run(sc)
    monkeypatch.setattr(assembly, "SELF_DISTANCE_ROWS", 0)
    _, without_rows = _run(sc)
    worst = lambda m: max(r["max_self_penetration_m"] for r in m["robots"].values())  # noqa: E731
    assert worst(without_rows) > 0.005
    assert worst(with_rows) < 0.001
