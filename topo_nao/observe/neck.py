"""Neck holds, as a run measures them after each control frame: where a holder Nao's
forearms are relative to a partner Nao's neck (:class:`NeckHoldMeter`).

Meters observe MjData and never steer the run; the run's
:class:`~topo_nao.observe.observer.RunObserver` owns them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from topo_nao.compiled import njit
from topo_nao.robots import index
from topo_nao.robots.native import DataViews

NECK_RADIUS_M = 0.12
"""A forearm is around a plain Nao's neck when its midpoint is within this horizontal
distance [m] of the neck axis. The neck itself is hidden between the chest box (half-width
0.065, corners 0.083 from the axis), the shoulder spheres (centres 0.098 out, radius 0.03)
and the head sphere (radius 0.058): a forearm (radius 0.025) against the neck lies
0.08–0.11 out; one resting on the outer half of a shoulder lies beyond 0.12 (the shoulder's
centre, 0.098, and 0.022 of the forearm's own thickness), one around the chest beyond 0.15.
For Naos of other sizes :class:`NeckHoldMeter` takes the partner's shoulder offset and the
holder's forearm radius from the model (:data:`NAO_SHOULDER_OFFSET_M`,
:data:`NAO_FOREARM_RADIUS_M`)."""

NAO_SHOULDER_OFFSET_M = 0.098
"""Horizontal distance [m] of a plain Nao's shoulder joints (its shoulder spheres' centres)
from its neck axis: the ``LShoulder`` and ``RShoulder`` bodies at y = ±0.098 in the torso
frame."""

NAO_FOREARM_RADIUS_M = 0.025
"""Radius [m] of a plain Nao's forearm capsules (``l_forearm``, ``r_forearm``)."""


