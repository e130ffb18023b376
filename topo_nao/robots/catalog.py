"""The robot kinds topo-nao knows (``nao``, ``strand``): model files, joints, keyframes.

The names and joint ranges a scenario file is checked against (:func:`joint_names`,
:func:`body_names`, :func:`keyframe_names`, :func:`joint_ranges`) are read from the robot's
MJCF text (:class:`MjcfNames`), without MuJoCo: ``topo-nao validate`` loads neither MuJoCo
nor numba. ``tests/robots/test_model.py`` checks them against MuJoCo's compiled model of
every kind; the keyframes' values still come from MuJoCo (:func:`keyframe_qpos`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from topo_nao.errors import ModelError

if TYPE_CHECKING:
    import mujoco
    import numpy as np

ROBOT_FILES = {"nao": ("nao", "nao.xml"), "strand": ("strand", "strand.xml")}
"""Model kind → (folder under models/, robot MJCF file: the robot and its keyframes)."""

DEFAULT_KEYFRAME = {"nao": "stand", "strand": "straight"}
"""Model kind → keyframe used when a scenario gives none."""

ROOT_BODY = {"nao": "torso", "strand": "root"}
"""Model kind → name of the robot's root body in its MJCF."""


def model_dir() -> Path:
    """The models folder: the installed copy inside the package first, else the repository's."""
    here = Path(__file__).resolve().parents[1]  # the topo_nao package
    for candidate in (here / "models", here.parent / "models"):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        "models/ not found; looked in " + ", ".join(str(c) for c in (here / "models", here.parent / "models")))


def robot_file(kind: str) -> Path:
    """The robot MJCF of a model kind (``models/nao/nao.xml``)."""
    folder, name = ROBOT_FILES[kind]
    return model_dir() / folder / name


def world_file() -> Path:
    """The world every scene is built in: options, floor, light (``models/world.xml``)."""
    return model_dir() / "world.xml"


@lru_cache(maxsize=None)
def _robot_model(kind: str) -> mujoco.MjModel:
    """The robot file of a kind compiled on its own (its joints and keyframes' values)."""
    import mujoco  # noqa: PLC0415 - a scene needs MuJoCo, checking a file's names does not

    return mujoco.MjModel.from_xml_path(str(robot_file(kind)))


@dataclass(frozen=True)
class MjcfNames:
    """What a scenario file is checked against, read from a robot's MJCF text.

    Attributes:
        joints: joint name → MuJoCo type (``free``, ``ball``, ``slide``, ``hinge``), every
            ``<joint>`` and ``<freejoint>`` of the worldbody.
        limited: hinge/slide joint name → (low, high) [rad or m] of a limited joint.
        bodies: the body names (the world excluded).
        keyframes: the keyframe names.
        actuated: the joints an ``<actuator>`` element drives (its ``joint`` attribute).
    """

    joints: dict[str, str]
    limited: dict[str, tuple[float, float]]
    bodies: frozenset[str]
    keyframes: frozenset[str]
    actuated: frozenset[str] = frozenset()

    @classmethod
    def read(cls, path: Path) -> "MjcfNames":
        """The names of one self-contained MJCF file (no ``<include>``), its joints' types
        and limits resolved through the ``<default>`` classes as MuJoCo does (an element's
        ``class``, else its nearest body's ``childclass``, then the class's parents), with
        ``autolimits`` (MuJoCo's default: a range makes a joint limited unless ``limited``
        says otherwise).

        Raises:
            ModelError: a file this reader does not follow (an ``<include>``, angles in
                degrees): its names must come from MuJoCo.
        """
        root = ET.parse(path).getroot()
        compiler = root.find("compiler")
        if root.find(".//include") is not None or compiler is None or compiler.get("angle") != "radian":
            raise ModelError(f"{path}: names are read from self-contained MJCF files in radians only")
        autolimits = compiler.get("autolimits", "true") == "true"
        classes: dict[str, tuple[dict, str | None]] = {}  # class → (its <joint> defaults, parent class)

        def walk_defaults(node: ET.Element, parent: str | None) -> None:
            for child in node.findall("default"):
                name = child.get("class", "main")
                joint = child.find("joint")
                classes[name] = (dict(joint.attrib) if joint is not None else {}, parent)
                walk_defaults(child, name)

        for top in root.findall("default"):  # the top-level <default> is class "main"
            classes[top.get("class", "main")] = (dict(top.find("joint").attrib) if top.find("joint") is not None
                                                 else {}, None)
            walk_defaults(top, top.get("class", "main"))

        def attribute(element: ET.Element, cls_name: str, key: str) -> str | None:
            if key in element.attrib:
                return element.get(key)
            while cls_name is not None and cls_name in classes:
                attrs, parent = classes[cls_name]
                if key in attrs:
                    return attrs[key]
                cls_name = parent
            return None

        joints: dict[str, str] = {}
        limited: dict[str, tuple[float, float]] = {}
        bodies: set[str] = set()

        def walk_bodies(node: ET.Element, childclass: str) -> None:
            for child in node:
                if child.tag == "body":
                    bodies.add(child.get("name", ""))
                    walk_bodies(child, child.get("childclass", childclass))
                elif child.tag == "freejoint":
                    joints[child.get("name", "")] = "free"
                elif child.tag == "joint":
                    cls_name = child.get("class", childclass)
                    kind = attribute(child, cls_name, "type") or "hinge"
                    name = child.get("name", "")
                    joints[name] = kind
                    span = attribute(child, cls_name, "range")
                    flag = attribute(child, cls_name, "limited") or "auto"
                    if kind in ("hinge", "slide") and (flag == "true" or (flag == "auto" and autolimits and span)):
                        low, high = (float(v) for v in (span or "0 0").split())
                        limited[name] = (low, high)

        for world in root.findall("worldbody"):
            walk_bodies(world, "main")
        keys = frozenset(key.get("name", "") for frame in root.findall("keyframe") for key in frame.findall("key"))
        actuated = frozenset(a.get("joint") for block in root.findall("actuator") for a in block if a.get("joint"))
        return cls(joints, limited, frozenset(bodies), keys, actuated)


