"""Every input ends in a clear exit (0, 1, 2 or 3), never a traceback.

One test (or parametrised group) per class of bad input, then property-based fuzz tests
that mutate the built-in scenarios and check the exit-code rule.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import threading
from pathlib import Path

import pytest

from topo_nao.errors import OutputError
from topo_nao.app.outputs import timestamped_dir
from topo_nao.sim.stop_signals import stop_deferred
from topo_nao.scenario import MAX_FRAMES, MAX_SUBSTEPS, builtin_scenarios, load_scenario, load_yaml, parse_scenario
from topo_nao.sim.drives import RawJointLine
from topo_nao.sim.simulation import Simulation

from cli_inputs import FUZZ_FIXED, FUZZ_SCALE, HOLDING, _dump, assert_exit_2, call, holding, mutate, write  # noqa: E402


def test_unexpected_exception_during_a_run_is_exit_3_with_error_log(tmp_path, monkeypatch):
    def broken(self, *args, **kwargs):
        raise ZeroDivisionError("injected")

    monkeypatch.setattr(Simulation, "run", broken)
    out = tmp_path / "run"
    code, stdout, err = call("run", "holding", "--duration", "0.1", "--no-recording", "--out", out)
    assert code == 3
    # on a cold numba cache (CI's first runs) the compile notice comes first: not the error's lines
    lines = [line for line in err.replace("\r", "\n").splitlines() if line.strip("\x1b[K ") and "numba kernel" not in line]
    assert "Traceback" not in stdout + err and len(lines) == 1, err
    assert "ZeroDivisionError: injected" in lines[0] and str(out / "error.log") in lines[0]
    assert "Traceback" in (out / "error.log").read_text() and "ZeroDivisionError" in (out / "error.log").read_text()
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "aborted" and "ZeroDivisionError: injected" in metrics["reason"]
    assert metrics["success"] is False


def test_unexpected_exception_before_a_run_is_exit_3_one_line(tmp_path, monkeypatch):
    import topo_nao.scenario

    def broken(*args, **kwargs):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(topo_nao.scenario, "load_scenario", broken)
    monkeypatch.setattr(topo_nao.scenario, "builtin_scenarios", broken)  # `list` reads the built-ins' YAML only
    monkeypatch.chdir(tmp_path)
    for argv in (("run", "holding", "--no-recording"), ("validate", "holding")):  # (list reads no scenario)
        code, stdout, err = call(*argv)
        assert code == 3, (argv, err)
        assert "Traceback" not in stdout + err and len(err.splitlines()) == 1, err
        assert "RuntimeError: boom\\nsecond line" in err
    assert list(tmp_path.iterdir()) == []  # nothing written


@pytest.mark.parametrize("argv", [
    ("run", "holding", "--seed", "-3"), ("run", "holding", "--seed", "9" * 5000), ("run", "holding", "--duration", "nan"),
    ("run", "holding", "--mode", "fast"), ("batch", "sweep-holding", "--workers", "0"), ("frobnicate",), ("run",),
    ("run", "no-such-scenario"), ("batch", "no-such-sweep"), ("validate", "a\nb.yaml"), ("validate", "x" * 5000),
    ("batch", "x" * 5000), ("run", "holding", "--out", "x" * 5000), ("bench", "--json", "/proc"),
    ("bench", "--quick", "--plot", "p.txt"), ("bench", "--quick", "--plot", "/dev/null/x.png"),
    # abbreviated flags: --vid ran the run without the OpenGL its --video needs, then failed after it
    ("run", "holding", "--vid", "v.gif", "--duration", "0.1"), ("run", "holding", "--no-rec", "--duration", "0.1"),
])
def test_bad_flags_and_names_are_one_line_exit_2(argv):
    code, out, err = call(*argv)
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in out + err, err


@pytest.mark.parametrize("command", ["export", "render", "plot"])
def test_a_scenario_name_where_a_run_directory_belongs_says_what_is_asked(command, tmp_path, monkeypatch):
    """``topo-nao export holding`` (a built-in's name, not a run's folder): one line naming the
    argument and saying what a run directory is; a folder without scenario.yaml is asked about."""
    monkeypatch.chdir(tmp_path)
    code, out, err = call(command, "holding")
    assert code == 2 and err.strip() == ("holding: (directory): missing (a run's directory: `topo-nao run` "
                                         "writes one under runs/, or where --out says)"), err
    (tmp_path / "empty").mkdir()
    code, out, err = call(command, str(tmp_path / "empty"))
    assert code == 2 and err.strip() == f"{tmp_path / 'empty' / 'scenario.yaml'}: (file): missing (is " \
                                        f"{tmp_path / 'empty'} a run directory?)", err


LAUGHS = "".join(f"l{k}: &l{k} [{', '.join([f'*l{k - 1}'] * 9)}]\n" for k in range(1, 8))


@pytest.mark.parametrize("content, problem", [
    (b"name: caf\xe9\nduration: 1\nrobots: {a: {}}\n", "not UTF-8"),
    ("duration: 1\nrobots: {a: {}}\ndescription: " + "[" * 2000 + "]" * 2000 + "\n", "nested deeper"),
    ("duration: 1\nduration: 2\nrobots: {a: {}}\n", "given twice"),
    ("duration: 1\nrobots: {a: {}}\ndescription: &x [*x]\n", "inside its own anchor"),
    ("duration: 1\nrobots: {a: {}}\nl0: &l0 [x, x, x, x, x, x, x, x, x]\n" + LAUGHS, "values once aliases are expanded"),
    ("duration: 1\nrobots: {a: {}}\nseed: " + "9" * 400 + "\n", "too large"),
    ("duration: 1\nrobots: {a: {}}\nseed: " + "9" * 5000 + "\n", "cannot be read"),
    ("duration: 1.0e+400\nrobots: {a: {}}\n", "finite"),
    ("duration: 1\nrobots: {a: {}}\n\"bad\\nkey\\u2028x\": 1\n", "bad\\nkey\\u2028x: unknown key"),
    ("duration: 1\nrobots: {a: {}}\ndescription: '" + "x" * (1 << 20) + "'\n", "larger than"),
    ("duration: !!python/object:os.system {}\nrobots: {a: {}}\n", "invalid YAML"),
    ("[1, 2\n", "invalid YAML"),
])
def test_bad_yaml_is_one_line_exit_2(tmp_path, content, problem):
    path = write(tmp_path / "bad.yaml", content)
    lines = assert_exit_2(*call("validate", path)[::2], str(path), "bad.yaml")
    assert len(lines) == 1 and problem in lines[0], lines


def test_merge_keys_are_not_duplicates(tmp_path):
    path = write(tmp_path / "merge.yaml", "duration: 0.1\nrobots:\n  a: &r {x: 0.0}\n  b: {<<: *r, x: 0.17, controlled: false}\n")
    assert call("validate", path)[0] == 0


@pytest.mark.parametrize("changes, problem", [
    (dict(name="../../x"), "name: '../../x' is not a plain name"),
    (dict(name="/abs"), "not a plain name"),
    (dict(name="a/b"), "not a plain name"),
    (dict(name=".."), "not a plain name"),
    (dict(pairs__0__name="ho/ld"), "pairs[0].name: 'ho/ld' is not a plain name"),
    (dict(pairs__0__schedule=[{"time": 0.5, "from_current": True},
                              {"time": 3.0, "writhe": -0.45, "center": [0.5, 0.3], "density": 0.6}]),
     "pairs[0].schedule[0].time: a first keyframe with from_current must be at time 0"),
    (dict(robots__a__controlled=False), "robots: no robot is controlled"),
    (dict(physics_dt=1e-320), "physics_dt: 1e-320 is out of range"),
    (dict(physics_dt=1e-5, control_dt=0.5), f"at most {MAX_SUBSTEPS} per control frame"),
    (dict(duration=3600.0, control_dt=0.002), f"at most {MAX_FRAMES}"),
    (dict(seed=2**40), "seed: 1099511627776 is out of range"),
    (dict(seed=10**30), "seed: an integer of 31 digits is too large"),
    (dict(robots__b__x=1e6), "robots.b.x: 1000000.0 is out of range"),
    (dict(robots__a__joints={"LShoulderPitch": 10.0}), "robots.a.joints.LShoulderPitch: 10.0 is out of range"),
    (dict(robots__a__joints={"LHipYawPitch": -0.1, "RHipYawPitch": 0.1}),
     "robots.a.joints.RHipYawPitch: 0.1 differs from LHipYawPitch (-0.1); one motor drives both"),
    (dict(robots__a__motion_cost=1e300), "robots.a.motion_cost: 1e+300 is out of range"),
    (dict(controller={"writhe_weight": 1e300}), "controller.writhe_weight: 1e+300 is out of range"),
    (dict(targets=[{"site": "a/l_hand_tip", "position": [0, 0, 1e9]}]), "targets[0].position[2]: 1000000000.0 is out of range"),
    (dict(recording={"every": 10**9}), "recording.every: 1000000000 is out of range"),
    (dict(pairs=HOLDING["pairs"] * 17), "pairs: 17 entries; at most 16"),
    (dict(pairs__0__schedule=[{"time": 0.0, "from_current": True}] * 1001), "pairs[0].schedule: 1001 entries; at most 1000"),
])
def test_what_running_needs_is_checked_by_validate(tmp_path, changes, problem):
    path = write(tmp_path / "s.yaml", holding(**changes))
    lines = assert_exit_2(*call("validate", path)[::2], str(path))
    assert any(problem in line for line in lines), lines


def test_partner_motion_of_a_follower_or_ball_joint_is_rejected(tmp_path):
    data = holding(partner_motion={"b": [{"joint": "RHipYawPitch", "amplitude": 0.1, "period": 2.0}]})
    path = write(tmp_path / "p.yaml", data)
    lines = assert_exit_2(*call("validate", path)[::2], str(path))
    assert lines == [f"{path}: partner_motion.b[0].joint: RHipYawPitch follows LHipYawPitch (one motor drives both); "
                     "script LHipYawPitch"]
    strands = load_yaml(builtin_scenarios()["strands"])
    strands["robots"]["a"]["joints"] = {"j2": 0.3}
    path = write(tmp_path / "st.yaml", strands)
    lines = assert_exit_2(*call("validate", path)[::2], str(path))
    assert f"{path}: robots.a.joints.j2: a ball joint of model strand" in lines[0]


def test_one_hip_yaw_pitch_sets_both_and_the_run_starts(tmp_path):
    """LHipYawPitch alone (the issue's crash) sets RHipYawPitch too, and the scene builds."""
    sc = parse_scenario(holding(robots__a__joints={"LHipYawPitch": -0.05}), file="h.yaml")
    assert sc.robot("a").joints == {"LHipYawPitch": -0.05, "RHipYawPitch": -0.05}
    sc = parse_scenario(holding(robots__a__joints={"RHipYawPitch": -0.05}), file="h.yaml")
    assert sc.robot("a").joints == {"LHipYawPitch": -0.05, "RHipYawPitch": -0.05}
    sim = Simulation(sc)
    q = {n: sim.qpos0[sim.model.joint(f"a/{n}").qposadr[0]] for n in ("LHipYawPitch", "RHipYawPitch")}
    assert q == pytest.approx({"LHipYawPitch": -0.05, "RHipYawPitch": -0.05})


def test_large_seed_flag_is_exit_2_and_writes_nothing(tmp_path):
    """A value a flag gave is blamed on the flag (it was on the file: 'holding.yaml: seed: …')."""
    out = tmp_path / "run"
    code, _, err = call("run", "holding", "--seed", str(2**70), "--out", out, "--no-recording")
    assert_exit_2(code, err, "--seed")
    assert not out.exists()
    code, _, err = call("run", "holding", "--duration", "1e9", "--out", out, "--no-recording")
    assert assert_exit_2(code, err, "--duration") == ["--duration: 1000000000.0 is out of range; allowed: > 0.0 and "
                                                      "<= 3600.0"]
    assert not out.exists()


def test_run_directories_are_created_exclusively(tmp_path):
    made: list[Path] = []
    threads = [threading.Thread(target=lambda: made.append(timestamped_dir("same", tmp_path))) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(made)) == 8 and all(p.is_dir() and p.parent == tmp_path for p in made)


@pytest.mark.parametrize("name", ["../x", "/abs", "a/b", "..", ".hidden", "a\nb", ""])
def test_names_cannot_leave_the_output_root(tmp_path, name):
    with pytest.raises(OutputError):
        timestamped_dir(name, tmp_path / "runs")
    assert not (tmp_path / "x").exists() and not Path("/abs").exists()


def test_out_that_is_a_file_or_cannot_be_made_is_exit_2(tmp_path):
    existing = write(tmp_path / "file", "keep me")
    for out in (existing, existing / "sub", Path("/proc/topo-nao-cannot-write")):
        code, _, err = call("run", "holding", "--duration", "0.1", "--no-recording", "--out", out)
        assert code == 2 and len(err.splitlines()) == 1 and err.startswith(f"topo-nao: {out}: --out:"), err
    assert existing.read_text() == "keep me"
    code, _, err = call("batch", "sweep-holding", "--out", existing, "--quiet")
    assert code == 2 and err.startswith(f"topo-nao: {existing}: --out: exists and is not a directory"), err


def test_an_empty_out_is_exit_2_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for argv in (("run", "holding", "--duration", "0.1"), ("batch", "sweep-holding"), ("dry-run", "holding")):
        code, _, err = call(*argv, "--out", "")
        assert code == 2 and len(err.splitlines()) == 1 and "--out: expected a directory, got an empty path" in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_run_into_an_earlier_runs_directory_replaces_its_outputs(tmp_path):
    """A run written where another was leaves none of the earlier run's files (its recording,
    variants, plot) beside its own, says so, and leaves other files alone; a sweep's
    directory is refused for a run, and a run's directory for a sweep."""
    out = tmp_path / "run"
    code, _, _ = call("run", "morphology", "--duration", "0.3", "--out", out)
    assert code in (0, 1) and (out / "recording.rrd").is_file() and (out / "variants").is_dir()
    write(out / "figure.png", "an old figure")
    write(out / "notes.txt", "the user's own")
    code, _, err = call("run", "strands", "--duration", "0.3", "--no-recording", "--out", out)
    assert code in (0, 1), err
    assert sorted(p.name for p in out.iterdir()) == ["joints.csv", "metrics.json", "notes.txt", "scenario.yaml",
                                                     "timeseries.csv"]
    assert "replaced the previous run's" in err and "recording.rrd" in err and "variants" in err
    assert json.loads((out / "metrics.json").read_text())["scenario"] == "strands"
    assert load_yaml(out / "scenario.yaml")["recording"]["enabled"] is False  # --no-recording, as run
    code, _, err = call("batch", "sweep-holding", "--out", out, "--quiet")
    assert code == 2 and "holds a run's outputs" in err, err
    assert not (out / "sweep.json").exists()
    (tmp_path / "sweep").mkdir()
    sweep_dir = write(tmp_path / "sweep" / "sweep.json", "{}").parent
    code, _, err = call("run", "holding", "--duration", "0.1", "--no-recording", "--out", sweep_dir)
    assert code == 2 and len(err.splitlines()) == 1 and f"{sweep_dir}: --out: holds a sweep" in err, err
    assert sorted(p.name for p in sweep_dir.iterdir()) == ["sweep.json"]


def test_a_directory_where_a_scenario_or_sweep_file_belongs_is_named_as_one(tmp_path, monkeypatch):
    """Not "no such file": the directory is there, and is not a file; a built-in's name
    still means the built-in when a directory of that name is here."""
    for name in ("scenarios", "somedir.yaml", "holding"):
        (tmp_path / name).mkdir()
    monkeypatch.chdir(tmp_path)
    for argv, line in ((("run", "scenarios"), "scenarios: is a directory, not a scenario file"),
                       (("validate", "somedir.yaml/"), "somedir.yaml/: is a directory, not a scenario file"),
                       (("batch", "scenarios"), "scenarios: is a directory, not a sweep file")):
        code, out, err = call(*argv)
        assert code == 2 and err.strip() == line, (argv, err)
    assert call("validate", "holding")[0] == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["holding", "scenarios", "somedir.yaml"]  # nothing written


def test_resume_without_out_is_refused_before_the_sweep_starts(tmp_path, monkeypatch):
    import topo_nao.sweep.runner

    def started(*args, **kwargs):
        raise AssertionError("the sweep started")

    monkeypatch.setattr(topo_nao.sweep.runner, "expand_sweep", started)
    monkeypatch.chdir(tmp_path)
    code, out, err = call("batch", "sweep-holding", "--resume", "--quiet")
    assert code == 2 and err.strip() == "topo-nao: --resume: needs --out, the sweep's directory to finish", err
    assert list(tmp_path.iterdir()) == []  # no fresh sweep in runs/


@pytest.mark.parametrize("value, shown", [("-1", "-1"), ("0", "0"), ("-0", "0"), ("x", "'x'"), ("1.5", "'1.5'")])
def test_every_refused_worker_count_says_a_positive_integer_is_expected(value, shown):
    code, out, err = call("batch", "sweep-holding", f"--workers={value}")
    assert code == 2 and err.strip() == (f"topo-nao batch: error: argument --workers: expected a positive integer, "
                                         f"got {shown} (see topo-nao batch --help)"), err


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_stop_while_results_are_written_waits_for_them(signum):
    previous = signal.getsignal(signum)
    done = []
    with pytest.raises(KeyboardInterrupt) as stop:
        with stop_deferred():
            os.kill(os.getpid(), signum)
            done.append("written")  # reached: the interrupt waits for the block
    assert done == ["written"]
    assert signal.getsignal(signum) is previous
    assert str(stop.value) == ("interrupted (Ctrl-C)" if signum == signal.SIGINT
                               else f"stopped by {signal.Signals(signum).name}")


def test_full_disk_while_writing_results_is_exit_3_one_line(tmp_path, monkeypatch):
    import errno

    import topo_nao.observe.results

    def full(path, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(topo_nao.observe.results, "write_atomic", full)
    code, out, err = call("run", "holding", "--duration", "0.1", "--no-recording", "--out", tmp_path / "run", "--quiet")
    assert code == 3 and len(err.splitlines()) == 1 and "No space left on device" in err, err
    assert "Traceback" not in out + err and "Traceback" in (tmp_path / "run" / "error.log").read_text()


def _stop_the_run(monkeypatch, stopped, reason: str = "interrupted (Ctrl-C)") -> list:
    """Simulation.run, but the runs ``stopped(sim, runs so far)`` picks end at once as a stop
    signal ends them (status aborted, ``reason``); returns the list of the runs started."""
    real_run, ran = Simulation.run, []

    def run(self, *args, **kwargs):
        ran.append(self)
        if stopped(self, ran):
            self.stop_reason = reason
            return "aborted", 0.0
        return real_run(self, *args, **kwargs)

    monkeypatch.setattr(Simulation, "run", run)
    return ran


def test_ctrl_c_during_the_comparison_peer_aborts_the_run(tmp_path, monkeypatch):
    # the peer (the raw joint-space line) is stopped
    _stop_the_run(monkeypatch, lambda sim, ran: any(isinstance(d, RawJointLine) for d in sim.drives))
    out = tmp_path / "run"
    code, stdout, err = call("run", "interpolation", "--duration", "0.1", "--no-recording", "--out", out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert code == 3, err
    assert metrics["status"] == "aborted" and "during the comparison peer 'joint_space'" in metrics["reason"]
    assert metrics["success"] is False and "reason: interrupted (Ctrl-C) during the comparison peer" in stdout
    said = [line for line in err.splitlines() if line.startswith("topo-nao: ")]  # exit 3's one line on stderr
    assert said == [f"topo-nao: run aborted: {metrics['reason']}; what was recorded is kept in {out}"], err


@pytest.mark.parametrize("reason", ["interrupted (Ctrl-C)", "stopped by SIGTERM"])
def test_a_stop_during_a_variant_aborts_the_run(tmp_path, monkeypatch, reason):
    """A stop during a variant stopped that variant only: the next one ran and the run said
    completed, exit 1, '[MISS] variant long-arms' (and a sweep's --resume took it as done)."""
    from topo_nao.sweep.outcomes import classify, is_done

    # the main run, b-small, then long-arms: the third is stopped
    ran = _stop_the_run(monkeypatch, lambda sim, ran: len(ran) == 3, reason)
    out = tmp_path / "run"
    code, stdout, err = call("run", "morphology", "--duration", "0.1", "--no-recording", "--out", out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert code == 3, err
    assert len(ran) == 3 and not (out / "variants" / "subdivided").exists()  # the variants after it not run
    assert metrics["status"] == "aborted" and metrics["success"] is False
    assert metrics["reason"] == f"{reason} during the variant 'long-arms'"
    assert metrics["variants"]["b-small"]["status"] == "completed"  # what finished is kept
    assert metrics["variants"]["long-arms"]["status"] == "aborted"
    assert metrics["variants"]["long-arms"]["reason"] == reason
    assert json.loads((out / "variants" / "long-arms" / "metrics.json").read_text())["reason"] == reason
    assert f"  [MISS] variant long-arms: aborted: {reason}" in stdout.splitlines(), stdout
    said = [line for line in err.splitlines() if line.startswith("topo-nao: ")]
    assert said == [f"topo-nao: run aborted: {metrics['reason']}; what was recorded is kept in {out}"], err
    assert not is_done(out)  # a sweep's --resume runs it again
    assert classify(0, out, 3).reason == "aborted"


def test_mujoco_state_reset_is_divergence(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sim = Simulation(load_scenario("holding", {"duration": 0.1}))
    sim.data.qvel[8] = 1e11  # MuJoCo resets the state (mjWARN_BADQVEL) at the next step
    status, wall = sim.run()
    assert status == "diverged" and "mjWARN_BADQVEL" in sim.stop_reason
    metrics = sim.results(status, wall)
    assert metrics["success"] is False and "mjWARN_BADQVEL" in metrics["reason"]
    assert metrics["mujoco_warnings"] == {"mjWARN_BADQVEL": 1}
    assert "QVEL" in metrics["mujoco_messages"][0]  # kept in the results, not printed
    assert list(tmp_path.iterdir()) == []  # nor logged to ./MUJOCO_LOG.TXT


def test_a_fall_is_reported_when_no_criterion_asks(tmp_path):
    """b leans far forward (hips at -1.2 rad) and falls; holding's upright criterion removed."""
    data = holding(robots__b__joints={"LHipPitch": -1.2}, robots__b__x=0.5, duration=1.5,
                   success={"max_penetration_m": 0.005})
    run = tmp_path / "run"
    code, out, err = call("run", write(tmp_path / "fall.yaml", data), "--out", run, "--no-recording")
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["robots"]["b"]["fell"] and "robot b fell" in metrics["warnings"]
    assert "  warning: robot b fell" in out.splitlines()
    assert code == (0 if metrics["success"] else 1)  # the verdict is the criteria's; the fall is reported


def test_a_scenario_without_criteria_is_not_called_a_success(tmp_path):
    path = write(tmp_path / "nocrit.yaml", holding(success={}))
    code, out, err = call("validate", path)
    assert code == 0 and "no success criteria" in out
    run = tmp_path / "run"
    code, out, err = call("run", path, "--out", run)
    assert code == 1, err
    assert "success none (no criteria)" in out and "warning: no success criteria" in out
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["success"] is None and metrics["judged"] is False and metrics["status"] == "completed"


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


def _files(root: Path) -> set[Path]:
    return set(root.rglob("*"))


SCENARIOS = {name: load_yaml(path) for name, path in builtin_scenarios().items()}
for _d in SCENARIOS.values():  # short runs for the run fuzz
    _d["duration"] = 0.1


@settings(max_examples=int(150 * FUZZ_SCALE), deadline=None, derandomize=FUZZ_FIXED, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_validate_mutated_builtin_scenarios(tmp_path_factory, data):
    name = data.draw(st.sampled_from(sorted(SCENARIOS)))
    root = tmp_path_factory.mktemp("fuzz")
    text = _dump(mutate(SCENARIOS[name], data.draw))
    if data.draw(st.booleans()):  # sometimes damage the text itself
        cut = data.draw(st.integers(0, len(text)))
        text = text[:cut] + data.draw(st.sampled_from(["\x00", "\t", ": :", "&a *a", "- [", "\ufeff", "{{", "\n  x"])) + text[cut:]
    path = root / "fuzzed.yaml"
    path.write_text(text, encoding="utf-8")
    before = _files(root)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        code, out, err = call("validate", path)
    finally:
        os.chdir(cwd)
    assert code in (0, 2), (code, err)  # validate never runs: 3 only for an internal error
    assert "Traceback" not in out + err
    if code == 2:
        assert err.splitlines() and all(line.startswith(("fuzzed.yaml:", f"{path}:")) for line in err.splitlines()), err
    assert _files(root) == before  # validate writes nothing


NUMERIC_EDITS = {
    ("robots", "b", "x"): st.floats(0.15, 0.4), ("robots", "b", "yaw"): st.floats(-0.3, 0.3),
    ("physics_dt",): st.sampled_from([0.001, 0.002, 0.004, 0.003]), ("control_dt",): st.sampled_from([0.01, 0.02, 0.03]),
    ("pairs", 0, "weight"): st.floats(0.1, 5.0), ("robots", "a", "scale"): st.floats(0.8, 1.3),
    ("constraints", "sigma"): st.floats(0.05, 0.5),
}
"""Fields a short run varies, each mostly within what runs (sometimes a wild value)."""


@settings(max_examples=int(10 * FUZZ_SCALE), deadline=None, derandomize=FUZZ_FIXED, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_short_runs(tmp_path_factory, data):
    """A few real runs of lightly mutated scenarios: exit code in {0, 1, 2, 3}, no
    traceback, nothing outside --out, nothing at all on exit 2."""
    name = data.draw(st.sampled_from(["holding", "strands", "partner-moves"]))
    scenario = copy.deepcopy(SCENARIOS[name])
    edit = data.draw(st.sampled_from(sorted(NUMERIC_EDITS, key=str)))
    value = data.draw(st.one_of(NUMERIC_EDITS[edit], NUMERIC_EDITS[edit], NUMERIC_EDITS[edit],
                                st.sampled_from([-1.0, 1e-9, 1e9, 0.0])))
    node = scenario
    for k in edit[:-1]:
        node = node.get(k) if isinstance(node, dict) else (node[k] if isinstance(node, list) and len(node) > k else None)
        if node is None:
            break
    if isinstance(node, dict) or (isinstance(node, list) and isinstance(edit[-1], int)):
        node[edit[-1]] = value
    root = tmp_path_factory.mktemp("runfuzz")
    path = write(root / "r.yaml", scenario)
    out = root / "out" / "run"
    before = _files(root)
    cwd = os.getcwd()
    os.chdir(root)
    try:
        code, stdout, err = call("run", path, "--duration", "0.1", "--no-recording", "--quiet", "--out", out)
    finally:
        os.chdir(cwd)
    assert code in (0, 1, 2, 3) and "Traceback" not in stdout + err
    new = _files(root) - before
    assert all(out in p.parents or p == out or p == out.parent for p in new), new
    if code == 2:
        assert not new and all(line.startswith(f"{path}:") for line in err.splitlines()), err
    else:
        assert json.loads((out / "metrics.json").read_text())["status"] in ("completed", "diverged", "aborted")


def test_mode_kinematic_on_the_command_line_leaves_out_the_force_criteria_and_says_so(tmp_path):
    """A scenario file that asks for the contact forces in kinematic mode is invalid (the
    validate test), but `--mode kinematic` asks to run a dynamic scenario without its
    physics: its force criteria go with the physics, named on stderr and in scenario.yaml."""
    out = tmp_path / "kin"
    code, _, err = call("run", "holding", "--mode", "kinematic", "--duration", "0.2", "--no-recording", "--out", out)
    assert code in (0, 1), err
    assert "--mode kinematic: leaves out success.contact_fraction_min, success.contact_force_min" in err, err
    written = load_yaml(out / "scenario.yaml")
    assert written["mode"] == "kinematic"
    assert not any(k.startswith("contact_") for k, v in written["success"].items() if v is not None)
    code, _, err = call("run", "partner-moves", "--mode", "kinematic", "--duration", "5", "--out", tmp_path / "pm")
    assert code == 2 and err.strip() == ("--mode kinematic: partner-moves.yaml has comparison.frozen (a frozen peer's "
                                         "servos), which only MuJoCo physics carries out; run it in its own mode "
                                         "(dynamic)"), err  # the comparison is the experiment itself, named by the flag
    code, _, err = call("run", "sweep-push", "--mode", "kinematic", "--out", tmp_path / "sp")
    assert code == 2 and "a built-in sweep" in err, err
    pushed = tmp_path / "pushed.yaml"
    data = copy.deepcopy(HOLDING)
    data["disturbances"] = [{"body": "a/torso", "force": [5.0, 0.0, 0.0], "start": 1.0, "duration": 0.2}]
    pushed.write_text(_dump(data))
    code, _, err = call("run", pushed, "--mode", "kinematic", "--out", tmp_path / "pu")
    assert code == 2 and err.strip().startswith(f"--mode kinematic: {pushed} has disturbances (pushes), which only "
                                                "MuJoCo physics carries out"), err  # was: 'use mode: dynamic'


def test_mode_kinematic_names_the_kinematic_refusal_first(tmp_path):
    """`run partner-moves --mode kinematic --duration 1` said first that the frozen peer's
    start (3.5 s) is not before the shortened run's end: moot, as a kinematic run has no
    frozen peer at all. The real cause, the refusal naming the flag, is the first line."""
    code, _, err = call("run", "partner-moves", "--mode", "kinematic", "--duration", "1", "--out", tmp_path / "pm")
    assert code == 2 and "Traceback" not in err, err
    assert err.splitlines()[0].startswith("--mode kinematic: partner-moves.yaml has comparison.frozen"), err


def test_mode_kinematic_validates_the_scenario_once(tmp_path, monkeypatch):
    """`--mode kinematic` validated the scenario twice (once in its own mode, to find what
    the physics carries, then again): once now, as a plain load of the same scenario."""
    import topo_nao.app.run as app_run
    import topo_nao.scenario.parse as parse
    from topo_nao.scenario import load_scenario

    real, seen = parse.parse_scenario, []

    def counting(*a, **k):
        seen.append(k.get("file"))
        return real(*a, **k)

    def no_run(scenario, *a, **k):
        seen.append(("ran", scenario.mode, tuple(scenario.success)))
        raise KeyboardInterrupt

    monkeypatch.setattr(parse, "parse_scenario", counting)
    from topo_nao.observe.criteria import DYNAMIC_ONLY

    load_scenario("holding", {"mode": "kinematic", "duration": 0.2} | {f"success.{c}": None for c in DYNAMIC_ONLY})
    once, seen[:] = len(seen), []
    monkeypatch.setattr(app_run, "run_scenario", no_run)
    call("run", "holding", "--mode", "kinematic", "--duration", "0.2", "--out", tmp_path / "kin")
    ran = [s for s in seen if isinstance(s, tuple)]
    assert ran and ran[0][1] == "kinematic" and not any(c.startswith("contact_") for c in ran[0][2]), seen
    assert len(seen) - len(ran) == once, seen


@pytest.mark.parametrize("speed", ["fast", "0"])
def test_serve_speed_words_its_bounds_alike_for_a_word_and_a_number(speed):
    """'--speed fast' said 'a positive number or max', '--speed 0' '(0, 1000]': one wording."""
    code, _, err = call("serve", "holding", "--robot", "a", "--speed", speed)
    assert code == 2 and "argument --speed: expected a number in (0, 1000] or max, got" in err, err


def test_a_stop_while_the_results_are_written_keeps_them_whole(tmp_path, monkeypatch):
    """A stop signal that waited for the results' write (stop_deferred) was raised after it
    and run_scenario overwrote the complete metrics.json with a bare aborted one (no
    criteria, wall time 0): the results are kept as written, the run's own exit code, and a
    line says the stop came late."""
    import contextlib

    import topo_nao.app.run
    from topo_nao.sim.stop_signals import Stopped

    @contextlib.contextmanager
    def stopped_at_the_end():
        yield
        raise Stopped(signal.SIGTERM)

    monkeypatch.setattr(topo_nao.app.run, "stop_deferred", stopped_at_the_end)
    out = tmp_path / "late"
    code, stdout, err = call("run", "strands", "--duration", "0.6", "--no-recording", "--out", out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed" and metrics["criteria"] and metrics["wall_s"] > 0
    assert code in (0, 1) and code == (0 if metrics["success"] else 1), err
    assert "topo-nao: stopped by SIGTERM after the run's results were written (they are complete)" in err


def test_a_stop_after_the_frame_loop_keeps_its_wall_time(tmp_path, monkeypatch):
    """A second stop signal after the frame loop (while the results were made): metrics.json
    said wall_s 0.0 and the terminal 'in 0.0 s (realtime x0.0)'; it keeps the loop's time."""
    real = Simulation.results
    calls = []

    def interrupted_once(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise KeyboardInterrupt
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Simulation, "results", interrupted_once)
    out = tmp_path / "second"
    code, stdout, err = call("run", "strands", "--duration", "0.6", "--no-recording", "--out", out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert code == 3 and metrics["status"] == "aborted" and metrics["wall_s"] > 0, (metrics["wall_s"], err)
    assert "realtime x0.0" not in stdout


def test_a_mujoco_gl_value_mujoco_refuses_is_invalid_input(tmp_path):
    """MUJOCO_GL=bogus: MuJoCo's import refuses it; that was an 'internal error' (exit 3),
    though the value is the user's: exit 2, one line naming MUJOCO_GL, nothing written."""
    import subprocess
    import sys

    out = tmp_path / "bogus"
    proc = subprocess.run([sys.executable, "-m", "topo_nao.app.cli", "run", "holding", "--duration", "0.1", "--no-recording", "--out", str(out)],
                          capture_output=True, text=True, timeout=120, env={**os.environ, "MUJOCO_GL": "bogus"})
    assert proc.returncode == 2 and proc.stderr.startswith("topo-nao: MUJOCO_GL: 'bogus' is not a value MuJoCo takes")
    assert len(proc.stderr.splitlines()) == 1 and not out.exists()


def test_a_physics_step_too_coarse_to_stand_is_refused_saying_why(tmp_path):
    """physics_dt up to 0.05 s was taken in dynamic mode, though at 0.03 s two standing Naos'
    feet slip and at 0.05 s they fall (measured: MAX_STABLE_PHYSICS_DT's docstring): refused
    above 0.025 s in one line naming the file and the field and why; 0.025 itself, and a
    coarse step in kinematic mode (no physics), are taken."""
    from topo_nao.scenario import load_scenario

    coarse = write(tmp_path / "coarse.yaml", holding(physics_dt=0.03, control_dt=0.03, duration=0.12))
    code, _, err = call("validate", coarse)
    lines = assert_exit_2(code, err, str(coarse))
    assert len(lines) == 1 and lines[0].startswith(f"{coarse}: physics_dt: 0.03 s is coarser than 0.025 s, the "
                                                   "largest step at which two Naos stand still"), lines
    fine = write(tmp_path / "fine.yaml", holding(physics_dt=0.025, control_dt=0.025, duration=0.1))
    assert load_scenario(fine).physics_dt == 0.025
    strands = load_scenario("strands", {"physics_dt": 0.04, "control_dt": 0.04, "duration": 0.4})
    assert strands.mode == "kinematic" and strands.physics_dt == 0.04


def test_pair_weights_whose_products_break_the_qp_are_refused(tmp_path):
    """A pair's weight multiplies controller.writhe_weight and writhe_sum_weight in the QP:
    each valid alone, pairs[0].weight 1e6 with writhe_sum_weight 1e6 (1e12) made holding's QP
    fall back on every frame, and the default writhe_weight 30 with a pair's weight 1e6 on 63
    of 101. Refused now, naming the pair's weight; products at the bounds are taken."""
    from topo_nao.scenario import load_scenario

    bad = write(tmp_path / "heavy.yaml", holding(pairs__0__weight=1e6, controller={"writhe_sum_weight": 1e6}))
    code, _, err = call("validate", bad)
    lines = assert_exit_2(code, err, str(bad))
    assert lines == [
        f"{bad}: pairs[0].weight: 1e6 × controller.writhe_weight 30 = 3e7 weighs each writhe-matrix entry's error "
        "past 1e4, where the frame's QP fails (holding, measured: 3e4 fell back on 12 frames of 101 and the holder "
        "fell); lower either",
        f"{bad}: pairs[0].weight: 1e6 × controller.writhe_sum_weight 1e6 = 1e12 weighs the total writhe's error "
        "past 1e6, where the frame's QP fails (holding, measured: 1e7 fell back on 32 frames of 101, 1e12 on every "
        "frame); lower either"], lines
    edge = load_scenario("holding", {"pairs[0].weight": 100.0, "controller.writhe_weight": 100.0,
                                     "controller.writhe_sum_weight": 1e4})
    assert edge.pairs[0].weight == 100.0  # 1e4 and 1e6: at the bounds, taken


@pytest.mark.parametrize("argv, command", [(("dry-run", "holding", "--motion", "a=t.json", "--duration", "3"), "dry-run"),
                                           (("list", "extra"), "list"), (("--bogus",), None)])
def test_an_argument_no_option_takes_points_to_the_commands_help(argv, command):
    """``dry-run … --duration 3`` (dry-run has no --duration) said ``(see topo-nao --help)``,
    the top level's help, where every other bad flag names ``topo-nao <cmd> --help``."""
    code, out, err = call(*argv)
    prog = "topo-nao" + (f" {command}" if command else "")
    assert code == 2 and err.startswith(f"{prog}: error: unrecognized arguments: ") and err.endswith(
        f" (see {prog} --help)\n"), err
