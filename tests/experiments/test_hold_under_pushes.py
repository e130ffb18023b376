"""The hold under pushes, end to end: it survives a 12 N push from every direction, and a soft
squeeze does not anchor the holder against the front push."""

from __future__ import annotations

import pytest

from topo_nao.scenario import parse_scenario
from topo_nao.sim.simulation import Simulation

from scenario_data import holding as _holding  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("force", [
    pytest.param([-12.0, 0.0, 0.0], id="front"),
    pytest.param([12.0, 0.0, 0.0], id="back"),
    pytest.param([0.0, -12.0, 0.0], id="left"),
    pytest.param([0.0, 12.0, 0.0], id="right")])
def test_the_hold_survives_a_12_n_push_from_every_direction(force):
    """12 N for 0.2 s on a's torso, 5 s into holding (2 s into the established hold): both
    robots stay up and every criterion of holding is met over the hold window. From the
    front, a tips onto its heel edge and the hold, which now holds it up, keeps it (the
    yield counts only the margin a contact takes; docs/holding.md)."""
    data = _holding(recording={"enabled": False},
                    disturbances=[{"body": "a/torso", "force": force, "start": 5.0, "duration": 0.2}])
    sim = Simulation(parse_scenario(data, file="push.yaml"))
    status, wall = sim.run()
    metrics = sim.results(status, wall)
    assert metrics["success"], {k: v for k, v in metrics["criteria"].items() if not v["passed"]}


@pytest.mark.slow
def test_a_soft_squeeze_does_not_anchor_the_holder_against_the_front_push():
    """The control: the same 12 N from the front with holding's squeeze band lowered to
    0.5-3 N (b no longer anchors a firmly enough): a falls backwards."""
    data = _holding(recording={"enabled": False},
                    disturbances=[{"body": "a/torso", "force": [-12.0, 0.0, 0.0], "start": 5.0, "duration": 0.2}])
    data["pairs"][0]["contact"]["force"] = [0.5, 3.0]
    sim = Simulation(parse_scenario(data, file="push.yaml"))
    status, wall = sim.run()
    assert sim.results(status, wall)["robots"]["a"]["fell"]
