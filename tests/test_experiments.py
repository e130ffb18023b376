"""The paper's remaining experiments and claims, measured (interpolation, moving partner,
different bodies, mutual hold)."""

from __future__ import annotations


import numpy as np
import pytest
import yaml

from topo_nao.scenario import builtin_scenarios, load_scenario, parse_scenario
from topo_nao.simulation import Simulation, frozen_comparison, joint_space_comparison


def _run(scenario):
    sim = Simulation(scenario)
    status, wall = sim.run()
    return sim, sim.results(status, wall)


def test_interpolation_four_routes_between_the_same_keyframes():
    """Fig. 8 with its controls, all four routes in one run (metrics.json comparison):

    - joint_space, the raw line: penetrates (> 1 cm) and passes through (a jump ≈ 1);
    - joint_space_constrained, the line tracked through the QP with the distance rows and
      balance but no writhe objective or σ rows: nothing penetrates or passes through, but
      it stops far from the second keyframe and loses the hold;
    - topology_paper, σ on the controlled pair only, no distance rows: no pass-through,
      but the volumes penetrate (the σ rows bound skeleton segments, not geoms);
    - topology, the full route: neither, and it reaches the neck hold.
    """
    sc = load_scenario("interpolation")
    sim, metrics = _run(sc)
    comparison = joint_space_comparison(sc, metrics, sim)
    assert list(comparison) == ["joint_space", "joint_space_constrained", "topology_paper", "topology"]
    for entry in comparison.values():
        assert {"max_penetration_m", "pass_through_frames", "max_tangle_jump", "final_joint_distance",
                "final"} <= set(entry)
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


def test_partner_moves_while_the_hold_is_kept_and_a_frozen_hold_drifts():
    """b, scripted, crouches 8 cm, sways and swings its arms with its feet planted; a keeps
    the hold in contact (the scenario's criteria), and the same run with a's targets frozen
    from 3.5 s drifts further from the target writhe and loses contact more often."""
    sc = load_scenario("partner-moves")
    sim = Simulation(sc)
    torso = sim.model.body("b/torso").id
    hand = sim.model.body("b/LGripper").id
    heights, hands = [], []

    class Partner:
        def start(self, scene):
            pass

        def log_frame(self, frame):
            heights.append(frame.body_xpos[torso, 2])
            hands.append(frame.body_xpos[hand].copy())

        def close(self):
            pass

    status, wall = sim.run([Partner()])
    comparison = frozen_comparison(sc, sim)
    metrics = sim.results(status, wall, comparison=comparison)
    assert metrics["success"], metrics["criteria"]
    assert max(heights) - min(heights) > 0.06  # b really crouched and rose
    assert np.ptp(np.array(hands), axis=0).max() > 0.05  # and swung its arms
    assert metrics["robots"]["b"]["max_foot_slip_m"] < 0.005  # with its feet planted
    frozen, controlled = comparison["frozen"], comparison["controlled"]
    assert frozen["max_writhe_error"] > 1.5 * controlled["max_writhe_error"]
    assert frozen["contact_fraction"]["a-b"] < controlled["contact_fraction"]["a-b"] - 0.1
    assert not controlled["fell"] and controlled["max_writhe_error"] <= 0.1


@pytest.mark.parametrize("scales", [(1.25, 1.0, 0.20), (1.0, 0.8, 0.16)], ids=["a x1.25", "b x0.8"])
def test_same_targets_work_for_a_different_body(scales):
    """morphology.yaml, and its second case: the holding targets, no retuning."""
    scale_a, scale_b, x_b = scales
    data = yaml.safe_load(builtin_scenarios()["morphology"].read_text())
    data["robots"]["a"]["scale"], data["robots"]["b"]["scale"], data["robots"]["b"]["x"] = scale_a, scale_b, x_b
    holding = yaml.safe_load(builtin_scenarios()["holding"].read_text())
    assert data["pairs"] == holding["pairs"] and data["success"] == holding["success"]
    assert "controller" not in data and "constraints" not in data  # nothing retuned
    _, metrics = _run(parse_scenario(data, file="morphology.yaml"))
    assert metrics["success"], metrics["criteria"]


def test_mutual_hold_both_pairs_reach_their_targets():
    _, metrics = _run(load_scenario("mutual-hold"))
    assert metrics["success"], metrics["criteria"]
    assert len(metrics["pairs"]) == 2 and all(abs(p["final"]["writhe"]) > 0.3 for p in metrics["pairs"])


def test_self_distance_rows_keep_limbs_out_of_the_own_body(monkeypatch):
    """Self-collisions are off in the physics; without the controller's self-distance rows
    the mutual hold pitches each head into its own chest (~9 mm), with them it does not."""
    import topo_nao.controller as controller

    sc = load_scenario("mutual-hold", {"duration": 4.0})
    _, with_rows = _run(sc)
    monkeypatch.setattr(controller, "SELF_DISTANCE_ROWS", 0)
    _, without_rows = _run(sc)
    worst = lambda m: max(r["max_self_penetration_m"] for r in m["robots"].values())  # noqa: E731
    assert worst(without_rows) > 0.005
    assert worst(with_rows) < 0.001
