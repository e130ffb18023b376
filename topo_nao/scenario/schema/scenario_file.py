"""The scenario file (:class:`ScenarioFile`, docs/scenarios.md) and its sections besides
the robots and the pairs: the QP's hard rows (``constraints``) and weights
(``controller``), ``recording``, position ``targets``, the scripted ``partner_motion``,
``disturbances``, the ``comparison`` runs, the ``success`` criteria and the ``variants``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, create_model

from topo_nao.observe.criteria import NEEDS, REGISTRY
from topo_nao.scenario.schema.bounds import (
    GAIN,
    MAX_DURATION,
    MAX_FRAMES,
    MAX_LIST,
    MAX_MOTIONS,
    MAX_PAIRS,
    MAX_ROBOTS,
    MAX_SEED,
    MAX_SUBSTEPS,
    MAX_TARGETS,
    MAX_WRITHE_SUM_WEIGHT,
    MAX_WRITHE_WEIGHT,
    MIN_PHYSICS_DT,
    TIME_S,
    WEIGHT,
    BodyText,
    FieldPath,
    GroupName,
    GroupNameOrNone,
    JointValues,
    MotionFactor,
    PeerName,
    RunName,
    Position,
    RobotName,
    SiteText,
    Time,
    VariantName,
    Vector3,
)
from topo_nao.scenario.schema.fields import (
    Declared,
    Entry,
    Expect,
    Quantity,
    F,
    Flag,
    NamedEntries,
    Integer,
    Number,
    Text,
    number_or_none,
    rule,
)
from topo_nao.scenario.schema.pairs import PairEntry
from topo_nao.scenario.schema.robots import RobotEntry

MODES = ("dynamic", "kinematic")
PEER_LINES = ("none", "raw", "tracked")

CRITERIA: dict[str, str] = {name: c.description for name, c in REGISTRY.items()}
"""Success criteria a scenario may set, with their meaning."""


def _end_after_start(raw: dict) -> list:
    """The rule of a section with ``start`` (default 0) and ``end`` [s]: end after start."""
    start, end = number_or_none(raw.get("start", 0.0)), number_or_none(raw.get("end"))
    if start is not None and end is not None and end <= start:
        return [rule(("end",), f"{raw['end']} must be after start ({start})", raw["end"])]
    return []



class ConstraintConfig(Declared):
    """``constraints``: the QP's hard rows."""

    sigma: Number = F(0.2, "bound on |T_ij + ΔT_ij| of controlled pairs, |T + ΔT| ≤ max(σ, |T|) (paper "
                      "eq. 7)", gt=0.0, le=0.5)
    sigma_all_pairs: Flag = F(True, "true: bound the closest segment pairs of every two robots (eq. 7 extended: "
                              "no limb passes through any other); false: the controlled pairs' entries only (eq. 7 "
                              "as written)")
    com_margin: Number = F(0.01, "each controlled Nao's CoM ground projection kept this far inside its support "
                           "polygon (no row for a strand nor a robot with controlled: false)", unit="m",
                           ge=0.0, le=0.05)
    angular_momentum_max: Number = F(0.05, "bound on each controlled Nao's centroidal angular momentum, per axis "
                                     "(no row for a strand nor a robot with controlled: false)",
                                     unit="kg m²/s", gt=0.0, le=100.0)
    collision_distance: Number = F(0.005, "minimum distance kept between the two robots' geoms (the "
                                   "robot_distance rows) and between the geoms of each controlled Nao's own "
                                   "parts (the self_distance rows)", unit="m",
                                   ge=0.0, le=0.1)
    feet_fixed: Flag = F(True, "keep each controlled Nao's feet in their initial pose on the floor (6 rows per "
                         "foot)")
    writhe_bound: Flag = F(True, "false: no σ rows at all (neither form of eq. 7)")
    robot_distance: Flag = F(True, "the robot–robot distance rows (beyond the paper); false: none")
    self_distance: Flag = F(True, "each controlled Nao's self-distance rows (beyond the paper); false: none")
    zmp: Flag = F(False, "eq. 9's ZMP rows: each controlled Nao's cart-table ZMP of the CoM acceleration Δq "
                  "implies, inside its support polygon")
    zmp_margin: Number = F(0.005, "the support polygon of the ZMP rows shrunk by this (zmp: true only)", unit="m",
                           ge=0.0, le=0.05)
    tilt_max: Number = F(0.1, "each controlled Nao that holds with contact keeps its torso within this of the "
                         "vertical (a holder reaches with its arms, it does not lean on its partner); with "
                         "controller.hold_yield: false there are no tilt rows and this does nothing", unit="rad",
                         gt=0.0, le=1.5)


