"""What observers (metrics, recordings) see of a run: the static scene and each frame.

The simulation loop hands a :class:`SceneInfo` once and a :class:`FrameRecord` per control
frame to every :class:`Recorder`; observers never steer the run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from topo_nao.topology import TopologyCoordinates


@dataclass(frozen=True)
class PairInfo:
    """A controlled pair: its name and the two paths, ``"<robot>/<path>"``."""

    name: str
    paths: tuple[str, str]


@dataclass(frozen=True)
class SceneInfo:
    """Static description of a run.

    Attributes:
        scenario: scenario name. mode: ``dynamic`` or ``kinematic``.
        model: the scene's MjModel (geoms, bodies: what to draw).
        robots: robot names, in model order.
        skeleton_edges: per robot, its segments as (node, node) index pairs into that
            robot's block of ``FrameRecord.skeleton_points``, shape (E, 2).
        skeleton_slices: per robot, (start, stop) of its nodes in ``skeleton_points``.
        pairs: the controlled pairs.
        path_names: per robot, the canonical path names (rows/columns of the tangle
            matrices).
        control_dt: control period [s].
    """

    scenario: str
    mode: str
    model: mujoco.MjModel
    robots: tuple[str, ...]
    skeleton_edges: dict[str, np.ndarray]
    skeleton_slices: dict[str, tuple[int, int]]
    pairs: tuple[PairInfo, ...]
    path_names: dict[str, tuple[str, ...]]
    control_dt: float


@dataclass(frozen=True)
class PairFrame:
    """One controlled pair in one frame.

    Attributes:
        name: pair name. actual, target: topology coordinates.
        writhe_matrix, desired_matrix: T and T_d, shape (n1, n2).
    """

    name: str
    actual: TopologyCoordinates
    target: TopologyCoordinates
    writhe_matrix: np.ndarray
    desired_matrix: np.ndarray


@dataclass(frozen=True)
class FrameRecord:
    """One control frame, after the controller and before the next physics steps.

    Attributes:
        frame: frame index (0-based). time: simulated time [s].
        body_xpos: (nbody, 3) [m]; body_xquat: (nbody, 4) wxyz (MuJoCo order).
        skeleton_points: (N, 3) [m], all robots' skeleton nodes.
        pairs: the controlled pairs.
        tangles: per robot pair ``"a-b"`` (:func:`~topo_nao.robots.index.robot_pair_key`), the writhe of every path of the first robot
            against every path of the second, shape (P1, P2) (paper §II.C).
        segment_writhe: per robot pair ``"a-b"`` (:func:`~topo_nao.robots.index.robot_pair_key`), the all-segments GLI matrix (E1, E2).
        scalars: named per-frame values, e.g. ``penetration_m``, ``zmp_margin_m/a``,
            ``timing_ms/control``; NaN where not defined this frame.
        qp_status: solver status or fallback reason.
        disturbances: every scenario disturbance as (index, ``"<robot>/<body>"``, origin
            (3,) [m] (the body's CoM), force (3,) [N], zero while it is not active).
    """

    frame: int
    time: float
    body_xpos: np.ndarray
    body_xquat: np.ndarray
    skeleton_points: np.ndarray
    pairs: tuple[PairFrame, ...]
    tangles: dict[str, np.ndarray]
    segment_writhe: dict[str, np.ndarray]
    scalars: dict[str, float] = field(default_factory=dict)
    qp_status: str = ""
    disturbances: tuple = ()


class Recorder(Protocol):
    """Receives a run's scene once and its frames; writes them somewhere.

    A recorder that logs only some frames may also have ``wants(frame: int) -> bool`` and
    ``skip(observation, poses)``: the simulation then makes no record of a frame it does not
    want and hands it that frame's observation and poses instead
    (:meth:`~topo_nao.observe.observer.RunObserver.frame_poses`), from which
    :meth:`~topo_nao.observe.observer.RunObserver.frame_record` can still make the record
    later (``topo_nao.app.run``'s every-n-th recorder, for a run that stops off its grid)."""

    def start(self, scene: SceneInfo) -> None:
        """Called once before the first frame (static geometry goes here)."""

    def log_frame(self, frame: FrameRecord) -> None:
        """Called once per control frame, in order; must be cheap (buffer, then flush)."""

    def close(self) -> None:
        """Called once at the end, also after an abort: write out what was buffered."""
