"""The robot files (models/nao/nao.xml, models/strand/strand.xml), their scenes and the one
world every scene includes (models/world.xml), as MuJoCo Menagerie lays out a model."""

from __future__ import annotations

import numpy as np
import pytest

import mujoco

from topo_nao.robots.nao_limits import ACTUATED_JOINT_NAMES, JOINT_NAMES, JOINT_RANGE, JOINT_VMAX
from topo_nao.robots.scene import model_dir


NAO_XML = model_dir() / "nao" / "nao.xml"
SCENE_XML = model_dir() / "nao" / "scene.xml"
STRAND_SCENE_XML = model_dir() / "strand" / "scene.xml"
TOTAL_MASS = 5.00591  # [kg], sum of the V3.3 URDF link masses

# Standing bounds (10 s holding the keyframe's ctrl, no balance control). Measured with the
# committed model: min height / initial ≈ 0.9989 (stand) and 0.998 (crouch), max tilt
# ≈ 0.007 rad (stand) and 0.004 rad (crouch), torso drift ≈ 1 mm.
MIN_HEIGHT_RATIO = 0.98
MAX_TILT = 0.05  # [rad]
MAX_DRIFT = 0.01  # [m]


@pytest.fixture(scope="module")
def nao() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(NAO_XML))


@pytest.fixture(scope="module")
def scene() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(SCENE_XML))


def _qpos(model: mujoco.MjModel, qpos: np.ndarray, joint: str) -> float:
    return float(qpos[model.joint(joint).qposadr[0]])


def _tilt(data: mujoco.MjData, body_id: int) -> float:
    """Angle [rad] between the body's z axis and the world's z axis."""
    return float(np.arccos(np.clip(data.xmat[body_id, 8], -1.0, 1.0)))


# --- compilation -------------------------------------------------------------------------


@pytest.mark.parametrize("path", [NAO_XML, SCENE_XML, STRAND_SCENE_XML], ids=["nao.xml", "scene.xml", "strand"])
def test_compiles_and_steps_without_warnings(path, capfd) -> None:
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_step(model, data, nstep=500)
    out, err = capfd.readouterr()
    assert "WARNING" not in (out + err).upper()
    assert [int(w.number) for w in data.warning] == [0] * len(data.warning)


