"""``topo-nao serve``: a scenario's scene in physics, some of its Naos driven by NAOqi clients.

Each served robot is its own endpoint (``--listen`` gives the first, the others take the
following ports; port 0: any free port), on which ALMotion, ALMemory, ALRobotPosture and
TopoNao are registered under their NAOqi names (`topo_nao.naoqi.services`); the endpoints
are printed on stdout at start, one line per robot (``robot a: tcp://127.0.0.1:9559``).
The served robots are driven by their clients (`topo_nao.naoqi.drives.ClientDrive`); the
others keep their scenario roles.

Time: ``speed`` X runs simulated time at X × real time (the loop sleeps when ahead and,
when the host cannot keep up, runs behind without catching up, noted on stderr);
``speed`` None (``--speed max``) runs as fast as the host allows and starts at t = 0 with
the first command of any client (a call that moves a robot, sets stiffness or a target;
reads before it see the initial state). Either way every duration a client sees — a blocking call,
``getTime`` — is simulated time, so what the clients measure does not depend on the host.

The run ends at ``duration`` or on a stop signal (Ctrl-C, SIGTERM, SIGHUP:
`topo_nao.sim.stop_signals`; then waiting calls are answered with an error) and writes its
run directory as ``topo-nao run`` does (no recording). Memory is
bounded: the run's tables cover at most `PART_S` of simulated time; a longer run writes
each part as a run directory of its own, ``OUT/part-001``, … (each judged over its own
span), else the one part is ``OUT`` itself. A part's times are the served run's (from its
start): its scenario.yaml is the served scenario up to the part's end, with the part's span
as hold window after the first (`Server._part_scenario`); the frame that ends a part starts
the next; a last part too short to judge is not written, the one before goes on to the end.
Every count in a part's metrics.json is the part's own (`Simulation.new_record`), its
``served`` entry too: the calls answered during the part.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from topo_nao.app.outputs import make_dir, timestamped_dir, write_error_log
from topo_nao.errors import EXIT_ABORTED, EXIT_MISSED, EXIT_SUCCESS, RunAborted, one_line
from topo_nao.naoqi import require_qi
from topo_nao.naoqi.drives import ClientDrive, driven_scenario
from topo_nao.naoqi.endpoints import DEFAULT_LISTEN, EndpointError, is_loopback, parse_url
from topo_nao.naoqi.hub import Hub
from topo_nao.robots.catalog import keyframe_joint_values
from topo_nao.robots.nao_limits import ACTUATED_JOINT_NAMES
from topo_nao.scenario import Scenario
from topo_nao.scenario.timing import MIN_WINDOW_FRAMES
from topo_nao.sim.stop_signals import StopAtFrameBoundary, reason_of, stop_deferred

PART_S = 120.0
"""Longest span [s] of simulated time one part's tables cover (6000 frames of 20 ms)."""

LAG_NOTE_S = 1.0
"""Real-time runs: falling this far [s] behind is noted and not caught up."""

GUARD_FRAMES = 25
"""Every this many frames the loop checks that each endpoint still has its services: qi's
service directory lets any client unregister a service (no authentication), and one that
was is registered again."""

ServeError = EndpointError
"""An endpoint that cannot be used (bad URL, port taken): exit 2, one line."""


def parse_listen(url: str) -> tuple[str, int]:
    """(host, port) of ``tcp://HOST:PORT`` (an IPv6 host in brackets; port 0: any free port):
    `topo_nao.naoqi.endpoints.parse_url`, play's check of ``--url`` too.

    Raises:
        ServeError: not such a URL, or a port outside 0-65535.
    """
    return parse_url(url, "--listen", any_port=True)


def endpoint_urls(url: str, count: int) -> list[str]:
    """The endpoints of ``count`` served robots: ``url``, then the following ports (all 0
    when the port is 0: each robot any free port)."""
    host, port = parse_listen(url)
    if port and port + count - 1 > 65535:
        raise ServeError(f"{url}: --listen: {count} robots need ports {port}-{port + count - 1}")
    return [f"tcp://{host}:{port + k if port else 0}" for k in range(count)]


