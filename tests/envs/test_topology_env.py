"""The Gymnasium environment (topo_nao.envs): every registered environment passes
Gymnasium's checker; the controller as a policy reproduces the run; actions move the servo
targets by their documented increments; rewards, termination, truncation and seeded
resets as documented (docs/gymnasium.md). Short: a few dozen steps each."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

if os.environ.get("CI"):  # CI installs the gym extra (.ci/run): these tests must run there
    import gymnasium as gym
else:
    gym = pytest.importorskip("gymnasium", reason="needs the gym extra (pip install 'topo-nao[gym]')")

from topo_nao.envs import ENVIRONMENTS, REWARD_WEIGHTS, TopologyEnv  # noqa: E402
from topo_nao.errors import ScenarioError  # noqa: E402


@pytest.mark.parametrize("env_id", sorted(ENVIRONMENTS))
def test_registered_environment_passes_the_checker(env_id, offscreen_gl):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, duration=0.3, render_mode="rgb_array")
    check_env(env.unwrapped)  # reset/step/render with seeds, spaces, determinism
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    image = env.render()
    assert image.shape == (480, 640, 3) and image.std() > 10  # the robots drawn, not a blank frame
    env.close()


def test_controller_as_policy_reproduces_the_run():
    from topo_nao.scenario import load_scenario
    from topo_nao.sim.simulation import Simulation

    env = TopologyEnv("holding", duration=1.0)
    env.reset(seed=0)
    sim = Simulation(load_scenario("holding", {"duration": 1.0}))
    for _ in range(25):
        obs, reward, terminated, truncated, info = env.step(env.controller_action())
        sim.step()
    assert not terminated and not truncated
    ours, theirs = env.sim.coordinates()["hold"], sim.coordinates()["hold"]
    assert abs(ours.writhe - theirs.writhe) < 1e-3  # float32 actions: not bit for bit
    assert np.max(np.abs(env.sim.data.ctrl - sim.data.ctrl)) < 1e-4
    # and the observation is that state's
    assert obs["coordinates"][0, 0] == pytest.approx(env.sim.last_observation.pairs[0].actual.writhe, abs=1e-6)
    # the control: doing nothing leaves the writhe where it started, far from the controller's
    still = TopologyEnv("holding", duration=1.0)
    still.reset(seed=0)
    for _ in range(25):
        still.step(np.zeros(still.action_space.shape, np.float32))
    assert abs(still.sim.coordinates()["hold"].writhe - ours.writhe) > 0.02


def test_a_joint_action_moves_its_servo_target_by_its_velocity_limit():
    from topo_nao.robots.nao_limits import JOINT_VMAX

    env = TopologyEnv("holding", duration=0.2)
    env.reset(seed=0)
    k = env.action_names.index("a/LShoulderPitch")
    act = env.actuators[k]
    before = env.sim.data.ctrl.copy()
    action = np.zeros(env.action_space.shape, np.float32)
    action[k] = -1.0
    env.step(action)
    assert env.max_increment[k] == pytest.approx(JOINT_VMAX["LShoulderPitch"] * 0.02)
    expected = max(before[act] - env.max_increment[k], env.sim.servos.ctrl_range[act, 0])
    assert env.sim.data.ctrl[act] == pytest.approx(expected, abs=1e-6)
    others = np.delete(np.arange(env.sim.model.nu), act)
    assert np.array_equal(env.sim.data.ctrl[others], before[others])  # nothing else moved (b is passive)


def test_a_nan_action_is_refused_and_the_episode_goes_on():
    """A NaN action used to reach the servo targets and the compiled rows (a segfault);
    ±inf saturates like every value outside the space."""
    env = TopologyEnv("holding", duration=0.2)
    env.reset(seed=0)
    before = env.sim.data.ctrl.copy()
    action = np.zeros(env.action_space.shape, np.float32)
    action[3] = np.nan
    with pytest.raises(ValueError, match=r"action is NaN at entries \[3\]"):
        env.step(action)
    assert np.array_equal(env.sim.data.ctrl, before)  # nothing moved
    action[3] = np.inf
    env.step(action)
    k = env.actuators[3]
    assert env.sim.data.ctrl[k] == pytest.approx(min(before[k] + env.max_increment[3],
                                                     env.sim.servos.ctrl_range[k, 1]), abs=1e-6)
    targets = TopologyEnv("holding", duration=0.2, action="targets")
    targets.reset(seed=0)
    bad = targets.action_space.sample()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="action is NaN"):
        targets.step(bad)


def test_random_actions_fall_and_the_fall_costs_the_steps_left():
    env = TopologyEnv("holding", duration=2.0)
    env.reset(seed=0)
    env.action_space.seed(0)
    for step in range(1, env.frames + 1):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        terms = info["reward_terms"]
        assert set(terms) == set(REWARD_WEIGHTS)
        assert reward == pytest.approx(sum(terms.values()))
        assert terms["topology"] <= 0 and terms["penetration"] <= 0 and terms["force"] <= 0
        if terminated:
            break
    assert terminated and info["fell"] and not truncated
    assert terms["fall"] == -(env.frames - step)
    assert step < 60  # flailing every joint at full speed topples a within a second


def test_truncation_at_the_duration():
    env = TopologyEnv("holding", duration=0.1)
    env.reset(seed=0)
    flags = [env.step(env.controller_action())[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(env.controller_action())


def test_seeded_resets_draw_the_ranges():
    ranges = {"robots.b.x": [0.17, 0.2], "robots.a.scale": [0.95, 1.05]}
    env = TopologyEnv("holding", duration=0.2, ranges=ranges)
    first, info = env.reset(seed=3)
    again, info2 = env.reset(seed=3)
    assert info["params"] == info2["params"]
    assert all(np.array_equal(first[k], again[k]) for k in first)
    other, info3 = env.reset(seed=4)
    assert info3["params"] != info["params"]
    for key, (lo, hi) in ranges.items():
        assert lo <= info3["params"][key] <= hi
    b = next(r for r in env.scenario.robots if r.name == "b")
    assert b.x == info3["params"]["robots.b.x"]  # the drawn scenario is the one simulated
    with pytest.raises(ScenarioError, match=r"holding.yaml: .*robots\.b\.q"):
        TopologyEnv("holding", ranges={"robots.b.q": [0, 1]})


def test_targets_steer_the_controller():
    env = TopologyEnv("holding", duration=0.5, action="targets")
    scheduled = TopologyEnv("holding", duration=0.5, action="targets")
    env.reset(seed=0)
    scheduled.reset(seed=0)
    assert env.action_space.shape == (4,)
    deep = np.array([-0.45, 0.5, 0.3, 0.6], np.float32)  # the hold's final target at once
    for _ in range(20):
        env.step(deep)
        scheduled.step(scheduled.controller_action())  # the schedule's targets: the run itself
    w_deep, w_sched = env.sim.coordinates()["hold"].writhe, scheduled.sim.coordinates()["hold"].writhe
    w0 = -0.23
    assert w_deep < w_sched - 0.02 < w0  # steered further toward -0.45 than the schedule goes


def test_mutual_hold_acts_for_both_robots():
    env = TopologyEnv("mutual-hold", duration=0.1)
    assert env.action_space.shape == (50,)
    assert env.action_names[0].startswith("a/") and env.action_names[-1].startswith("b/")
    assert env.observation_space["coordinates"].shape == (2, 4)
    with pytest.raises(ScenarioError, match="not a controlled robot"):
        TopologyEnv("holding", robots=["b"])


def test_density_error_is_folded():
    """The reward's density term and the run's metrics take |d − d*| modulo π (one function)."""
    from topo_nao.topology import density_error

    assert density_error(math.pi - 0.1, 0.0) == pytest.approx(0.1)
    assert density_error(0.3, 0.0) == pytest.approx(0.3)
    assert density_error(-math.pi / 2, math.pi / 2) == 0.0  # the same density, read at either end
    assert density_error(np.array([1.56, -1.57]), 1.5707963267948966).tolist() == pytest.approx([0.0108, 0.0008],
                                                                                              abs=1e-4)


def _same(x, y) -> bool:
    """x and y equal to the bit (dicts in order, arrays by dtype, shape and bytes)."""
    if isinstance(x, dict):
        return isinstance(y, dict) and list(x) == list(y) and all(_same(x[k], y[k]) for k in x)
    if isinstance(x, np.ndarray):
        return isinstance(y, np.ndarray) and x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
    return type(x) is type(y) and (x == y or (x != x and y != y))


def test_a_step_returns_the_same_without_the_run_record(tmp_path):
    """The default environment measures only what a step returns (keep_run=False: the
    observer keeps no run record); with keep_run=True it keeps the record as a run does.
    Observation, reward, flags and info are the same, bit for bit, step by step, for the
    same seed and actions (the controller's and random ones, into the contact); only the
    recording environment can write the episode as a run directory."""
    lean, full = TopologyEnv("holding", duration=0.6), TopologyEnv("holding", duration=0.6, keep_run=True)
    first = [env.reset(seed=1) for env in (lean, full)]
    assert _same(first[0][0], first[1][0]) and _same(first[0][1], first[1][1])
    rng = np.random.default_rng(0)
    for k in range(lean.frames):
        action = lean.controller_action() if k % 3 else rng.uniform(-0.3, 0.3, lean.action_space.shape)
        ours, theirs = lean.step(action), full.step(action)
        assert all(_same(a, b) for a, b in zip(ours, theirs)), f"step {k}"
    assert lean.sim.observer.metrics is None and full.sim.observer.frames == lean.frames + 1
    with pytest.raises(RuntimeError, match="keep_run=True"):
        lean.sim.finish(tmp_path / "lean")
    metrics = full.sim.finish(tmp_path / "full")
    assert metrics["frames"] == lean.frames + 1  # the reset's frame and each step's: finish adds none
    times = [float(r.split(",")[0]) for r in (tmp_path / "full" / "timeseries.csv").read_text().splitlines()[1:]]
    assert len(times) == lean.frames + 1 and all(b > a for a, b in zip(times, times[1:]))  # no frame twice
    assert full.sim.finish()["frames"] == lean.frames + 1  # nor a second finish
    with pytest.raises(ValueError, match="keep_run: 'no'; True or False"):  # not read as truthy
        TopologyEnv("holding", keep_run="no")


def test_a_diverged_state_stays_inside_the_observation_space():
    """The step that ends an episode on a diverged state: NaN joints read as 0, infinite
    velocities as the bound; the observation is still inside the space. Stepped on, MuJoCo
    resets the state and says so in its warning counters: the episode ends, with the reason."""
    env = TopologyEnv("holding", duration=0.1)
    env.reset(seed=0)
    d = env.sim.data
    d.qpos[env._qposadr[0]] = math.nan
    d.qvel[env._dofs[1]] = -math.inf
    obs = env._observation()
    assert obs["joint_pos"][0] == 0.0 and obs["joint_vel"][1] == -100.0
    assert env.observation_space.contains(obs)
    obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert terminated and info["diverged"].startswith("MuJoCo mjWARN_BADQPOS (x1)")
    assert env.observation_space.contains(obs)


def test_the_robots_are_each_a_controlled_robot_once():
    """robots=["a", "a"] was accepted (the first copy's 25 entries ignored), robots=[] said
    "'(none)' is not a controlled robot", and action="targets" with robots=["a"] still steered
    both of mutual-hold's pairs."""
    with pytest.raises(ScenarioError, match=r"^holding.yaml: robots: 'a' named twice; each robot once "
                                            r"\(controlled: a\)$"):
        TopologyEnv("holding", robots=["a", "a"], duration=0.1)
    with pytest.raises(ScenarioError, match=r"^holding.yaml: robots: empty; name the robots the actions drive "
                                            r"\(controlled: a\), or leave robots out for all of them$"):
        TopologyEnv("holding", robots=[], duration=0.1)
    with pytest.raises(ScenarioError, match=r"^mutual-hold.yaml: robots: a: with action='targets' an action steers "
                                            r"every controlled pair, so it drives every controlled robot \(a, b\); "
                                            r"leave robots out or name them all$"):
        TopologyEnv("mutual-hold", robots=["a"], action="targets", duration=0.1)
    env = TopologyEnv("mutual-hold", robots=["b", "a"], action="targets", duration=0.1)  # all of them, in any order
    assert env.robots == ("b", "a") and env.action_names[0] == "b/HeadYaw"
    assert TopologyEnv("holding", robots="a", duration=0.1).robots == ("a",)  # one name, not its letters
    with pytest.raises(TypeError, match=r"^robots: expected a list of robot names"):
        TopologyEnv("holding", robots=[1], duration=0.1)


def test_a_scenario_object_makes_the_episode_its_name_makes():
    """A Scenario given skipped the duration's checks (1.01 s accepted, 0.01 s ended the
    episode at its first step, -1 a Box error, 5000 s past the limit accepted), kept its peers
    and their criteria, and took no ranges. It is read as its YAML data now, as a file is."""
    from topo_nao.observe.criteria import COMPARISON_CRITERIA
    from topo_nao.scenario import load_scenario

    holding = load_scenario("holding")
    for duration in (1.01, 0.01, -1, 5000):
        with pytest.raises(ScenarioError) as by_name:
            TopologyEnv("holding", duration=duration)
        with pytest.raises(ScenarioError) as by_object:
            TopologyEnv(holding, duration=duration)
        assert by_object.value.problems == by_name.value.problems
        assert by_object.value.problems[0].startswith("holding.yaml: duration: ")
    given = load_scenario("partner-moves")
    assert given.frozen is not None and set(COMPARISON_CRITERIA) & set(given.success)
    for env in (TopologyEnv(given, duration=0.1), TopologyEnv("partner-moves", duration=0.1)):
        env.reset(seed=0)
        sc = env.scenario
        assert sc.frozen is None and sc.comparison is None and sc.peers == () and sc.variants == ()
        assert not set(COMPARISON_CRITERIA) & set(sc.success)
    ranges = {"robots.b.x": [0.17, 0.2], "robots.a.scale": [0.95, 1.05]}
    named, made = TopologyEnv("holding", duration=0.1, ranges=ranges), TopologyEnv(holding, duration=0.1, ranges=ranges)
    (obs_n, info_n), (obs_m, info_m) = named.reset(seed=5), made.reset(seed=5)
    assert info_n["params"] == info_m["params"] and _same(obs_n, obs_m)
    assert made.scenario.robot("b").x == info_m["params"]["robots.b.x"]


def test_a_range_into_a_robot_the_scenario_lacks_says_so():
    """ranges={"robots.c.x": ...} said "robots: 3 entries; at most 2"; now load_scenario's message."""
    with pytest.raises(ScenarioError, match=r"^holding.yaml: ranges.robots.c.x: no robot 'c' in holding.yaml "
                                            r"\(robots: a, b\); a field path sets a field of a robot the file has$"):
        TopologyEnv("holding", ranges={"robots.c.x": [0, 1]})


def test_the_episode_before_the_first_reset_is_a_reset_one():
    """Stepped before reset(), an environment ran the base scenario (holding: 8 s, 400 frames)
    whatever its duration; its first scene is built as reset builds it."""
    env = TopologyEnv("holding", duration=0.1)
    assert env.frames == 5 and env.scenario.duration == 0.1
    flags = [env.step(np.zeros(env.action_space.shape, np.float32))[2:4] for _ in range(5)]
    assert flags[-1] == (False, True)
    fresh = TopologyEnv("holding", duration=0.1)
    before = fresh._observation()
    assert _same(before, fresh.reset()[0])


def test_arguments_are_checked_when_the_environment_is_made():
    """A reward weight "x" failed at the first step, NaN made every reward NaN, duration="abc"
    raised float()'s ValueError and render_size=(0, 0) a ZeroDivisionError at render()."""
    with pytest.raises(TypeError, match=r"^reward_weights\['topology'\]: 'x'; a finite number$"):
        TopologyEnv("holding", reward_weights={"topology": "x"})
    with pytest.raises(ValueError, match=r"^reward_weights\['fall'\]: nan; a finite number$"):
        TopologyEnv("holding", reward_weights={"fall": float("nan")})
    with pytest.raises(TypeError, match=r"^duration: 'abc'; a number of seconds \(None: the scenario's\)$"):
        TopologyEnv("holding", duration="abc")
    for size in ((0, 0), (640,), (640.0, 480), "640x480"):
        with pytest.raises(ValueError, match=r"^render_size: .*; \(width, height\), two whole numbers of pixels, at "
                                             r"least 1$"):
            TopologyEnv("holding", render_mode="rgb_array", render_size=size)
    env = TopologyEnv("holding", duration=0.1, reward_weights={"topology": 2}, render_size=[64, 48])
    assert env.weights["topology"] == 2 and env.render_size == (64, 48)


def test_a_scenario_object_keeps_its_placed_robots_place():
    """A Scenario given was read with its placed robot's resolved x, y and yaw: a range on
    ``robots.b.place.distance`` was refused, and one on ``robots.a.x`` moved a but left b
    where it stood (the same ranges on the file move b with a). It is read by its place now."""
    from topo_nao.scenario import load_scenario

    for ranges in ({"robots.b.place.distance": [0.21, 0.25]}, {"robots.a.x": [-0.02, 0.02]}):
        named = TopologyEnv("face-hold", duration=0.1, ranges=ranges)
        made = TopologyEnv(load_scenario("face-hold"), duration=0.1, ranges=ranges)
        (obs_n, info_n), (obs_m, info_m) = named.reset(seed=2), made.reset(seed=2)
        assert info_n["params"] == info_m["params"] and _same(obs_n, obs_m)
        a, b = made.scenario.robot("a"), made.scenario.robot("b")
        distance = info_m["params"].get("robots.b.place.distance", 0.23)
        assert b.x == pytest.approx(a.x + distance, abs=1e-12)  # b stays placed relative to a


def test_a_target_the_schema_allows_is_observed_and_asked_for_as_it_is(tmp_path):
    """A keyframe ``writhe: 3.0`` (the schema allows [−50, 50]) was observed clipped to 2.0
    while the reward measured against 3.0, and in ``targets`` mode could not be asked for:
    the target bounds are the keyframe's now."""
    import yaml

    from topo_nao.scenario.files import builtin_scenarios

    data = yaml.safe_load(builtin_scenarios()["strands"].read_text())
    data["pairs"][0]["schedule"] = [{"time": 0.0, "writhe": 3.0, "center": [0.5, 0.5], "density": 0.0}]
    path = tmp_path / "far.yaml"
    path.write_text(yaml.safe_dump(data))
    env = TopologyEnv(str(path), duration=0.1, action="targets")
    env.reset(seed=0)
    assert env.controller_action()[0] == 3.0  # the scheduled target, not clipped
    obs, _, _, _, info = env.step(env.controller_action())
    assert obs["targets"][0, 0] == 3.0 and env.observation_space.contains(obs)
    w = env.sim.last_observation.pairs[0].actual.writhe
    assert env.reward_terms(False)["topology"] <= -abs(w - 3.0) + 1e-6  # the reward's target is the one observed
    assert env.action_space.high[0] >= 50.0 and env.observation_space["targets"].low[0, 0] <= -50.0


def test_a_stepping_robot_takes_targets_not_joints(tmp_path):
    """``robots.<r>.steps`` in the env: with ``action="joints"`` (the drive owns the robot) the
    planned footholds stepped though the policy's robot did not (a zero policy: slip 0.020 m,
    the 2 cm counted as slip, lift 0), and the controller as the policy stepped without the
    gravity feed-forward (lifts 7.8 / 8.2 mm against 13.5 in run): refused, one line naming the
    steps and the action mode. With ``action="targets"`` the controller steps the robot as
    ``topo-nao run`` does (measured: tilt 0.051, slip 2.2 mm, lifts 13.2 / 13.5 mm)."""
    import yaml

    data = {"name": "alone", "mode": "dynamic", "duration": 9.5,
            "robots": {"a": {"x": 0.0, "y": 0.0, "yaw": 0.0, "keyframe": "stand",
                             "steps": [{"foot": "right", "forward": 0.02}, {"foot": "left", "forward": 0.02}]},
                       "b": {"x": 1.0, "y": 0.0, "yaw": 0.0, "keyframe": "stand", "controlled": False}},
            "recording": {"enabled": False}, "success": {"upright": True, "max_foot_slip_m": 0.01}}
    file = tmp_path / "alone.yaml"
    file.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError) as caught:
        TopologyEnv(str(file))
    assert str(caught.value).startswith("alone.yaml: robots.a.steps: with action='joints' the policy drives a's "
                                        "servos, and its steps are the controller's plan")
    env = TopologyEnv(str(file), action="targets", keep_run=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.unwrapped.controller_action())
        done = terminated or truncated
    m = env.unwrapped.sim.finish()
    a = m["robots"]["a"]
    assert m["success"] and not a["fell"] and a["max_foot_slip_m"] < 0.004
    for site in ("l_sole", "r_sole"):
        assert a["footholds"][site]["stepped_m"] == pytest.approx(0.02, abs=0.002)
        assert a["footholds"][site]["max_lift_m"] > 0.0105  # the feed-forward's lift (without: 8 mm)
