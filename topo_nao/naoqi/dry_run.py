"""``topo-nao dry-run``: exported trajectories played open loop in a scenario's scene.

Each robot given a trajectory (``--motion ROBOT=FILE``) is driven only by it
(`topo_nao.naoqi.drives.TrajectoryDrive`: the keys' curve sampled every 20 ms ALMotion
cycle through the served robot's limits, joined linearly between physics steps, from
t = 0) — no topology feedback, no contact regulation, as on a Nao; the other robots keep
their scenario roles. The run directory and its metrics and criteria are the usual ones,
so the question "does the hold survive without the controller?" has the same answer
format as a run. A file that breaks a joint limit is replayed with a warning (the limits
clip it, as on a Nao); one whose key times are refused by the check (``export --check``'s
``times``: not increasing from > 0, past the 3600 s that ``serve`` accepts, or an angle
that is not a number) is invalid input, nothing replayed. A kinematic scenario is
replayed in physics (mode dynamic): a dry run is about the real robot.
"""

from __future__ import annotations

import re
from pathlib import Path

from topo_nao.errors import InputError
from topo_nao.naoqi.drives import TrajectoryDrive, check_driven_robots, driven_scenario
from topo_nao.naoqi.interpolation import INTERPOLATIONS

_MOTION = re.compile(r"^([a-z][a-z0-9_]{0,15})=(.+)$")


def parse_motion(text: str) -> tuple[str, Path]:
    """``ROBOT=FILE`` → (robot, path).

    Raises:
        InputError: not of that form.
    """
    m = _MOTION.match(text or "")
    if m is None:
        raise InputError([f"{text[:80]}: --motion: expected ROBOT=FILE (e.g. a=runs/h/trajectory-a.json)"])
    return m.group(1), Path(m.group(2))


def dry_run(scenario_arg: str, motions: list[str], out_dir: Path | None = None, interpolation: str = "cubic",
            log=print, progress: bool | None = None):
    """Replay the trajectories of ``motions`` (``ROBOT=FILE`` each) in the scenario
    ``scenario_arg`` (a file or built-in name); returns the run's `RunResult`.

    Raises:
        InputError / ScenarioError: a bad --motion, file or scenario (a trajectory whose
            key times `check_trajectory` refuses: not increasing from > 0, past
            `MAX_MOTION_S`, or a non-finite angle); a robot named twice.
    """
    from topo_nao.export.formats import read_trajectory
    from topo_nao.app.run import run_scenario
    from topo_nao.scenario import load_scenario
    from topo_nao.export.trajectory import check_trajectory

    if interpolation not in INTERPOLATIONS:
        raise InputError([f"{interpolation}: --interpolation: one of {', '.join(INTERPOLATIONS)}"])
    if not motions:
        raise InputError(["--motion: give at least one ROBOT=FILE"])
    pairs = [parse_motion(m) for m in motions]
    robots = [r for r, _ in pairs]
    trajectories = {}
    for robot, path in pairs:
        traj = read_trajectory(path, f"--motion {robot}")
        violations = check_trajectory(traj)
        timing = [v for v in violations if v.kind == "times"]
        if timing:  # no curve to replay (and serve would refuse the call)
            raise InputError([f"{path}: --motion {robot}: {timing[0]}; nothing replayed"])
        if violations:
            log(f"topo-nao dry-run: warning: {path}: {violations[0]} (the replay clips to the limits, as a Nao would)")
        trajectories[robot] = traj
    scenario = load_scenario(scenario_arg)
    file = scenario.source.name if scenario.source else str(scenario_arg)
    if scenario.mode != "dynamic":
        check_driven_robots(scenario, robots, file, needs_physics=False, given_as="--motion")  # Naos, once
        log(f"topo-nao dry-run: {file} is {scenario.mode}; replayed in physics (mode dynamic)")
        scenario = load_scenario(scenario_arg, {"mode": "dynamic"})
    served = driven_scenario(scenario, robots, file, given_as="--motion")
    for robot, traj in trajectories.items():
        end = max(float(t[-1]) for t in traj.times)
        if end > served.duration + 1e-9:
            log(f"topo-nao dry-run: note: robot {robot}'s trajectory runs to {end:.2f} s, the scenario to "
                f"{served.duration:g} s; its end is not played")
    drives = [TrajectoryDrive(r, trajectories[r], interpolation) for r in robots]
    return run_scenario(served, out_dir, recording=False, log=log, progress=progress, drives=drives,
                        out_name="--out")
