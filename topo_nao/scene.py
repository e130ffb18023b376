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

import functools
import math
import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from topo_nao.nao_limits import JOINT_NAMES

__all__ = [
    "RobotPlacement",
    "build_scene",
    "build_scene_spec",
    "initial_state",
    "keyframe_joint_values",
    "model_dir",
    "nao_xml_path",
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
    """

    name: str
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    scale: float = 1.0

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name:
            raise ValueError(
                f"RobotPlacement.name must be a non-empty prefix without '/', got {self.name!r}"
            )
        if not (math.isfinite(self.scale) and self.scale > 0.0):
            raise ValueError(f"RobotPlacement.scale must be finite and > 0, got {self.scale!r}")
        for field in ("x", "y", "yaw"):
            if not math.isfinite(getattr(self, field)):
                raise ValueError(f"RobotPlacement.{field} must be finite, got {getattr(self, field)!r}")


def model_dir() -> pathlib.Path:
    """Return the `models/` directory.

    Looks first for an installed copy next to the package (``<package>/models``), then for
    the source tree's ``<repo root>/models``.

    Raises:
        FileNotFoundError: neither location holds ``nao/nao.xml``.
    """
    package_dir = pathlib.Path(__file__).resolve().parent
    candidates = (package_dir / "models", package_dir.parent / "models")
    for candidate in candidates:
        if (candidate / "nao" / "nao.xml").is_file():
            return candidate
    raise FileNotFoundError(
        "models/nao/nao.xml not found; looked in " + ", ".join(str(c) for c in candidates)
    )


def nao_xml_path() -> pathlib.Path:
    """Path of the single-robot model `models/nao/nao.xml`."""
    return model_dir() / "nao" / "nao.xml"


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

    xml_path = str(nao_xml_path())
    for index, placement in enumerate(robots):
        child = mujoco.MjSpec.from_file(xml_path)
        _scale_robot_spec(child, placement.scale)
        _set_robot_contacts(child, *_contact_bits(index, len(robots)))
        half = 0.5 * placement.yaw
        frame = spec.worldbody.add_frame(
            pos=[placement.x, placement.y, 0.0], quat=[math.cos(half), 0.0, 0.0, math.sin(half)]
        )
        frame.attach_body(child.body("torso"), placement.name + "/", "")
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


@functools.lru_cache(maxsize=1)
def _scene_keyframes() -> dict[str, tuple[float, dict[str, float]]]:
    """{keyframe name: (torso height [m], {joint name: value [rad]})} of models/nao/scene.xml."""
    model = mujoco.MjModel.from_xml_path(str(model_dir() / "nao" / "scene.xml"))
    keyframes: dict[str, tuple[float, dict[str, float]]] = {}
    for k in range(model.nkey):
        key = model.key(k)
        values = {name: float(key.qpos[model.joint(name).qposadr[0]]) for name in JOINT_NAMES}
        height = float(key.qpos[model.joint("root").qposadr[0] + 2])
        keyframes[key.name] = (height, values)
    return keyframes


def keyframe_joint_values(name: str) -> dict[str, float]:
    """Joint values of a keyframe of `models/nao/scene.xml`.

    Args:
        name: Keyframe name, e.g. ``"stand"`` or ``"crouch"``.

    Returns:
        {Aldebaran joint name: value [rad]} for all 26 joints (a fresh dict).

    Raises:
        KeyError: unknown name; the message lists the available keyframe names.
    """
    keyframes = _scene_keyframes()
    if name not in keyframes:
        raise KeyError(f"No keyframe named {name!r}. Available keyframe names: {sorted(keyframes)}")
    return dict(keyframes[name][1])


def _keyframe_height(name: str) -> float:
    """Torso height [m] of a keyframe of `models/nao/scene.xml` (robot at scale 1)."""
    keyframe_joint_values(name)  # raises the KeyError with the names
    return _scene_keyframes()[name][0]


def _resolve_pose(robot: str, pose: str | Mapping[str, float]) -> tuple[dict[str, float], float | None]:
    """(joint values [rad], keyframe torso height at scale 1 [m] or None) of one pose."""
    if isinstance(pose, str):
        return keyframe_joint_values(pose), _keyframe_height(pose)
    unknown = sorted(set(pose) - set(JOINT_NAMES))
    if unknown:
        raise KeyError(
            f"robot {robot!r}: unknown joint names {unknown}. Valid joint names: {list(JOINT_NAMES)}"
        )
    values = keyframe_joint_values(_DEFAULT_KEYFRAME)
    values.update({name: float(v) for name, v in pose.items()})
    if "RHipYawPitch" in pose and "LHipYawPitch" in pose:
        if not math.isclose(values["RHipYawPitch"], values["LHipYawPitch"], abs_tol=1e-9):
            raise ValueError(
                f"robot {robot!r}: RHipYawPitch ({values['RHipYawPitch']}) must equal "
                f"LHipYawPitch ({values['LHipYawPitch']}): one motor drives both"
            )
    elif "RHipYawPitch" in pose:
        values["LHipYawPitch"] = values["RHipYawPitch"]
    return values, None


def initial_state(
    model: mujoco.MjModel,
    robots: Sequence[RobotPlacement],
    keyframes: Mapping[str, str | Mapping[str, float]],
) -> tuple[np.ndarray, np.ndarray]:
    """Initial qpos and matching ctrl for a model built by `build_scene`.

    Args:
        model: Model built from `robots` (same names and scales).
        robots: The placements the model was built with.
        keyframes: Per robot name either the name of a keyframe of `models/nao/scene.xml`
            (``"stand"``, ``"crouch"``) or a dict {Aldebaran joint name: value [rad]}.
            In a dict, unlisted joints take their ``"stand"`` value (arms down, straight
            legs), and RHipYawPitch follows LHipYawPitch (giving only RHipYawPitch sets
            both; giving both with different values is an error). Robots missing from the
            mapping stand in ``"stand"``.

    Returns:
        (qpos shape (model.nq,), ctrl shape (model.nu,)). Each free joint is placed at
        (x, y, h) with the placement's yaw, where h is the keyframe's torso height times the
        scale, or, for a dict pose, the height that puts the lowest sole point on the floor
        (z = 0). ctrl equals the joint targets (through each actuator's joint).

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
        values, height = _resolve_pose(placement.name, keyframes.get(placement.name, _DEFAULT_KEYFRAME))
        values["RHipYawPitch"] = values["LHipYawPitch"]
        for joint_name, value in values.items():
            qpos[model.joint(prefix + joint_name).qposadr[0]] = value
        root = model.joint(prefix + "root").qposadr[0]
        half = 0.5 * placement.yaw
        qpos[root : root + 3] = [placement.x, placement.y, 0.0]
        qpos[root + 3 : root + 7] = [math.cos(half), 0.0, 0.0, math.sin(half)]
        if height is None:
            heights_to_solve.append(placement)
        else:
            qpos[root + 2] = height * placement.scale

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