class ControllerConfig(Declared):
    """``controller``: weights and rates of the topology controller."""

    writhe_gain: Number = F(0.5, "fraction of the writhe-matrix error asked for per frame", gt=0.0, le=1.0)
    writhe_weight: Number = F(30.0, "weight of each writhe-matrix entry's error (times each pair's weight, the "
                              "product also at most 1e4); at most 1e4: at 1e5 the holder falls (holding, measured)",
                              ge=0.0, le=MAX_WRITHE_WEIGHT)
    writhe_sum_weight: Number = F(10.0, "weight of the total writhe's error (paper eq. 2; times each pair's "
                                  "weight, the product also at most 1e6: at 1e7 the QP fails on a third of the "
                                  "frames, holding, measured)", ge=0.0, le=MAX_WRITHE_SUM_WEIGHT)
    posture_weight: Number = F(0.05, "weight pulling the joints toward the initial posture", unit="1/rad", **GAIN)
    damping: Number = F(3.0, "weight of the step ‖Δq‖² (times each robot's motion_cost)", **WEIGHT)
    iterations: Integer = F(1, "QP solves per control frame in kinematic mode (dynamic uses one); metrics.json "
                            "qp and timing_ms.control count the frames' first, qp.later_iterations the others "
                            "(their counts, last fallback and time a frame); no_fallback_after judges both", ge=1, le=100)
    inertia_weighted: Flag = F(True, "weigh the step by the joint-space inertia M(q) (its kinetic energy)")
    inertia_floor: Number = F(0.0, "the least joint inertia the inertia-weighted step weighs a dof with (0: M alone); "
                              "0.05 stops the arms' targets swinging from frame to frame but, measured, makes a "
                              "holder too slow to yield to a partner at its toe edge (docs/holding.md)",
                              unit="kg m²", ge=0.0, le=1.0)
    upright_weight: Number = F(1.0, "weight keeping each controlled Nao's torso orientation; at most 1000: at 1e4 "
                               "the QP fails on most frames (holding, measured)", unit="1/rad", ge=0.0, le=1e3)
    leg_posture_weight: Number = F(3.0, "posture weight of the Nao's leg joints (the legs carry the balance)",
                                   unit="1/rad", **GAIN)
    hold_yield: Flag = F(True, "contact holds yield to both robots' balance (docs/holding.md): below yield_margin "
                         "of ZMP margin the writhe target follows the measured one and the squeeze is capped; above "
                         "its band the arms follow the partner; the holder's legs move slowly and its torso keeps "
                         "within constraints.tilt_max. false: none of it (the yield's control)")
    yield_margin: Number = F(0.025, "ZMP margin below which a hold yields (hold_yield: true only)", unit="m",
                             ge=0.0, le=0.08)
    open_margin: Number = F(0.01, "ZMP margin at which a hold yields fully (and opens if its contact takes the "
                            "margin); below yield_margin (hold_yield: true only)", unit="m", ge=0.0, le=0.08)
    hold_leg_speed: Number = F(0.2, "from a contact hold's start, the holder Nao's leg joints move at most this "
                               "fast (0 locks them); with hold_yield: false the legs are not slowed and this does "
                               "nothing", unit="rad/s", ge=0.0, le=10.0)

    @classmethod
    def rules(cls, raw):
        low = number_or_none(raw.get("open_margin", 0.01))
        high = number_or_none(raw.get("yield_margin", 0.025))
        if low is not None and high is not None and low >= high:
            return [rule(("open_margin",), f"{raw.get('open_margin', 0.01)} must be below controller.yield_margin "
                         f"({high})", raw.get("open_margin", 0.01))]
        return []