def posture_targets() -> dict[str, np.ndarray]:
    """ALRobotPosture name → the 25 motors' targets [rad] of the model's keyframe."""
    from topo_nao.naoqi.services import POSTURES

    out = {}
    for name, key in POSTURES.items():
        values = keyframe_joint_values("nao", key)
        out[name] = np.array([values[j] for j in ACTUATED_JOINT_NAMES])
    return out


@dataclasses.dataclass
class ServeResult:
    """Outcome of a served run: its (last part's) metrics, exit code (0 when every part met
    the criteria), (last part's) run directory, parts, and the calls over the whole run."""

    metrics: dict
    exit_code: int
    out_dir: Path
    parts: list[Path]
    outcomes: list[dict] = dataclasses.field(default_factory=list)
    """Per part (none for a run in one part): its number, span [s], status and success."""
    simulated_s: float = 0.0
    """Simulated time [s] of the whole served run (its last frame recorded)."""
    served: dict = dataclasses.field(default_factory=dict)
    """Per served robot, its endpoint, calls and errors over the whole served run (each
    part's metrics.json ``served`` counts those of the part)."""


class Server:
    """A served run, built and listening (`listen`), then `run` until it ends.

    Args:
        scenario: a validated scenario. robots: the served robots (Naos). file: the scenario
            as the user named it (for messages). speed: real-time factor, None for max.
        duration: simulated duration [s], None until stopped. out_dir: run directory
            (default ``runs/<scenario>-serve-<timestamp>``). log: one-line notes (stderr).
        given_as: where ``robots`` came from, named by a bad one's message (``--robot``).
    """

    def __init__(self, scenario: Scenario, robots: list[str], file: str, speed: float | None = 1.0,
                 duration: float | None = None, out_dir: Path | None = None, log=None, given_as: str = "robots"):
        from topo_nao.sim.simulation import Simulation

        self.qi = require_qi()
        self.qi.logging.setLevel(self.qi.logging.ERROR)  # its log goes to stdout, which carries the endpoints
        self.log = log or (lambda text: print(text, file=sys.stderr, flush=True))
        self.speed = speed
        self.duration = duration
        self._part_frames = max(MIN_WINDOW_FRAMES, round(PART_S / scenario.control_dt))
        """Frames of simulated time [s] one part covers (its last frame is the next part's first)."""
        part = self._part_frames * scenario.control_dt
        self.served = driven_scenario(scenario, robots, file, part if duration is None else min(duration, part),
                                      given_as)
        postures = posture_targets()
        self.drives = [ClientDrive(r, postures) for r in robots]
        self.sim = Simulation(self.served, drives=self.drives)
        controlled = {r.name for r in self.served.robots if r.controlled}
        self.hub = Hub({p.name: bool({p.paths[0].robot, p.paths[1].robot} & controlled) for p in self.served.pairs})
        self.hub.initial(self.sim.coordinates())  # what getCoordinates reads before the first frame
        from topo_nao.naoqi.services import ServedRobot

        self.robots = [ServedRobot(d.robot, d.motion, self.hub, d.base_force[:, 1].copy(), postures) for d in self.drives]
        self.out_dir = out_dir
        self.sessions: list = []
        self.endpoints: list[str] = []
        self.parts: list[Path] = []
        self.outcomes: list[dict] = []
        """The metrics of the parts written, in order."""
        self._first = 0
        """The frame the current part starts at."""
        self._part_wall0: float | None = None
        self._grace_wall0 = 0.0
        self._grace = None
        """The part before the current one (its record), while the current one holds fewer
        than MIN_WINDOW_FRAMES frames: a run ending then carries it on to the end instead."""
        self._calls0 = self._grace_calls0 = [(0, 0)] * len(self.robots)
        """Per served robot, its (calls, errors) when the current part (the part before) started."""
        self.reregistered = 0

    def listen(self, url: str = DEFAULT_LISTEN) -> list[str]:
        """Open one endpoint per served robot and register its services; returns the
        endpoints (also printed, one line per robot).

        Raises:
            ServeError: a bad URL or an endpoint that cannot be opened.
        """
        from topo_nao.naoqi.services import SERVICES

        urls = endpoint_urls(url, len(self.robots))
        host, _ = parse_listen(url)
        if not is_loopback(host):
            self.log(f"topo-nao serve: warning: listening on {host}: anyone who can reach this address can move "
                     "the simulated robot (qi has no authentication)")
        for robot, u in zip(self.robots, urls):
            session = self.qi.Session()
            try:
                session.listenStandalone(u)
            except RuntimeError as exc:
                self.close()
                raise ServeError(f"{u}: --listen: cannot listen ({one_line(str(exc).splitlines()[-1])[:160]})") from None
            objects = {name: cls(robot) for name, cls in SERVICES.items()}
            for name, obj in objects.items():
                session.registerService(name, obj)
            self.sessions.append((session, objects))
            tcp = [e for e in session.endpoints() if e.startswith("tcp://")]
            self.endpoints.append(tcp[0] if tcp else u)
            print(f"robot {robot.name}: {self.endpoints[-1]}", flush=True)
        return self.endpoints

    def close(self) -> None:
        """Close the sessions (no more calls)."""
        for session, _ in self.sessions:
            try:
                session.close()
            except RuntimeError:
                pass
        self.sessions = []

    def guard(self) -> int:
        """Register again every service a client unregistered; returns how many were."""
        again = 0
        for session, objects in self.sessions:
            try:
                present = {entry["name"] for entry in session.services()}
            except RuntimeError:
                continue
            for name, obj in objects.items():
                if name not in present:
                    try:
                        session.registerService(name, obj)
                        again += 1
                    except RuntimeError as exc:  # e.g. a client registered one of that name
                        self.log(f"topo-nao serve: warning: {name} was unregistered by a client and cannot be "
                                 f"registered again ({one_line(str(exc))[:120]})")
        if again:
            self.log(f"topo-nao serve: warning: a client unregistered {again} service(s); registered again")
        self.reregistered += again
        return again

    # ------------------------------------------------------------------ the loop

    def run(self, viewer: bool = False) -> ServeResult:
        """Run until the duration or a stop signal; write the run directory (or parts)."""
        sim, hub = self.sim, self.hub
        out_dir = make_dir(self.out_dir) if self.out_dir is not None else timestamped_dir(f"{self.served.name}-serve")
        self.out_dir = out_dir
        total = None if self.duration is None else round(self.duration / self.served.control_dt)
        part_frames = self._part_frames
        stop = StopAtFrameBoundary()  # SIGINT, SIGTERM, SIGHUP: stop after the frame
        status, reason = "completed", None
        handle = self._viewer() if viewer else None
        wall0 = time.perf_counter()
        try:
            if self.speed is None:  # max: time starts with the first command
                while not (hub.started.wait(0.05) or stop.requested):
                    if hub.metrics_due(sim.time):  # nothing measured yet
                        hub.answer_metrics(sim.time, json.dumps({"status": "waiting for the first command",
                                                                 "duration_s": 0.0, "frames": 0}))
            wall0, sim0, lag = time.perf_counter(), sim.time, 0
            self._part_wall0 = wall0  # the wall time each part took starts here (wall0 paces, shifted by lags)
            while not stop.requested and (total is None or sim.frame < total):
                targets = hub.targets_at(sim.time)
                result = sim.begin_frame(targets or None)  # this frame solved and recorded
                if self._grace is not None:  # the part before, while this one is too short to judge
                    if sim.frame - self._first + 1 < MIN_WINDOW_FRAMES:
                        sim.observe_into(self._grace)
                    else:
                        self._grace = None
                if sim.frame - self._first == part_frames:  # it ends this part and starts the next
                    self._new_part(out_dir)
                sim.advance(result)
                why = sim.divergence()
                if why is not None:
                    status, reason = "diverged", f"{why} (t = {sim.time:.3f} s)"
                    break
                hub.observe(sim.time, result.pairs)
                if sim.frame % GUARD_FRAMES == 0:
                    self.guard()
                if hub.metrics_due(sim.time):
                    from topo_nao.naoqi.services import metrics_text

                    hub.answer_metrics(sim.time, metrics_text(sim.results("running", time.perf_counter() - wall0)))
                if handle is not None:
                    handle.sync()
                if self.speed is not None:
                    wall0, lagged = self._pace(wall0, sim0, stop)
                    lag += lagged
            if stop.requested and total is not None:  # the time of the last frame recorded (the
                # state had moved on to the next frame's, which is not recorded: `run` stops the same way)
                status, reason = "aborted", (f"{stop.reason} after the frame at t = "
                                             f"{(sim.frame - 1) * self.served.control_dt:.2f} s" if sim.frame
                                             else f"{stop.reason} before the first frame")
            if lag:
                self.log(f"topo-nao serve: the host fell behind real time {lag} time(s) (over {LAG_NOTE_S:g} s each)")
        except KeyboardInterrupt as exc:  # a second stop signal
            status, reason = "aborted", f"{reason_of(exc)} (a second stop signal)"
        except Exception as exc:  # noqa: BLE001 - as `run`: exit 3, what was recorded kept
            self._abort(out_dir, exc)  # raises RunAborted
        finally:
            stop.restore()
            if handle is not None:
                handle.close()
            message = f"the served run ended at t = {sim.time:.2f} s"
            for robot in self.robots:
                robot.motion.fail_all(message)
            hub.close(message)
            self.close()
            for drive in self.drives:
                drive.restore()
        return self._finish(out_dir, status, reason, time.perf_counter() - wall0)

    def _pace(self, wall0: float, sim0: float, stop: StopAtFrameBoundary) -> tuple[float, int]:
        """Sleep until real time catches up with simulated time (× speed); a lag over
        LAG_NOTE_S is dropped (returns the shifted origin and 1)."""
        target = wall0 + (self.sim.time - sim0) / self.speed
        now = time.perf_counter()
        if now - target > LAG_NOTE_S:
            return wall0 + (now - target), 1
        while target - now > 0 and not stop.requested:
            time.sleep(min(target - now, 0.05))
            now = time.perf_counter()
        return wall0, 0

    def _viewer(self):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            self.log("topo-nao serve: --viewer: no display found (DISPLAY/WAYLAND_DISPLAY unset); running headless")
            return None
        import mujoco.viewer

        return mujoco.viewer.launch_passive(self.sim.model, self.sim.data)

    def _part_scenario(self, t0: float, t1: float) -> Scenario:
        """The scenario a part's record is judged against and its scenario.yaml says: the
        served scenario up to the part's end ``t1`` (its ``duration``: times are the served
        run's, from its start), and a hold window its span makes sense of: the first part's
        the scenario's own, every later part its whole span [t0, t1]."""
        t0, t1 = round(float(t0), 9), round(float(t1), 9)  # frame · control_dt, without its last bits
        if t0 <= 0.0:
            return dataclasses.replace(self.served, duration=t1)
        return dataclasses.replace(self.served, duration=t1, success={**self.served.success, "hold_window": (t0, t1)})

    def _part_dir(self, out_dir: Path, number: int) -> Path:
        return out_dir / f"part-{number:03d}"

    def _new_part(self, out_dir: Path) -> None:
        """Write the part that this frame (observed) ends, and start the next from it: the
        frame is the last of the one and the first of the other. The part written is kept
        (`_grace`) until the next one holds MIN_WINDOW_FRAMES frames, to be carried on to the
        end instead when the run ends before."""
        sim = self.sim
        dt = self.served.control_dt
        number = len(self.parts) + 1
        part = self._part_dir(out_dir, number)
        now = time.perf_counter()
        with stop_deferred():
            metrics = self._part_metrics(sim.results("completed", now - self._part_wall0), number, self._first * dt,
                                         sim.frame * dt)
            metrics["served"] = self._served(since=self._calls0)
            sim.write_outputs(part, metrics)
        self._grace_wall0, self._part_wall0 = self._part_wall0, now
        self._grace_calls0, self._calls0 = self._calls0, [(r.calls, r.errors) for r in self.robots]
        self.parts.append(part)
        self.outcomes.append(metrics)
        t0 = sim.frame * dt
        t1 = t0 + self._part_frames * dt
        if self.duration is not None:
            t1 = min(t1, round(self.duration / dt) * dt)
        self._grace = sim.new_record(self._part_scenario(t0, t1), frames=self._part_frames)
        self._first = sim.frame

    def _part_metrics(self, metrics: dict, number: int, t0: float, t1: float) -> dict:
        """A part's metrics.json: with ``part`` (its number and span [s], on the served run's
        clock) when the run has parts."""
        metrics["part"] = {"number": number, "start_s": round(t0, 9), "end_s": round(t1, 9)}
        return metrics

    def _finish(self, out_dir: Path, status: str, reason: str | None, wall: float) -> ServeResult:
        sim = self.sim
        dt = self.served.control_dt
        completed = status == "completed"
        last = sim.frame if completed else max(sim.frame - 1, 0)  # the last frame recorded (finish: the final state)
        number = len(self.parts) + 1
        if self._grace is not None and last - self._first + 1 < MIN_WINDOW_FRAMES:
            # the last part would be too short to judge (and to draw): the part before goes on to the end
            written = self.parts.pop()
            previous = self.outcomes.pop()["part"]
            number, t0 = previous["number"], previous["start_s"]
            sim.resume_record(self._grace, self._part_scenario(t0, last * dt))
            self._part_wall0, self._calls0 = self._grace_wall0, self._grace_calls0
            if not self.parts:  # the first part goes on to the end: the one part, OUT itself
                shutil.rmtree(written, ignore_errors=True)
        else:
            t0 = self._first * dt
            if completed and abs(last * dt - sim.scenario.duration) > 1e-9:  # ended before the end planned
                shortened = self._part_scenario(t0, last * dt)
                if self._window_fits(shortened):
                    sim.extend_record(shortened)
        if self._part_wall0 is not None:  # the wall time of this part (of the run, in one part)
            wall = time.perf_counter() - self._part_wall0
        if completed:
            metrics = sim.finish(targets=self.hub.targets_at(sim.time) or None)  # the final state, as `run` ends
            metrics["wall_s"] = wall
            metrics["realtime_factor"] = metrics["duration_s"] / wall if wall > 0 else None
        else:
            metrics = sim.results(status, wall, reason=reason)
        metrics["served"] = self._served(since=self._calls0)  # this part's (the run's, in one part)
        where = out_dir
        if self.parts:
            where = self._part_dir(out_dir, number)
            self._part_metrics(metrics, number, t0, last * dt)
            self.parts.append(where)
            self.outcomes.append(metrics)
        with stop_deferred():
            sim.write_outputs(where, metrics)
        if status != "completed":
            code = EXIT_ABORTED
        elif all(m["success"] for m in self.outcomes or [metrics]):  # every part met the criteria
            code = EXIT_SUCCESS
        else:
            code = EXIT_MISSED
        return ServeResult(metrics, code, where, list(self.parts), [self._outcome(m) for m in self.outcomes],
                           last * dt, self._served())

    def _served(self, since: list[tuple[int, int]] | None = None) -> dict:
        """metrics.json's ``served``: per served robot, its endpoint and the calls answered
        (and those answered with an error) since ``since`` (a part's start; None: the start)."""
        since = since or [(0, 0)] * len(self.robots)
        return {r.name: {"endpoint": e, "calls": r.calls - c0, "errors": r.errors - e0}
                for r, e, (c0, e0) in zip(self.robots, self.endpoints or [""] * len(self.robots), since)}

    @staticmethod
    def _outcome(metrics: dict) -> dict:
        part = metrics.get("part", {})
        return {"number": part.get("number"), "start_s": part.get("start_s"), "end_s": part.get("end_s"),
                "status": metrics["status"], "success": metrics["success"]}

    def _window_fits(self, scenario: Scenario) -> bool:
        """Whether ``scenario``'s hold window, when the scenario sets one, holds the frames a
        scenario file's must (else the part keeps the end planned, as an aborted run does)."""
        given = scenario.success.get("hold_window")
        if given is None:
            return True
        from topo_nao.scenario.timing import frames_in

        t1 = scenario.duration if given[1] is None else given[1]
        return given[0] < t1 and frames_in(given[0], t1, scenario.duration, scenario.control_dt) >= MIN_WINDOW_FRAMES

    def _abort(self, out_dir: Path, exc: BaseException) -> None:
        logged = write_error_log(out_dir, exc) is not None
        reason = one_line(f"{type(exc).__name__}: {exc}")[:300]
        where = self._part_dir(out_dir, len(self.parts) + 1) if self.parts else out_dir
        try:
            with stop_deferred():
                self.sim.write_outputs(where, self.sim.results("aborted", 0.0, reason=f"internal error: {reason}"))
        except BaseException:  # noqa: BLE001 - the outputs themselves may be what fails
            pass
        raise RunAborted(reason, out_dir, logged) from exc