def test_keyframes_live_in_the_robot_files_and_every_scene_includes_the_one_world() -> None:
    import xml.etree.ElementTree as ET  # noqa: PLC0415

    from topo_nao.robots.catalog import keyframe_names, robot_file, world_file  # noqa: PLC0415
    from topo_nao.robots.scene import build_scene  # noqa: PLC0415
    from topo_nao.scenario import RobotConfig  # noqa: PLC0415

    assert keyframe_names("nao") == {"stand", "crouch"} and keyframe_names("strand") == {"straight", "bent"}
    for kind in ("nao", "strand"):
        keys = [k.get("name") for k in ET.parse(robot_file(kind)).getroot().iter("key")]
        assert sorted(keys) == sorted(keyframe_names(kind)), kind  # read from the robot file itself
        scene = ET.parse(robot_file(kind).parent / "scene.xml").getroot()
        assert [i.get("file") for i in scene.iter("include")] == ["../world.xml", robot_file(kind).name], kind
        assert not list(scene.iter("key")) and not list(scene.iter("option")), kind  # nothing of its own
    assert world_file() == model_dir() / "world.xml" and len(list(ET.parse(world_file()).getroot().iter("option"))) == 1
    scene = build_scene([RobotConfig("a"), RobotConfig("b", x=0.3, model="strand")])
    assert scene.nkey == 0  # the robots' own keyframes stay out of a multi-robot scene
    assert scene.opt.timestep == 0.002 and scene.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_the_names_read_from_the_mjcf_text_are_mujocos_own(tmp_path) -> None:
    """The joint, body and keyframe names and joint ranges a scenario file is checked
    against (read from the MJCF text, without MuJoCo) equal MuJoCo's compiled model's, for
    every kind; a joint limited only through its default class, or unlimited, reads so."""
    from topo_nao.robots import catalog  # noqa: PLC0415

    types = {mujoco.mjtJoint.mjJNT_FREE: "free", mujoco.mjtJoint.mjJNT_BALL: "ball",
             mujoco.mjtJoint.mjJNT_SLIDE: "slide", mujoco.mjtJoint.mjJNT_HINGE: "hinge"}

    def compiled(m: mujoco.MjModel) -> tuple:
        joints = {m.joint(j).name: types[mujoco.mjtJoint(int(m.jnt_type[j]))] for j in range(m.njnt)}
        limited = {m.joint(j).name: (float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1]))
                   for j in range(m.njnt) if m.jnt_limited[j] and joints[m.joint(j).name] in ("hinge", "slide")}
        return joints, limited, {m.body(b).name for b in range(1, m.nbody)}, {m.key(k).name for k in range(m.nkey)}

    def actuated(m: mujoco.MjModel) -> set:
        return {m.joint(m.actuator_trnid[a, 0]).name for a in range(m.nu)}

    for kind in catalog.ROBOT_FILES:
        names = catalog.mjcf_names(kind)
        model = mujoco.MjModel.from_xml_path(str(catalog.robot_file(kind)))
        assert compiled(model) == (names.joints, names.limited, set(names.bodies), set(names.keyframes)), kind
        assert actuated(model) == set(names.actuated) and catalog.has_servos(kind) == (model.nu > 0), kind
    assert catalog.has_servos("nao") and not catalog.has_servos("strand")
    assert len(catalog.joint_ranges("nao")) == 26 and not catalog.joint_ranges("strand")  # strand: ball joints
    probe = tmp_path / "probe.xml"  # defaults, childclass, autolimits and an unlimited hinge
    probe.write_text("""<mujoco><compiler angle="radian"/>
      <default><joint range="-1 1"/><default class="c"><joint limited="false"/></default>
        <default class="s"><joint type="slide" range="0 0.5"/></default></default>
      <worldbody><body name="b1" childclass="c"><joint name="free1" type="hinge"/><geom size=".1"/>
        <body name="b2"><joint name="lim" class="main"/><joint name="sl" class="s" limited="true"/><geom size=".1"/>
        </body></body></worldbody>
      <keyframe><key name="k0"/></keyframe></mujoco>""", encoding="utf-8")
    names = catalog.MjcfNames.read(probe)
    assert compiled(mujoco.MjModel.from_xml_path(str(probe))) == (
        names.joints, names.limited, set(names.bodies), set(names.keyframes))
    assert names.limited == {"lim": (-1.0, 1.0), "sl": (0.0, 0.5)}  # free1: class c says unlimited


def test_compiler_uses_radians(nao) -> None:
    # The MJCF default is degrees: a missing <compiler angle="radian"/> turns 2.0857 into 2°.
    assert nao.joint("HeadYaw").range[1] == pytest.approx(2.0857)


# --- masses and inertias -----------------------------------------------------------------


def test_total_mass(nao) -> None:
    assert nao.body("torso").subtreemass[0] == pytest.approx(TOTAL_MASS, abs=1e-3)
    assert float(nao.body_mass.sum()) == pytest.approx(TOTAL_MASS, abs=1e-9)


def test_link_masses_literal(nao) -> None:
    expected = {"torso": 1.03948, "Head": 0.52065, "LThigh": 0.39798, "RTibia": 0.29159,
                "LFoot": 0.16175, "LBicep": 0.12309, "Neck": 0.05930}
    for body, mass in expected.items():
        assert nao.body(body).mass[0] == pytest.approx(mass, abs=1e-9), body


