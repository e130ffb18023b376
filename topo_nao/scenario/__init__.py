"""Scenario files: schema, loading and strict validation.

A scenario is a YAML mapping (loaded with the safe loader). Every problem found is reported
as one line ``"<file>: <field path>: <what is wrong>"`` and raised together as a
:class:`~topo_nao.errors.ScenarioError`; nothing is run from an invalid file.
The schema, with units and defaults, is documented in ``docs/scenarios.md``.

Modules, each importing only those before it: ``schema`` (typed values and bounds),
``reader`` (:class:`FieldReader`: field conversion, one line per problem; the sweep file
reads with it too), ``robot_config`` (robots), ``pair_config`` (pairs, their schedules and
contact holds), ``motion`` (targets, partner motion, pushes), ``comparison`` (joint-space
line, frozen peer, peers), ``parse`` (the whole file: data → Scenario) and ``files``
(built-ins, loading). Every public name is importable from ``topo_nao.scenario``.
"""

from topo_nao.scenario.schema import (  # noqa: F401
    MODES,
    HOLD_SETTLE_S,
    ROBOT_NAME,
    MAX_ROBOTS,
    MAX_DURATION,
    MIN_PHYSICS_DT,
    MAX_SUBSTEPS,
    MAX_FRAMES,
    MAX_PHYSICS_STEPS,
    MAX_SEED,
    TIME_S,
    PLACEMENT_M,
    WEIGHT,
    GAIN,
    THRESHOLD,
    MAX_LIST,
    MAX_PAIRS,
    MAX_TARGETS,
    MAX_MOTIONS,
    COUPLED_JOINTS,
    RobotConfig,
    PROPORTION_PARTS,
    Variant,
    PathRef,
    CoordinateKeyframe,
    NAO_ARM_BODIES,
    ContactConfig,
    PairConfig,
    ConstraintConfig,
    ControllerConfig,
    PositionTarget,
    JointSine,
    RecordingConfig,
    FrozenComparison,
    JointSpaceComparison,
    Disturbance,
    PeerRun,
    PEER_LINES,
    CRITERIA,
    Scenario,
)
from topo_nao.scenario.reader import (  # noqa: F401
    FieldReader,
    MISSING,
    show_value,
    join_path,
    field_names,
)
from topo_nao.scenario.comparison import set_field  # noqa: F401
from topo_nao.scenario.parse import (  # noqa: F401
    parse_scenario,
    VARIANT_NAME,
    check_time_steps,
)
from topo_nao.scenario.files import (  # noqa: F401
    scenario_dir,
    builtin_scenarios,
    resolve_scenario_path,
    load_yaml,
    load_scenario,
)

__all__ = [
    'MODES',
    'HOLD_SETTLE_S',
    'ROBOT_NAME',
    'MAX_ROBOTS',
    'MAX_DURATION',
    'MIN_PHYSICS_DT',
    'MAX_SUBSTEPS',
    'MAX_FRAMES',
    'MAX_PHYSICS_STEPS',
    'MAX_SEED',
    'TIME_S',
    'PLACEMENT_M',
    'WEIGHT',
    'GAIN',
    'THRESHOLD',
    'MAX_LIST',
    'MAX_PAIRS',
    'MAX_TARGETS',
    'MAX_MOTIONS',
    'COUPLED_JOINTS',
    'RobotConfig',
    'PROPORTION_PARTS',
    'Variant',
    'PathRef',
    'CoordinateKeyframe',
    'NAO_ARM_BODIES',
    'ContactConfig',
    'PairConfig',
    'ConstraintConfig',
    'ControllerConfig',
    'PositionTarget',
    'JointSine',
    'RecordingConfig',
    'FrozenComparison',
    'JointSpaceComparison',
    'Disturbance',
    'PeerRun',
    'PEER_LINES',
    'CRITERIA',
    'Scenario',
    'parse_scenario',
    'VARIANT_NAME',
    'check_time_steps',
    'FieldReader',
    'MISSING',
    'show_value',
    'join_path',
    'field_names',
    'set_field',
    'scenario_dir',
    'builtin_scenarios',
    'resolve_scenario_path',
    'load_yaml',
    'load_scenario',
]
