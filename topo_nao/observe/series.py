"""The per-frame tables of a run directory: ``timeseries.csv``'s preallocated rows and
``joints.csv``'s (every robot's joint angles, commanded and measured), filled once per
control frame without allocating, and written as CSV."""

from __future__ import annotations

import io
from collections.abc import Sequence

import mujoco
import numpy as np

from topo_nao.compiled import njit
from topo_nao.robots import index
from topo_nao.robots.nao_limits import COUPLED_JOINTS


class Table:
    """A table of float rows (NaN where unset), preallocated for ``capacity`` rows and
    doubled when more are appended (a run stepped beyond its duration).

    Args:
        columns: column names. capacity: rows to preallocate.
    """

    def __init__(self, columns: Sequence[str], capacity: int):
        self.columns = list(columns)
        self._rows = np.full((max(1, capacity), len(self.columns)), np.nan)
        self._count = 0

    def append(self) -> np.ndarray:
        """The next row (len(columns),), a view to fill in place."""
        if self._count >= len(self._rows):
            self._rows = np.vstack([self._rows, np.full_like(self._rows, np.nan)])
        row = self._rows[self._count]
        self._count += 1
        return row

    def __len__(self) -> int:
        return self._count

    def table(self) -> tuple[list[str], np.ndarray]:
        """(column names, rows filled so far (rows, columns))."""
        return list(self.columns), self._rows[: self._count]


class JointLog:
    """joints.csv: per control frame, every robot's joints, commanded and measured.

    Columns: ``time`` [s], then per robot and joint ``<robot>/<joint>/cmd`` and
    ``<robot>/<joint>/meas`` [rad] (hinges; joints named as NAOqi names them on a Nao, the
    0–1 LHand/RHand included), ``<robot>/base/{x,y,z,qw,qx,qy,qz}/meas`` [m, quaternion] for
    a floating base and ``<robot>/<joint>/{qw,qx,qy,qz}/meas`` for a ball joint. ``cmd`` is
    the servo target in dynamic mode (a coupled follower, the Nao's RHipYawPitch: its
    leader's, their one motor) and the
    configuration itself in kinematic mode.

    Args:
        model: the scene. robots: robot names, in the order of the columns.
        dynamic: commanded values are servo targets (``ctrl``), else the configuration.
        capacity: rows to preallocate (the run's frames).
    """

    def __init__(self, model: mujoco.MjModel, robots: Sequence[str], dynamic: bool, capacity: int):
        m = model
        names, meas, cmd_kind, cmd_index = [], [], [], []
        actuator_of = {int(m.actuator_trnid[i, 0]): i for i in range(m.nu)}
        followers = {f: leader for pairs in COUPLED_JOINTS.values() for leader, f in pairs}
        for robot in robots:
            for j in index.robot_joints(m, robot):
                joint = index.local_name(m.joint(j).name)
                column = index.scoped(robot, joint)
                adr = int(m.jnt_qposadr[j])
                jtype = int(m.jnt_type[j])
                if jtype == int(mujoco.mjtJoint.mjJNT_FREE):
                    for k, part in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
                        names.append(index.scoped(robot, f"base/{part}/meas"))
                        meas.append(adr + k)
                    continue
                if jtype == int(mujoco.mjtJoint.mjJNT_BALL):
                    for k, part in enumerate(("qw", "qx", "qy", "qz")):
                        names.append(f"{column}/{part}/meas")
                        meas.append(adr + k)
                    continue
                # a hinge: commanded (servo target; a coupled follower takes its leader's;
                # kinematic mode, or no servo: the configuration itself), then measured
                act = actuator_of.get(j)
                if act is None and joint in followers:
                    act = actuator_of.get(index.joint_id(m, robot, followers[joint]))
                names += [f"{column}/cmd", f"{column}/meas"]
                cmd_kind.append(len(names) - 2)
                cmd_index.append(act if (act is not None and dynamic) else -1 - adr)
                meas.append(adr)
        cmd_cols = np.array(cmd_kind, dtype=np.int64) + 1
        commanded = {names[i] for i in cmd_kind}
        self._meas_cols = np.array([c + 1 for c, n in enumerate(names) if n not in commanded], dtype=np.int64)
        self._meas_adr = np.array(meas, dtype=np.int64)
        cmd_index = np.array(cmd_index, dtype=np.int64)
        ctrl = cmd_index >= 0
        self._cmd_ctrl = (cmd_cols[ctrl], cmd_index[ctrl])
        self._cmd_qpos = (cmd_cols[~ctrl], -1 - cmd_index[~ctrl])
        self.rows = Table(["time"] + names, capacity)

    def log(self, t: float, data: mujoco.MjData) -> None:
        """One row: time ``t`` [s] and a gather of ``data``'s qpos and ctrl (one compiled
        pass, :func:`_gather_row`)."""
        row = self.rows.append()
        row[0] = t
        _gather_row(row, data.qpos, data.ctrl, self._meas_cols, self._meas_adr, *self._cmd_ctrl, *self._cmd_qpos)


@njit(cache=True)
def _gather_row(row, qpos, ctrl, meas_cols, meas_adr, ctrl_cols, ctrl_idx, qpos_cols, qpos_idx):  # pragma: no cover
    """row[meas_cols] = qpos[meas_adr], row[ctrl_cols] = ctrl[ctrl_idx], row[qpos_cols] =
    qpos[qpos_idx] (compiled)."""
    for k in range(meas_cols.shape[0]):
        row[meas_cols[k]] = qpos[meas_adr[k]]
    for k in range(ctrl_cols.shape[0]):
        row[ctrl_cols[k]] = ctrl[ctrl_idx[k]]
    for k in range(qpos_cols.shape[0]):
        row[qpos_cols[k]] = qpos[qpos_idx[k]]


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`_gather_row` with a run's argument types."""
    ints = np.zeros(1, dtype=np.int64)
    _gather_row(Table(["a", "b"], 1).append(), np.zeros(2), np.zeros(1), ints, ints, ints, ints, ints, ints)


def csv_text(columns: Sequence[str], rows: np.ndarray, newline: str = "\n") -> str:
    """A header line and the rows as ``%.9g`` CSV, each line ending in ``newline``."""
    buf = io.StringIO()
    buf.write(",".join(columns) + newline)
    np.savetxt(buf, rows, fmt="%.9g", delimiter=",", newline=newline)
    return buf.getvalue()
