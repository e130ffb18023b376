"""The planners' validity: MuJoCo collision checks, balance, and the floating-base
feet-planted whole body (the configurations OMPL samples)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from topo_nao import topology

ARM_JOINTS = tuple(f"{side}{j}" for side in "LR" for j in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll"))
"""The 8 arm joints of the reaching and re-planning problems (per robot, Aldebaran names)."""

LEG_WORDS = ("Hip", "Knee", "Ankle")

SELF_PAIR_CLEARANCE = 1e-9
"""[m] A self pair is checked when its geoms are at least this far apart in the reference
posture (``tasks.self_collision_pairs``' clearance: apart, not touching or penetrating)."""


def _body_ancestors(model: mujoco.MjModel, body: int) -> set[int]:
    out = set()
    while body > 0:
        out.add(body)
        body = int(model.body_parentid[body])
    return out


class RobotValidityChecker:
    """Validity of configurations of some joints of one robot, by MuJoCo collision checks.

    A configuration (values of ``joints``, the rest of the scene from :meth:`set_background`)
    is valid when

    - every geom of the robot that the planned joints move is clear of every geom of the
      partner: no penetration (signed ``mj_geomDistance`` ≥ 0), as
      :class:`topo_nao.observe.penetration.PenetrationMeter` scans it (bounding spheres first).
      Pairs whose relative pose the planned joints cannot change (a's torso or, in an arm
      query, its feet against b's) are the same in every configuration of a query, so they
      are not part of validity; :attr:`static_clear` says whether they are clear;
    - with ``self_collision``, the robot's geoms that the planned joints move are clear of
      its own other geoms, over :func:`topo_nao.control.tasks.self_collision_pairs` (not on the
      same or adjacent (parent–child) bodies, not already penetrating in the reference
      posture, as MoveIt's "default" collisions) less the pairs the planned joints cannot
      move apart;
    - with ``balance``: both soles within ``foot_tolerance`` = (position [m], angle [rad])
      of their reference poses and the robot's CoM ground projection at least
      ``com_margin`` [m] inside the support polygon of its soles.

    Args:
        model: scene model. joints: full joint names (``a/LShoulderPitch``); a coupled
            joint (``a/RHipYawPitch`` when ``a/LHipYawPitch`` is planned) follows its
            master. reference_qpos: the reference posture (nq,) (self-collision filter,
            sole poses). robot, partner: name prefixes.
    """

    def __init__(self, model: mujoco.MjModel, joints: Sequence[str], reference_qpos: np.ndarray,
                 robot: str = "a", partner: str = "b", self_collision: bool = True,
                 balance: bool = False, com_margin: float = 0.01,
                 foot_tolerance: tuple[float, float] = (0.005, 0.05)):
        from topo_nao.control.tasks import self_collision_pairs  # noqa: PLC0415
        from topo_nao.robots import index  # noqa: PLC0415
        from topo_nao.robots.index import robot_geoms  # noqa: PLC0415
        from topo_nao.robots.nao_limits import NAO_COUPLED, NAO_FEET, NAO_SOLE_GEOMS  # noqa: PLC0415

        self.model = model
        self.data = mujoco.MjData(model)
        self.joints = list(joints)
        ids = [model.joint(n).id for n in self.joints]
        self.qpos_adr = model.jnt_qposadr[ids].astype(np.int64)
        self.lower = model.jnt_range[ids, 0].copy()
        self.upper = model.jnt_range[ids, 1].copy()
        coupled = []
        leader, follower = NAO_COUPLED
        for i, n in enumerate(self.joints):
            owner, joint = index.split_scoped(n)
            if joint == leader:
                coupled.append((i, index.qpos_address(model, owner, follower)))
        self.coupled = coupled
        # Bodies the planned joints move.
        moving_bodies = set()
        joint_bodies = {int(model.jnt_bodyid[j]) for j in ids}
        for b in range(model.nbody):
            if _body_ancestors(model, b) & joint_bodies:
                moving_bodies.add(b)
        if coupled:
            rb = int(model.jnt_bodyid[index.joint_id(model, robot, follower)])
            moving_bodies |= {b for b in range(model.nbody) if rb in _body_ancestors(model, b)}
        own, other = robot_geoms(model, robot), robot_geoms(model, partner)
        moving = np.array([model.geom_bodyid[g] in moving_bodies for g in own])
        pairs = np.array([(g1, g2) for g1 in own for g2 in other], dtype=np.int64).reshape(-1, 2)
        pair_moving = np.repeat(moving, len(other))
        self.partner_pairs = pairs[pair_moving]
        self.static_pairs = pairs[~pair_moving]
        self.self_pairs = np.zeros((0, 2), dtype=np.int64)
        self.filtered_self_pairs = 0
        self.data.qpos[:] = reference_qpos
        mujoco.mj_kinematics(model, self.data)
        if self_collision:
            own_list, movers = [int(g) for g in own], {int(b) for b in moving_bodies}

            def movable(pairs: np.ndarray) -> np.ndarray:
                """The pairs a planned joint can move apart (not both on rigidly moved bodies)."""
                b = model.geom_bodyid[pairs]
                ok = [not (b1 in movers and b2 in movers) or self._relative(int(b1), int(b2), joint_bodies)
                      for b1, b2 in b.tolist()]
                return pairs[np.array(ok, dtype=bool)] if len(pairs) else pairs

            # every candidate (any distance passes), then those not penetrating at the reference
            candidates = movable(self_collision_pairs(model, self.data, own_list, -1.0, movers))
            self.self_pairs = movable(self_collision_pairs(model, self.data, own_list, SELF_PAIR_CLEARANCE, movers))
            self.filtered_self_pairs = int(len(candidates) - len(self.self_pairs))
        self._pairs_changed()
        self.balance = balance
        self.com_margin = float(com_margin)
        self.foot_tolerance = (float(foot_tolerance[0]), float(foot_tolerance[1]))
        self.sole_sites = [index.site_id(model, robot, s) for s in NAO_FEET]
        self.sole_geoms = [index.geom_id(model, robot, s) for s in NAO_SOLE_GEOMS]
        self.sole_pos = self.data.site_xpos[self.sole_sites].copy()
        self.sole_mat = self.data.site_xmat[self.sole_sites].reshape(-1, 3, 3).copy()
        self.bodies = np.array(index.robot_bodies(model, robot))
        self.body_mass = model.body_mass[self.bodies]
        self.static_clear = True
        self.checks = 0
        self.set_background(reference_qpos)

    def _relative(self, b1: int, b2: int, joint_bodies: set[int]) -> bool:
        """Can a planned joint move body b1 relative to body b2?"""
        return bool((_body_ancestors(self.model, b1) ^ _body_ancestors(self.model, b2)) & joint_bodies)

    def _pairs_changed(self) -> None:
        """The penetration scans of :attr:`moving_pairs` (partner and self pairs, validity)
        and :attr:`static_pairs` (:attr:`static_clear`)."""
        from topo_nao.observe.penetration import PenetrationMeter  # noqa: PLC0415

        self.moving_pairs = np.vstack([self.partner_pairs, self.self_pairs])
        self._moving_meter = PenetrationMeter(self.model, pairs=self.moving_pairs)
        self._static_meter = PenetrationMeter(self.model, pairs=self.static_pairs)

    @property
    def dimension(self) -> int:
        return len(self.joints)

    def set_background(self, qpos: np.ndarray) -> None:
        """The rest of the scene (nq,): partner pose, the robot's unplanned joints."""
        self.background = np.array(qpos, dtype=float)
        self.data.qpos[:] = self.background
        mujoco.mj_kinematics(self.model, self.data)
        self.static_clear = self._static_meter.depth(self.data) == 0.0

    def configure(self, values: Sequence[float]) -> mujoco.MjData:
        """Set the planned joints to ``values`` (kinematics updated); returns the MjData."""
        q = self.data.qpos
        q[self.qpos_adr] = values
        for i, adr in self.coupled:
            q[adr] = q[self.qpos_adr[i]]
        mujoco.mj_kinematics(self.model, self.data)
        return self.data

    def min_distance(self, values: Sequence[float]) -> float:
        """Smallest signed distance [m] (capped at 0.05) over the pairs validity checks."""
        self.configure(values)
        return self._moving_meter.closest_pair(self.data)[0]

    def balance_margins(self) -> tuple[float, float, float]:
        """(largest sole displacement [m], largest sole rotation [rad], CoM margin [m])
        of the configured state."""
        from topo_nao.control.tasks import point_polygon_margin, support_polygon  # noqa: PLC0415

        d = self.data
        shift = float(np.max(np.linalg.norm(d.site_xpos[self.sole_sites] - self.sole_pos, axis=1)))
        angle = 0.0
        for k, s in enumerate(self.sole_sites):
            R = self.sole_mat[k].T @ d.site_xmat[s].reshape(3, 3)
            angle = max(angle, math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(R) - 1.0)))))
        com = (self.body_mass @ d.xipos[self.bodies]) / self.body_mass.sum()
        margin = point_polygon_margin(com[:2], support_polygon(self.model, d, self.sole_geoms))
        return shift, angle, margin

    def is_valid(self, values: Sequence[float]) -> bool:
        """Validity of one configuration of the planned joints (see the class)."""
        self.checks += 1
        self.configure(values)
        if self.balance:
            shift, angle, margin = self.balance_margins()
            if shift > self.foot_tolerance[0] or angle > self.foot_tolerance[1] or margin < self.com_margin:
                return False
        return self._moving_meter.depth(self.data) == 0.0

    def __call__(self, state) -> bool:
        """OMPL validity callback (a RealVectorStateSpace state)."""
        return self.is_valid([state[i] for i in range(len(self.joints))])

    def values(self, qpos: np.ndarray) -> np.ndarray:
        """The planned joints' values in a configuration (nq,)."""
        return np.asarray(qpos)[self.qpos_adr].copy()


