"""Checking what a NAOqi client sends before anything reaches the simulation (pure).

ALMotion's methods take "a name, a list of names" (joints, chains, groups: `names`),
"an angle, list of angles or list of list of angles" and "a time, list of times or list of
list of times" (Aldebaran's Joint control API, doc.aldebaran.com/2-1/naoqi/motion/
control-joint-api.html). The readers here turn those forms into per-joint NumPy arrays or
raise `CallError` naming the argument and the problem; nothing else is accepted:

- a number is an ``int`` or ``float`` (not ``bool``), finite, and within the bounds of the
  argument (angles: |value| ≤ `MAX_ABS_ANGLE`, then clipped to the joint's range by the
  motion; times: (0, `MAX_TIME_S`]; stiffness: [0, 1]; speed fractions: (0, 1], and not
  so small that a joint's whole range would take longer than `MAX_TIME_S`, checked by
  `topo_nao.naoqi.motion`);
- one number given for several joints is used for each (``setStiffnesses("Body", 1.0)``);
- a flat list for one joint is its keys, for several joints one value (one key) each;
- a list of lists has one list per joint (after expanding chains and groups);
- times: a flat list for several joints whose angles are lists of lists is shared by every
  joint (their key counts must match it) — an assumption, as is the broadcast of one number;
- at most `MAX_KEYS` keys in one call, key times strictly increasing from > 0.

Lists may be Python lists or tuples (what qi hands a Python service for a client's list).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from topo_nao.naoqi import names as naoqi_names
from topo_nao.robots.nao_limits import MAX_MOTION_S

MAX_ABS_ANGLE = 100.0
"""Largest |angle| [rad] (or |change|) accepted before clipping to the joint range; a
larger finite value is a client's mistake, answered with an error."""

MAX_TIME_S = MAX_MOTION_S
"""Latest key time [s] of one call, and longest motion (a motion task may last an hour):
`topo_nao.robots.nao_limits.MAX_MOTION_S`, which trajectory files are checked against too."""

MAX_KEYS = 100_000
"""Most keys (summed over joints) one call may give: every motor for 80 s at 20 ms. With
MAX_TASKS calls waiting per robot, a client can hold at most about 80 MB of keys."""


class CallError(Exception):
    """A call that cannot be executed: ``method`` and the problem; the client sees
    ``"<Service>::<method>: <problem>"`` (Aldebaran's C++ errors start the same way)."""

    def __init__(self, method: str, problem: str):
        super().__init__(f"{method}: {problem}")
        self.method = method
        self.problem = problem


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _is_list(x) -> bool:
    return isinstance(x, (list, tuple))


def number(method: str, what: str, x, low: float = -math.inf, high: float = math.inf,
           low_open: bool = False) -> float:
    """``x`` as a float, finite and within [low, high] (``low_open``: (low, high])."""
    if not is_number(x):
        raise CallError(method, f"{what}: expected a number, got {_show(x)}")
    try:
        v = float(x)
    except OverflowError:  # a huge Python int
        raise CallError(method, f"{what}: {_show(x)} is too large") from None
    if not math.isfinite(v):
        raise CallError(method, f"{what}: {v} is not a finite number")
    if v < low or v > high or (low_open and v == low):
        lo = "(" if low_open else "["
        raise CallError(method, f"{what}: {v:g} is outside {lo}{low:g}, {high:g}]")
    return v


def boolean(method: str, what: str, x) -> bool:
    """``x`` as a bool (True/False; qi may hand 0/1 ints for a client's bool)."""
    if isinstance(x, bool):
        return x
    if isinstance(x, int) and x in (0, 1):
        return bool(x)
    raise CallError(method, f"{what}: expected true or false, got {_show(x)}")


def text(method: str, what: str, x, choices: Sequence[str] | None = None) -> str:
    """``x`` as a string (one of ``choices`` when given)."""
    if not isinstance(x, str):
        raise CallError(method, f"{what}: expected a string, got {_show(x)}")
    if len(x) > 200:
        raise CallError(method, f"{what}: a string of {len(x)} characters")
    if choices is not None and x not in choices:
        raise CallError(method, f"{what}: {x!r} is not one of {', '.join(choices)}")
    return x


