"""topo-nao: two Nao humanoids in MuJoCo controlled in topology coordinates.

Reproduces Ho, Komura, Ramamoorthy, Vijayakumar, "Controlling Humanoid Robots in Topology
Coordinates", IROS 2010.

The public API (imported lazily: ``import topo_nao`` loads neither MuJoCo nor numba):

Scenarios
    `load_scenario` (a built-in name or a YAML path, with overrides such as
    ``{"duration": 2.0, "robots.b.x": 0.2}``), `parse_scenario` (a scenario built in code from a dict of the
    YAML form, docs/scenarios.md), `builtin_scenarios`, `Scenario`.
Running
    `run_scenario` (build, run and write a run directory: the CLI's ``topo-nao run``),
    `Simulation` (a scenario built and ready: ``step(targets)`` one control frame at a time
    with targets of your own, ``iter_frames()``, ``coordinates()``, ``writhe_matrices()``,
    ``finish(out_dir)``; its ``model``, ``data`` and ``controller`` are MuJoCo's and
    `TopologyController`'s), `TopologyController` (the per-frame QP alone:
    ``solve(qpos, targets)`` returns Δq).
Scenes
    `build_scene` and `RobotConfig` (the MuJoCo model of Naos or strands placed in a
    world; one `RobotConfig` describes a robot, in a scenario and in a scene).
Topology (pure numpy + numba, no simulator)
    `writhe_matrix` (two polylines, (n, 3) and (m, 3) points → (n−1, m−1) Gauss linking
    integrals), `topology_coordinates` (writhe, center, density of a writhe matrix),
    `TopologyCoordinates`, `desired_writhe_matrix` (eqs. 3–4), `interpolate_coordinates`.
Real robots
    `check_trajectory` and `Trajectory` (the Nao V3.3 limits of a joint trajectory;
    ``topo-nao export`` writes one for NAOqi), `robot_trajectory` (one Nao's trajectory of a
    run directory).
Errors
    `ScenarioError` (a scenario or sweep that does not validate, or a run directory that
    cannot be read: ``problems``, one line each, naming the file and the field),
    `TopoNaoError` (the base of every error topo-nao raises on purpose).

See examples/ for four short scripts that use it (docs/api.md, "Examples").
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

from topo_nao.control.solver_build import prefer_generic_build as _prefer_generic_build

_prefer_generic_build()  # before mink imports ProxSuite: reproducible runs (solver_build.py)

_EXPORTS = {
    "load_scenario": "topo_nao.scenario",
    "parse_scenario": "topo_nao.scenario",
    "builtin_scenarios": "topo_nao.scenario",
    "Scenario": "topo_nao.scenario",
    "run_scenario": "topo_nao.app.run",
    "Simulation": "topo_nao.sim.simulation",
    "RunResult": "topo_nao.app.run",
    "TopologyController": "topo_nao.control.controller",
    "FrameResult": "topo_nao.control.controller",
    "build_scene": "topo_nao.robots.scene",
    "RobotConfig": "topo_nao.scenario",
    "writhe_matrix": "topo_nao.topology",
    "topology_coordinates": "topo_nao.topology",
    "TopologyCoordinates": "topo_nao.topology",
    "desired_writhe_matrix": "topo_nao.topology",
    "interpolate_coordinates": "topo_nao.topology",
    "check_trajectory": "topo_nao.export.trajectory",
    "Trajectory": "topo_nao.export.trajectory",
    "robot_trajectory": "topo_nao.export.formats",
    "ScenarioError": "topo_nao.errors",
    "TopoNaoError": "topo_nao.errors",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'topo_nao' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The public API only (not the modules and helpers this file itself uses)."""
    return sorted(__all__)
