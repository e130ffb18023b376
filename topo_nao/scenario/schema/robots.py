"""The ``robots`` section: a robot as a file gives it (:class:`RobotEntry`, placed by x,
y, yaw or relative to another robot, :class:`Placement`) and as a run uses it
(:class:`RobotConfig`, built in code too); what both are, :class:`RobotBody`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, model_validator

from topo_nao.scenario.schema.bounds import (
    ANGLE_RAD,
    MAX_DURATION,
    MAX_SUBDIVIDE,
    PLACEMENT_M,
    JointValues,
    RobotName,
)
from topo_nao.scenario.schema.fields import (
    Declared,
    F,
    Flag,
    Integer,
    Number,
    Text,
    Values,
    rule,
)

MODEL_KINDS = ("nao", "strand")
"""Robot model kinds (topo_nao.robots.skeleton.TREES; tests/scenario/test_schema.py keeps them equal)."""

DEFAULT_KEYFRAMES = {"nao": "stand", "strand": "straight"}
"""Model kind → the keyframe a robot takes when it gives none (topo_nao.robots.catalog.DEFAULT_KEYFRAME;
tests/scenario/test_schema.py keeps them equal)."""

PROPORTION_KEYS = ("arms", "legs", "trunk", "head")
"""The parts ``robots.<r>.proportions`` names (topo_nao.robots.nao_limits.PROPORTION_PARTS, which
owns them; tests/scenario/test_schema.py keeps them equal: the declaration imports neither
numpy nor numba)."""


class Placement(Declared):
    """``robots.<r>.place``: a robot placed relative to another instead of by x, y, yaw."""

    relative_to: RobotName = F(doc="the reference robot")
    distance: Number = F(doc="between the two robots' roots in the ground plane", unit="m", gt=0.0, le=20.0)
    bearing: Number = F(0.0, "direction from the reference robot in its own frame (0: straight ahead, "
                        "π/2: to its left)", unit="rad", **ANGLE_RAD)
    facing: Flag = F(False, "true: the placed robot turns toward the reference robot's root (then no yaw)")
    yaw: Number = F(0.0, "heading relative to the reference robot's (facing: false)", unit="rad", **ANGLE_RAD)

    model_config = dict(json_schema_extra={
        "if": {"properties": {"facing": {"const": True}}, "required": ["facing"]},
        "then": {"properties": {"yaw": {"type": "null"}}}})

    @classmethod
    def rules(cls, raw):
        if raw.get("facing") is True and "yaw" in raw:
            return [rule(("yaw",), "not allowed together with facing: true (facing sets the heading)", raw["yaw"])]
        return []


STEP_FORWARD_MAX_M = 0.03
"""The longest scripted step [m]: 3 cm measured safe (tilt 0.059 rad, docs/holding.md)."""

MAX_STEPS = 20
"""The most scripted steps of one robot."""


class Footstep(Declared):
    """``robots.<r>.steps[i]``: one scripted step of a controlled Nao (dynamic mode): the
    weight shifts onto the other foot, this foot lifts, moves forward and is put down, the
    weight comes onto both feet (topo_nao.scenario.steps gives the timing, docs/holding.md
    the measurements)."""

    foot: Literal["left", "right"] = F(doc="the foot that steps (the other one carries the robot meanwhile)")
    forward: Number = F(doc="how far the foot moves forward, along its own x axis (0: a step on the spot)",
                        unit="m", ge=0.0, le=STEP_FORWARD_MAX_M)
    lift: Number = F(0.012, "how high the foot lifts (measured: 0.8, 1.2 and 1.5 cm all work)", unit="m", ge=0.008,
                     le=0.015)
    start: Number | None = F(None, "when the weight shift of this step starts (absent: right after the previous "
                             "step, the first step at 0.2 s; a later start after the robot stood again begins a "
                             "new sequence)", unit="s", ge=0.0, le=MAX_DURATION)


APPROACH_TOLERANCE_M = 0.002
"""An approach's forward gap at or below this takes no steps (the run is the run without it) [m]."""


