"""`TopologyEnv`: a scenario as a Gymnasium environment, one step per control frame.

The scenario runs in a :class:`~topo_nao.sim.simulation.Simulation` with a drive
(:class:`~topo_nao.envs.action_drive.JointIncrementDrive`, :mod:`topo_nao.sim.drives`) that
owns the environment's robots: each step the simulation has solved and observed the frame
(:meth:`~topo_nao.sim.simulation.Simulation.begin_frame`), the drive writes the policy's
increments to the robots' servo targets in place of the controller's Δq (or, with
``action="targets"``, no drive: the controller solves toward the policy's (w, c, d) targets
and its Δq is applied), and the state advances by ``control_dt``. The observation,
the reward terms and the termination come from the observer's measurement of the frame
(the same meters as ``metrics.json``; without the run's record unless ``keep_run``: a step
computes what it returns). docs/gymnasium.md documents the spaces and the reward.
"""

from __future__ import annotations

from topo_nao.video import offscreen  # noqa: F401  first: MuJoCo's GL backend (egl with no display)

import math
import numbers
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from topo_nao.errors import ScenarioError
from topo_nao.observe.meters import BalanceSample
from topo_nao.robots import index
from topo_nao.scenario.schema.bounds import TARGET_DENSITY_RAD, TARGET_WRITHE

ACTIONS = ("joints", "targets")
"""What an action is: ``joints`` (default), an increment of each servo target in
[−1, 1] × the joint's velocity limit × control_dt; ``targets``, each controlled pair's
(w, c1, c2, d) target for the topology controller."""

REWARD_WEIGHTS = {"topology": 1.0, "penetration": 1.0, "force": 1.0, "fall": 1.0}
"""Default weight of each reward term (the reward is their weighted sum; see `reward_terms`)."""

DENSITY_WEIGHT = 0.5
"""Weight of the density error [rad] in the topology error (its criteria allow twice the writhe's)."""
PENETRATION_PER_MM = 0.1
"""Penalty per mm of penetration (robot–robot plus each Nao's own body) per step."""
FORCE_PER_N = 0.1
"""Penalty per N the contact force lies outside a contact hold's band, per step, from its start."""
FALL_PER_STEP_LEFT = 1.0
"""Penalty of a fall: this for each step the episode had left (a fall never pays)."""

TARGET_BOUNDS = {"w": (TARGET_WRITHE["ge"], TARGET_WRITHE["le"]), "c1": (0.0, 1.0), "c2": (0.0, 1.0),
                 "d": (TARGET_DENSITY_RAD["ge"], TARGET_DENSITY_RAD["le"])}
"""Bounds of the target coordinates: an action in ``targets`` mode and the ``targets``
observation. They are those of a scenario's keyframe (the schema's, `TARGET_WRITHE`:
w ∈ [−50, 50]; the density an angle in (−π/2, π/2]), so that every target a valid scenario
schedules is observed as it is (a ``writhe: 3.0`` was clipped to 2 while the reward used 3)
and can be asked for."""
WRITHE_BOUND = TARGET_WRITHE["le"]
"""|w| bound of the ``coordinates`` observation (|T_ij| ≤ ½, so |w| ≤ n1·n2 / 2; no
scenario here comes near): a target's."""
JOINT_MARGIN = 0.2
"""[rad] the ``joint_pos`` bounds extend each joint's range by (MuJoCo's limits are soft);
positions are clipped to them."""
BALANCE_KEYS = ("com_margin_m", "zmp_margin_m", "tilt_rad")
"""Per Nao in the ``balance`` observation: CoM and ZMP margins in the support polygon [m]
(a ZMP the meter cannot place: 0) and the torso tilt [rad]."""
BALANCE_BOUNDS = ((-1.0, 1.0), (-1.0, 1.0), (0.0, math.pi))
"""Bounds of the ``balance`` entries (margins [m], tilt [rad]); values are clipped to them."""
JOINT_VEL_BOUND = 100.0
"""[rad/s] bound of ``joint_vel`` (the Nao's fastest joint is limited to 8.3 rad/s); clipped."""
FORCE_BOUND = 1000.0
"""[N] bound of ``contact_force``; clipped."""
PENETRATION_BOUND = 0.1
"""[m] bound of each ``penetration`` entry; clipped."""


