"""What the served simulation and its clients share besides ALMotion (pure, thread-safe).

The ``TopoNao`` service (`topo_nao.naoqi.services`) reads and writes a `Hub` from qi's
threads; the serve loop (`topo_nao.naoqi.server`) updates it once per control frame:

- the measured topology coordinates of every pair (``getCoordinates``), those of the
  initial state until the first frame;
- client targets (``setTarget``): from the pair's current target at the call to the new
  one, linear over ``duration`` [s] of simulated time, replacing its schedule;
- metrics (``getMetrics``): a request waits for the loop, which computes the run's metrics
  at most once per `METRICS_EVERY_S` of simulated time (a client asking in a loop cannot
  slow the simulation) and answers every waiting request;
- the first command of any client (``--speed max`` waits for it before time starts).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping

from topo_nao.naoqi.arguments import CallError
from topo_nao.naoqi.motion import Completion
from topo_nao.topology import TopologyCoordinates, interpolate_coordinates

METRICS_EVERY_S = 0.5
"""Least simulated time [s] between two computations of the metrics."""

MAX_WAITERS = 64
"""Most ``getMetrics`` requests waiting at once."""

WRITHE_BOUND = 50.0
"""|writhe| a target may ask for (the scenario files' bound)."""


class Hub:
    """Shared state of a served run (see the module).

    Args:
        steerable: pair name → whether its controller moves a robot of the pair (only such
            a pair takes targets); every scenario pair is listed.
    """

    def __init__(self, steerable: Mapping[str, bool]):
        self.lock = threading.Lock()
        self.started = threading.Event()
        self.steerable = dict(steerable)
        self.time = 0.0
        self.coordinates: dict[str, tuple[float, float, float, float]] = {}
        self.current_target: dict[str, TopologyCoordinates] = {}
        self.client_targets: dict[str, tuple[float, TopologyCoordinates, float, TopologyCoordinates]] = {}
        self.waiters: list[Completion] = []
        self.metrics_time = -math.inf
        self.closed = False

    # ------------------------------------------------------------------ clients (qi threads)

    def touch(self) -> None:
        """A client's command was accepted (time starts, with ``--speed max``)."""
        self.started.set()

    def _pair(self, method: str, pair) -> str:
        if not isinstance(pair, str) or pair not in self.steerable:
            raise CallError(method, f"pair: {pair!r:.60} is not a pair of this scenario; pairs: "
                                    f"{', '.join(self.steerable) or '(none)'}")
        return pair

    def read_coordinates(self, method: str, pair) -> list[float]:
        """[writhe, center x, center y, density] of ``pair`` measured at the last frame."""
        pair = self._pair(method, pair)
        with self.lock:
            return list(self.coordinates.get(pair, (math.nan,) * 4))

    def set_target(self, method: str, pair, target: TopologyCoordinates, duration: float) -> None:
        """Steer ``pair`` to ``target`` over ``duration`` [s] from now (checked values)."""
        pair = self._pair(method, pair)
        if not self.steerable[pair]:
            raise CallError(method, f"pair: {pair!r}: no robot of it is topology controlled in this served "
                                    "run (the served robots are driven by their clients)")
        with self.lock:
            start = self.current_target.get(pair, target)
            self.client_targets[pair] = (self.time, start, self.time + duration, target)

    def request_metrics(self, method: str, done: Completion) -> Completion:
        with self.lock:
            if self.closed:
                raise CallError(method, "the served run has ended")
            if len(self.waiters) >= MAX_WAITERS:
                raise CallError(method, f"{len(self.waiters)} metrics requests are waiting; at most {MAX_WAITERS}")
            self.waiters.append(done)
        return done

    # ------------------------------------------------------------------ the loop

    def targets_at(self, t: float) -> dict[str, TopologyCoordinates]:
        """The client targets at simulated time ``t`` [s] (pairs without one: absent)."""
        with self.lock:
            self.time = t
            out = {}
            for pair, (t0, a, t1, b) in self.client_targets.items():
                out[pair] = b if t1 <= t0 else interpolate_coordinates(a, b, (t - t0) / (t1 - t0))
            return out

    def observe(self, t: float, pairs) -> None:
        """A frame's pairs (each with ``name``, ``actual`` and ``target`` coordinates)."""
        with self.lock:
            self.time = t
            for p in pairs:
                c = p.actual
                self.coordinates[p.name] = (float(c.writhe), float(c.center[0]), float(c.center[1]), float(c.density))
                self.current_target[p.name] = p.target

    def initial(self, coordinates: Mapping[str, TopologyCoordinates]) -> None:
        """The pairs' coordinates in the initial state, read until the first frame is
        observed (with ``--speed max`` until the first command)."""
        with self.lock:
            for name, c in coordinates.items():
                self.coordinates.setdefault(name, (float(c.writhe), float(c.center[0]), float(c.center[1]),
                                                   float(c.density)))

    def metrics_due(self, t: float) -> bool:
        """Whether the loop should compute the metrics now (someone waits, and the last
        computation is at least METRICS_EVERY_S old)."""
        with self.lock:
            return bool(self.waiters) and t - self.metrics_time >= METRICS_EVERY_S - 1e-9

    def answer_metrics(self, t: float, text: str) -> None:
        with self.lock:
            waiters, self.waiters = self.waiters, []
            self.metrics_time = t
        for done in waiters:
            done.resolve(text)

    def close(self, message: str) -> None:
        """The run ended: answer waiting requests with an error."""
        with self.lock:
            waiters, self.waiters = self.waiters, []
            self.closed = True
        for done in waiters:
            done.fail(message)