@lru_cache(maxsize=None)
def mjcf_names(kind: str) -> MjcfNames:
    """The names of a kind's robot file (:class:`MjcfNames`), read once."""
    return MjcfNames.read(robot_file(kind))


def joint_names(kind: str) -> set[str]:
    """Names of the robot's joints (hinges and balls; the free root joint excluded)."""
    return {name for name, kind_ in mjcf_names(kind).joints.items() if kind_ != "free"}


def has_servos(kind: str) -> bool:
    """Whether the robot's MJCF drives any joint by an actuator (a Nao's 25 servos; a strand's
    ball joints have none): only such a robot moves in MuJoCo physics when controlled."""
    return bool(mjcf_names(kind).actuated)


def body_names(kind: str) -> set[str]:
    """Names of the robot's bodies (``torso``, ``LGripper``, …; the world excluded)."""
    return set(mjcf_names(kind).bodies)


@lru_cache(maxsize=None)
def joint_ranges(kind: str) -> dict[str, tuple[float, float]]:
    """Hinge and slide joint name → (low, high) [rad or m]: the MJCF range, or (−∞, ∞)
    for an unlimited joint. Ball and free joints are absent (they take no single value)."""
    names = mjcf_names(kind)
    return {name: names.limited.get(name, (-float("inf"), float("inf")))
            for name, kind_ in names.joints.items() if kind_ in ("hinge", "slide")}


def keyframe_names(kind: str) -> set[str]:
    """Names of the keyframes of the robot file."""
    return set(mjcf_names(kind).keyframes)


def _keyframe_qpos(kind: str, keyframe: str) -> np.ndarray:
    """The qpos of a keyframe of the robot file (KeyError naming the available ones)."""
    if keyframe not in keyframe_names(kind):
        raise KeyError(f"No keyframe named {keyframe!r} for {kind}. Available keyframe names: {sorted(keyframe_names(kind))}")
    return _robot_model(kind).key(keyframe).qpos


def keyframe_qpos(kind: str, keyframe: str) -> dict[str, np.ndarray]:
    """Joint name → its qpos block (free: 7, ball: 4, hinge: 1) in a keyframe of the
    robot file; the free joint keeps its MJCF name (``root``).

    Raises:
        KeyError: unknown keyframe; the message lists the available ones.
    """
    from mink.constants import qpos_width  # noqa: PLC0415 - mink loads when a scene is posed, not on validation

    m, qpos = _robot_model(kind), _keyframe_qpos(kind, keyframe)
    return {
        m.joint(j).name: qpos[m.jnt_qposadr[j]: m.jnt_qposadr[j] + qpos_width(int(m.jnt_type[j]))].copy()
        for j in range(m.njnt)
    }


def keyframe_joint_values(kind: str, keyframe: str) -> dict[str, float]:
    """Joint name → value [rad] of a keyframe of the robot file (1-dof joints only).

    Raises:
        KeyError: unknown keyframe; the message lists the available ones.
    """
    import mujoco  # noqa: PLC0415

    m, qpos = _robot_model(kind), _keyframe_qpos(kind, keyframe)
    return {
        m.joint(j).name: float(qpos[m.jnt_qposadr[j]])
        for j in range(m.njnt)
        if int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    }


def keyframe_root_height(kind: str, keyframe: str) -> float:
    """Height [m] of the free root joint in a keyframe (0 for fixed-base robots)."""
    import mujoco  # noqa: PLC0415

    m = _robot_model(kind)
    for j in range(m.njnt):
        if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE):
            return float(m.key(keyframe).qpos[m.jnt_qposadr[j] + 2])
    return 0.0
