"""`topo-nao bench`: the quick bench (made smaller still, :data:`SMALLER`) completes and
writes its keys (never its timings), the RRT-Connect validity checker and the topological
goal region against known configurations."""

from __future__ import annotations

import json
import math
import os
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from topo_nao import bench
from topo_nao.bench import scaling
from topo_nao.bench.holding import KinematicHolding
from topo_nao.bench.planners import feet_constraint, ompl_modules, topological_goal
from topo_nao.bench.rrt import QUICK_BUDGETS
from topo_nao.bench.validity import robot_joints
from topo_nao.observe.penetration import PenetrationMeter

from cli_inputs import call  # noqa: E402
from numba_cache import seed_cache_without  # noqa: E402


ARM = [f"a/{j}" for j in bench.ARM_JOINTS]


@pytest.fixture(scope="module")
def holding():
    """The kinematic holding run after 3 s: (run, stand qpos, hold qpos)."""
    run = KinematicHolding()
    run.run_until(3.0)
    return run, run.qpos0.copy(), run.data.qpos.copy()


def _number_or_skipped(value) -> bool:
    if isinstance(value, dict):
        return set(value) == {"skipped"} and isinstance(value["skipped"], str) and value["skipped"]
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


# ----------------------------------------------------------------------------- the whole bench


LEFT_TO_COMPILE = ("skeleton", "head_limit")
"""The modules (robots/skeleton.py, control/head_limit.py: 4 kernels, ~3 s of the ~30 s of a
cold compile here) whose kernels the suite's first-run measurement compiles: enough that the
cold run stays well above the warm one."""


def _cache_without_some_kernels(cache) -> None:
    """A numba cache with every kernel topo_nao has in numba's in-tree cache but those of the
    modules :data:`LEFT_TO_COMPILE`."""
    seed_cache_without(cache, LEFT_TO_COMPILE)


SMALLER = {"startup": partial(bench.bench_startup, repeats=1, seed_cache=_cache_without_some_kernels),
           "sweep": partial(bench.bench_sweep, runs=2, alone_repeats=1),
           "physics": partial(bench.bench_physics, repeats=1),
           "rrtconnect": partial(bench.bench_rrtconnect, budgets=replace(
               QUICK_BUDGETS, events=2, body_trials=1, body_budget_s=0.5))}
"""The sections of ``--quick`` whose counts the suite makes smaller (these tests check what the
bench writes, not how fast anything is): one process of each kind at start-up and a first
run whose numba cache lacks two modules' kernels (:func:`_cache_without_some_kernels`), a sweep of 2
runs beside 1 run alone, one run of each kind of physics, and of RRT-Connect 2 re-planning
events and one 0.5 s trial of the whole and the upper body. Every other budget and section
is ``--quick``'s (RRT-Connect's two constrained trials too: at 2 s the constrained
whole-body problem is solved in some trials and not others, and a solved one is checked)."""


@pytest.fixture(scope="module")
def quick_result(tmp_path_factory):
    """``topo-nao bench --quick --json PATH`` in this process (``cli.main``; its sections'
    processes are fresh ones), with :data:`SMALLER`: (the JSON, stdout)."""
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    with pytest.MonkeyPatch.context() as mp:
        for name, section in SMALLER.items():
            assert name in bench.SECTIONS, name
            mp.setitem(bench.SECTIONS, name, section)
        code, stdout, stderr = call("bench", "--quick", "--json", str(path))
    assert code == 0, stderr[-4000:]
    return json.loads(path.read_text()), stdout


