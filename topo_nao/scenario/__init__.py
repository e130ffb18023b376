"""Scenario and sweep files: the declared schema, reading and strict validation.

A scenario is a YAML mapping (loaded with the safe loader). Every problem found is reported
as one line ``"<file>: <field path>: <what is wrong>"`` and raised together as a
:class:`~topo_nao.errors.ScenarioError`; nothing is run from an invalid file.
The schema is declared once, in ``schema/`` (types, units, ranges, defaults, descriptions;
one module per section group, see its ``__init__``); docs/scenarios.md's field reference and
the JSON Schema (``topo-nao schema``) are generated from it.

Modules, each importing only those before it: ``safe_yaml`` (YAML read safely), ``schema/``
(the declared sections and files; ``reader``, validation against the declaration, one line
per problem, and field paths, needs only its ``fields``, and a ``RobotConfig`` built in code
words its problems with it), ``assembled`` (the :class:`Scenario` a run uses), ``robot_config`` (robots: the model checks, placement), ``pair_config`` (pairs' paths and
contact bodies), ``motion`` (targets' sites, partner motion, pushes), ``comparison``
(joint-space line, frozen peer, peers), ``parse`` (the whole file: data → Scenario),
``files`` (built-ins, loading) and ``reference`` (the JSON Schema and the field reference).

Every public name is importable from ``topo_nao.scenario``; they are imported on first use,
so that listing the built-ins (``files``) needs neither pydantic nor the robot models.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    **dict.fromkeys((
        "ROBOT_NAME", "MAX_ROBOTS", "MAX_DURATION", "MIN_PHYSICS_DT", "MAX_SUBSTEPS", "MAX_FRAMES",
        "MAX_PHYSICS_STEPS", "MAX_SEED", "TIME_S", "PLACEMENT_M", "WEIGHT", "GAIN", "THRESHOLD", "MAX_LIST",
        "MAX_PAIRS", "MAX_TARGETS", "MAX_MOTIONS", "MAX_RUNS", "VARIANT_NAME"),
        "topo_nao.scenario.schema.bounds"),
    **dict.fromkeys(("RobotConfig", "RobotEntry", "Placement", "PROPORTION_KEYS"), "topo_nao.scenario.schema.robots"),
    **dict.fromkeys(("CoordinateKeyframe", "NAO_ARM_BODIES", "ContactConfig"), "topo_nao.scenario.schema.pairs"),
    **dict.fromkeys((
        "MODES", "ConstraintConfig", "ControllerConfig", "PositionTarget", "JointSine", "RecordingConfig",
        "FrozenComparison", "JointSpaceComparison", "Disturbance", "PEER_LINES", "CRITERIA", "ScenarioFile"),
        "topo_nao.scenario.schema.scenario_file"),
    **dict.fromkeys(("SweepFile",), "topo_nao.scenario.schema.sweep_file"),
    **dict.fromkeys((
        "HOLD_SETTLE_S", "Variant", "PathRef", "PairConfig", "PeerRun", "Scenario"),
        "topo_nao.scenario.assembled"),
    **dict.fromkeys(("Problems", "Token", "read", "declared_at", "declared_keys", "format_field_path",
                     "parse_field_path", "set_field", "show_value"), "topo_nao.scenario.reader"),
    **dict.fromkeys(("parse_scenario", "check_time_steps"), "topo_nao.scenario.parse"),
    **dict.fromkeys(("scenario_dir", "builtin_scenarios", "builtin_sweeps", "resolve_scenario_path",
                     "load_yaml", "load_scenario"), "topo_nao.scenario.files"),
    **dict.fromkeys(("json_schema", "field_reference"), "topo_nao.scenario.reference"),
    **dict.fromkeys(("COUPLED_JOINTS", "PROPORTION_PARTS"), "topo_nao.robots.nao_limits"),  # the Nao's, re-exported
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'topo_nao.scenario' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
