"""MuJoCo's C functions callable from numba kernels, so that a per-frame loop over geom
pairs, bodies or sites runs without a Python call per item. The one module of topo-nao that
touches the bindings' private pointers (:func:`model_pointer`, :func:`data_pointer`):
nothing public gives them, and the distance rows and skeleton Jacobians need them for
their speed; ``tests/robots/test_native.py`` pins the MuJoCo versions this was checked on.

The kernels of topo_nao (distance rows, skeleton Jacobians) call the very library the
``mujoco`` bindings load (``libmujoco`` in the package directory) through numba's
external functions: same code, same results to the last bit as ``mujoco.mj_geomDistance``
and friends, without the ~1.5 µs the bindings spend per call. Pointers are passed as
integers: :func:`model_pointer` and :func:`data_pointer` (the bindings' mjModel* and mjData*)
and ``array.ctypes.data`` for the output arrays (float64, C-contiguous, of the sizes the
C functions write). Symbols are resolved by name when a kernel is compiled or loaded from
numba's cache, so the cache stays valid from one process to the next.
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding as llvm
import mujoco
from numba import types

from topo_nao.errors import ModelError

CHECKED_MUJOCO_VERSIONS = ("4.2.0",)
"""MuJoCo versions on which ``_address`` was checked to be the mjModel*/mjData* of the
bindings (the kernels' results equal the bindings' own calls, bit for bit)."""


def model_pointer(model: mujoco.MjModel) -> int:
    """The address of the bindings' mjModel (an int a compiled kernel passes to C)."""
    return model._address  # noqa: SLF001 - no public accessor


def data_pointer(data: mujoco.MjData) -> int:
    """The address of the bindings' mjData (an int a compiled kernel passes to C)."""
    return data._address  # noqa: SLF001 - no public accessor


def _library_path() -> str:
    """The libmujoco the ``mujoco`` package ships (its bindings link against it)."""
    folder = os.path.dirname(mujoco.__file__)
    for pattern in (f"libmujoco.so.{mujoco.__version__}", "libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(folder, pattern)))
        if found:
            return found[0]
    raise ModelError(f"no libmujoco library next to the mujoco package in {folder}")


llvm.load_library_permanently(_library_path())

_ptr, _int, _num = types.voidptr, types.intc, types.float64

geom_distance = types.ExternalFunction("mj_geomDistance", _num(_ptr, _ptr, _int, _int, _num, _ptr))
"""mj_geomDistance(m, d, geom1, geom2, distmax, fromto (6,)) → signed distance [m]
(distmax when farther), fromto the nearest points (geom1's, then geom2's)."""

jac_body = types.ExternalFunction("mj_jacBody", types.void(_ptr, _ptr, _ptr, _ptr, _int))
"""mj_jacBody(m, d, jacp (3, nv), jacr (3, nv), body): the body frame's Jacobians."""

jac_site = types.ExternalFunction("mj_jacSite", types.void(_ptr, _ptr, _ptr, _ptr, _int))
"""mj_jacSite(m, d, jacp (3, nv), jacr (3, nv) or 0, site): a site's Jacobians."""

contact_force = types.ExternalFunction("mj_contactForce", types.void(_ptr, _ptr, _int, _ptr))
"""mj_contactForce(m, d, contact id, result (6,)): the contact's force and torque in its
own frame (normal first): the force on the contact's second geom."""


class DataViews:
    """The MjData arrays a meter reads each frame, fetched once per MjData (the bindings'
    arrays are views of its buffers, which live as long as it does) with its and the
    model's native addresses (:func:`model_pointer`, :func:`data_pointer`)."""

    __slots__ = ("data", "arrays", "pointers")

    def __init__(self):
        self.data = None
        self.arrays: tuple = ()
        self.pointers: tuple[int, int] = (0, 0)

    def of(self, model: mujoco.MjModel, data: mujoco.MjData, names: tuple[str, ...]) -> tuple:
        """(model address, data address, *the named arrays of data)."""
        if data is not self.data:
            self.data = data
            self.pointers = (model_pointer(model), data_pointer(data))
            self.arrays = tuple(getattr(data, n) for n in names)
        return (*self.pointers, *self.arrays)