@pytest.mark.slow
def test_quick_bench_writes_the_keys(quick_result):
    result, stdout = quick_result
    for key in ("control_frame_ms", "paper_ms", "parts_ms", "ratios", "rrtconnect", "realtime_factor",
                "machine", "targets", "sections", "date", "command"):
        assert key in result, key
    assert result["paper_ms"] == 31
    assert result["quick"] is True
    for k in ("median", "p95"):
        assert _number_or_skipped(result["control_frame_ms"][k])
    assert set(result["parts_ms"]) >= {"skeleton", "topology", "writhe", "qp"}
    for part in result["parts_ms"].values():
        assert _number_or_skipped(part["median"]) and _number_or_skipped(part["p95"])
    for k in ("control_frame_vs_mink", "rrtconnect_reach_vs_controller", "rrtconnect_replan_vs_frame",
              "writhe_vs_topoly"):
        assert _number_or_skipped(result["ratios"][k]), (k, result["ratios"][k])
    assert "whole_body_constrained" in result["sections"]["rrtconnect"]
    wbc = result["sections"]["rrtconnect"]["whole_body_constrained"]
    assert wbc["dof"] == 31 and wbc["start_valid"] and 0.0 <= wbc["success_rate"] <= 1.0
    assert wbc["median_ms"] is None or wbc["median_ms"] > 0
    assert wbc["space"] == "ProjectedStateSpace"
    assert result["sections"]["physics"]["with_recording"]["runs"] == 1  # SMALLER's count
    assert result["sections"]["rrtconnect"]["whole_body_constrained_atlas"]["space"] == "AtlasStateSpace"
    for entry in (wbc, result["sections"]["rrtconnect"]["whole_body_constrained_atlas"]):
        if entry["success_rate"]:  # a solution is on the manifold and valid, checked outside OMPL
            assert entry["solutions_all_states_valid"] and entry["solutions_max_feet_residual"] < 1e-3
    for k in ("reach", "replan", "whole_body", "whole_body_constrained"):
        entry = result["rrtconnect"][k]
        if set(entry) == {"skipped"}:
            continue
        assert _number_or_skipped(entry["success_rate"]) and _number_or_skipped(entry["median_ms"])
    for k in ("with_recording", "without_recording"):
        assert _number_or_skipped(result["realtime_factor"][k])
    m = result["machine"]
    assert m["cpu"] and m["cores"] >= 1 and "mujoco" in m["versions"]
    assert not [n for n, s in result["sections"].items() if "error" in s]
    assert "| Control frame, holding" in stdout


@pytest.mark.slow
def test_quick_bench_scaling_section(quick_result, tmp_path):
    """sections.scaling: segments ×1/×2/×4 and 1/2/4 pairs, a table, exponents, the plot."""
    result, stdout = quick_result
    sc = result["sections"]["scaling"]
    assert [v["skeleton_subdivide"] for v in sc["segments"]] == [1, 2, 4]
    assert [v["pairs"] for v in sc["pairs"]] == [1, 2, 4]
    seg = [v["mean_segments_per_path"] for v in sc["segments"]]
    assert seg[1] == 2 * seg[0] and seg[2] == 4 * seg[0]  # subdivision multiplies every path
    entries = [v["writhe_entries"] for v in sc["pairs"]]
    assert entries[0] < entries[1] < entries[2]
    for v in sc["segments"] + sc["pairs"]:
        assert v["frames"] > 0 and v["control_frame_ms"]["median"] > 0 and v["status"] == "completed"
    assert len(sc["table"]) == 5 and len(sc["table"][0]) == len(sc["table_columns"])
    for key in ("segments", "pairs"):
        assert _number_or_skipped(sc["exponent"][key])
    assert os.path.getsize(sc["plot"]) > 1000 and sc["plot"].endswith("_scaling.png")
    assert "| Scaling:" in stdout


