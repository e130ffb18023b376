"""The scenario a run uses, assembled from a file's validated sections
(``scenario/parse.py`` builds it): :class:`Scenario`, with its path pairs
(:class:`PairConfig`), peer runs (:class:`PeerRun`) and variants (:class:`Variant`); written
back as plain data or YAML (:meth:`Scenario.to_dict`, :meth:`Scenario.to_yaml`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from topo_nao.scenario.schema.pairs import ContactConfig, CoordinateKeyframe
from topo_nao.scenario.schema.robots import Placement, RobotConfig
from topo_nao.scenario.schema.scenario_file import (
    ConstraintConfig,
    ControllerConfig,
    Disturbance,
    FrozenComparison,
    JointSine,
    JointSpaceComparison,
    PositionTarget,
    RecordingConfig,
)

HOLD_SETTLE_S = 1.0
"""Settling time [s] after the last schedule keyframe before the default hold window."""


@dataclass(frozen=True)
class Variant:
    """One more body of the same scenario (``variants.<name>``), run after the main one
    and judged by the same criteria.

    Attributes:
        name: its key. description: one line.
        scenario: the whole scenario with the variant's robot fields replaced.
    """

    name: str
    description: str
    scenario: "Scenario"


@dataclass(frozen=True)
class PathRef:
    """A path of one robot's skeleton, written ``"<robot>/<path>"`` (``a/l_hand-r_hand``)."""

    robot: str
    path: str

    def __str__(self) -> str:
        return f"{self.robot}/{self.path}"


@dataclass(frozen=True)
class PairConfig:
    """A controlled path pair: the writhe matrix of ``paths[0]`` against ``paths[1]``.

    Attributes:
        name: label used in metrics and recordings.
        paths: the two paths (usually of two robots; two paths of one robot work too);
            rows of T belong to the first.
        weight: weight of this pair's writhe-matrix error in the QP objective.
        schedule: keyframes of target coordinates, times increasing, linearly
            interpolated, the last one held.
        contact: optional hold with contact (the first path's robot holds the second's).
    """

    name: str
    paths: tuple[PathRef, PathRef]
    weight: float
    schedule: tuple[CoordinateKeyframe, ...]
    contact: ContactConfig | None = None


@dataclass(frozen=True)
class PeerRun:
    """A run next to the main run, in the same process, judged beside it in
    ``metrics.json`` ``comparison.<name>`` (e.g. an ablation).

    Attributes:
        name: its key in ``comparison``.
        line: ``none`` (the controller, as the main run), ``raw`` (the joint-space line of
            ``comparison.joint_space`` set on the configuration, no controller step: the
            paper's joint-space interpolation; in dynamic mode the line drives the
            servos) or ``tracked`` (the same line as the target of a joint-tracking
            objective in the controller's QP, with whatever constraints the scenario and
            ``overrides`` leave on).
        overrides: field path → value replacing the main scenario's (``constraints.zmp``,
            ``controller.writhe_weight``, ``partner_motion``), as in a sweep's overrides.
        scenario: the peer's scenario (the main one with the overrides applied).
    """

    name: str
    line: str
    overrides: tuple[tuple[str, Any], ...]
    scenario: "Scenario"