@pytest.mark.parametrize("side,sign", [("L", 1.0), ("R", -1.0)])
def test_gripper_split_keeps_the_urdf_wrist_link(nao, side, sign) -> None:
    """LWrist + LGripper together have the URDF l_wrist mass, CoM and inertia."""
    data = mujoco.MjData(nao)
    mujoco.mj_kinematics(nao, data)
    mujoco.mj_comPos(nao, data)
    wrist, gripper = nao.body(f"{side}Wrist").id, nao.body(f"{side}Gripper").id
    masses = nao.body_mass[[wrist, gripper]]
    assert masses.sum() == pytest.approx(0.16653, abs=1e-9)
    assert nao.body_mass[gripper] == pytest.approx(0.010)
    # CoMs in the wrist frame (all bodies have identity orientation in the zero pose)
    coms = data.xipos[[wrist, gripper]] - data.xpos[wrist]
    com = masses @ coms / masses.sum()
    np.testing.assert_allclose(com, [0.0318, sign * 0.00083, 0.00477], atol=1e-8)
    inertia = np.zeros((3, 3))
    for body, m, c in zip((wrist, gripper), masses, coms):
        rot = data.ximat[body].reshape(3, 3)
        local = rot @ np.diag(nao.body_inertia[body]) @ rot.T
        d = c - com
        inertia += local + m * (d @ d * np.eye(3) - np.outer(d, d))
    ixx, iyy, izz, ixy, ixz, iyz = (5.7153e-05, 0.000107283, 0.000111471,
                                    -6.41007e-07, -1.36934e-05, -2.27145e-06)
    urdf = np.array([[ixx, sign * ixy, ixz], [sign * ixy, iyy, sign * iyz], [ixz, sign * iyz, izz]])
    np.testing.assert_allclose(inertia, urdf, rtol=0, atol=1e-10)  # XML has 8 digits


def test_hip_inertia_typo_fixed(nao) -> None:
    # URDF izz 0.000255291 -> 5.52895e-05: the trace of the principal inertia must match.
    for body in ("LHip", "RHip"):
        assert nao.body(body).inertia.sum() == pytest.approx(2.4849e-05 + 6.16256e-05 + 5.52895e-05, rel=1e-6)


# --- joints ------------------------------------------------------------------------------