@pytest.mark.slow
def test_quick_bench_startup_section(quick_result):
    """sections.startup: fresh processes; the first run on a numba cache without one module's
    kernels compiles them (a warm cache would report none), and the warm tiny run costs more than the
    interpreter's start and less than the cold run."""
    result, stdout = quick_result
    st = result["sections"]["startup"]
    # one sample each: `python -c pass` against `topo-nao --help` is an order of wall times ~0.03 s
    # apart since the bytecode is read (a loaded CI host read 0.14 s against 0.11 s), so the test
    # checks that the reported ratio is the two measured times', not their order (the bench's job)
    assert st["repeats"] == 1 and 0 < st["python_start_s"] and 0 < st["cli_help_s"] <= st["list_s"] * 1.5
    assert st["cli_help_vs_python_start"] == round(st["cli_help_s"] / st["python_start_s"], 2)
    assert st["first_run_kernels"] > 0 and 0 < st["first_run_compile_s"] < st["first_run_wall_s"]
    assert st["first_run_kernels"] < 10  # the seeded cache was found: only the two modules' kernels compiled
    assert st["python_start_s"] < st["tiny_run_s"] < st["first_run_wall_s"]
    assert st["cli_help_s"] < st["validate_s"] < st["tiny_run_s"]  # validate: the file alone, no scene
    for name in ("cli_help_s", "validate_s", "first_run_compile_s", "tiny_run_s"):
        assert result["targets"][name]["value"] == st[name], name
    assert "| Start-up: `topo-nao --help`" in stdout and "| First run on an empty numba cache" in stdout
    assert "| Start-up: `topo-nao validate holding`" in stdout
    assert st["pycache_prefix"] == os.environ.get("PYTHONPYCACHEPREFIX")


_SOURCES_COMPILED = """
import importlib._bootstrap_external as external
compiled = []
to_code = external.SourceLoader.source_to_code
def counted(self, data, path, **kw):
    compiled.append(path)
    return to_code(self, data, path, **kw)
external.SourceLoader.source_to_code = counted
import topo_nao.app.run, topo_nao.app.cli
print(sum("topo_nao" in str(p) for p in compiled))
"""


@pytest.mark.slow
def test_the_startup_bench_s_processes_read_bytecode_though_the_host_asks_for_none(tmp_path):
    """Under ``PYTHONDONTWRITEBYTECODE`` the startup bench's processes
    (:func:`~topo_nao.bench.startup.bytecode_env`) write their bytecode outside the tree, and
    the second process that imports what a run imports compiles none of topo-nao's modules
    from source (each did: ~0.1 s a run); without it their environment is unchanged."""
    import subprocess
    import sys

    from topo_nao.bench.startup import bytecode_env

    plain = {k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
    assert bytecode_env(plain) == plain
    env = bytecode_env({**plain, "PYTHONDONTWRITEBYTECODE": "1", "PYTHONPYCACHEPREFIX": str(tmp_path)})
    assert "PYTHONDONTWRITEBYTECODE" not in env and env["PYTHONPYCACHEPREFIX"] == str(tmp_path)
    assert bytecode_env({**plain, "PYTHONDONTWRITEBYTECODE": "1"})["PYTHONPYCACHEPREFIX"].endswith(
        f"topo-nao-pycache-{os.getuid()}")
    counts = []
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", _SOURCES_COMPILED], env=env, capture_output=True, text=True,
                             timeout=300)
        assert out.returncode == 0, out.stderr[-500:]
        counts.append(int(out.stdout))
    assert counts[0] > 50 and counts[1] == 0, counts
    assert len([p for p in tmp_path.rglob("*.pyc") if "topo_nao" in p.parts]) == counts[0]  # written there


@pytest.mark.slow
def test_quick_bench_sweep_section(quick_result):
    """sections.sweep: every run of the small sweep finished; its rate against a process per
    run is the ratio of the two measured rates."""
    result, stdout = quick_result
    sw = result["sections"]["sweep"]
    assert sw["runs"] == sw["finished"] == 2 and sw["workers"] == 1 and sw["process_per_run"]["runs"] == 1
    # the rates are rounded to 0.01, the wall times to 0.001 s
    assert sw["runs_per_core_minute"] == pytest.approx(2 / (sw["sweep_wall_s"] / 60), rel=1e-3, abs=0.006)
    alone = sw["process_per_run"]
    assert alone["runs_per_core_minute"] == pytest.approx(60 / alone["run_wall_s"], rel=1e-3, abs=0.006)
    assert sw["vs_process_per_run"] == pytest.approx(sw["runs_per_core_minute"] / alone["runs_per_core_minute"],
                                                     rel=1e-2)
    assert result["targets"]["sweep_vs_process_per_run"]["value"] == sw["vs_process_per_run"]
    assert "| Sweep of 2 holding runs" in stdout


