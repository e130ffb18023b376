"""``topo-nao play``: an exported trajectory on any NAOqi 2.x endpoint (a Nao, Choregraphe's
simulated robot, ``topo-nao serve``), over qi.

In order: the URL is checked (`topo_nao.naoqi.endpoints.parse_url`, serve's ``--listen`` check; exit 2
at once); the file is read and checked against every Nao V3.3 limit (as ``export
--check``; a violation is exit 1, nothing sent); the endpoint is connected, tried again
for up to `CONNECT_WAIT_S` while nothing listens there yet or ALMotion is not registered
yet (exit 2 with one line when it cannot be); the trajectory's joints are stiffened
(stiffnessInterpolation to 1 over `STIFFEN_S` where they are not already at 1); the
robot's measured pose is compared with the trajectory's start (``start``, else each
joint's first key): farther than ``tolerance`` on some joint is exit 1 naming the joint
and the gap, unless
``move_to_start`` (angleInterpolationWithSpeed there at `START_SPEED` of the maximum
speed) or ``force`` (no check); then ``angleInterpolation`` plays it (blocking); with
``restore_stiffness`` the stiffness read before is set back after.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from topo_nao.errors import TopoNaoError, one_line
from topo_nao.errors import EXIT_ABORTED, EXIT_MISSED
from topo_nao.naoqi import require_qi

START_TOLERANCE_RAD = 0.05
"""Largest gap [rad] between the robot's joints and the trajectory's start played without
--move-to-start or --force."""

START_SPEED = 0.1
"""Fraction of the maximum speed for --move-to-start (Aldebaran's examples use 0.1-0.2)."""

STIFFEN_S = 0.5
"""Time [s] over which play raises the joints' stiffness to 1."""

CONNECT_WAIT_S = 20.0
"""Longest time [s] play tries again to connect while nothing listens at the URL yet or its
ALMotion is not registered yet (a ``topo-nao serve`` started just before takes a few
seconds to listen, more on a loaded host)."""

CONNECT_RETRY_S = 0.25
"""Time [s] between two tries."""

_NOT_YET = ("Connection refused", "Cannot find service")
"""qi's errors (connect, service) of an endpoint that is not up yet; others are final."""


class PlayError(TopoNaoError):
    """play cannot go on: ``exit_code`` 1 (start pose, limits), 2 (endpoint), 3 (a call failed)."""

    def __init__(self, message: str, exit_code: int):
        super().__init__(one_line(message))
        self.exit_code = exit_code


@dataclass(frozen=True)
class PlayReport:
    """What was played: joints, duration [s], the start gap [rad] and where, whether the
    robot was moved to the start first, the largest gap to the last keys at the end [rad]."""

    joints: int
    duration_s: float
    start_gap_rad: float
    start_gap_joint: str
    moved_to_start: bool
    end_gap_rad: float


def connect(url: str, wait: float | None = None, log=print):
    """(session, ALMotion) of the endpoint ``url``, trying again every `CONNECT_RETRY_S`
    for up to ``wait`` seconds (default `CONNECT_WAIT_S`) while nothing listens there yet
    (connection refused) or ALMotion is not registered yet (a ``serve`` starting); any
    other failure (e.g. an unknown host) at once.

    Raises:
        PlayError: exit 2, one line with qi's reason (and how long it was tried).
    """
    wait = CONNECT_WAIT_S if wait is None else wait
    qi = require_qi()
    qi.logging.setLevel(qi.logging.ERROR)  # its log goes to stdout
    deadline = time.monotonic() + wait
    said = False
    while True:
        session = qi.Session()
        try:
            session.connect(url)
            return session, session.service("ALMotion")
        except RuntimeError as exc:
            reason = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
            try:
                session.close()
            except RuntimeError:
                pass
        waiting = any(text in reason for text in _NOT_YET)
        if not waiting or time.monotonic() + CONNECT_RETRY_S > deadline:
            tried = f"; tried for {wait:g} s" if waiting and wait > 0 else ""
            raise PlayError(f"{url}: --url: cannot reach ALMotion ({reason}{tried})", 2)
        if not said:
            log(f"{url}: nothing answers yet ({reason}); trying again for up to {wait:g} s")
            said = True
        time.sleep(CONNECT_RETRY_S)


def play(file: Path, url: str, move_to_start: bool = False, force: bool = False,
         tolerance: float = START_TOLERANCE_RAD, restore_stiffness: bool = False, log=print,
         connect_wait: float | None = None) -> PlayReport:
    """Play ``file`` on the NAOqi endpoint ``url`` (see the module).

    Raises:
        InputError: an unreadable trajectory file (exit 2).
        PlayError: a broken limit or a start gap (1), an endpoint unreachable (within
            ``connect_wait`` seconds, default `CONNECT_WAIT_S`: `connect`) (2), a call
            answered with an error (3).
    """
    from topo_nao.export.formats import read_trajectory
    from topo_nao.export.trajectory import check_trajectory
    from topo_nao.naoqi.endpoints import parse_url

    parse_url(url, "--url")  # serve --listen's check, at once (not 20 s of connection refused)
    traj = read_trajectory(file)
    violations = check_trajectory(traj)
    if violations:
        more = f" (and {len(violations) - 1} more)" if len(violations) > 1 else ""
        raise PlayError(f"{file}: {violations[0]}{more}; nothing played", EXIT_MISSED)
    session, motion = connect(url, connect_wait, log)
    names = list(traj.names)
    start = traj.start if traj.start is not None else np.array([a[0] for a in traj.angles])
    duration = max(float(t[-1]) for t in traj.times)
    try:
        before = list(motion.getStiffnesses(names))
        if min(before) < 1.0:
            motion.stiffnessInterpolation(names, 1.0, STIFFEN_S)
        measured = np.array(motion.getAngles(names, True))
        gaps = np.abs(measured - start)
        k = int(np.argmax(gaps))
        gap, joint = float(gaps[k]), names[k]
        moved = False
        if gap > tolerance and not force:
            if not move_to_start:
                raise PlayError(f"{url}: the robot is {gap:.3f} rad from the trajectory's start at {joint} "
                                f"(measured {measured[k]:.3f}, start {start[k]:.3f} rad; tolerance {tolerance:g}); "
                                "--move-to-start moves it there first, --force plays anyway", EXIT_MISSED)
            log(f"moving to the start pose at {START_SPEED:g} of the maximum speed ({joint} is {gap:.3f} rad off)")
            motion.angleInterpolationWithSpeed(names, [float(v) for v in start], START_SPEED)
            moved = True
        motion.angleInterpolation(names, [[float(v) for v in a] for a in traj.angles],
                                  [[float(v) for v in t] for t in traj.times], True)
        final = np.array(motion.getAngles(names, False))
        end_gap = float(np.max(np.abs(final - np.array([a[-1] for a in traj.angles]))))
        if restore_stiffness:
            motion.setStiffnesses(names, before)
    except RuntimeError as exc:
        raise PlayError(f"{url}: the robot answered with an error: {str(exc).splitlines()[0][:200]}", EXIT_ABORTED) from None
    finally:
        try:
            session.close()
        except RuntimeError:
            pass
    return PlayReport(len(names), duration, gap, joint, moved, end_gap)