class Approach(Declared):
    """``robots.<r>.approach``: steps sized to a partner: the robot steps straight ahead (its
    heading) until ``partner`` stands ``distance`` in front of it. At build time, from the
    resolved placements, the forward gap g = (partner's root − this robot's root) along this
    robot's heading − distance becomes the robot's ``steps``: none where g ≤ 2 mm, else two
    steps (right, then left) of g each; a gap over two steps' reach (3 cm) is capped at
    3 cm, and the run's warnings say so (topo_nao.scenario.approach, docs/scenarios.md
    "Approach")."""

    partner: RobotName = F(doc="the robot stepped toward")
    distance: Number = F(doc="how far in front (along this robot's heading, root to root) the partner stands "
                         "after the steps", unit="m", gt=0.0, le=1.0)
    start: Number | None = F(None, "when the first step's weight shift starts (absent: 0.2 s, as steps)", unit="s",
                             ge=0.0, le=MAX_DURATION)
    lift: Number = F(0.012, "how high each foot lifts (as steps' lift)", unit="m", ge=0.008, le=0.015)


class RobotBody(Declared):
    """What a robot is, in a file and in a scene: model, placement, posture, body."""

    model: Literal["nao", "strand"] = F("nao", "model kind")
    x: Number = F(0.0, "root placement along the world's x axis", unit="m", **PLACEMENT_M)
    y: Number = F(0.0, "root placement along the world's y axis", unit="m", **PLACEMENT_M)
    yaw: Number = F(0.0, "heading about +z (0 faces +x)", unit="rad", **ANGLE_RAD)
    scale: Number = F(1.0, "uniform body scale (lengths ∝ s, masses ∝ s³)", ge=0.5, le=2.0)
    keyframe: Text | None = F(None, "initial posture, a keyframe of the model (nao: stand, crouch; strand: "
                              "straight, bent); not given: the model's, stand for a nao, straight for a strand")
    joints: JointValues = F({}, "joint name → value overriding the keyframe (hinge joints, each within its "
                            "range; the Nao's LHipYawPitch and RHipYawPitch are one motor)", unit="rad")
    controlled: Flag = F(True, "moved by the topology controller (false: holds its pose or follows "
                         "partner_motion)")
    motion_cost: Number = F(1.0, "weight of this robot's step in the QP (larger: it moves less); only the "
                            "default for a robot with controlled: false", ge=1e-3, le=1e3)
    proportions: Values(Literal[PROPORTION_KEYS],
                        Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.5, le=2.0)]) = F(
        {}, "nao only: part → size factor in [0.5, 2] on top of scale, for arms, legs, trunk, head "
        "(unlisted parts: 1)")
    skeleton_subdivide: Integer = F(1, "every skeleton segment split into this many (k× segments per path)",
                                    ge=1, le=MAX_SUBDIVIDE)
    steps: list[Footstep] = F([], "a controlled Nao's scripted footsteps, in order (dynamic mode; "
                                    "docs/scenarios.md \"Footsteps\")", max_length=MAX_STEPS)
    approach: Approach | None = F(None, "a controlled Nao's steps sized to a partner: it steps toward it until "
                                  "the partner stands distance in front (instead of steps; docs/scenarios.md "
                                  "\"Approach\")")

    @model_validator(mode="after")
    def _model_keyframe(self):
        """A keyframe not given is the model's (:data:`DEFAULT_KEYFRAMES`); None: a robot a
        tolerant reading dropped."""
        if self is not None and self.keyframe is None:
            object.__setattr__(self, "keyframe", DEFAULT_KEYFRAMES[self.model])
        return self