@pytest.mark.slow
def test_quick_bench_observers_section(quick_result):
    """sections.observers: the frame split into controller, physics and each observer."""
    ob = quick_result[0]["sections"]["observers"]
    pf = ob["per_frame_ms"]
    for key in ("controller", "physics", "observe", "penetration", "balance", "neck", "observed_writhe", "rest"):
        assert pf[key] > 0, key
    assert pf["controller"] + pf["physics"] + pf["observe"] < ob["frame_ms"]  # parts of the frame
    assert 0 < ob["observe_fraction"] < 1 and ob["realtime_factor"] > 0
    # the stall diagnosis timed on both kinds of hold-window frame (the quick run's window:
    # 1-2 s), its average against the median control frame
    plain, solving = ob["diagnosis_ms_plain_and_solving_frame"]
    assert 0 < plain < solving and plain <= ob["diagnosis_ms_per_window_frame"] <= solving
    assert 0 < ob["diagnosis_fraction_of_control"] < 0.5
    # the physics of 1 in 5 frames replayed alone: the same steps as in the run, bit for bit
    ph = ob["physics_in_run_vs_alone"]
    assert ph["same_physics"] is True and ph["frames"] >= 5
    assert min(ph["in_run_ms"], ph["alone_hot_ms"], ph["alone_after_cache_sweep_ms"], ph["alone_mj_step_only_ms"]) > 0


def test_fit_exponent_recovers_a_power_law():
    x = [7.0, 14.0, 28.0]
    assert scaling._fit_exponent(x, [0.5 * v ** 1.5 for v in x]) == pytest.approx(1.5, abs=1e-3)
    assert scaling._fit_exponent([3.0, 3.0], [1.0, 2.0]) is None  # one distinct x: no slope


def test_missing_peers_are_skipped_with_a_reason():
    summary = bench.compose({"topology": {"writhe_numba": {"median_us": 20.0}, "topoly": {"skipped": "no topoly"}},
                             "control_frame": {"control_frame_ms": {"median": 0.5, "p95": 2.0},
                                               "parts_ms": {k: {"median": 0.1, "p95": 0.2} for k in ("skeleton", "topology", "writhe", "qp")}},
                             "mink": {"skipped": "no mink"}, "rrtconnect": {"skipped": "ompl not importable"},
                             "physics": {"without_recording": {"realtime_factor": 6.0}, "with_recording": {"realtime_factor": 3.0}}})
    assert summary["ratios"]["writhe_vs_topoly"] == {"skipped": "no topoly"}
    assert summary["ratios"]["control_frame_vs_mink"] == {"skipped": "no mink"}
    assert summary["rrtconnect"]["reach"] == {"skipped": "ompl not importable"}
    assert summary["ratios"]["rrtconnect_replan_vs_frame"] == {"skipped": "ompl not importable"}
    assert summary["realtime_factor"] == {"with_recording": 3.0, "without_recording": 6.0}
    assert summary["targets"]["control_frame_ms"]["met"] is True  # 0.5 ms <= 0.6
    assert summary["targets"]["control_frame_vs_mink"]["met"] is None
    assert summary["targets"]["realtime_factor_without_recording"]["met"] is False  # 6 < 12
    assert summary["targets"]["realtime_factor_with_recording"] == {"target": ">= 10", "value": 3.0, "met": False}


# ----------------------------------------------------------------------------- validity checker


def test_validity_checker_free_and_colliding(holding):
    run, stand, hold = holding
    m = run.model
    checker = bench.RobotValidityChecker(m, ARM, stand)
    assert checker.is_valid(checker.values(stand))  # upright, arms at the sides
    forward = checker.values(stand)
    forward[ARM.index("a/LShoulderPitch")] = forward[ARM.index("a/RShoulderPitch")] = 0.0
    assert not checker.is_valid(forward)  # arms straight forward: into b, 17 cm ahead
    assert checker.min_distance(forward) < 0
    # The left hand folded into a's own chest: free of b, but a self collision.
    folded = checker.values(stand)
    folded[:4] = [1.0, -0.3, 1.0, -1.5]
    partner_only = bench.RobotValidityChecker(m, ARM, stand, self_collision=False)
    assert partner_only.is_valid(folded)
    assert not checker.is_valid(folded)
    # The controller's holding posture (it keeps ≥ 5 mm, softly) is close to free.
    checker.set_background(hold)
    assert checker.min_distance(checker.values(hold)) > -0.002


