"""The NAOqi drives of a served or replayed Nao, on the loop's drive contract
(`topo_nao.sim.drives`: bound once, ``command(t_next, data, dynamic)`` each control frame
for the robots it ``owns``):

- `ClientDrive`: from a `topo_nao.naoqi.motion.MotionState` (the served Nao's clients);
- `TrajectoryDrive`: from an exported trajectory, the open-loop replay of ``dry-run``.

Each control frame is one ALMotion cycle (the scenario's ``control_dt``: 20 ms, NAOqi's
cycle, in every built-in): the drive computes its robot's 25 servo targets for the frame's
end (a served cycle, or the trajectory's curve there through the same limits) and its
stiffness, which scales each servo's torque cap in the model (0 leaves the joint limp).
The targets hold over the frame's physics steps, as the controller's do. `driven_scenario`
is the scenario of such a run: the driven robots neither topology controlled nor scripted.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from topo_nao.errors import ScenarioError
from topo_nao.naoqi import names as naoqi_names
from topo_nao.naoqi.interpolation import KeyCurve
from topo_nao.naoqi.motion import MOTORS, VMAX, MotionState, limit_command
from topo_nao.observe.criteria import COMPARISON_CRITERIA
from topo_nao.scenario import Scenario
from topo_nao.sim.drives import DriveScene


def driven_scenario(scenario: Scenario, robots: list[str], file: str, duration: float | None = None,
                    given_as: str = "robots") -> Scenario:
    """``scenario`` with ``robots`` driven from outside: not topology controlled (the rule
    that a scenario controls some robot does not apply), no scripted motion, and without
    comparisons, peers and variants (and their criteria); ``duration`` [s] when given.
    ``given_as``: where the names came from (:func:`check_driven_robots`).

    Raises:
        ScenarioError: a kinematic scenario, an unknown robot, a robot that is not a Nao.
    """
    check_driven_robots(scenario, robots, file, needs_physics=True, given_as=given_as)
    driven = set(robots)
    return dataclasses.replace(
        scenario,
        robots=tuple(r.model_copy(update={"controlled": False}) if r.name in driven else r for r in scenario.robots),
        partner_motion={k: v for k, v in scenario.partner_motion.items() if k not in driven},
        success={k: v for k, v in scenario.success.items() if k not in COMPARISON_CRITERIA},
        duration=scenario.duration if duration is None else float(duration),
        comparison=None, frozen=None, peers=(), variants=(), main_label="topology")


def check_driven_robots(scenario: Scenario, robots: list[str], file: str, needs_physics: bool = True,
                        given_as: str = "robots") -> None:
    """:func:`driven_scenario`'s checks: each of ``robots`` a Nao of the scenario, none named
    twice, none with steps (``robots.<r>.steps``: the controller's plan, which a driven robot
    does not have), and (``needs_physics``) the scenario dynamic. A bad name is blamed on
    ``given_as``, where the names came from (``--robot`` of serve, ``--motion`` of
    dry-run; the argument ``robots`` in code), not on the scenario file.

    Raises:
        ScenarioError: one line per problem (``"--motion: no robot 'c' in short.yaml
            (robots: a, b)"``).
    """
    problems = []
    if needs_physics and scenario.mode != "dynamic":
        problems.append(f"{file}: mode: {scenario.mode!r}; a driven robot needs physics (mode: dynamic)")
    names = [r.name for r in scenario.robots]
    for r in robots:
        if r not in names:
            problems.append(f"{given_as}: no robot {r!r} in {file} (robots: {', '.join(names)})")
        elif scenario.robot(r).model != "nao":
            problems.append(f"{given_as}: robot {r!r} of {file} is a {scenario.robot(r).model!r}, not a Nao")
        elif scenario.robot(r).steps:
            field = scenario.robot(r).steps_field
            problems.append(f"{given_as}: robot {r!r} of {file} has steps (robots.{r}.{field}): a robot driven from "
                            "outside does not step, its steps are the topology controller's plan; drive another "
                            f"robot, or remove its {field} (its client or trajectory steps it)")
    if len(set(robots)) != len(robots):
        twice = sorted({r for r in robots if robots.count(r) > 1})
        problems.append(f"{given_as}: {', '.join(twice)} named more than once (each robot is driven by one "
                        "--motion or --robot)")
    if problems:
        raise ScenarioError(problems)


class NaoServoDrive:
    """The common part: one Nao's 25 servos (targets and torque caps), owned for the whole
    run, commanded once per control frame from `targets_at`.

    Args:
        robot: the driven robot.
    """

    def __init__(self, robot: str):
        self.robot = robot

    def bind(self, scene: DriveScene) -> None:
        """Look up the robot's actuators and joints; the initial targets are its servos' at
        the start (the initial configuration's joints, within the control range)."""
        model = scene.model
        self.model = model
        self.dt = float(scene.scenario.control_dt)
        self.actuators = np.array([model.actuator(f"{self.robot}/{n}").id for n in MOTORS])
        self.base_force = model.actuator_forcerange[self.actuators].copy()
        self.ctrl_lo = model.actuator_ctrlrange[self.actuators, 0].copy()
        self.ctrl_hi = model.actuator_ctrlrange[self.actuators, 1].copy()
        self.initial = np.clip(scene.qpos0[model.jnt_qposadr[model.actuator_trnid[self.actuators, 0]]],
                               self.ctrl_lo, self.ctrl_hi)
        self.sensor_adr = np.array([model.joint(f"{self.robot}/{n}").qposadr[0] for n in naoqi_names.BODY])
        self.sensors0 = scene.qpos0[self.sensor_adr].copy()

    def owns(self, t: float) -> tuple[str, ...]:
        return (self.robot,)

    def before_solve(self, t_next: float) -> None:
        pass

    def targets_at(self, t: float, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """(servo targets (25,) [rad], stiffness (25,) in [0, 1]) for ``t + dt``, ``t`` [s]
        the frame's start and ``data`` its state."""
        raise NotImplementedError

    def command(self, t_next: float, data: mujoco.MjData, dynamic: bool) -> None:
        """The frame's servo targets and torque caps (stiffness × the model's cap)."""
        targets, stiffness = self.targets_at(t_next - self.dt, data)
        data.ctrl[self.actuators] = np.clip(targets, self.ctrl_lo, self.ctrl_hi)
        self.model.actuator_forcerange[self.actuators] = self.base_force * stiffness[:, None]

    def restore(self) -> None:
        """Put the model's torque caps back (the model may be reused)."""
        self.model.actuator_forcerange[self.actuators] = self.base_force

class ClientDrive(NaoServoDrive):
    """A served Nao: each cycle its measured joints go to its `MotionState` (``motion``,
    made when the drive is bound, from the robot's initial servo targets) and the state's
    cycle gives the targets and stiffness; the calls that completed are answered.

    Args:
        robot: the served robot. postures: ALRobotPosture name → motor targets (25,).
    """

    def __init__(self, robot: str, postures: dict[str, np.ndarray]):
        super().__init__(robot)
        self.postures = postures
        self.motion: MotionState | None = None

    def bind(self, scene: DriveScene) -> None:
        super().bind(scene)
        self.motion = MotionState(self.initial, self.sensors0, self.postures)

    def targets_at(self, t, data):
        self.motion.sense(t, data.qpos[self.sensor_adr])
        command, stiffness, done = self.motion.cycle(t, self.dt)
        MotionState.resolve(done)
        if not (np.all(np.isfinite(command)) and np.all(np.isfinite(stiffness))):
            # the arguments are checked before they reach the state: this is a bug, not a client's
            raise RuntimeError(f"robot {self.robot}: a non-finite servo target or stiffness at t = {t:.3f} s")
        return command, stiffness


class TrajectoryDrive(NaoServoDrive):
    """An exported trajectory played open loop from t = 0: each motor follows its keys'
    curve (`topo_nao.naoqi.interpolation`) from the trajectory's ``start`` pose (or the
    robot's initial target when the file has none), sampled every cycle through the same
    limits as a served command (`topo_nao.naoqi.motion.limit_command`); motors the file
    leaves out hold their initial target. Stiffness stays 1.

    Args:
        robot: the driven robot. traj: a `topo_nao.export.trajectory.Trajectory`.
        interpolation: ``cubic`` (as the served robot) or ``linear``.
    """

    def __init__(self, robot: str, traj, interpolation: str = "cubic"):
        super().__init__(robot)
        self.traj = traj
        self.interpolation = interpolation

    def bind(self, scene: DriveScene) -> None:
        super().bind(scene)
        initial = self.initial.copy()
        index = {n: k for k, n in enumerate(self.traj.names)}
        self.curves = []
        for m, name in enumerate(MOTORS):
            j = index.get(name)
            if j is None:
                self.curves.append(None)
                continue
            start = self.traj.start[j] if self.traj.start is not None else initial[m]
            self.curves.append(KeyCurve(start, self.traj.times[j], self.traj.angles[j], self.interpolation))
        self.targets = initial
        self.end = max((c.end for c in self.curves if c is not None), default=0.0)

    def targets_at(self, t, data):
        t_next = t + self.dt
        desired = self.targets.copy()
        for m, curve in enumerate(self.curves):
            if curve is not None:
                desired[m] = curve(t_next)
        self.targets = limit_command(self.targets, desired, VMAX * self.dt)
        return self.targets, np.ones(len(MOTORS))