def _scene_of(sim):
    """The `DriveScene` of a simulation (for a drive it was not handed: its spaces only)."""
    from topo_nao.sim.drives import DriveScene

    return DriveScene(sim.model, sim.scenario, sim.qpos0, sim.servos, sim.controller)


def _render_size(size: Any) -> tuple[int, int]:
    """``render_size`` checked: (width, height), two whole numbers of pixels, at least 1."""
    ok = (isinstance(size, Sequence) and not isinstance(size, str) and len(size) == 2
          and all(isinstance(v, numbers.Integral) and not isinstance(v, bool) and v >= 1 for v in size))
    if not ok:
        raise ValueError(f"render_size: {size!r:.60}; (width, height), two whole numbers of pixels, at least 1")
    return int(size[0]), int(size[1])


def _reward_weights(weights: Any) -> dict[str, float]:
    """``reward_weights`` checked: known terms, each weight a finite number."""
    if weights is not None and not isinstance(weights, Mapping):
        raise TypeError(f"reward_weights: expected a mapping of term to weight ({{'topology': 1.0}}), got "
                        f"{type(weights).__name__}")
    out = {**REWARD_WEIGHTS, **(weights or {})}
    unknown = set(out) - set(REWARD_WEIGHTS)
    if unknown:
        raise ValueError(f"reward_weights: unknown term {sorted(unknown)[0]!r}; terms: {', '.join(REWARD_WEIGHTS)}")
    for term, weight in out.items():
        if isinstance(weight, bool) or not isinstance(weight, numbers.Real):
            raise TypeError(f"reward_weights[{term!r}]: {weight!r:.60}; a finite number")
        if not math.isfinite(weight):
            raise ValueError(f"reward_weights[{term!r}]: {weight!r}; a finite number")
    return out


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


_BALANCE_FIELDS = tuple(BalanceSample._fields.index(k) for k in BALANCE_KEYS)
"""Where each of :data:`BALANCE_KEYS` lies in a `BalanceSample`."""