def test_validity_checker_agrees_with_the_penetration_meter(holding):
    """Robot–robot validity equals 'no a–b penetration' as observe.penetration.PenetrationMeter sees it."""
    run, stand, _ = holding
    checker = bench.RobotValidityChecker(run.model, ARM, stand, self_collision=False)
    meter = PenetrationMeter(run.model, "a", "b")
    rng = np.random.default_rng(3)
    invalid = 0
    for _ in range(150):
        x = rng.uniform(checker.lower, checker.upper)
        valid = checker.is_valid(x)
        _, closest = meter.measure(checker.configure(x))
        assert valid == (closest > 0), x
        invalid += not valid
    assert 0 < invalid < 150


def test_balance_validity(holding):
    run, stand, _ = holding
    m = run.model
    joints = robot_joints(m, "a", legs=True)
    assert len(joints) == 25 and "a/RHipYawPitch" not in joints
    wb = bench.RobotValidityChecker(m, joints, stand, balance=True)
    s = wb.values(stand)
    assert wb.is_valid(s)
    shift, angle, margin = wb.balance_margins()
    assert shift < 1e-9 and angle < 1e-6 and margin > 0.01
    knee = s.copy()
    knee[joints.index("a/LKneePitch")] += 0.2  # torso fixed: the left foot lifts off its pose
    assert not wb.is_valid(knee)
    assert wb.balance_margins()[0] > 0.005
    strict = bench.RobotValidityChecker(m, joints, stand, balance=True, com_margin=0.5)
    assert not strict.is_valid(s)  # no CoM is 50 cm inside a Nao's feet


def test_hold_writhe_probe_matches_the_controller(holding):
    run, _, hold = holding
    probe = bench.HoldWritheProbe(run.model)
    checker = bench.RobotValidityChecker(run.model, ARM, hold)
    measured = run.sim.controller.measure(hold)["hold"].actual.writhe
    assert probe(checker.configure(checker.values(hold))) == pytest.approx(measured, abs=1e-9)


# ----------------------------------------------------------------------------- goal region, planner


def test_topological_goal_region(holding):
    pytest.importorskip("ompl")
    ob, og, _ = ompl_modules()
    run, stand, hold = holding
    checker = bench.RobotValidityChecker(run.model, ARM, stand)
    checker.set_background(hold)
    probe = bench.HoldWritheProbe(run.model)
    n = checker.dimension
    space = bench.state_space(checker)
    ss = og.SimpleSetup(space)
    deadline = [float("inf")]
    goal = topological_goal(ss.getSpaceInformation(), checker, probe, 0.4, np.random.default_rng(0), deadline)
    state = space.allocState()

    def put(values):
        for i, v in enumerate(values):
            state[i] = float(v)

    w_stand = probe(checker.configure(checker.values(stand)))
    w_hold = probe(checker.configure(checker.values(hold)))
    assert abs(w_stand) < 0.4 <= abs(w_hold)
    put(checker.values(stand))
    assert goal.distanceGoal(state) == pytest.approx(0.4 - abs(w_stand), abs=1e-9)
    assert not goal.isSatisfied(state)
    put(checker.values(hold))
    assert goal.distanceGoal(state) == 0.0 and goal.isSatisfied(state)
    for _ in range(5):  # samples pass the threshold (validity is OMPL's to check)
        goal.sampleGoal(state)
        values = np.array([state[i] for i in range(n)])
        if np.all(values <= checker.upper):
            assert abs(probe(checker.configure(values))) >= 0.4
    assert goal.hits >= 1
    deadline[0] = 0.0  # past: the sampler gives up with a state outside the bounds (skipped)
    goal.sampleGoal(state)
    assert all(state[i] > checker.upper[i] for i in range(n))