class RecordingConfig(Declared):
    """``recording``: what recording.rrd holds."""

    enabled: Flag = F(True, "write recording.rrd")
    every: Integer = F(1, "log every n-th control frame", ge=1, le=MAX_FRAMES)
    tree_tangles: Flag = F(True, "log the writhe of all path pairs of the two robots each logged frame")


class PositionTarget(Declared):
    """``targets[k]``: a soft task moving a controlled robot's site toward a world point (a
    target on a robot with ``controlled: false`` is refused: the controller does not move
    that robot, so nothing would follow it)."""

    site: SiteText = F(doc="'<robot>/<site>', a skeleton node of a controlled robot (l_hand_tip, ...)")
    position: tuple[Position, Position, Position] = F(doc="target point in the world [x, y, z]", unit="m")
    weight: Number = F(1.0, "task weight; at most 1000: at 1e4 the QP fails on every frame (holding, measured)",
                       unit="1/m", gt=0.0, le=1e3)
    start: Number = F(0.0, "active from", unit="s", **TIME_S)
    end: Number | None = F(None, "active until (absent or null: the end)", unit="s", **TIME_S)

    @classmethod
    def rules(cls, raw):
        return _end_after_start(raw)




class JointSine(Declared):
    """``partner_motion.<robot>[i]``: scripted motion of one joint,
    q0 + ramp(t)·(bias + amplitude·sin(2π(t−start)/period + phase)).

    q0 is the joint's initial value; ramp(t) rises from 0 to 1 over ``ramp`` seconds after
    ``start``; ``bias`` shifts the swing (bias = amplitude gives a one-sided motion from q0,
    e.g. a crouch that never over-straightens the knee).
    """

    joint: Text = F(doc="a hinge joint of the robot (not the Nao's RHipYawPitch: it follows LHipYawPitch)")
    amplitude: Number = F(doc="of the swing", unit="rad", ge=-3.0, le=3.0)
    period: Number = F(doc="of the swing, at least two control frames", unit="s", ge=1e-3, le=MAX_DURATION)
    phase: Number = F(0.0, "of the sine", unit="rad", ge=-100.0, le=100.0)
    start: Number = F(0.0, "when the motion starts", unit="s", **TIME_S)
    ramp: Number = F(1.0, "time over which it fades in from start", unit="s", **TIME_S)
    bias: Number = F(0.0, "offset of the swing", unit="rad", ge=-3.0, le=3.0)
    group: GroupNameOrNone = F("", "names the joints that move together (a leg's crouch, an arm's swing): "
                                       "motion_scale multiplies a whole group's amplitude and bias")


class Disturbance(Declared):
    """``disturbances[k]``: an external push on one body (dynamic mode), through MuJoCo's
    ``xfrc_applied``, active for start ≤ t < start + duration at physics-step resolution."""

    body: BodyText = F(doc="'<robot>/<body>', a body of the robot's MJCF (a/torso, a/Head, ...)")
    force: Vector3 = F(doc="world frame, at the body's centre of mass", unit="N")
    start: Number = F(doc="when the push starts", unit="s", **TIME_S)
    duration: Number = F(doc="how long it lasts, at least one physics step", unit="s", gt=0.0, le=MAX_DURATION)
    torque: Vector3 = F((0.0, 0.0, 0.0), "world frame", unit="N m")


