"""The forces between two robots and of each robot on the floor, as MuJoCo's contacts
give them, sampled after every physics step and averaged per control frame.

A hold is more than a pose near the partner: after the wrap, the holder closes its arms
onto the partner and keeps a bounded squeeze (:mod:`topo_nao.control.squeeze`).

- :class:`ContactForceMeter` reads MuJoCo's contacts (``mj_contactForce``) and sums the
  normal force [N] between the geoms of two robots.
- :class:`StepContacts` samples, after every physics step of a control frame, the contact
  forces between every two robots (normal sum, force and moment vectors) and each robot's
  floor support (vertical force and centre of pressure); :meth:`StepContacts.frame` gives
  the frame's means (:class:`PairContact`, :class:`FloorSupport`). The squeeze, the
  balance of the hold (:class:`~topo_nao.observe.meters.HoldBalance`) and the metrics read these
  per-frame means, not one sample: a contact's force swings within a frame (a new
  contact's impulse lasts a step or two).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from topo_nao.compiled import njit
from topo_nao.robots.native import contact_force, data_pointer, model_pointer


@njit(cache=True)
def _sample_contacts(m, d, n, geom, frame, pos, robot_of_geom, pair_of, pairs, floor, out6):  # pragma: no cover
    """Add one physics step's contacts into the accumulators, compiled (m, d: the mjModel*
    and mjData* addresses; n contacts with geom (n, 2), frame (n, 9), pos (n, 3)).

    ``robot_of_geom`` (ngeom,): the robot index of each geom, −1 for the world body's
    geoms (the floor), −2 for geoms that count for nothing. ``pair_of`` (R, R): the index
    of each robot pair (−1 on the diagonal). ``pairs`` (P, 9) += per pair: [0] the step's
    contact count (kept as the maximum), [1] its total normal force (summed), [2] the
    largest step total (maximum), [3:6] the force on the pair's second robot (world,
    summed), [6:9] its moment about the world origin (summed). ``floor`` (R, 3) += per
    robot: Σ f_z, Σ f_z p_x, Σ f_z p_y of its floor contacts."""
    P = pairs.shape[0]
    count, normal = np.empty(P), np.empty(P)
    for p in range(P):
        count[p], normal[p] = 0.0, 0.0
    for i in range(n):
        r1, r2 = robot_of_geom[geom[i, 0]], robot_of_geom[geom[i, 1]]
        if r1 == -2 or r2 == -2 or r1 == r2:
            continue
        contact_force(m, d, i, out6.ctypes.data)
        fx = frame[i, 0] * out6[0] + frame[i, 3] * out6[1] + frame[i, 6] * out6[2]  # on geom2, world
        fy = frame[i, 1] * out6[0] + frame[i, 4] * out6[1] + frame[i, 7] * out6[2]
        fz = frame[i, 2] * out6[0] + frame[i, 5] * out6[1] + frame[i, 8] * out6[2]
        if r1 == -1 or r2 == -1:  # a robot on the floor
            robot = r2 if r1 == -1 else r1
            vertical = fz if r1 == -1 else -fz
            vertical = abs(vertical)
            floor[robot, 0] += vertical
            floor[robot, 1] += vertical * pos[i, 0]
            floor[robot, 2] += vertical * pos[i, 1]
            continue
        p = pair_of[r1, r2]
        lo = r1 if r1 < r2 else r2
        sign = 1.0 if r2 != lo else -1.0  # the force on the pair's second robot
        fx, fy, fz = sign * fx, sign * fy, sign * fz
        count[p] += 1.0
        normal[p] += out6[0] if out6[0] > 0.0 else 0.0
        pairs[p, 3] += fx
        pairs[p, 4] += fy
        pairs[p, 5] += fz
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        pairs[p, 6] += py * fz - pz * fy
        pairs[p, 7] += pz * fx - px * fz
        pairs[p, 8] += px * fy - py * fx
    for p in range(P):
        if count[p] > pairs[p, 0]:
            pairs[p, 0] = count[p]
        pairs[p, 1] += normal[p]
        if normal[p] > pairs[p, 2]:
            pairs[p, 2] = normal[p]


def _robot_of_geom(model: mujoco.MjModel, robots: Sequence[Sequence[int]]) -> np.ndarray:
    """(ngeom,) robot index of each geom (its position in ``robots``, lists of geom ids),
    −1 for the world body's geoms, −2 for any other."""
    out = np.full(model.ngeom, -2, dtype=np.int64)
    out[np.asarray(model.geom_bodyid) == 0] = -1
    for k, geoms in enumerate(robots):
        out[np.asarray(geoms, dtype=np.int64)] = k
    return out


def _contacts(data: mujoco.MjData):
    c = data.contact
    return c.geom, c.frame, c.pos