def joint_names(method: str, x, what: str = "names") -> list[str]:
    """A name or list of names (joints, chains, groups) → the joints, in order.

    Raises:
        CallError: not a string or list of strings, empty, too long, an unknown name.
    """
    if isinstance(x, str):
        given = [x]
    elif _is_list(x):
        if not x:
            raise CallError(method, f"{what}: an empty list")
        if len(x) > naoqi_names.MAX_NAMES:
            raise CallError(method, f"{what}: {len(x)} names; at most {naoqi_names.MAX_NAMES}")
        bad = next((n for n in x if not isinstance(n, str)), None)
        if bad is not None or any(not isinstance(n, str) for n in x):
            raise CallError(method, f"{what}: expected names (strings), got {_show(bad)}")
        given = list(x)
    else:
        raise CallError(method, f"{what}: expected a name or a list of names, got {_show(x)}")
    for n in given:
        if naoqi_names.collection(n) is None:
            raise CallError(method, f"{what}: {n[:60]!r} is not a joint, chain or group of a Nao; "
                                    f"names: {naoqi_names.known_names()}")
    joints = naoqi_names.expand(given)
    assert joints is not None
    return joints


def values_per_joint(method: str, what: str, x, n: int, low: float, high: float, low_open: bool = False) -> np.ndarray:
    """One value per joint (n,): a number (used for every joint) or a list of n numbers."""
    if is_number(x):
        return np.full(n, number(method, what, x, low, high, low_open))
    if not _is_list(x):
        raise CallError(method, f"{what}: expected a number or a list of {n} numbers, got {_show(x)}")
    if len(x) != n:
        raise CallError(method, f"{what}: {len(x)} values for {n} joints")
    return np.array([number(method, f"{what}[{j}]", v, low, high, low_open) for j, v in enumerate(x)])


def keys_per_joint(method: str, values, times, n: int, low: float, high: float,
                   values_name: str = "angleLists", times_name: str = "timeLists"
                   ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per joint (times (K_j,) [s], values (K_j,)): the key forms of ``angleInterpolation``
    and ``stiffnessInterpolation`` (see the module). Times strictly increase from > 0.

    Raises:
        CallError: a form that does not match ``n`` joints, lengths that differ, a value
            that is not a finite number in range, too many keys.
    """
    value_lists = _lists(method, values_name, values, n)
    if n > 1 and _is_list(times) and times and all(is_number(t) for t in times) \
            and _is_list(values) and len(values) == n and all(_is_list(v) for v in values):
        time_lists = [list(times)] * n  # one time list for every joint
    else:
        time_lists = _lists(method, times_name, times, n)
    total = sum(len(v) for v in value_lists)
    if total > MAX_KEYS:
        raise CallError(method, f"{values_name}: {total} keys in one call; at most {MAX_KEYS}")
    out = []
    for j, (vs, ts) in enumerate(zip(value_lists, time_lists)):
        if len(vs) != len(ts):
            raise CallError(method, f"{values_name}[{j}]: {len(vs)} values for {len(ts)} times")
        if not vs:
            raise CallError(method, f"{values_name}[{j}]: no keys")
        t = np.array([number(method, f"{times_name}[{j}][{k}]", v, 0.0, MAX_TIME_S, low_open=True)
                      for k, v in enumerate(ts)])
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise CallError(method, f"{times_name}[{j}][{k}]: times must increase strictly "
                                    f"({t[k - 1]:g} then {t[k]:g})")
        q = np.array([number(method, f"{values_name}[{j}][{k}]", v, low, high) for k, v in enumerate(vs)])
        out.append((t, q))
    return out


def _lists(method: str, what: str, x, n: int) -> list[list]:
    """Per joint a list of keys: a number (one key for every joint), a flat list (one
    joint: its keys; n joints: one key each), or n lists."""
    if is_number(x):
        return [[x]] * n
    if not _is_list(x):
        raise CallError(method, f"{what}: expected a number, a list or a list of lists, got {_show(x)}")
    if not x:
        raise CallError(method, f"{what}: an empty list")
    if all(is_number(v) for v in x):
        if n == 1:
            return [list(x)]
        if len(x) != n:
            raise CallError(method, f"{what}: {len(x)} values for {n} joints (give one per joint, "
                                    f"or one list per joint)")
        return [[v] for v in x]
    if len(x) != n:
        raise CallError(method, f"{what}: {len(x)} lists for {n} joints")
    out = []
    for j, v in enumerate(x):
        if is_number(v):
            out.append([v])
        elif _is_list(v):
            out.append(list(v))
        else:
            raise CallError(method, f"{what}[{j}]: expected a number or a list of numbers, got {_show(v)}")
    return out