class RobotEntry(RobotBody):
    """``robots.<name>``: one robot of the scene."""

    place: Placement | None = F(None, "placement relative to another robot, instead of x, y and yaw")

    essential = ("model", "controlled")
    model_config = dict(json_schema_extra={"allOf": [
        {"if": {"properties": {"place": {"type": "object"}}, "required": ["place"]},
         "then": {"properties": {"x": {"type": "null"}, "y": {"type": "null"}, "yaw": {"type": "null"}}}},
        {"if": {"properties": {"controlled": {"const": False}}, "required": ["controlled"]},
         "then": {"properties": {"motion_cost": {"anyOf": [{"type": "null"}, {"const": 1.0}]}}}},
        {"if": {"properties": {"approach": {"type": "object"}}, "required": ["approach"]},
         "then": {"properties": {"steps": {"type": "null"}}}}]})

    @classmethod
    def rules(cls, raw):
        out = []
        given = [k for k in ("x", "y", "yaw") if k in raw]
        if "place" in raw and given:
            out.append(rule(("place",), f"excludes x, y and yaw ({', '.join(given)} given too); give one or the other"))
        if isinstance(raw.get("approach"), dict) and "steps" in raw:
            out.append(rule(("approach",), "given together with steps: the approach makes the robot's steps; give "
                            "one or the other"))
        cost = raw.get("motion_cost")
        if raw.get("controlled") is False and cost is not None and cost != 1.0:  # given, not the default
            # (the default, which run directories written before this rule carry, changes nothing)
            out.append(rule(("motion_cost",), "the robot is not controlled (controlled: false): motion_cost weighs "
                            "a controlled robot's step in the QP; remove it", cost))
        return out


_ROBOT_POSITIONAL = ("name", "model", "x", "y", "yaw", "scale", "keyframe", "joints", "controlled", "motion_cost",
                     "proportions", "skeleton_subdivide")


class RobotConfig(RobotBody):
    """One robot of a scene: its name (the prefix of its MJCF names and Rerun entities,
    ``a`` → ``a/LShoulderPitch``) and its :class:`RobotBody` fields (x, y, yaw resolved
    from ``place`` when the file placed it so)."""

    name: RobotName = F(doc="the robot's name")

    def __init__(self, /, *args: Any, **fields: Any):
        """``RobotConfig("a", x=0.17)``: the name, and the other fields in the order of the
        dataclass this was, may be given by position (a robot built in code; a file's robots
        are read as RobotEntry, so this never runs inside a file's validation). An invalid
        field raises a :class:`~topo_nao.errors.ConfigError` (a ScenarioError and a
        ValueError), one line per field
        (``"RobotConfig: scale: -1.0 is out of range; allowed: >= 0.5 and <= 2.0"``), as a
        file's robots are reported."""
        for key, value in zip(_ROBOT_POSITIONAL, args, strict=False):
            if key in fields:
                raise TypeError(f"RobotConfig got two values for {key!r}")
            fields[key] = value
        if len(args) > len(_ROBOT_POSITIONAL):
            raise TypeError(f"RobotConfig takes at most {len(_ROBOT_POSITIONAL)} positional arguments")
        try:
            super().__init__(**fields)
        except ValidationError as exc:
            from topo_nao.errors import ConfigError  # noqa: PLC0415 - the error path only
            from topo_nao.scenario.reader import describe  # noqa: PLC0415 - the reader imports the schema

            raise ConfigError([f"RobotConfig: {path}: {message}" if path else f"RobotConfig: {message}"
                                 for path, message in describe(exc, RobotConfig)]) from None

    @property
    def steps_field(self) -> str:
        """The field a message about this robot's steps names: ``approach`` where the file
        sized them by one (the steps are made from it), else ``steps``."""
        return "approach" if self.approach is not None else "steps"

    def skeleton_tree(self):
        """This robot's skeleton tree (its model's, subdivided when asked)."""
        from topo_nao.robots.trees import subdivided_tree

        return subdivided_tree(self.model, self.skeleton_subdivide)