class TopologyEnv(gym.Env):
    """A topo-nao scenario as a Gymnasium environment.

    Args:
        scenario: a built-in name (``holding``), a scenario file, or a `Scenario` (read as
            its YAML data, ``Scenario.to_dict()``: the same episodes as its file makes).
        robots: the robots the actions drive (default: the scenario's controlled robots);
            each controlled in the scenario, named once; with ``action="targets"`` (an
            action steers every controlled pair) all of the controlled robots; with
            ``action="joints"`` none that steps (``robots.<r>.steps``: the controller's plan).
        action: ``joints`` (default) or ``targets`` (see :data:`ACTIONS`).
        ranges: field path → [low, high]: each reset draws every field uniformly from its
            range (in file order) from the environment's seeded generator, as a sweep's
            ``random.ranges`` (``{"robots.b.x": [0.17, 0.2], "robots.a.scale": [0.9, 1.1]}``);
            a draw that places the robots inside each other is drawn again (up to 20 times).
        duration: episode length [s] (default the scenario's; truncation), checked as a
            file's duration.
        reward_weights: weights of the reward terms (default :data:`REWARD_WEIGHTS`), finite.
        render_mode: ``rgb_array`` (offscreen, the video's front camera) or ``human``
            (MuJoCo's viewer; offered only where a display exists).
        render_size: (width, height) [px] of ``rgb_array`` frames (default 640×480).
        keep_run: keep the episode's run record (metrics, time series, joints), so that
            ``env.sim.finish(out_dir)`` writes it as a run directory. Off by default: a step
            then measures only what it returns (the observer's ``records=False``; the same
            observation, reward and info).

    Raises:
        ScenarioError: an invalid scenario, duration, range or robot (one line per problem).
        ValueError, TypeError: another argument of the wrong value or type, named.

    Before the first :meth:`reset` the environment holds the episode reset builds without a
    draw (the scenario's own values, ``duration``).
    """

    metadata = {"render_modes": ["rgb_array"] + (["human"] if _has_display() else []), "render_fps": 50}

    def __init__(self, scenario: Any = "holding", *, robots: Sequence[str] | None = None, action: str = "joints",
                 ranges: Mapping[str, Sequence[float]] | None = None, duration: float | None = None,
                 reward_weights: Mapping[str, float] | None = None, render_mode: str | None = None,
                 render_size: tuple[int, int] = (640, 480), keep_run: bool = False):
        from topo_nao.scenario import Scenario, load_scenario, load_yaml, parse_field_path, resolve_scenario_path
        from topo_nao.scenario.files import check_robot_paths

        if action not in ACTIONS:
            raise ValueError(f"action: {action!r}; one of {', '.join(ACTIONS)}")
        if render_mode == "human" and not _has_display():
            raise ValueError("render_mode 'human' needs a display (DISPLAY or WAYLAND_DISPLAY); use 'rgb_array'")
        if render_mode is not None and render_mode not in ("rgb_array", "human"):
            raise ValueError(f"render_mode: {render_mode!r}; one of {', '.join(self.metadata['render_modes'])}")
        if not isinstance(keep_run, bool):
            raise ValueError(f"keep_run: {keep_run!r}; True or False")
        self.render_size = _render_size(render_size)
        self.weights = _reward_weights(reward_weights)
        if duration is not None and (isinstance(duration, bool) or not isinstance(duration, numbers.Real)):
            raise TypeError(f"duration: {duration!r}; a number of seconds (None: the scenario's)")
        if isinstance(scenario, Scenario):
            # the scenario as its YAML data, placed robots by their place: validated, and drawn
            # into, as a file's (an episode is the run alone either way, _scenario_with)
            self._label = Path(scenario.file).name if scenario.file else f"{scenario.name}.yaml"
            self._data = scenario.to_dict(places=True)
            self._source, self._given = scenario.source, True
            base = scenario
        else:
            path = resolve_scenario_path(str(scenario)) if not Path(str(scenario)).is_file() else Path(scenario)
            self._label = path.name
            self._data = load_yaml(path)
            self._source, self._given = None, False
            base = load_scenario(path)
        self._base = base
        self.action_mode = action
        self.render_mode = render_mode
        self.keep_run = keep_run
        self.duration = float(duration) if duration is not None else base.duration
        self.ranges: list[tuple[tuple, str, float, float]] = []
        problems = []
        for key, bounds in (ranges or {}).items():
            tokens = parse_field_path(key)
            ok = (isinstance(bounds, (list, tuple)) and len(bounds) == 2
                  and all(isinstance(b, (int, float)) and math.isfinite(b) for b in bounds))
            if tokens is None:
                problems.append(f"{self._label}: ranges.{key}: not a field path (e.g. robots.b.x)")
            elif not ok or bounds[0] > bounds[1]:
                problems.append(f"{self._label}: ranges.{key}: expected [low, high], two finite numbers, low ≤ high")
            else:
                self.ranges.append((tokens, key, float(bounds[0]), float(bounds[1])))
        if problems:
            raise ScenarioError(problems)
        check_robot_paths(self._data, [key for _, key, _, _ in self.ranges], self._label, "ranges.")
        first = self._scenario_with({})  # the duration checked as a file's; reset builds the same
        for value in (0, 1) if self.ranges else ():  # both ends of every range must make a valid scenario
            self._scenario_with({key: (lo, hi)[value] for _, key, lo, hi in self.ranges})
        self.robots = self._robots(robots, [r.name for r in base.robots if r.controlled])
        stepping = [r for r in self.robots if action == "joints" and base.robot(r).steps]
        if stepping:  # the policy owns their servos: the plan's footholds would step without them
            r = stepping[0]
            field = base.robot(r).steps_field
            raise ScenarioError([f"{self._label}: robots.{r}.{field}: with action='joints' the policy drives {r}'s "
                                 f"servos, and its steps are the controller's plan (its planned footholds would step "
                                 f"without it, its slip measured from them); use action='targets' (the controller "
                                 f"steps {r}, as topo-nao run does), drive the other robots (robots=[...]), or remove "
                                 f"the {field}"])
        self.sim = None
        self._renderer = self._viewer = None
        self._build(first)  # the spaces come from the base scenario's shapes
        self.observation_space = self._observation_space()
        self.action_space = self._action_space()
        self._vector_bounds()

    def _robots(self, robots: Sequence[str] | str | None, controlled: list[str]) -> tuple[str, ...]:
        """The robots the actions drive: each a controlled robot of the scenario, once; with
        ``action="targets"`` every controlled robot (an action steers every controlled pair)."""
        listed = f"controlled: {', '.join(controlled) or 'none'}"
        if robots is None:
            return tuple(controlled)
        if isinstance(robots, str):
            robots = (robots,)
        if not isinstance(robots, Sequence) or not all(isinstance(r, str) for r in robots):
            raise TypeError(f"robots: expected a list of robot names (['a']), got {robots!r:.80}")
        robots = tuple(robots)
        problems = []
        if not robots:
            problems.append(f"{self._label}: robots: empty; name the robots the actions drive ({listed}), or leave "
                            "robots out for all of them")
        bad = [r for r in robots if r not in controlled]
        if bad:
            problems.append(f"{self._label}: robots: {bad[0]!r} is not a controlled robot of the scenario; {listed}")
        twice = [r for k, r in enumerate(robots) if r in robots[:k]]
        if twice:
            problems.append(f"{self._label}: robots: {twice[0]!r} named twice; each robot once ({listed})")
        if not problems and self.action_mode == "targets" and set(robots) != set(controlled):
            problems.append(f"{self._label}: robots: {', '.join(robots)}: with action='targets' an action steers "
                            f"every controlled pair, so it drives every controlled robot ({', '.join(controlled)}); "
                            "leave robots out or name them all")
        if problems:
            raise ScenarioError(problems)
        return robots

    # ------------------------------------------------------------------ scenario and simulation

    def _scenario_with(self, params: Mapping[str, float]):
        """The base scenario with ``params`` (field path → value) and the duration set, as an
        episode runs it: without comparison peers, variants and the criteria judging peers."""
        from topo_nao.observe.criteria import COMPARISON_CRITERIA
        from topo_nao.scenario import parse_scenario
        from topo_nao.scenario.reader import FieldPathError, with_fields

        data = dict(self._data)  # top-level entries replaced below; with_fields copies the rest
        data["duration"] = self.duration
        # an episode is the run alone: no comparison peers, no variants, no criteria judging peers
        data.pop("comparison", None)
        data.pop("variants", None)
        if isinstance(data.get("success"), dict):
            data["success"] = {k: v for k, v in data["success"].items() if k not in COMPARISON_CRITERIA}
        try:
            data = with_fields(data, params.items())
        except FieldPathError as exc:
            raise ScenarioError([f"{self._label}: ranges.{exc.path}: " + (exc.reason or "cannot be set on this scenario "
                                 "(a list index out of range, or a path through a value that is not a mapping)")]) from None
        return parse_scenario(data, file=self._label, source=self._source)

    def _build(self, scenario) -> None:
        from topo_nao.envs.action_drive import JointIncrementDrive
        from topo_nao.sim.simulation import Simulation

        self.scenario = scenario
        drive = JointIncrementDrive(self.robots)
        # joints: the drive owns the robots and writes the action; targets: the controller moves them
        self.sim = sim = Simulation(scenario, drives=[drive] if self.action_mode == "joints" else [],
                                    records=self.keep_run)
        if self.action_mode != "joints":
            drive.bind(_scene_of(sim))  # its actuators and limits name the action space only
        if self.action_mode == "joints" and len(drive.actuators) == 0:
            raise ScenarioError([f"{self._label}: robots: {', '.join(self.robots)} have no servos (a strand is a "
                                 "chain without actuators); drive it with action='targets'"])
        self.drive = drive
        self.actuators = drive.actuators
        self.action_names = drive.names
        self._dofs, self._qposadr = drive.dofs, drive.qposadr
        self.velocity_limits = drive.velocity_limits  # [rad/s]
        self.max_increment = drive.max_increment  # [rad] per step at |a| = 1
        self._joint_low = drive.ctrl_range[:, 0] - JOINT_MARGIN
        self._joint_high = drive.ctrl_range[:, 1] + JOINT_MARGIN
        self.pair_names = tuple(p.name for p in scenario.pairs)
        self.robot_pair_keys = tuple(index.robot_pair_key(a, b) for a, b in sim.robot_pairs)
        self.naos = tuple(sim.observer.balance)
        self.bands = {index.robot_pair_key(p.paths[0].robot, p.paths[1].robot): (p.contact.start, *p.contact.force)
                      for p in scenario.pairs if p.contact is not None}
        self.frames = sim.frames
        self._result = sim.begin_frame()
        self._steps = 0

    # ------------------------------------------------------------------ spaces

    def _observation_space(self) -> spaces.Dict:
        f32 = np.float32
        n = len(self.pair_names)
        t_lo = np.array([TARGET_BOUNDS[k][0] for k in ("w", "c1", "c2", "d")], f32)
        t_hi = np.array([TARGET_BOUNDS[k][1] for k in ("w", "c1", "c2", "d")], f32)
        c_lo, c_hi = t_lo.copy(), t_hi.copy()
        c_lo[0], c_hi[0] = -WRITHE_BOUND, WRITHE_BOUND
        space = {
            "time": spaces.Box(0.0, self.duration, (1,), f32),
            "coordinates": spaces.Box(np.tile(c_lo, (n, 1)), np.tile(c_hi, (n, 1)), (n, 4), f32),
            "targets": spaces.Box(np.tile(t_lo, (n, 1)), np.tile(t_hi, (n, 1)), (n, 4), f32),
            "joint_pos": spaces.Box(self._joint_low.astype(f32), self._joint_high.astype(f32), dtype=f32),
            "joint_vel": spaces.Box(-JOINT_VEL_BOUND, JOINT_VEL_BOUND, (len(self.actuators),), f32),
            "contact_force": spaces.Box(0.0, FORCE_BOUND, (len(self.robot_pair_keys),), f32),
            "penetration": spaces.Box(0.0, PENETRATION_BOUND, (1 + len(self.naos),), f32),
            "balance": spaces.Box(np.tile(np.array([b[0] for b in BALANCE_BOUNDS], f32), (len(self.naos), 1)),
                                  np.tile(np.array([b[1] for b in BALANCE_BOUNDS], f32), (len(self.naos), 1)),
                                  (len(self.naos), len(BALANCE_KEYS)), f32),
        }
        for pair, T in zip(self.pair_names, self._result.pairs):
            space[f"writhe_matrix/{pair}"] = spaces.Box(-0.5, 0.5, np.shape(T.desired_matrix), f32)
        return spaces.Dict(space)

    def _action_space(self) -> spaces.Box:
        if self.action_mode == "joints":
            return spaces.Box(-1.0, 1.0, (len(self.actuators),), np.float32)
        lo = np.array([TARGET_BOUNDS[k][0] for k in ("w", "c1", "c2", "d")] * len(self.pair_names), np.float32)
        hi = np.array([TARGET_BOUNDS[k][1] for k in ("w", "c1", "c2", "d")] * len(self.pair_names), np.float32)
        return spaces.Box(lo, hi, dtype=np.float32)

    # ------------------------------------------------------------------ observation and reward

    def _observation(self) -> dict[str, np.ndarray]:
        obs = self.sim.last_observation
        d = self.sim.data
        f32 = np.float32
        n = len(self.pair_names)
        coordinates = [[c.writhe, *c.center, c.density] for c in (p.actual for p in obs.pairs)]
        targets = [[c.writhe, *c.center, c.density] for c in (p.target for p in obs.pairs)]
        pairs = np.array(coordinates + targets, f32).reshape(2, n, 4)  # measured, then the targets
        # the joints, the contact forces, the penetrations and the balance in one vector
        # (the slices of :meth:`_vector_bounds`), clipped to their bounds at once
        balance = obs.balance
        x = np.concatenate((d.qpos[self._qposadr], d.qvel[self._dofs], np.array(
            [obs.contacts[k].force_n for k in self.robot_pair_keys] + [obs.penetration_m]
            + [obs.self_penetration_m[r] for r in self.naos]
            + [balance[r][i] for r in self.naos for i in _BALANCE_FIELDS], np.float64)))
        if not np.isfinite(x).all():
            # a diverged state (the step that ends the episode) stays inside the space; a
            # ZMP the meter cannot place: 0 (NaN forces and penetrations stay NaN)
            x[self._finite_only] = np.nan_to_num(x[self._finite_only])
        y = np.clip(x, self._vector_low, self._vector_high).astype(f32)
        sl = self._slices
        out = {
            "time": np.array([min(obs.time, self.duration)], f32),
            "coordinates": pairs[0],
            "targets": np.clip(pairs[1], self._target_low, self._target_high),
            "joint_pos": y[sl["joint_pos"]],
            "joint_vel": y[sl["joint_vel"]],
            "contact_force": y[sl["contact_force"]],
            "penetration": y[sl["penetration"]],
            "balance": y[sl["balance"]].reshape(len(self.naos), len(BALANCE_KEYS)),
        }
        for p in obs.pairs:
            out[f"writhe_matrix/{p.name}"] = np.clip(p.writhe_matrix, -0.5, 0.5).astype(f32)
        return out

    def _vector_bounds(self) -> None:
        """The slices of `_observation`'s vector (joint positions, velocities, contact
        forces, penetrations, balance), their bounds (float64, as the float32 bounds of the
        balance promote against the float64 measurements) and the entries a non-finite
        value is replaced in (``np.nan_to_num``: the joints and the balance)."""
        space = self.observation_space
        parts = [("joint_pos", self._joint_low, self._joint_high, True),
                 ("joint_vel", -JOINT_VEL_BOUND, JOINT_VEL_BOUND, True),
                 ("contact_force", 0.0, FORCE_BOUND, False),
                 ("penetration", 0.0, PENETRATION_BOUND, False),
                 ("balance", space["balance"].low.ravel(), space["balance"].high.ravel(), True)]
        self._slices, low, high, finite_only = {}, [], [], []
        at = 0
        for key, lo, hi, replace in parts:
            size = int(np.prod(space[key].shape))
            self._slices[key] = slice(at, at + size)
            low.append(np.broadcast_to(np.asarray(lo, np.float64), (size,)))
            high.append(np.broadcast_to(np.asarray(hi, np.float64), (size,)))
            finite_only.append(np.full(size, replace))
            at += size
        self._vector_low, self._vector_high = np.concatenate(low), np.concatenate(high)
        self._finite_only = np.concatenate(finite_only)
        self._target_low, self._target_high = space["targets"].low, space["targets"].high

    def reward_terms(self, fell: bool) -> dict[str, float]:
        """The unweighted reward terms of the latest frame (docs/gymnasium.md):

        - ``topology``: −Σ over the pairs of |w − w*| + |c1 − c1*| + |c2 − c2*| + ½·|d − d*|
          (d folded modulo π), against the scenario's scheduled targets;
        - ``penetration``: −0.1 per mm of robot–robot penetration plus each Nao's own-body
          penetration;
        - ``force``: −0.1 per N the contact force between a contact hold's two robots lies
          outside its band, from the hold's start;
        - ``fall``: −1 for each step the episode had left, at the step a robot falls (or the
          physics diverges), else 0.
        """
        from topo_nao.topology import density_error  # noqa: PLC0415 - the simulation has imported it

        obs = self.sim.last_observation
        topo = 0.0
        for p in obs.pairs:
            a, t = p.actual, p.target
            topo += (abs(a.writhe - t.writhe) + abs(a.center[0] - t.center[0]) + abs(a.center[1] - t.center[1])
                     + DENSITY_WEIGHT * density_error(a.density, t.density))
        pen_mm = 1e3 * (obs.penetration_m + sum(obs.self_penetration_m[r] for r in self.naos))
        force = 0.0
        for key, (start, lo, hi) in self.bands.items():
            if obs.time >= start:
                f = obs.contacts[key].force_n
                force += max(lo - f, 0.0) + max(f - hi, 0.0)
        left = self.frames - self._steps
        return {"topology": -topo, "penetration": -PENETRATION_PER_MM * pen_mm, "force": -FORCE_PER_N * force,
                "fall": -FALL_PER_STEP_LEFT * left if fell else 0.0}

    def controller_action(self) -> np.ndarray:
        """The topology controller's own step at the current state, as an action of this
        environment (``joints``: its servo increments over the velocity limits, clipped to
        [−1, 1]; ``targets``: the scheduled targets): the controller as a policy."""
        if self.action_mode == "targets":
            scheduled = [[p.target.writhe, *p.target.center, p.target.density] for p in self.sim.last_observation.pairs]
            return np.clip(np.array(scheduled, np.float32).ravel(), self.action_space.low, self.action_space.high)
        dq = self._result.delta_q[self._dofs]
        return np.clip(dq / self.max_increment, -1.0, 1.0).astype(np.float32)

    # ------------------------------------------------------------------ Gymnasium API

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self.ranges:
            for _ in range(20):
                params = {key: float(self.np_random.uniform(lo, hi)) for _, key, lo, hi in self.ranges}
                try:
                    self._build(self._scenario_with(params))
                    break
                except ScenarioError as exc:  # e.g. robots placed inside each other: draw again
                    last = exc
            else:
                raise last
        else:
            params = {}
            self._build(self._scenario_with({}))
        if self._renderer is not None:
            self._close_renderer()
        return self._observation(), {"params": params, "time": 0.0}

    def step(self, action):
        sim = self.sim
        if self._steps >= self.frames:
            raise RuntimeError("the episode is over (truncated); call reset()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action of shape {a.shape}; expected {self.action_space.shape}")
        if np.isnan(a).any():  # ±inf saturates, as every value outside the space is clipped
            raise ValueError(f"action is NaN at entries {np.flatnonzero(np.isnan(a)).tolist()[:8]}")
        if self.action_mode == "joints":
            self.drive.set_action(a)  # written by the drive in place of the controller's Δq
            result = self._result
        else:
            from topo_nao.topology import TopologyCoordinates

            a = np.clip(a, self.action_space.low, self.action_space.high).reshape(-1, 4)
            goal = {name: TopologyCoordinates(float(v[0]), (float(v[1]), float(v[2])), float(v[3]))
                    for name, v in zip(self.pair_names, a)}
            result = sim.controller.solve(sim.planned_configuration(), goal, sim.time, sim.hold_depths)
        sim.advance(result)
        self._steps += 1
        diverged = sim.divergence()
        if diverged is None:
            self._result = sim.begin_frame()
        obs_frame = sim.last_observation
        fell = diverged is not None or any(obs_frame.balance[r].fell for r in self.naos)
        terms = self.reward_terms(fell) if diverged is None else {
            "topology": 0.0, "penetration": 0.0, "force": 0.0, "fall": -FALL_PER_STEP_LEFT * (self.frames - self._steps)}
        reward = float(sum(self.weights[k] * v for k, v in terms.items()))
        terminated = bool(fell)
        truncated = bool(not terminated and self._steps >= self.frames)
        info = {"reward_terms": terms, "time": sim.time, "fell": bool(fell), "diverged": diverged,
                "controller_action": self.controller_action() if diverged is None else None}
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, truncated, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode; make the environment with render_mode='rgb_array'")
            return None
        if self.render_mode == "human":
            if self._viewer is None:
                import mujoco.viewer

                self._viewer = mujoco.viewer.launch_passive(self.sim.model, self.sim.data)
            self._viewer.sync()
            return None
        return self._render_rgb()

    def _render_rgb(self) -> np.ndarray:
        from topo_nao.video.offscreen import (CAMERAS, fit_view, free_camera, open_renderer, robot_bounds,
                                              tinted_model)
        import mujoco

        if self._renderer is None:
            w, h = self.render_size
            self._draw_model = tinted_model(self.sim.model, tuple(r.name for r in self.scenario.robots), fast=True)
            self._draw_data = mujoco.MjData(self._draw_model)
            self._renderer = open_renderer(self._draw_model, h, w)
            self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
            self._draw_data.qpos[:] = self.sim.data.qpos
            mujoco.mj_kinematics(self._draw_model, self._draw_data)
            low, high = robot_bounds(self._draw_model, self._draw_data, tuple(r.name for r in self.scenario.robots))
            low[2] = 0.0
            pad = 0.1 * (high - low)  # room for the arms' motion
            view = fit_view(CAMERAS["front"], low - pad, high + pad, w / h, float(self._draw_model.vis.global_.fovy))
            self._camera = free_camera(view, (low + high) / 2)
        self._draw_data.qpos[:] = self.sim.data.qpos
        mujoco.mj_kinematics(self._draw_model, self._draw_data)
        self._renderer.update_scene(self._draw_data, camera=self._camera)
        return self._renderer.render().copy()

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def close(self):
        self._close_renderer()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