def test_rrtconnect_solves_a_short_query(holding):
    pytest.importorskip("ompl")
    run, stand, hold = holding
    checker = bench.RobotValidityChecker(run.model, ARM, stand)
    start = checker.values(stand)
    goal = start.copy()
    goal[ARM.index("a/LShoulderRoll")] += 0.3  # the left arm a little outward, away from b
    assert checker.is_valid(goal)
    r = bench.plan_rrtconnect(checker, start, goal, 2.0)
    assert r["solved"] and r["waypoints"] >= 2 and r["checks"] > 0
    blocked = start.copy()
    blocked[ARM.index("a/LShoulderPitch")] = blocked[ARM.index("a/RShoulderPitch")] = 0.0  # into b
    assert not bench.plan_rrtconnect(checker, start, blocked, 0.2)["solved"]


def test_feet_planted_constraint_projects_onto_a_crouch(holding):
    """The constrained whole-body space: bent knees lift the soles off their poses; OMPL's
    projection (with the analytic Jacobian) moves base, hips and ankles to put them back,
    balanced, knees still bent: a crouch, which a torso fixed in the world cannot reach."""
    pytest.importorskip("ompl")
    run, stand, _ = holding
    m = run.model
    joints = robot_joints(m, "a", True)
    checker = bench.FloatingBaseChecker(m, joints, stand, balance=True)
    x0 = checker.values(stand)
    assert checker.dimension == 31 and checker.is_valid(x0)
    assert np.abs(checker.feet_residual(x0)).max() < 1e-12
    x = x0.copy()
    knees = [6 + joints.index(f"a/{s}KneePitch") for s in "LR"]
    x[knees] += 0.4
    assert np.abs(checker.feet_residual(x)).max() > 0.01 and not checker.is_valid(x)
    constraint = feet_constraint(checker)
    x = np.ascontiguousarray(x)
    assert constraint.project(x)
    assert np.abs(checker.feet_residual(x)).max() < 1e-4 and checker.is_valid(x)
    assert np.all(x[knees] - x0[knees] > 0.15) and x[2] < -0.002  # crouched: knees bent, base lower
    # the Jacobian against central differences on the manifold (exact there)
    J = checker.feet_jacobian(x)
    fd = np.empty_like(J)
    for i in range(len(x)):
        e = np.zeros(len(x))
        e[i] = 1e-6
        fd[:, i] = (checker.feet_residual(x + e) - checker.feet_residual(x - e)) / 2e-6
    np.testing.assert_allclose(J, fd, atol=1e-4)


@pytest.mark.slow
def test_quick_bench_solver_table(quick_result):
    """sections.qp_solvers: the controller's recorded frames solved by every installed solver
    (proxqp at least, through qpsolvers) and ProxQP's call variants, each with a time and its
    largest difference from the controller's Δq."""
    result, _ = quick_result
    section = result["sections"]["qp_solvers"]
    table = section["solvers"]
    assert table["frames"] > 0 and "proxqp" in table["solvers"]
    for entry in table["solvers"].values():
        assert {"median_ms", "max_dq_diff"} <= set(entry)
    assert section["proxqp_settings"]


def test_ratio_to_mink_is_the_interleaved_one():
    """The mink ratio (and its target) come from the frames timed interleaved with mink's,
    not from the two sections' medians measured seconds apart."""
    frame = {"control_frame_ms": {"median": 0.5, "p95": 0.6},
             "parts_ms": {k: {"median": 0.1, "p95": 0.2} for k in ("skeleton", "topology", "writhe", "qp")}}
    mink = {"proxqp": {"median": 0.25}, "daqp": {"median": 0.2},
            "interleaved": {"controller_ms": {"median": 0.4}, "ratio_vs_proxqp": 0.8, "ratio_vs_daqp": 1.25}}
    summary = bench.compose({"control_frame": frame, "mink": mink})
    assert summary["ratios"]["control_frame_vs_mink"] == 0.8  # not 0.5 / 0.25 = 2
    assert summary["ratios"]["control_frame_vs_mink_daqp"] == 1.25
    assert summary["targets"]["control_frame_vs_mink"] == {"target": "<= 1", "value": 0.8, "met": True}
    del mink["interleaved"]
    assert bench.compose({"control_frame": frame, "mink": mink})["ratios"]["control_frame_vs_mink"] == 2.0