class NeckHoldMeter:
    """Where a holder Nao's forearms are relative to a partner Nao's neck.

    In the partner's torso frame (z up the trunk), the neck axis is the line along z
    through its ``neck`` site and the shoulder line is at the height of its shoulder sites'
    midpoint. Per arm of the holder (left, right), each frame:

    - ``wrist_height_m``: the wrist site's height above the shoulder line [m];
    - ``forearm_radius_m``: the horizontal distance [m] of the forearm's midpoint (between
      the elbow and wrist sites) from the neck axis;
    - ``forearm_height_m``: that midpoint's height above the shoulder line [m].

    A neck hold has both wrists at or above the shoulder line, both forearm midpoints
    within ``radius_m`` of the neck axis and no higher than the head's centre
    (``head_height_m`` above the shoulder line): around the neck, not over the head.
    ``radius_m`` = the partner's shoulder offset from its neck axis + 0.022 m × the
    holder's forearm radius / 0.025 m (:data:`NECK_RADIUS_M` for two plain Naos): the
    shoulders are the partner's, the forearm's thickness the holder's.
    """

    def __init__(self, model: mujoco.MjModel, holder: str, partner: str):
        site = lambda r, n: index.site_id(model, r, n)  # noqa: E731
        self.torso = index.body_id(model, partner, "torso")
        self.neck = site(partner, "neck")
        self.shoulders = [site(partner, "l_shoulder"), site(partner, "r_shoulder")]
        self.head = index.body_id(model, partner, "Head")
        self.elbows = [site(holder, "l_elbow"), site(holder, "r_elbow")]
        self.wrists = [site(holder, "l_wrist"), site(holder, "r_wrist")]
        head_geom = index.geom_id(model, partner, "head")
        self._head_offset = model.geom_pos[head_geom].copy()
        self._site_index = np.array(self.shoulders + self.elbows + self.wrists, dtype=np.int64)
        self.model = model
        self._views = DataViews()
        self.shoulder_offset_m = _shoulder_offset(model, self.torso, self.neck, self.shoulders)
        forearm = float(model.geom_size[index.geom_id(model, holder, "l_forearm"), 0])
        # o_partner + 0.022 m · r_forearm / 0.025 m, written so that plain Naos give 0.12 exactly
        self.radius_m = (NECK_RADIUS_M + (self.shoulder_offset_m - NAO_SHOULDER_OFFSET_M)
                         + (NECK_RADIUS_M - NAO_SHOULDER_OFFSET_M) * (forearm / NAO_FOREARM_RADIUS_M - 1.0))

    def measure(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """Per arm (left, right) of the holder: wrist_height_m, forearm_radius_m,
        forearm_height_m, each shape (2,) [m]; and head_height_m (scalar) [m].

        One compiled kernel (:func:`_neck_kernel`), the computation of :meth:`measure_numpy`."""
        out = np.empty(7)
        _, _, site_xpos, xmat, xpos = self._views.of(self.model, data, ("site_xpos", "xmat", "xpos"))
        _neck_kernel(site_xpos, xmat, xpos, self.torso, self.neck, self._site_index, self.head, self._head_offset, out)
        return {"wrist_height_m": out[0:2], "forearm_radius_m": out[2:4], "forearm_height_m": out[4:6],
                "head_height_m": float(out[6]), "neck_radius_m": self.radius_m}

    def measure_numpy(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """:meth:`measure` in numpy (the reference the kernel is tested against)."""
        R = data.xmat[self.torso].reshape(3, 3)  # partner torso frame → world
        neck = data.site_xpos[self.neck]
        shoulder = data.site_xpos[self.shoulders].mean(axis=0)
        z = R[:, 2]
        level = float(z @ shoulder)
        head = data.xpos[self.head] + data.xmat[self.head].reshape(3, 3) @ self._head_offset
        mid = 0.5 * (data.site_xpos[self.elbows] + data.site_xpos[self.wrists])
        rel = mid - neck
        radial = rel - np.outer(rel @ z, z)
        return {"wrist_height_m": data.site_xpos[self.wrists] @ z - level,
                "forearm_radius_m": np.linalg.norm(radial, axis=1),
                "forearm_height_m": mid @ z - level,
                "head_height_m": float(z @ head) - level, "neck_radius_m": self.radius_m}


def _shoulder_offset(model: mujoco.MjModel, torso: int, neck: int, shoulders: Sequence[int]) -> float:
    """Mean horizontal distance [m] of a Nao's two shoulder sites from its neck axis, in its
    torso frame at the model's reference configuration (the sites sit on the shoulder
    joints' axes and the neck site on the head joints', so no joint angle moves them in
    that frame)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    R = data.xmat[torso].reshape(3, 3)
    rel = (data.site_xpos[list(shoulders)] - data.site_xpos[neck]) @ R  # rows in the torso frame
    return float(np.mean(np.hypot(rel[:, 0], rel[:, 1])))


@njit(cache=True)
def _neck_kernel(site_xpos, xmat, xpos, torso, neck, sites, head, head_offset, out):  # pragma: no cover - compiled
    """NeckHoldMeter.measure into ``out`` (7,): wrist heights (2), forearm radii (2),
    forearm heights (2) [m], head height [m]. ``sites``: the partner's two shoulder sites,
    the holder's two elbow and two wrist sites."""
    zx, zy, zz = xmat[torso, 2], xmat[torso, 5], xmat[torso, 8]  # the torso's z axis
    s1, s2 = sites[0], sites[1]
    shx = (site_xpos[s1, 0] + site_xpos[s2, 0]) / 2.0
    shy = (site_xpos[s1, 1] + site_xpos[s2, 1]) / 2.0
    shz = (site_xpos[s1, 2] + site_xpos[s2, 2]) / 2.0
    level = zx * shx + zy * shy + zz * shz
    for arm in range(2):
        e, w = sites[2 + arm], sites[4 + arm]
        mx = 0.5 * (site_xpos[e, 0] + site_xpos[w, 0])
        my = 0.5 * (site_xpos[e, 1] + site_xpos[w, 1])
        mz = 0.5 * (site_xpos[e, 2] + site_xpos[w, 2])
        rx, ry, rz = mx - site_xpos[neck, 0], my - site_xpos[neck, 1], mz - site_xpos[neck, 2]
        along = rx * zx + ry * zy + rz * zz
        qx, qy, qz = rx - along * zx, ry - along * zy, rz - along * zz
        out[arm] = site_xpos[w, 0] * zx + site_xpos[w, 1] * zy + site_xpos[w, 2] * zz - level
        out[2 + arm] = math.sqrt(qx * qx + qy * qy + qz * qz)
        out[4 + arm] = mx * zx + my * zy + mz * zz - level
    hz = 0.0
    for r in range(3):
        c = xpos[head, r] + (xmat[head, 3 * r] * head_offset[0] + xmat[head, 3 * r + 1] * head_offset[1]
                             + xmat[head, 3 * r + 2] * head_offset[2])
        hz += (zx, zy, zz)[r] * c
    out[6] = hz - level