class HoldWritheProbe:
    """Writhe of the holding pair (a/l_hand-r_hand against b/head-l_foot by default) in
    an MjData with current kinematics, via topo_nao.robots.skeleton and topo_nao.topology."""

    def __init__(self, model: mujoco.MjModel, paths: tuple[str, str] = ("a/l_hand-r_hand", "b/head-l_foot")):
        from topo_nao.robots.index import split_scoped  # noqa: PLC0415
        from topo_nao.robots.skeleton import SkeletonPoints  # noqa: PLC0415

        (self.r1, self.p1), (self.r2, self.p2) = (split_scoped(p) for p in paths)
        self.skeleton = SkeletonPoints(model, {self.r1: "nao", self.r2: "nao"} if self.r1 != self.r2 else {self.r1: "nao"})

    def __call__(self, data: mujoco.MjData) -> float:
        sk = self.skeleton
        sk.update(data, jacobians=False)
        return float(topology.writhe_matrix(sk.path_points(self.r1, self.p1), sk.path_points(self.r2, self.p2)).sum())


def robot_joints(model: mujoco.MjModel, robot: str, legs: bool) -> list[str]:
    """Hinge joints of a robot, without the coupled follower (the Nao's RHipYawPitch follows
    LHipYawPitch)."""
    from topo_nao.robots import index  # noqa: PLC0415
    from topo_nao.robots.nao_limits import NAO_COUPLED  # noqa: PLC0415

    out = []
    for j in index.robot_joints(model, robot):
        name = model.joint(j).name
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            continue
        if index.local_name(name) == NAO_COUPLED[1]:
            continue
        if not legs and any(w in name for w in LEG_WORDS):
            continue
        out.append(name)
    return out


