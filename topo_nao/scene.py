"""Build MuJoCo scenes with several Nao robots from `models/nao/nao.xml`.

Each robot is a copy of nao.xml attached with `MjsFrame.attach_body` under the prefix
``"<name>/"``: joints ``a/LShoulderPitch``, actuators ``a/LShoulderPitch`` (named after
their joints), sites ``a/l_hand_tip``, root body ``a/torso`` with free joint ``a/root``.
The scene has one floor, one light and the physics options of `models/nao/scene.xml`
(implicitfast, elliptic cones, impratio 10). `models/nao/scene.xml`'s keyframes are not
attached; use `initial_state` to pose the robots.

Contacts: robot i (0-based, in the order given) gets contype ``2 << i`` and conaffinity
``1 | (bits of every other robot)``; the floor gets contype 1 and conaffinity ``bits of all
robots``. So every robot touches the floor and every other robot, never itself. For two
robots this is floor 1/6, robot a 2/5, robot b 4/3. At most 30 robots fit in the 32-bit
masks.

Scaling (`RobotPlacement.scale` = s) is Froude scaling under unchanged gravity, so that a
scaled robot behaves like the original one slowed down by sqrt(s): lengths ∝ s, masses ∝ s³,
inertias and armature ∝ s⁵, torques (actuator kp, force ranges, joint frictionloss) ∝ s⁴,
damping (actuator kv, joint damping) ∝ s^4.5; joint ranges and ctrl ranges are unchanged.
A controller should scale joint speed limits by 1/sqrt(s) (see `topo_nao.nao_limits`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from topo_nao import robots as robots_module
from topo_nao.robots import ROBOT_FILES, ROOT_BODY, model_dir, robot_file

__all__ = [
    "RobotPlacement",
    "build_scene",
    "build_scene_spec",
    "initial_state",
    "keyframe_joint_values",
    "model_dir",
]

_DEFAULT_KEYFRAME = "stand"
_FLOOR_BIT = 1
_MAX_ROBOTS = 30


@dataclass(frozen=True)
class RobotPlacement:
    """Where one robot stands and how big it is.

    Attributes:
        name: Prefix without the slash, e.g. ``"a"``; names become ``"a/LShoulderPitch"``.
        x: Torso origin x in the world [m].
        y: Torso origin y in the world [m].
        yaw: Heading about +z [rad]; yaw 0 faces +x.
        scale: Uniform size factor s (> 0): lengths ∝ s, masses ∝ s³, inertias ∝ s⁵,
            actuator kp / force ranges ∝ s⁴, damping / kv ∝ s^4.5 (Froude scaling; see the
            module docstring).
        kind: Robot kind, ``"nao"`` or ``"strand"`` (topo_nao.robots).
    """

    name: str
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    scale: float = 1.0
    kind: str = "nao"

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name:
            raise ValueError(
                f"RobotPlacement.name must be a non-empty prefix without '/', got {self.name!r}"
            )
        if self.kind not in ROBOT_FILES:
            raise ValueError(f"RobotPlacement.kind must be one of {sorted(ROBOT_FILES)}, got {self.kind!r}")
        if not (math.isfinite(self.scale) and self.scale > 0.0):
            raise ValueError(f"RobotPlacement.scale must be finite and > 0, got {self.scale!r}")
        for field in ("x", "y", "yaw"):
            if not math.isfinite(getattr(self, field)):
                raise ValueError(f"RobotPlacement.{field} must be finite, got {getattr(self, field)!r}")


def _scale_robot_spec(spec: mujoco.MjSpec, s: float) -> None:
    """Scale one robot's spec in place by s (Froude scaling, see the module docstring)."""
    if s == 1.0:
        return
    s4, s45, s5 = s**4, s**4.5, s**5
    for body in spec.bodies:
        if body.name == "world":
            continue
        body.pos = body.pos * s
        body.ipos = body.ipos * s
        body.mass = body.mass * s**3
        body.inertia = body.inertia * s5
        body.fullinertia = body.fullinertia * s5  # NaN (unused) stays NaN
    for geom in spec.geoms:
        geom.pos = geom.pos * s
        geom.size = geom.size * s
        geom.fromto = geom.fromto * s
    for site in spec.sites:
        site.pos = site.pos * s
        site.size = site.size * s
        site.fromto = site.fromto * s
    for joint in spec.joints:
        joint.pos = joint.pos * s
        joint.armature = joint.armature * s5
        joint.damping = joint.damping * s45
        joint.frictionloss = joint.frictionloss * s4
    for actuator in spec.actuators:
        gain = actuator.gainprm.copy()
        bias = actuator.biasprm.copy()
        gain[0] *= s4  # kp
        bias[1] *= s4  # -kp
        bias[2] *= s45  # -kv
        actuator.gainprm = gain
        actuator.biasprm = bias
        actuator.forcerange = actuator.forcerange * s4


