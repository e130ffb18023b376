"""Compiling a run's numba kernels before its first frame — on a cold cache, in two processes.

Every :class:`~topo_nao.sim.simulation.Simulation` starts with :func:`warm_up_run_kernels`:
each kernel a run uses is called once with the run's argument types, so that no frame pays
for a compile. After an install or an edit numba compiles them (about twenty seconds on one
core of this project's 2-core CI machine); afterwards it loads them from its cache (about
0.1 s). numba compiles in the calling process alone, one kernel after another, so on a cold
cache about a third of the kernels (:data:`HELPER_UNITS`, about half of the compile time) are
compiled by a second process, ``python -m topo_nao.sim.warm_up UNIT ...``, while this one
compiles the rest; once the helper has written them to numba's cache, this process loads
them from there. Whether the cache is cold is read off the first, smallest unit
(:data:`PROBE`): a helper starts only when that unit compiled something. Where fewer than
two cores are free, or ``TOPO_NAO_COMPILE_HELPER=0``, or the helper fails, this process
compiles everything itself, as before; the kernels are the same either way.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from functools import partial

HELPER_ENV = "TOPO_NAO_COMPILE_HELPER"
"""``0``: no helper process; this process compiles every kernel itself."""

HELPER_EVENT = "topo_nao:compile_helper"
"""The numba event (:mod:`numba.core.event`) around the helper's compile, from its start
to its end; its data's ``kernels`` lists the names of the kernels the helper compiled (set
at the end; ``<module>.<qualified name>`` each).
:class:`~topo_nao.app.progress.CompileNotice` counts them and the time."""


UNITS = ("series", "topology", "rows", "history", "diagnosis", "qp", "contacts", "distance", "meters", "head_limit")
"""The run's kernels in units, each one module's warm-up (:func:`unit_functions`), in the
order this process runs them."""


def unit_functions() -> dict[str, Callable[[], None]]:
    """Each of :data:`UNITS`' warm-up function (the modules are imported here, not before)."""
    from topo_nao import topology
    from topo_nao.control import diagnosis, head_limit, qp, tasks
    from topo_nao.observe import contact, history, meters, series

    return {"series": series.warm_up, "topology": partial(topology.warm_up, run_only=True),
            "rows": tasks.warm_up_rows, "history": history.warm_up, "diagnosis": diagnosis.warm_up,
            "qp": qp.warm_up, "contacts": contact.warm_up, "distance": tasks.warm_up_distance,
            "meters": meters.warm_up, "head_limit": head_limit.warm_up}


def run_unit(name: str) -> None:
    """Run one of :data:`UNITS`."""
    unit_functions()[name]()


PROBE = "series"
"""The first unit (one small kernel, ~0.1 s to compile): a compile there means a cold cache."""

HELPER_UNITS = ("distance", "meters", "head_limit")
"""The units a helper compiles on a cold cache: measured on a cold cache here, about half of
the compile time (the distance rows ~9 s, the balance and penetration meters ~6 s, the head
limit ~3 s, against ~19 s for the others and the helper's own start-up of ~1 s)."""


def _compiling(name: str) -> set[str]:
    """Run the unit ``name``; the kernels numba compiled meanwhile (not loads from its cache),
    by name: the top-level compiles that finished, as
    :class:`~topo_nao.app.progress.KernelCount` counts them for the compile notice (this
    floor cannot import it; the helper's names are what the notice adds to its own)."""
    from numba.core import event

    names: set[str] = set()
    depth = [0]

    class _Count(event.Listener):
        def on_start(self, ev):
            depth[0] += 1

        def on_end(self, ev):
            depth[0] -= 1
            if depth[0] == 0 and getattr(ev, "_exc_details", None) is None:  # finished, not broken off
                func = ev.data["dispatcher"].py_func
                names.add(f"{func.__module__}.{func.__qualname__}")

    listener = _Count()
    event.register("numba:compile", listener)
    try:
        run_unit(name)
    finally:
        event.unregister("numba:compile", listener)
    return names


def _helper_wanted() -> bool:
    """:data:`HELPER_ENV` unset or ``1``: a helper may start; ``0``: never. Any other value
    raises TopoNaoError (exit 2), whether or not the cache is cold."""
    value = os.environ.get(HELPER_ENV, "1").strip()
    if value not in ("0", "1"):
        from topo_nao.errors import TopoNaoError

        raise TopoNaoError(f"{HELPER_ENV}: {value!r} is neither 0 (no compile helper) nor 1 (the default)")
    return value == "1"


def _helper_allowed() -> bool:
    """A helper may start: :func:`_helper_wanted` and two cores or more for this process."""
    if not _helper_wanted():
        return False
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return cores >= 2


def _start_helper() -> subprocess.Popen | None:
    """The helper process compiling :data:`HELPER_UNITS` (None when it cannot start)."""
    try:
        return subprocess.Popen([sys.executable, "-m", "topo_nao.sim.warm_up", *HELPER_UNITS],
                                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                text=True)
    except OSError:
        return None


def warm_up_run_kernels() -> None:
    """Compile (or load from numba's cache) every kernel a run uses (module docstring):
    :data:`UNITS` in order, :data:`HELPER_UNITS` in a helper process when the cache is cold."""
    from numba.core import event

    _helper_wanted()  # a bad value of the switch fails on a warm cache too
    helper = _start_helper() if _compiling(PROBE) and _helper_allowed() else None
    if helper is None:
        for name in UNITS:
            if name != PROBE:
                run_unit(name)
        return
    data: dict = {"kernels": []}
    with event.trigger_event(HELPER_EVENT, data=data):
        try:
            for name in UNITS:
                if name != PROBE and name not in HELPER_UNITS:
                    run_unit(name)
            out, _ = helper.communicate()
        except BaseException:  # a stop (Ctrl-C, SIGTERM) or an error here: the helper goes too
            helper.kill()
            helper.communicate()
            raise
        try:
            names = json.loads(out) if helper.returncode == 0 else []
        except ValueError:
            names = []
        if isinstance(names, list) and all(isinstance(n, str) for n in names):
            data["kernels"] = names
        for name in HELPER_UNITS:  # from the cache the helper filled (compiled here if it failed)
            run_unit(name)


def _helper_main(names: list[str]) -> int:
    """The helper process: compile the named units; print the names of the kernels that
    compiled (a JSON list), so that one this process compiles again counts once."""
    unknown = [n for n in names if n not in UNITS]
    if unknown:
        print(f"unknown warm-up unit(s): {', '.join(unknown)}; known: {', '.join(UNITS)}", file=sys.stderr)
        return 2
    print(json.dumps(sorted(set().union(*(_compiling(n) for n in names)))))
    return 0


if __name__ == "__main__":
    from topo_nao.errors import exit_without_teardown

    exit_without_teardown(_helper_main(sys.argv[1:]))