class JointSpaceComparison(Declared):
    """``comparison.joint_space``: the peer of a topology-coordinate interpolation (paper
    Fig. 8): the same motion as a linear interpolation of one robot's joints, from its
    initial posture to ``to`` over [start, end]; the other robots hold still."""

    robot: RobotName = F(doc="the robot whose joints are interpolated")
    to: JointValues = F(doc="joint values reached at end", unit="rad")
    start: Number = F(0.0, "the interpolation starts", unit="s", **TIME_S)
    end: Number = F(doc="the interpolation ends", unit="s", **TIME_S)

    @classmethod
    def rules(cls, raw):
        return _end_after_start(raw)


class FrozenComparison(Declared):
    """``comparison.frozen``: a peer run with ``robot``'s servo targets held from ``start``
    on (its controller stops), to show what the controller does while the partner moves.
    Dynamic mode only."""

    robot: RobotName = F(doc="a controlled robot")
    start: Number = F(doc="the freeze, before the end of the run", unit="s", **TIME_S)


class PeerEntry(Declared):
    """``comparison.peers.<name>``: a run next to the main run, in the same process, judged
    beside it in ``metrics.json`` ``comparison.<name>``."""

    line: Literal["none", "raw", "tracked"] = F("none", "none: the controller, as the main run; raw: the "
                                                "joint-space line of comparison.joint_space instead of the "
                                                "controller; tracked: that line as a joint-tracking objective")
    overrides: Annotated[dict[FieldPath, Any], Expect("a mapping field path → value")] = F(
        {}, "field path → value replacing the main scenario's (as a sweep's "
                                   "overrides; not name, mode or comparison)")


class Comparison(Declared):
    """``comparison``: runs next to the main run (``metrics.json`` ``comparison.<name>``)."""

    joint_space: JointSpaceComparison | None = F(None, "a joint-space line (needed by peers with line raw or "
                                                 "tracked)")
    frozen: FrozenComparison | None = F(None, "the same run with a robot's servo targets frozen")
    main: Annotated[PeerName, Expect("a name (letters, digits, _)")] = F("topology", "the main run's key in comparison")
    peers: Annotated[dict[PeerName, Entry(PeerEntry)], NamedEntries,
                     Expect("a mapping peer name → {line, overrides}")] | None = F(
        None, "name → peer run (default with joint_space: {joint_space: {line: raw}})", min_length=1)


def _criterion_field(name: str) -> tuple[Any, Any]:
    criterion = REGISTRY[name]
    doc = criterion.description + "".join(f" ({NEEDS[need][0]})" for need in criterion.needs)
    if criterion.kind == "flag":
        return Flag | None, F(None, doc)
    if criterion.kind == "time":
        return Number | None, F(None, doc, unit="s", **TIME_S)
    if criterion.kind == "window":
        return Annotated[tuple[Time, Time | None], Expect("[t0, t1] in seconds (t1 may be null: the end)")] | None, \
            F(None, doc, unit="s")
    low, high = criterion.bounds  # the quantity's own range (a share 0–1, ...): outside it never passes or fails
    tp = Annotated[Number | None, Quantity(criterion.what)] if criterion.what else Number | None
    return tp, F(None, doc, ge=low, le=high)


class _SuccessRules(Declared):
    @classmethod
    def rules(cls, raw):
        out = []
        if "tracking_start" in raw and "tracking_writhe_error_max" not in raw:
            out.append(rule(("tracking_start",), "only meaningful with tracking_writhe_error_max", raw["tracking_start"]))
        window = raw.get("hold_window")
        if isinstance(window, list) and len(window) == 2:
            t0, t1 = number_or_none(window[0]), number_or_none(window[1])
            if t0 is not None and t1 is not None and t0 >= t1:
                out.append(rule(("hold_window",), f"{window}: the window is empty (t0 must be before t1)", window))
        return out


Success = create_model(
    "Success", __base__=_SuccessRules, __doc__="``success``: the criteria a run is judged by; only those given "
    "are evaluated (metrics.json ``criteria``).", __module__=__name__,
    **{name: _criterion_field(name) for name in REGISTRY})