def _contact_bits(index: int, n_robots: int) -> tuple[int, int]:
    """(contype, conaffinity) of robot `index` among `n_robots` robots."""
    own = 2 << index
    others = sum(2 << j for j in range(n_robots) if j != index)
    return own, _FLOOR_BIT | others


def _set_robot_contacts(spec: mujoco.MjSpec, contype: int, conaffinity: int) -> None:
    """Give every colliding geom of one robot the robot's bits (visual geoms stay 0/0)."""
    for geom in spec.geoms:
        if geom.contype != 0 or geom.conaffinity != 0:
            geom.contype = contype
            geom.conaffinity = conaffinity


def build_scene_spec(robots: Sequence[RobotPlacement], *, timestep: float = 0.002) -> mujoco.MjSpec:
    """Build the (uncompiled) spec of a floor with the given robots.

    Args:
        robots: One placement per robot; names must be unique. Robot i gets contact bit
            ``2 << i`` (see the module docstring).
        timestep: Physics time step [s].

    Returns:
        An `mujoco.MjSpec`; call `.compile()` (or use `build_scene`) for the `MjModel`.

    Raises:
        ValueError: no robots, too many robots, duplicate names, or timestep <= 0.
    """
    robots = list(robots)
    if not robots:
        raise ValueError("build_scene_spec needs at least one RobotPlacement")
    if len(robots) > _MAX_ROBOTS:
        raise ValueError(f"at most {_MAX_ROBOTS} robots fit the contact bit masks, got {len(robots)}")
    names = [r.name for r in robots]
    if len(set(names)) != len(names):
        raise ValueError(f"robot names must be unique, got {names}")
    if not (math.isfinite(timestep) and timestep > 0.0):
        raise ValueError(f"timestep must be finite and > 0 [s], got {timestep!r}")

    spec = mujoco.MjSpec()
    spec.modelname = "topo_nao scene"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.stat.center = [0.0, 0.0, 0.3]
    spec.stat.extent = 1.0
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.visual.global_.azimuth = 150.0
    spec.visual.global_.elevation = -20.0

    spec.add_texture(
        name="groundplane",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        mark=mujoco.mjtMark.mjMARK_EDGE,
        rgb1=[0.2, 0.3, 0.4],
        rgb2=[0.1, 0.2, 0.3],
        markrgb=[0.8, 0.8, 0.8],
        width=300,
        height=300,
    )
    material = spec.add_material(name="groundplane", texuniform=True, texrepeat=[5, 5], reflectance=0.2)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "groundplane"

    robot_bits = sum(2 << i for i in range(len(robots)))
    spec.worldbody.add_light(
        pos=[0.0, 0.0, 1.5], dir=[0.0, 0.0, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],
        material="groundplane",
        contype=_FLOOR_BIT,
        conaffinity=robot_bits,
        condim=3,
        friction=[1.0, 0.005, 0.0001],
    )

    for index, placement in enumerate(robots):
        child = mujoco.MjSpec.from_file(str(robot_file(placement.kind)))
        _scale_robot_spec(child, placement.scale)
        _set_robot_contacts(child, *_contact_bits(index, len(robots)))
        half = 0.5 * placement.yaw
        frame = spec.worldbody.add_frame(
            pos=[placement.x, placement.y, 0.0], quat=[math.cos(half), 0.0, 0.0, math.sin(half)]
        )
        frame.attach_body(child.body(ROOT_BODY[placement.kind]), placement.name + "/", "")
    return spec


def build_scene(robots: Sequence[RobotPlacement], *, timestep: float = 0.002) -> mujoco.MjModel:
    """Compile a floor with the given robots into an `MjModel`.

    Args:
        robots: One placement per robot (see `build_scene_spec`).
        timestep: Physics time step [s].

    Returns:
        The compiled model: per robot 7 + 26 qpos, 6 + 26 dofs, 25 actuators, one
        HipYawPitch equality.
    """
    return build_scene_spec(robots, timestep=timestep).compile()


def keyframe_joint_values(name: str) -> dict[str, float]:
    """Joint values {Aldebaran joint name: value [rad]} (all 26) of a keyframe of
    `models/nao/scene.xml` (``"stand"``, ``"crouch"``).

    Raises:
        KeyError: unknown name; the message lists the available keyframe names.
    """
    return robots_module.keyframe_joint_values("nao", name)


def _keyframe_height(name: str) -> float:
    """Torso height [m] of a keyframe of `models/nao/scene.xml` (robot at scale 1)."""
    return robots_module.keyframe_root_height("nao", name)