# ----------------------------------------------------------------------------------------
# c'. Whole body on the feet-planted manifold: OMPL's constrained planning
# ----------------------------------------------------------------------------------------


BASE_BOUNDS = np.array([[-0.08, 0.08], [-0.08, 0.08], [-0.12, 0.01],
                        [-0.4, 0.4], [-0.4, 0.4], [-0.4, 0.4]])
"""Bounds of the floating base's offset from the reference: x, y, z [m] (world frame),
rotation vector r [rad] (body frame; torso orientation = reference ⊗ exp(r))."""


def _right_jacobian_so3(r: np.ndarray) -> np.ndarray:
    """J_r(r) (3, 3): body angular velocity of R0·exp([r]×) is ω = J_r(r) ṙ,
    J_r = I − (1 − cos θ)/θ² [r]× + (θ − sin θ)/θ³ [r]×² (θ = |r|)."""
    x, y, z = float(r[0]), float(r[1]), float(r[2])
    t2 = x * x + y * y + z * z
    if t2 < 1e-16:
        a, b = 0.5, 1.0 / 6.0
    else:
        t = math.sqrt(t2)
        a, b = (1.0 - math.cos(t)) / t2, (t - math.sin(t)) / (t2 * t)
    # [r]×² = r rᵀ − θ² I
    return np.array([[1.0 + b * (x * x - t2), a * z + b * x * y, -a * y + b * x * z],
                     [-a * z + b * x * y, 1.0 + b * (y * y - t2), a * x + b * y * z],
                     [a * y + b * x * z, -a * x + b * y * z, 1.0 + b * (z * z - t2)]])


