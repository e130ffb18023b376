"""The robot kinds topo-nao knows (``nao``, ``strand``): model files, joints, keyframes."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import mujoco

ROBOT_FILES = {"nao": ("nao", "nao.xml"), "strand": ("strands", "strand.xml")}
"""Model kind → (folder under models/, robot MJCF file)."""


def model_dir() -> Path:
    """The models folder: the installed copy inside the package first, else the repository's."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "models", here.parent / "models"):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError("models/ not found next to the package")


def robot_file(kind: str) -> Path:
    """The robot MJCF of a model kind (``models/nao/nao.xml``)."""
    folder, name = ROBOT_FILES[kind]
    return model_dir() / folder / name


def scene_file(kind: str) -> Path:
    """The single-robot scene of a model kind, holding its keyframes (``models/nao/scene.xml``)."""
    return model_dir() / ROBOT_FILES[kind][0] / "scene.xml"


@lru_cache(maxsize=None)
def _single_scene(kind: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(scene_file(kind)))


def joint_names(kind: str) -> set[str]:
    """Names of the robot's joints (hinges and balls; the free root joint excluded)."""
    m = _single_scene(kind)
    return {m.joint(j).name for j in range(m.njnt) if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE}


def keyframe_names(kind: str) -> set[str]:
    """Names of the keyframes of the robot's single-robot scene."""
    m = _single_scene(kind)
    return {m.key(k).name for k in range(m.nkey)}


def keyframe_joint_values(kind: str, keyframe: str) -> dict[str, float]:
    """Joint name → value [rad] of a keyframe of the single-robot scene (1-dof joints only).

    Raises:
        KeyError: unknown keyframe; the message lists the available ones.
    """
    m = _single_scene(kind)
    if keyframe not in keyframe_names(kind):
        raise KeyError(f"unknown keyframe {keyframe!r} of {kind}; available: {sorted(keyframe_names(kind))}")
    qpos = m.key(keyframe).qpos
    return {
        m.joint(j).name: float(qpos[m.jnt_qposadr[j]])
        for j in range(m.njnt)
        if m.jnt_type[j] in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    }


def keyframe_root_height(kind: str, keyframe: str) -> float:
    """Height [m] of the free root joint in a keyframe (0 for fixed-base robots)."""
    m = _single_scene(kind)
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            return float(m.key(keyframe).qpos[m.jnt_qposadr[j] + 2])
    return 0.0