def _resolve_pose(placement: RobotPlacement, pose: str | Mapping[str, float]) -> tuple[dict[str, np.ndarray], bool]:
    """({joint name: qpos block}, whether the root height comes from a keyframe) of one pose."""
    kind = placement.kind
    if isinstance(pose, str):
        return robots_module.keyframe_qpos(kind, pose), True
    valid = robots_module.joint_names(kind)
    unknown = sorted(set(pose) - valid)
    if unknown:
        raise KeyError(
            f"robot {placement.name!r}: unknown joint names {unknown}. Valid joint names: {sorted(valid)}"
        )
    blocks = robots_module.keyframe_qpos(kind, robots_module.DEFAULT_KEYFRAME[kind])
    for name, v in pose.items():
        blocks[name] = np.array([float(v)])
    if kind == "nao":
        if "RHipYawPitch" in pose and "LHipYawPitch" in pose:
            if not math.isclose(pose["RHipYawPitch"], pose["LHipYawPitch"], abs_tol=1e-9):
                raise ValueError(
                    f"robot {placement.name!r}: RHipYawPitch ({pose['RHipYawPitch']}) must equal "
                    f"LHipYawPitch ({pose['LHipYawPitch']}): one motor drives both"
                )
        elif "RHipYawPitch" in pose:
            blocks["LHipYawPitch"] = blocks["RHipYawPitch"].copy()
    return blocks, False


def initial_state(
    model: mujoco.MjModel,
    robots: Sequence[RobotPlacement],
    keyframes: Mapping[str, str | Mapping[str, float]],
) -> tuple[np.ndarray, np.ndarray]:
    """Initial qpos and matching ctrl for a model built by `build_scene`.

    Args:
        model: Model built from `robots` (same names, kinds and scales).
        robots: The placements the model was built with.
        keyframes: Per robot name either the name of a keyframe of its kind's single-robot
            scene (Nao: ``"stand"``, ``"crouch"``; strand: ``"straight"``) or a dict
            {joint name: value [rad]} of 1-dof joints. In a dict, unlisted joints take
            their default keyframe's value (Nao: ``"stand"``, arms down, straight legs);
            for a Nao, RHipYawPitch follows LHipYawPitch (giving only RHipYawPitch sets
            both; giving both with different values is an error). Robots missing from the
            mapping take their default keyframe.

    Returns:
        (qpos shape (model.nq,), ctrl shape (model.nu,)). Each free joint is placed at
        (x, y, h) with the placement's yaw, where h is the keyframe's root height times the
        scale, or, for a dict pose of a Nao, the height that puts the lowest sole point on
        the floor (z = 0). ctrl equals the joint targets (through each actuator's joint).

    Raises:
        KeyError: an unknown robot name, keyframe name or joint name (the message lists the
            valid ones).
        ValueError: RHipYawPitch and LHipYawPitch given with different values.
    """
    robots = list(robots)
    robot_names = [r.name for r in robots]
    unknown_robots = sorted(set(keyframes) - set(robot_names))
    if unknown_robots:
        raise KeyError(f"unknown robot names {unknown_robots}. Robots in the scene: {robot_names}")

    qpos = model.qpos0.copy()
    ctrl = np.zeros(model.nu)
    heights_to_solve: list[RobotPlacement] = []
    for placement in robots:
        prefix = placement.name + "/"
        pose = keyframes.get(placement.name, robots_module.DEFAULT_KEYFRAME[placement.kind])
        blocks, from_keyframe = _resolve_pose(placement, pose)
        if placement.kind == "nao":
            blocks["RHipYawPitch"] = blocks["LHipYawPitch"].copy()
        for joint_name, block in blocks.items():
            adr = model.joint(prefix + joint_name).qposadr[0]
            qpos[adr : adr + len(block)] = block
        free = [j for j in range(model.njnt)
                if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE) and model.joint(j).name.startswith(prefix)]
        if not free:
            continue
        root = model.jnt_qposadr[free[0]]
        height = qpos[root + 2]
        half = 0.5 * placement.yaw
        qpos[root : root + 3] = [placement.x, placement.y, 0.0]
        qpos[root + 3 : root + 7] = [math.cos(half), 0.0, 0.0, math.sin(half)]
        if from_keyframe or placement.kind != "nao":
            qpos[root + 2] = height * placement.scale
        else:
            heights_to_solve.append(placement)

    if heights_to_solve:
        data = mujoco.MjData(model)
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        for placement in heights_to_solve:
            prefix = placement.name + "/"
            lowest = math.inf
            for side in "lr":  # the lowest corner of either sole box
                geom = data.geom(prefix + f"{side}_sole")
                half_size = model.geom(prefix + f"{side}_sole").size
                corners = np.array([[sx, sy, -1.0] for sx in (-1.0, 1.0) for sy in (-1.0, 1.0)])
                z = geom.xpos[2] + (geom.xmat.reshape(3, 3) @ (corners * half_size).T)[2]
                lowest = min(lowest, float(z.min()))
            root = model.joint(prefix + "root").qposadr[0]
            qpos[root + 2] = -lowest

    for i in range(model.nu):
        joint_id = model.actuator_trnid[i, 0]
        ctrl[i] = qpos[model.jnt_qposadr[joint_id]]
    return qpos, ctrl