class FloatingBaseChecker(RobotValidityChecker):
    """:class:`RobotValidityChecker` whose configuration also moves the robot's floating
    base, so that the legs can move with both feet planted (a closed chain with 5 free
    dofs, the controller's situation) instead of being locked by a torso fixed in the world.

    Values: (dx, dy, dz [m], r [rad] (3), joints...) of length 6 + len(joints); the base
    offsets are bounded by :data:`BASE_BOUNDS`. Every geom of the robot now moves, so all
    of its geom pairs with the partner are checked (none is static). Balance as in the
    parent class (feet within tolerance of their reference poses, CoM margin).
    """

    def __init__(self, model: mujoco.MjModel, joints: Sequence[str], reference_qpos: np.ndarray,
                 robot: str = "a", **kwargs):
        self._configured = None
        super().__init__(model, joints, reference_qpos, robot=robot, **kwargs)
        self._configured = None
        from topo_nao.robots.index import scoped  # noqa: PLC0415

        root = model.joint(scoped(robot, "root"))
        self.root_qadr, self.root_dadr = int(root.qposadr[0]), int(root.dofadr[0])
        ref = np.asarray(reference_qpos, dtype=float)
        self.base_pos0 = ref[self.root_qadr:self.root_qadr + 3].copy()
        self.base_quat0 = ref[self.root_qadr + 3:self.root_qadr + 7].copy()
        self.joint_dofs = model.jnt_dofadr[[model.joint(n).id for n in self.joints]].astype(np.int64)
        self.coupled_dofs = [(i, int(model.jnt_dofadr[model.jnt_qposadr.tolist().index(adr)]))
                             for i, adr in self.coupled]
        self.lower = np.concatenate([BASE_BOUNDS[:, 0], self.lower])
        self.upper = np.concatenate([BASE_BOUNDS[:, 1], self.upper])
        self.partner_pairs = np.vstack([self.partner_pairs, self.static_pairs])
        self.static_pairs = np.zeros((0, 2), dtype=np.int64)
        self._pairs_changed()
        self._quat = np.zeros(4)
        self._quat_buf, self._vel_buf = np.zeros(4), np.zeros(3)
        self._jacp, self._jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    @property
    def dimension(self) -> int:
        return 6 + len(self.joints)

    def set_background(self, qpos: np.ndarray) -> None:
        self._configured = None
        super().set_background(qpos)

    def configure(self, values: Sequence[float]) -> mujoco.MjData:
        values = np.asarray(values, dtype=float)
        if self._configured is not None and np.array_equal(values, self._configured):
            return self.data  # OMPL's projection asks F and J at the same point in turn
        self._configured = values.copy()
        q = self.data.qpos
        q[self.root_qadr:self.root_qadr + 3] = self.base_pos0 + values[:3]
        self._quat[:] = self.base_quat0
        mujoco.mju_quatIntegrate(self._quat, values[3:6], 1.0)
        q[self.root_qadr + 3:self.root_qadr + 7] = self._quat
        return super().configure(values[6:])

    def __call__(self, state) -> bool:
        return self.is_valid([state[i] for i in range(self.dimension)])

    def values(self, qpos: np.ndarray) -> np.ndarray:
        """Values of a configuration (nq,) whose base is at the reference (offsets 0)."""
        return np.concatenate([np.zeros(6), np.asarray(qpos)[self.qpos_adr]])

    def feet_residual(self, values: Sequence[float]) -> np.ndarray:
        """(12,): per sole, position − reference [m] and the rotation vector of
        R·R_refᵀ [rad] (world frame)."""
        d = self.configure(values)
        out = np.empty(12)
        quat, vel = self._quat_buf, self._vel_buf
        for k, s in enumerate(self.sole_sites):
            out[6 * k:6 * k + 3] = d.site_xpos[s] - self.sole_pos[k]
            err = d.site_xmat[s].reshape(3, 3) @ self.sole_mat[k].T
            mujoco.mju_mat2Quat(quat, err.ravel())
            mujoco.mju_quat2Vel(vel, quat, 1.0)
            out[6 * k + 3:6 * k + 6] = vel
        return out

    def feet_jacobian(self, values: Sequence[float]) -> np.ndarray:
        """(12, dimension) Jacobian of :meth:`feet_residual` (the rotation rows to first
        order in the residual: the soles' angular Jacobians)."""
        values = np.asarray(values, dtype=float)
        m, d = self.model, self.configure(values)
        mujoco.mj_comPos(m, d)
        jacp, jacr = self._jacp, self._jacr
        Jr = _right_jacobian_so3(values[3:6])
        out = np.empty((12, self.dimension))
        for k, s in enumerate(self.sole_sites):
            mujoco.mj_jacSite(m, d, jacp, jacr, s)
            for rows, jac in ((slice(6 * k, 6 * k + 3), jacp), (slice(6 * k + 3, 6 * k + 6), jacr)):
                out[rows, 0:3] = jac[:, self.root_dadr:self.root_dadr + 3]
                out[rows, 3:6] = jac[:, self.root_dadr + 3:self.root_dadr + 6] @ Jr
                cols = jac[:, self.joint_dofs].copy()
                for i, dof in self.coupled_dofs:
                    cols[:, i] += jac[:, dof]
                out[rows, 6:] = cols
        return out