def test_joint_names(nao) -> None:
    hinges = [nao.joint(i).name for i in range(nao.njnt) if nao.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert hinges == list(JOINT_NAMES)
    assert len(hinges) == 26
    assert set(JOINT_VMAX) == set(JOINT_RANGE)
    assert nao.joint("root").type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert nao.body(nao.joint("root").bodyid[0]).name == "torso"


def test_joint_ranges_equal_table(nao) -> None:
    for name, (lower, upper) in JOINT_RANGE.items():
        np.testing.assert_allclose(nao.joint(name).range, [lower, upper], atol=1e-12, err_msg=name)
        assert nao.jnt_limited[nao.joint(name).id], name


def test_joint_table_literal() -> None:
    """A few values of docs/nao-v33.md ("Joints"), so that the table cannot drift."""
    assert JOINT_RANGE["HeadPitch"] == (-0.6720, 0.5149)
    assert JOINT_RANGE["LShoulderRoll"] == (-0.3142, 1.3264)
    assert JOINT_RANGE["RShoulderRoll"] == (-1.3264, 0.3142)
    assert JOINT_RANGE["LElbowRoll"] == (-1.5446, -0.0349)
    assert JOINT_RANGE["LHipYawPitch"] == (-1.1453, 0.7407)
    assert JOINT_RANGE["RHipRoll"] == (-0.7905, 0.3794)
    assert JOINT_RANGE["LKneePitch"] == (-0.0923, 2.1126)
    assert JOINT_RANGE["LAnklePitch"] == (-1.1894, 0.9226)
    assert JOINT_RANGE["RAnklePitch"] == (-1.1863, 0.9320)
    assert JOINT_RANGE["LHand"] == (0.0, 1.0)
    assert JOINT_VMAX["LWristYaw"] == 24.62
    assert JOINT_VMAX["LHipRoll"] == 4.162
    assert JOINT_VMAX["RKneePitch"] == 6.402
    assert JOINT_VMAX["HeadYaw"] == 8.268
    assert JOINT_VMAX["RHand"] == 8.33


def test_joint_axes_and_origins(nao) -> None:
    data = mujoco.MjData(nao)
    mujoco.mj_kinematics(nao, data)
    s = 0.707106 / np.hypot(0.707106, 0.707106)
    np.testing.assert_allclose(nao.joint("LHipYawPitch").axis, [0, s, -s], atol=1e-6)
    np.testing.assert_allclose(nao.joint("RHipYawPitch").axis, [0, s, s], atol=1e-6)
    np.testing.assert_allclose(nao.joint("LElbowYaw").axis, [1, 0, 0])
    np.testing.assert_allclose(nao.joint("LKneePitch").axis, [0, 1, 0])
    torso = data.body("torso").xpos
    expected = {  # joint anchors relative to the torso origin, zero pose [m]
        "HeadYaw": [0, 0, 0.1265], "LShoulderPitch": [0, 0.098, 0.1],
        "RElbowYaw": [0.105, -0.113, 0.1], "LWristYaw": [0.16095, 0.113, 0.1],
        "LHand": [0.2187, 0.113, 0.1 - 0.01231], "RHipRoll": [0, -0.05, -0.085],
        "LKneePitch": [0, 0.05, -0.185], "RAnkleRoll": [0, -0.05, -0.2879],
    }
    for joint, pos in expected.items():
        np.testing.assert_allclose(data.joint(joint).xanchor - torso, pos, atol=1e-9, err_msg=joint)
    for body in range(1, nao.nbody):
        np.testing.assert_allclose(nao.body_quat[body], [1, 0, 0, 0], err_msg=nao.body(body).name)


# --- actuators and the HipYawPitch coupling ----------------------------------------------


def test_actuators(nao) -> None:
    names = [nao.actuator(i).name for i in range(nao.nu)]
    assert nao.nu == 25
    assert names == list(ACTUATED_JOINT_NAMES)
    for i, name in enumerate(names):
        joint_id = nao.actuator_trnid[i, 0]
        assert nao.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
        assert nao.joint(joint_id).name == name
        np.testing.assert_allclose(nao.actuator_ctrlrange[i], JOINT_RANGE[name], err_msg=name)
        assert nao.actuator_forcelimited[i], name
    assert "RHipYawPitch" not in names


def test_actuator_gains_per_class(nao) -> None:
    expected = {  # joint: (kp, kv, max force)
        "LKneePitch": (60.0, 0.6, 3.3), "RAnkleRoll": (60.0, 0.6, 3.3),
        "LShoulderPitch": (10.0, 0.2, 1.5), "RElbowRoll": (10.0, 0.2, 1.5),
        "HeadYaw": (5.0, 0.15, 1.5), "LWristYaw": (1.0, 0.03, 0.4), "RHand": (0.3, 0.012, 0.29),
    }
    for name, (kp, kv, force) in expected.items():
        act = nao.actuator(name)
        assert act.gainprm[0] == pytest.approx(kp)
        assert act.biasprm[1] == pytest.approx(-kp)
        assert act.biasprm[2] == pytest.approx(-kv)
        np.testing.assert_allclose(act.forcerange, [-force, force])


def test_hip_yaw_pitch_equality(nao) -> None:
    assert nao.neq == 1
    eq = nao.eq(0)
    assert eq.type[0] == mujoco.mjtEq.mjEQ_JOINT
    assert nao.joint(eq.obj1id[0]).name == "RHipYawPitch"
    assert nao.joint(eq.obj2id[0]).name == "LHipYawPitch"
    np.testing.assert_allclose(eq.data[:5], [0, 1, 0, 0, 0])


def test_hip_yaw_pitch_equality_holds_in_simulation(scene) -> None:
    data = mujoco.MjData(scene)
    mujoco.mj_resetDataKeyframe(scene, data, scene.key("crouch").id)
    act = scene.actuator("LHipYawPitch").id
    worst = 0.0
    for step in range(1500):  # 3 s: hold, ramp LHipYawPitch to -0.3 rad, hold
        t = step * scene.opt.timestep
        data.ctrl[act] = -0.3 * np.clip(t - 0.5, 0.0, 1.0)
        mujoco.mj_step(scene, data)
        delta = _qpos(scene, data.qpos, "RHipYawPitch") - _qpos(scene, data.qpos, "LHipYawPitch")
        worst = max(worst, abs(delta))
    assert _qpos(scene, data.qpos, "LHipYawPitch") == pytest.approx(-0.3, abs=0.05)
    assert worst < 5e-3  # [rad]; the soft constraint gives ≈ 0.5 mrad under load


# --- keyframes ---------------------------------------------------------------------------


@pytest.mark.parametrize("key", ["stand", "crouch"])
def test_keyframe_ctrl_matches_qpos(scene, key) -> None:
    keyframe = scene.key(key)
    for i in range(scene.nu):
        joint = scene.joint(scene.actuator_trnid[i, 0]).name
        assert keyframe.ctrl[i] == pytest.approx(_qpos(scene, keyframe.qpos, joint)), joint
    assert _qpos(scene, keyframe.qpos, "RHipYawPitch") == _qpos(scene, keyframe.qpos, "LHipYawPitch")
    for joint, (lower, upper) in JOINT_RANGE.items():
        assert lower <= _qpos(scene, keyframe.qpos, joint) <= upper, joint


def test_keyframe_poses(scene) -> None:
    stand, crouch = scene.key("stand"), scene.key("crouch")
    for side, sign in (("L", 1.0), ("R", -1.0)):
        assert _qpos(scene, stand.qpos, f"{side}ShoulderPitch") == pytest.approx(1.4)
        assert _qpos(scene, stand.qpos, f"{side}ShoulderRoll") == pytest.approx(sign * 0.25)
        assert _qpos(scene, stand.qpos, f"{side}ElbowYaw") == pytest.approx(-sign * 1.2)
        assert _qpos(scene, stand.qpos, f"{side}ElbowRoll") == pytest.approx(-sign * 0.5)
        assert _qpos(scene, crouch.qpos, f"{side}HipPitch") == pytest.approx(-0.35)
        assert _qpos(scene, crouch.qpos, f"{side}KneePitch") == pytest.approx(0.70)
        assert _qpos(scene, crouch.qpos, f"{side}AnklePitch") == pytest.approx(-0.35)
    # straight legs: 0.085 + 0.1 + 0.1029 + 0.04511 [m]
    assert stand.qpos[2] == pytest.approx(0.33301, abs=1e-9)
    assert crouch.qpos[2] == pytest.approx(0.085 + 0.2029 * np.cos(0.35) + 0.04511, abs=1e-6)


@pytest.mark.parametrize("key", ["stand", "crouch"])
def test_keyframe_soles_touch_the_floor(scene, key) -> None:
    data = mujoco.MjData(scene)
    mujoco.mj_resetDataKeyframe(scene, data, scene.key(key).id)
    mujoco.mj_forward(scene, data)
    for site in ("l_sole", "l_toe", "l_heel", "r_sole", "r_toe", "r_heel"):
        assert data.site(site).xpos[2] == pytest.approx(0.0, abs=1e-5), site


# --- dynamic standing --------------------------------------------------------------------


@pytest.mark.parametrize("key", ["stand", "crouch"])
def test_stands_ten_seconds(scene, key) -> None:
    data = mujoco.MjData(scene)
    mujoco.mj_resetDataKeyframe(scene, data, scene.key(key).id)
    mujoco.mj_forward(scene, data)
    torso = scene.body("torso").id
    start = data.xpos[torso].copy()
    min_height, max_tilt = start[2], 0.0
    for _ in range(round(10.0 / scene.opt.timestep)):
        mujoco.mj_step(scene, data)
        min_height = min(min_height, data.xpos[torso, 2])
        max_tilt = max(max_tilt, _tilt(data, torso))
    assert min_height >= MIN_HEIGHT_RATIO * start[2]
    assert max_tilt <= MAX_TILT
    assert np.linalg.norm(data.xpos[torso, :2] - start[:2]) <= MAX_DRIFT
    assert np.abs(data.qvel).max() < 0.01  # quiet at the end
    assert [int(w.number) for w in data.warning] == [0] * len(data.warning)