@dataclass(frozen=True)
class Scenario:
    """A whole scenario (see docs/scenarios.md for the YAML form).

    Times in [s]: ``duration`` simulated, ``physics_dt`` MuJoCo step, ``control_dt`` the
    controller's period (a multiple of physics_dt). ``placements``: robot → the ``place``
    its x, y and yaw were resolved from.
    """

    name: str
    description: str
    mode: str
    duration: float
    physics_dt: float
    control_dt: float
    seed: int
    robots: tuple[RobotConfig, ...]
    pairs: tuple[PairConfig, ...]
    constraints: ConstraintConfig
    controller: ControllerConfig
    targets: tuple[PositionTarget, ...]
    partner_motion: dict[str, tuple[JointSine, ...]]
    success: dict[str, Any]
    recording: RecordingConfig
    comparison: JointSpaceComparison | None = None
    source: Path | None = None
    frozen: FrozenComparison | None = None
    disturbances: tuple[Disturbance, ...] = ()
    peers: tuple[PeerRun, ...] = ()
    main_label: str = "topology"
    variants: tuple[Variant, ...] = ()
    placements: dict[str, Placement] = field(default_factory=dict)
    motion_scale: dict[str, dict[str, float]] = field(default_factory=dict)
    """Per scripted robot, group name → factor of the amplitude and bias of that group's
    ``partner_motion`` entries (1 for groups not listed)."""
    file: str | None = None
    """The file as the user named it (messages about the scene start with it)."""
    where: str = ""
    """Where the file holds this scenario, as problem lines name it: ``""`` (the file's
    own), ``variants.<name>.`` for a variant's, ``comparison.peers.<name>.overrides: `` for
    a peer's."""

    def robot(self, name: str) -> RobotConfig:
        return next(r for r in self.robots if r.name == name)

    def to_dict(self, places: bool = False) -> dict[str, Any]:
        """The scenario as plain data with every default filled in (YAML-ready); robots
        placed with ``place`` are written with their resolved x, y and yaw, or with
        ``places`` their ``place`` as the file gives it (what ``scenario.yaml`` holds: a
        peer's or a sweep's overrides of the robots then act on it as on the file — moving
        the reference robot moves the placed one); a robot with ``controlled: false``
        without the ``motion_cost`` it may not give."""
        return {
            "name": self.name,
            "description": self.description,
            "mode": self.mode,
            "duration": self.duration,
            "physics_dt": self.physics_dt,
            "control_dt": self.control_dt,
            "seed": self.seed,
            "robots": {r.name: self._robot_dict(r, places) for r in self.robots},
            "pairs": [
                {
                    "name": p.name,
                    "paths": [str(p.paths[0]), str(p.paths[1])],
                    "weight": p.weight,
                    "schedule": [k.model_dump(mode="json", include=_keyframe_keys(k)) for k in p.schedule],
                    **({"contact": p.contact.model_dump(mode="json")} if p.contact else {}),
                }
                for p in self.pairs
            ],
            "constraints": self.constraints.model_dump(mode="json"),
            "controller": self.controller.model_dump(mode="json"),
            "targets": [t.model_dump(mode="json") for t in self.targets],
            "partner_motion": {robot: [m.model_dump(mode="json") for m in motions]
                               for robot, motions in self.partner_motion.items()},
            "success": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.success.items()},
            "recording": self.recording.model_dump(mode="json"),
            **({"comparison": self._comparison_dict()} if self.comparison or self.peers or self.frozen else {}),
            **({"motion_scale": {r: dict(g) for r, g in self.motion_scale.items()}} if self.motion_scale else {}),
            **({"disturbances": [d.model_dump(mode="json") for d in self.disturbances]} if self.disturbances else {}),
            **({"variants": {v.name: {"description": v.description,
                                      "robots": self._variant_robots(v, places)} for v in self.variants}}
               if self.variants else {}),
        }

    def _variant_robots(self, variant: Variant, places: bool) -> dict[str, dict[str, Any]]:
        """A variant's robots for :meth:`to_dict`: with ``places``, only the fields it changes
        (a changed placement whole: its place, or x, y and yaw), as a file writes a variant,
        so that overrides of the main robots (moving a) reach it as they reach the file's;
        else every robot in full."""
        theirs = {r.name: variant.scenario._robot_dict(r, places) for r in variant.scenario.robots}
        if not places:
            return theirs
        ours = {r.name: self._robot_dict(r, places) for r in self.robots}
        placement = ("place", "x", "y", "yaw")
        out = {}
        for name, fields in theirs.items():
            mine = ours.get(name, {})
            changed = {k: v for k, v in fields.items() if k not in placement and mine.get(k) != v}
            if any(mine.get(k) != fields.get(k) for k in placement):
                changed |= {k: fields[k] for k in placement if k in fields}
            if changed:
                out[name] = changed
        return out

    def _robot_dict(self, robot: RobotConfig, places: bool) -> dict[str, Any]:
        """One robot of :meth:`to_dict`."""
        leave_out = {"name"} if robot.controlled else {"name", "motion_cost"}
        if not robot.steps or robot.approach is not None:  # the files written before steps existed; an
            leave_out = leave_out | {"steps"}                # approach's steps are made from it
        if robot.approach is None:  # the files written before approach existed
            leave_out = leave_out | {"approach"}
        placement = self.placements.get(robot.name) if places else None
        if placement is None:
            return robot.model_dump(mode="json", exclude=leave_out)
        out = robot.model_dump(mode="json", exclude=leave_out | {"x", "y", "yaw"})
        out["place"] = _place_dict(placement)
        return out

    def to_yaml(self) -> str:
        """:meth:`to_dict` with ``places`` as YAML, headed by a comment giving the x, y and
        yaw each placed robot's ``place`` resolves to (what a run writes to ``scenario.yaml``)."""
        from topo_nao.scenario.safe_yaml import dump_yaml

        notes = "".join(f"# robots.{name}.place resolves to x {r.x!r}, y {r.y!r}, yaw {r.yaw!r}\n"
                        for name in self.placements for r in [self.robot(name)])
        return notes + dump_yaml(self.to_dict(places=True), sort_keys=False)

    def _comparison_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.comparison:
            out["joint_space"] = self.comparison.model_dump(mode="json")
        if self.frozen:
            out["frozen"] = self.frozen.model_dump(mode="json")
        if self.peers:
            out["main"] = self.main_label
            out["peers"] = {p.name: {"line": p.line, "overrides": {k: v for k, v in p.overrides}} for p in self.peers}
        return out

    def hold_window(self, until: float | None = None) -> tuple[float, float]:
        """The window [t0, t1] [s] the hold criteria judge: ``success.hold_window``, or from
        the last schedule keyframe + HOLD_SETTLE_S to the end (the last frame alone if
        that is past the end). ``until``: the time [s] a run got to; a run stopped before the
        end is judged up to there (t1 no later, and no earlier than t0)."""
        given = self.success.get("hold_window")
        if given is not None:
            t0, t1 = float(given[0]), float(self.duration if given[1] is None else given[1])
        else:
            last = max((k.time for p in self.pairs for k in p.schedule), default=0.0)
            t0, t1 = min(last + HOLD_SETTLE_S, self.duration), float(self.duration)
        return (t0, t1) if until is None else (t0, max(t0, min(t1, float(until))))


def _place_dict(p: Placement) -> dict[str, Any]:
    """A ``place`` as a file may write it (facing: true excludes yaw)."""
    return p.model_dump(mode="json", exclude={"yaw"} if p.facing else None)


def _keyframe_keys(k: CoordinateKeyframe) -> set[str]:
    return {"time", "from_current"} if k.from_current else {"time", "writhe", "center", "density"}
