"""Scenario data the tests of several packages build: the built-in holding scenario with
changes, a short holding run pushed once, and a recorder that keeps the frames it is given."""

from __future__ import annotations

import yaml

from topo_nao.scenario import builtin_scenarios, parse_scenario
from topo_nao.sim.simulation import Simulation


def holding(**changes) -> dict:
    """The holding scenario's data with top-level keys replaced."""
    data = yaml.safe_load(builtin_scenarios()["holding"].read_text())
    for key, value in changes.items():
        data[key] = value
    return data


def holding_pair(duration: float, **changes) -> dict:
    """The holding scenario's data, ``duration`` [s] long, no recording, its pair's keys
    replaced (None: removed)."""
    data = yaml.safe_load(builtin_scenarios()["holding"].read_text())
    data["duration"] = duration
    data["recording"] = {"enabled": False}
    for key, value in changes.items():
        if value is None:
            data["pairs"][0].pop(key, None)
        else:
            data["pairs"][0][key] = value
    return data


def pushed_run(force, recorders=()) -> Simulation:
    """0.6 s of holding, a pushed at the torso with ``force`` [N] (3,) from 0.2 s for 0.1 s."""
    data = holding(duration=0.6, recording={"enabled": False},
                   disturbances=[{"body": "a/torso", "force": force, "start": 0.2, "duration": 0.1}])
    sim = Simulation(parse_scenario(data, file="push.yaml"))
    sim.run(list(recorders))
    return sim


class KeptFrames:
    """A recorder (topo_nao.recording's protocol) that keeps every frame record it is given."""

    def __init__(self):
        self.frames = []

    def start(self, scene):
        pass

    def log_frame(self, frame):
        self.frames.append(frame)

    def close(self, wait=True):
        pass