class ContactForceMeter:
    """Total normal contact force [N] between two sets of geoms (two robots' geoms).

    Args:
        model: the scene's MjModel. geoms1, geoms2: geom ids of each side.
    """

    def __init__(self, model: mujoco.MjModel, geoms1, geoms2):
        self.model = model
        self._robot_of = np.full(model.ngeom, -2, dtype=np.int64)
        self._robot_of[np.asarray(geoms1, dtype=np.int64)] = 0
        self._robot_of[np.asarray(geoms2, dtype=np.int64)] = 1
        self._pair_of = np.array([[-1, 0], [0, -1]], dtype=np.int64)
        self._pairs = np.zeros((1, 9))
        self._floor = np.zeros((2, 3))
        self._out = np.zeros(6)

    def measure(self, data: mujoco.MjData) -> tuple[int, float]:
        """(number of contacts between the two sides, their total normal force [N] ≥ 0).

        Needs the contacts of the current state (after mj_step or mj_collision)."""
        n = data.ncon
        if n == 0:
            return 0, 0.0
        self._pairs[:] = 0.0
        _sample_contacts(model_pointer(self.model), data_pointer(data), n, *_contacts(data), self._robot_of,
                         self._pair_of, self._pairs, self._floor, self._out)
        return int(self._pairs[0, 0]), float(self._pairs[0, 1])


@dataclass(frozen=True)
class PairContact:
    """The contact between two robots over one control frame's physics steps.

    Attributes:
        count: the most contacts between them at any step of the frame.
        force_n: the frame's mean total normal force [N] (the mean over its steps).
        max_sample_n: the largest total normal force of a single step [N].
        force: the mean contact force on the pair's second robot (3,) [N] (world frame;
            the first robot feels its opposite).
        moment: the mean moment of those forces about the world origin (3,) [N m].
    """

    count: int = 0
    force_n: float = 0.0
    max_sample_n: float = 0.0
    force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    moment: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class FloorSupport:
    """A robot's floor support over one control frame: ``vertical_n``, the mean vertical
    floor force [N], and ``cop``, the centre of pressure (2,) [m] of all its floor
    contacts over the frame's steps (None without floor contact)."""

    vertical_n: float
    cop: np.ndarray | None


class StepContacts:
    """Contact forces between robots and of each robot on the floor, sampled after every
    physics step of a control frame and averaged over the frame (one compiled pass per
    step, :func:`_sample_contacts`).

    Args:
        model: the scene's MjModel. robots: robot names, in scene order.
        geoms: each robot's colliding geom ids.
    """

    def __init__(self, model: mujoco.MjModel, robots: Sequence[str], geoms: Sequence[Sequence[int]]):
        self.model = model
        self.robots = list(robots)
        R = len(self.robots)
        self._robot_of = _robot_of_geom(model, geoms)
        self.pairs = [(self.robots[i], self.robots[j]) for i in range(R) for j in range(i + 1, R)]
        self._pair_of = np.full((R, R), -1, dtype=np.int64)
        for p, (a, b) in enumerate(self.pairs):
            i, j = self.robots.index(a), self.robots.index(b)
            self._pair_of[i, j] = self._pair_of[j, i] = p
        self._acc = np.zeros((len(self.pairs), 9))
        self._floor = np.zeros((R, 3))
        self._out = np.zeros(6)
        self.steps = 0

    def reset(self) -> None:
        """Start a new frame."""
        self._acc[:] = 0.0
        self._floor[:] = 0.0
        self.steps = 0

    def sample(self, data: mujoco.MjData) -> None:
        """Add the contacts of the current state (after an mj_step)."""
        self.steps += 1
        n = data.ncon
        if n:
            _sample_contacts(model_pointer(self.model), data_pointer(data), n, *_contacts(data), self._robot_of,
                             self._pair_of, self._acc, self._floor, self._out)

    def frame(self) -> tuple[dict[tuple[str, str], PairContact], dict[str, FloorSupport]]:
        """The frame's means: per robot pair (a, b), its :class:`PairContact`; per robot,
        its :class:`FloorSupport`."""
        k = max(self.steps, 1)
        pairs = {key: PairContact(int(a[0]), float(a[1] / k), float(a[2]), a[3:6] / k, a[6:9] / k)
                 for key, a in zip(self.pairs, self._acc)}
        floor = {}
        for name, (fz, mx, my) in zip(self.robots, self._floor):
            cop = np.array([mx / fz, my / fz]) if fz > 1e-6 else None
            floor[name] = FloorSupport(float(fz / k), cop)
        return pairs, floor


_WARM_UP_MODEL = """<mujoco><worldbody>
  <geom type="plane" size="1 1 .1"/>
  <body name="a" pos="0 0 .009"><freejoint/><geom type="box" size=".05 .05 .01"/></body>
  <body name="b" pos="0 0 .028"><freejoint/><geom type="capsule" size=".01 .05"/></body>
</worldbody></mujoco>"""
"""A box on the floor under a capsule: contacts between two "robots" and with the floor."""


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`_sample_contacts` with the argument types
    a run passes (MjData's strided contact arrays)."""
    model = mujoco.MjModel.from_xml_string(_WARM_UP_MODEL)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    StepContacts(model, ["a", "b"], [[1], [2]]).sample(data)