class VariantEntry(Declared):
    """``variants.<name>``: one more body for the same scenario, run after the main one and
    judged by the same criteria."""

    description: Text = F("", "one line")
    robots: Annotated[dict[RobotName, Entry(RobotEntry)], NamedEntries,
                      Expect("a mapping robot → fields to replace")] = F(
        doc="robot → the fields replacing its own (any but model; x, y, yaw or place replace its placement)",
        min_length=1)


class ScenarioFile(Declared):
    """A scenario file: one YAML mapping (docs/scenarios.md)."""

    name: RunName | None = F(None, "names the run directory (default: the file's name, made plain; letters of any "
                             "script kept)")
    description: Text = F("", "one line shown by topo-nao list")
    mode: Literal["dynamic", "kinematic"] = F("dynamic", "dynamic: MuJoCo physics; kinematic: Δq integrated, "
                                              "no physics")
    duration: Number = F(doc="simulated time, a whole number of control frames (control_dt)", unit="s", gt=0.0,
                         le=MAX_DURATION)
    physics_dt: Number = F(0.002, "MuJoCo step (dynamic mode, at most 0.025: the Naos do not stand still at a "
                           "coarser one; in kinematic mode it does nothing, but control_dt must still be a whole "
                           "multiple of it: the same file may run with --mode dynamic)",
                           unit="s", ge=MIN_PHYSICS_DT, le=0.05)
    control_dt: Number = F(0.02, "the controller's period, a whole multiple of physics_dt (at most "
                           f"{MAX_SUBSTEPS} steps), in kinematic mode too", unit="s", ge=MIN_PHYSICS_DT, le=1.0)
    seed: Integer = F(0, "recorded with the results (nothing in a run is random yet)", ge=0, le=MAX_SEED)
    robots: Annotated[dict[RobotName, Entry(RobotEntry)], NamedEntries, Expect("a mapping robot name → robot")] = F(
        doc=f"robot name → robot (1 to {MAX_ROBOTS}; the name prefixes its MJCF names: a/LShoulderPitch)",
        min_length=1, max_length=MAX_ROBOTS)
    pairs: list[PairEntry] = F([], "controlled path pairs", max_length=MAX_PAIRS)
    constraints: ConstraintConfig = Field(default_factory=lambda: ConstraintConfig(), description="the QP's hard rows")
    controller: ControllerConfig = Field(default_factory=lambda: ControllerConfig(),
                                         description="weights and rates of the controller")
    targets: list[PositionTarget] = F([], "soft position targets", max_length=MAX_TARGETS)
    partner_motion: Annotated[dict[RobotName, Annotated[Entry(list[JointSine]), Field(max_length=MAX_MOTIONS),
                                                        Expect("a list of joint motions")]],
                              NamedEntries, Expect("a mapping robot name → list of joint motions")] = F(
        {}, "robot with controlled: false → scripted joint motions (the motions of one joint add up)")
    motion_scale: Annotated[dict[RobotName, Annotated[dict[GroupName, MotionFactor],
                                                      Expect("a mapping group → factor")]],
                            NamedEntries, Expect("a mapping robot name → {group: factor}")] = F(
        {}, "scripted robot → {group: factor of the amplitude and bias of that group's partner_motion entries} "
        "(1 for groups not listed; the targets stay clipped to the joint ranges)")
    success: Success = Field(default_factory=lambda: Success(), description="the criteria the run is judged by")
    recording: RecordingConfig = Field(default_factory=lambda: RecordingConfig(), description="recording options")
    comparison: Comparison | None = F(None, "peer runs next to the main run")
    disturbances: list[Disturbance] = F([], "pushes (dynamic mode only)", max_length=MAX_LIST)
    variants: Annotated[dict[VariantName, Entry(VariantEntry)], NamedEntries,
                        Expect("a mapping name → {description, robots}")] = F({}, "name → another body for the same scenario")