@pytest.mark.slow
def test_quick_bench_env_section(quick_result):
    result, stdout = quick_result
    env = result["sections"]["env"]
    if "skipped" in env:
        assert not os.environ.get("CI"), f"CI installs the gym extra: {env['skipped']}"
        assert "gymnasium" in env["skipped"]
        return
    for key in ("env_step_ms", "frame_ms", "run_step_ms"):
        assert _number_or_skipped(env[key]["median"]) and _number_or_skipped(env[key]["p95"])
    assert env["steps"] == 50 and env["episodes"] == 1
    assert env["ratio_vs_run_step"] == pytest.approx(env["env_step_ms"]["median"] / env["run_step_ms"]["median"], rel=1e-2)
    assert result["targets"]["env_step_vs_run_step"]["target"] == "<= 1.3"
    assert "Gymnasium step" in stdout


@pytest.mark.slow
def test_the_sweep_section_counts_its_runs_as_finished_though_too_short_to_judge(tmp_path):
    """The bench's sweep runs holding for 1 s, short of its hold window: the sweep reports
    those runs 'not judged' (not in summary.json's finished, the success rate's count), but
    they ran, and the section's finished and rate count both of them, per the one worker."""
    from topo_nao.bench.sweeps import bench_sweep

    sw = bench_sweep(runs=2, alone_repeats=1)
    assert (sw["runs"], sw["finished"], sw["workers"]) == (2, 2, 1), sw
    assert sw["runs_per_core_minute"] == pytest.approx(2 / (sw["sweep_wall_s"] / 60), rel=1e-3, abs=0.006)


def _stop_at_first_frame(monkeypatch, signum):
    """Send ``signum`` to this process at the next run's first physics step (its run then
    stops by itself at the frame's end, status aborted)."""
    import signal

    from topo_nao.sim.simulation import Simulation

    advance = Simulation.advance
    sent = []

    def advance_and_signal(self, *args, **kwargs):
        if not sent:
            sent.append(signum)
            signal.raise_signal(signum)
        return advance(self, *args, **kwargs)

    monkeypatch.setattr(Simulation, "advance", advance_and_signal)


def test_a_stop_signal_stops_the_bench_not_only_its_run(monkeypatch, tmp_path):
    """SIGTERM (or Ctrl-C) while the bench ran a scenario used to stop only that run: the bench
    went on for minutes, wrote its JSON (aborted runs in it) and exited 0. Now it stops: exit 3,
    one line, no JSON."""
    import signal

    from topo_nao.bench.holding import holding_state

    holding_state(0.2)  # the physics section's held state, cached: its own run is not the one stopped
    monkeypatch.setattr(bench.physics, "holding_state", lambda t: holding_state(0.2))
    monkeypatch.setattr(bench, "SECTIONS", {"topology": lambda quick: {}, "physics": bench.bench_physics,
                                            "after": lambda quick: pytest.fail("the bench went on")})
    _stop_at_first_frame(monkeypatch, signal.SIGTERM)
    path = tmp_path / "bq.json"
    code, stdout, err = call("bench", "--quick", "--json", path)
    assert code == 3 and err.splitlines()[-1] == ("topo-nao bench: stopped by SIGTERM: the bench did not finish; no "
                                                  "JSON, table or plot written"), err
    assert stdout == "" and not path.exists()


@pytest.mark.parametrize("signum", ["SIGINT", "SIGTERM"])
def test_a_stop_signal_in_a_bench_run_raises_it(signum, monkeypatch):
    """The sections that run a Simulation themselves (the held states, observers, scaling,
    RRT-Connect's moving partner) raise the signal that stopped it."""
    import signal

    from topo_nao.bench.holding import holding_state
    from topo_nao.sim.stop_signals import Stopped

    _stop_at_first_frame(monkeypatch, getattr(signal, signum))
    with pytest.raises(KeyboardInterrupt) as stopped:
        holding_state(0.14)
    assert isinstance(stopped.value, Stopped) and stopped.value.signum == getattr(signal, signum)
