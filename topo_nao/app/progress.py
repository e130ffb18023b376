"""The progress display of the command line: one line on stderr, redrawn in place.

:class:`ProgressLine` draws (``"\\r" + text``, throttled) and ends the line; :func:`bar`
draws the ``[###   ]`` part. Two displays use them: :class:`ProgressBar`, a run's frames
(``topo-nao run``), and the sweep's runs (:class:`topo_nao.sweep.runner.SweepProgress`).
:class:`CompileNotice` says when numba compiles kernels (a first run), so that a long
first frame reads as what it is, not as an estimate of the run's time.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from collections import deque
from collections.abc import Callable


def bar(fraction: float, width: int) -> str:
    """``[####    ]``: ``width`` cells, ``int(width · fraction)`` of them filled."""
    return f"[{'#' * int(width * fraction):<{width}}]"


class ProgressLine:
    """One line redrawn in place on ``stream``, at most once per ``interval`` seconds.

    Args:
        stream: where to draw (a terminal; nothing checks).
        interval: the least time between two redraws that are not forced [s].
        clear: erase what is left of a longer previous line (``ESC [K``) after each redraw.
        clock: the time source (seconds).
    """

    def __init__(self, stream=sys.stderr, *, interval: float, clear: bool = False,
                 clock: Callable[[], float] = time.monotonic):
        self.stream = stream
        self.interval = interval
        self.clear = clear
        self.clock = clock
        self.start = clock()
        self.last = 0.0

    def due(self) -> bool:
        """True when a redraw now would not be throttled."""
        return self.clock() - self.last >= self.interval

    def draw(self, text: str, *, force: bool = False, end: bool = False) -> None:
        """Redraw the line as ``text`` (skipped if throttled, unless ``force``); ``end``:
        finish it with a newline."""
        now = self.clock()
        if not (force or end) and now - self.last < self.interval:
            return
        self.last = now
        self.stream.write("\r" + text + ("\033[K" if self.clear else ""))
        if end:
            self.stream.write("\n")
        self.stream.flush()

    def close(self) -> None:
        """End the line (a newline)."""
        self.stream.write("\n")
        self.stream.flush()


ETA_FRAMES = 50
"""A run's time left is estimated from the median duration of its last this many frames."""


class ProgressBar:
    """A run's frames as a one-line bar on stderr: ``label [####   ]  42.0%  eta    3 s``,
    redrawn at most every 0.1 s and once more, with a newline, at the last frame. A
    ``progress(done, total)`` callable for :meth:`topo_nao.sim.simulation.Simulation.run`.

    The time left is the median duration of the last :data:`ETA_FRAMES` frames times the
    frames left: a frame that compiled kernels (seconds, on a first run) does not make it
    an estimate of minutes."""

    def __init__(self, label: str, stream=sys.stderr, clock: Callable[[], float] = time.perf_counter):
        self.label = label
        self.line = ProgressLine(stream, interval=0.1, clock=clock)
        self._calls: deque[tuple[int, float]] = deque(maxlen=ETA_FRAMES + 1)

    def eta(self, done: int, total: int) -> float:
        """Seconds left by the recent frames' median duration (from the bar's start on)."""
        calls = list(self._calls)
        steps = [(t1 - t0) / (n1 - n0) for (n0, t0), (n1, t1) in zip(calls, calls[1:]) if n1 > n0]
        return statistics.median(steps) * max(total - done, 0) if steps else 0.0

    def __call__(self, done: int, total: int) -> None:
        line = self.line
        if not self._calls:
            self._calls.append((0, line.start))
        self._calls.append((done, line.clock()))
        if done < total and not line.due():
            return
        frac = done / max(total, 1)
        line.draw(f"{self.label} {bar(frac, 30)} {100 * frac:5.1f}%  eta {self.eta(done, total):4.0f} s",
                  force=True, end=done >= total)


def numba_cache_place() -> str:
    """Where numba caches compiled kernels, as a user would look for it: the folder named
    by ``NUMBA_CACHE_DIR`` when it is set, else ``__pycache__`` beside the package's modules."""
    folder = os.environ.get("NUMBA_CACHE_DIR", "").strip()
    return folder or "__pycache__"


def kernel_name(dispatcher) -> str:
    """A numba kernel's name, ``<module>.<qualified name>``, the same in every process."""
    func = getattr(dispatcher, "py_func", None)
    return f"{func.__module__}.{func.__qualname__}" if func is not None else repr(dispatcher)


class KernelCount:
    """The kernels numba compiles (not loads from its cache), fed its ``numba:compile`` events
    (:meth:`start`, :meth:`end`): the names of the top-level ones whose compile finished
    (:attr:`names`). A kernel's callees,
    compiled inside it, are not kernels of their own; a compile that failed or that a stop
    (Ctrl-C) broke off compiled nothing; a kernel compiled for a second signature is the same
    kernel. :class:`CompileNotice`'s count (``sim.warm_up._compiling``, a floor below, counts
    the same way: the helper's names are the notice's to add). ``on_start``/``on_end``: called at every
    compile's start and end, nested ones too (the notice's spans)."""

    def __init__(self, on_start=None, on_end=None):
        self.names: set[str] = set()
        self._depth = 0
        self._hooks = (on_start, on_end)

    def start(self, ev) -> None:
        self._depth += 1
        if self._hooks[0] is not None:
            self._hooks[0]()

    def end(self, ev) -> None:
        self._depth -= 1
        # numba's Event.is_failed is inverted (True without an exception): read the details
        failed = getattr(ev, "_exc_details", None) is not None
        if self._depth == 0 and not failed:
            self.names.add(kernel_name((ev.data or {}).get("dispatcher")))
        if self._hooks[1] is not None:
            self._hooks[1]()


class CompileNotice:
    """While active (a ``with`` block), says on ``stream`` when numba compiles a kernel:
    one line at the first compile (``compiling numba kernels …``) and one at the end with
    how many and how long. Nothing when every kernel comes from numba's cache.

    Listens to numba's event API (``numba.core.event``): kind ``"numba:compile"``, which
    fires only for a real compile, not for a cache load, counted by
    :class:`KernelCount` (a kernel whose compile a stop broke off is
    not compiled), and ``helper_event``, the kind of the event around a compile helper
    (``topo_nao.sim.warm_up.HELPER_EVENT``: a second process compiling half of a run's
    kernels on a cold cache), whose kernels it counts too, by name: one compiled in both
    processes (the helper's not found in the cache) counts once. ``seconds`` is the wall
    time spent compiling: the union of the spans, the helper's included."""

    def __init__(self, stream=None, clock: Callable[[], float] = time.perf_counter,
                 helper_event: str | None = None):
        self.stream = stream if stream is not None else sys.stderr  # the stderr of now (redirected or not)
        self.clock = clock
        self.helper_event = helper_event
        self.count = KernelCount(on_start=self._open, on_end=self._close)
        self.helper_names: set[str] = set()
        self.seconds = 0.0
        self._depth = 0  # open spans: compiles and the helper's
        self._announced = False
        self._started = 0.0
        self._listeners: list = []

    @property
    def kernels(self) -> int:
        """The kernels compiled: here and in the helper, each once."""
        return len(self.count.names | self.helper_names)

    @property
    def helper_kernels(self) -> int:
        """Those of them compiled in the helper alone."""
        return len(self.helper_names - self.count.names)

    def _open(self) -> None:
        if self._depth == 0:
            if not self._announced:
                self.stream.write("\rcompiling numba kernels (the first run after an install or an edit; "
                                  f"cached in {numba_cache_place()} for later runs) ...\033[K\n")
                self.stream.flush()
                self._announced = True
            self._started = self.clock()
        self._depth += 1

    def _close(self) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.seconds += self.clock() - self._started

    def on_start(self, event) -> None:
        """A kernel's compile starts (``numba:compile``)."""
        self.count.start(event)

    def on_end(self, event) -> None:
        """It ends: a kernel when it is no callee and did not fail (a stop broke it off)."""
        self.count.end(event)

    def on_helper_start(self, event) -> None:
        """The compile helper starts (its event's data: ``{"kernels": [names]}``, set at its end)."""
        self._open()

    def on_helper_end(self, event) -> None:
        names = (event.data or {}).get("kernels") or []
        self.helper_names.update(n for n in names if isinstance(n, str))
        self._close()

    def __enter__(self) -> "CompileNotice":
        from numba.core import event

        notice = self

        class _Compiles(event.Listener):
            def on_start(self, ev):
                notice.on_start(ev)

            def on_end(self, ev):
                notice.on_end(ev)

        class _Helper(event.Listener):
            def on_start(self, ev):
                notice.on_helper_start(ev)

            def on_end(self, ev):
                notice.on_helper_end(ev)

        self._listeners = [("numba:compile", _Compiles())]
        if self.helper_event is not None:
            self._listeners.append((self.helper_event, _Helper()))
        for kind, listener in self._listeners:
            event.register(kind, listener)
        return self

    def __exit__(self, *exc) -> None:
        from numba.core import event

        for kind, listener in self._listeners:
            event.unregister(kind, listener)
        self._listeners = []
        stopped = bool(exc) and isinstance(exc[0], type) and issubclass(exc[0], KeyboardInterrupt)
        if self.kernels or (stopped and self._announced):  # a stop in the first compile: 0 compiled, said
            helper = f", {self.helper_kernels} of them in a second process" if self.helper_kernels else ""
            tail = " before the stop (the others compile at the next run)" if stopped else ""
            self.stream.write(f"\rcompiled {self.kernels} numba kernel(s) in {self.seconds:.1f} s{helper}{tail}\033[K\n")
            self.stream.flush()
