"""The numba decorator of the package's kernels.

:data:`njit` is ``numba.njit`` with ``no_cfunc_wrapper=True``: numba otherwise compiles,
next to every function, a C-ABI wrapper for calling it through a function pointer (a
dispatcher passed as a first-class function value into another kernel), which no kernel
here is. A kernel is still called from Python through its CPython wrapper and from other
kernels directly; the compiled code of its body is the same. Leaving the wrappers out cuts
a cold start's LLVM IR by ~6 % and its machine code by ~8 % (docs/performance.md, thirteenth
step). Every other option is each kernel's own (``cache=True`` everywhere).
"""

from __future__ import annotations

from functools import partial

import numba

njit = partial(numba.njit, no_cfunc_wrapper=True)
"""``numba.njit`` without the cfunc wrapper (module docstring); called as ``njit(...)``."""
