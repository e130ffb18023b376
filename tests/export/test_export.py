"""joints.csv, `topo-nao export` and its check of the Nao V3.3 limits, end to end."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest

from topo_nao.robots.nao_limits import ACTUATED_JOINT_NAMES, JOINT_NAMES, JOINT_RANGE, JOINT_VMAX
from topo_nao.export.trajectory import check_trajectory, from_naoqi

from cli_inputs import call  # noqa: E402


def topo_nao(*args: str) -> subprocess.CompletedProcess:
    """``topo-nao ARGS`` in this process (``cli.main``, tests/cli_inputs.py): exit code,
    stdout and stderr as a user's command gives them, without a new interpreter's start-up."""
    code, out, err = call(*args)
    return subprocess.CompletedProcess(args, code, out, err)


@pytest.fixture(scope="module")
def holding(builtin_run, tmp_path_factory):
    """A copy of the session's run of the built-in holding, full length (export writes
    into the run directory; the session's run is shared)."""
    run = builtin_run("holding")
    assert run.proc.returncode == 0, run.proc.stderr
    out = tmp_path_factory.mktemp("holding") / "run"
    shutil.copytree(run.out, out)
    return out


@pytest.fixture(scope="module")
def exported(holding):
    proc = topo_nao("export", holding, "--robot", "a")
    assert proc.returncode == 0, proc.stderr
    return json.loads((holding / "trajectory-a.json").read_text())


def _joints(run_dir):
    lines = (run_dir / "joints.csv").read_text().splitlines()
    header = lines[0].split(",")
    return header, np.loadtxt(lines[1:], delimiter=",", ndmin=2)


@pytest.mark.slow
def test_joints_csv_has_every_joint_commanded_and_measured(holding):
    header, rows = _joints(holding)
    metrics = json.loads((holding / "metrics.json").read_text())
    assert rows.shape == (metrics["frames"], len(header))
    assert np.allclose(rows[:, 0], 0.02 * np.arange(len(rows)))
    for robot in "ab":
        for name in JOINT_NAMES:
            assert f"{robot}/{name}/cmd" in header and f"{robot}/{name}/meas" in header
        assert [f"{robot}/base/{p}/meas" for p in ("x", "y", "z", "qw", "qx", "qy", "qz")] <= header
    col = {k: i for i, k in enumerate(header)}
    # one motor: the commanded RHipYawPitch is LHipYawPitch's; measured they differ a little
    assert np.array_equal(rows[:, col["a/RHipYawPitch/cmd"]], rows[:, col["a/LHipYawPitch/cmd"]])
    # the servos follow the commands, which moved (a reached around b); they lag most in
    # the first frames (0.12 rad, a's RShoulderRoll at 0.04 s), 0.009 rad on average
    cmd = rows[:, [col[f"a/{n}/cmd"] for n in JOINT_NAMES]]
    meas = rows[:, [col[f"a/{n}/meas"] for n in JOINT_NAMES]]
    assert 0 < np.abs(cmd - meas).mean() < 0.02 and np.abs(cmd - meas).max() < 0.2
    assert np.abs(cmd[-1] - cmd[0]).max() > 0.5
    # b is not controlled: its commands never change
    b_cmd = rows[:, [col[f"b/{n}/cmd"] for n in JOINT_NAMES]]
    assert np.array_equal(b_cmd, np.repeat(b_cmd[:1], len(b_cmd), axis=0))


def test_kinematic_run_commands_are_the_configuration(tmp_path):
    import yaml

    from topo_nao.observe.criteria import DYNAMIC_ONLY
    from topo_nao.scenario import builtin_scenarios, load_yaml

    data = load_yaml(builtin_scenarios()["holding"])  # without the criteria only a dynamic run judges
    data["success"] = {k: v for k, v in data["success"].items() if k not in DYNAMIC_ONLY}
    scenario = tmp_path / "holding.yaml"
    scenario.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "run"
    assert topo_nao("run", scenario, "--mode", "kinematic", "--duration", "0.2", "--no-recording", "--quiet",
                    "--out", out).returncode in (0, 1)
    header, rows = _joints(out)
    for name in ("LShoulderPitch", "HeadPitch", "RHipYawPitch"):
        assert np.array_equal(rows[:, header.index(f"a/{name}/cmd")], rows[:, header.index(f"a/{name}/meas")])


@pytest.mark.slow
def test_holding_exports_inside_every_limit(holding, exported):
    assert exported["names"] == list(ACTUATED_JOINT_NAMES) and len(exported["names"]) == 25
    assert "RHipYawPitch" not in exported["names"] and exported["isAbsolute"] is True
    frames = json.loads((holding / "metrics.json").read_text())["frames"]
    for angles, times in zip(exported["angleLists"], exported["timeLists"]):
        assert len(angles) == len(times) == frames - 1
        assert times[0] > 0 and np.all(np.diff(times) > 0)
    for hand in ("LHand", "RHand"):
        values = exported["angleLists"][exported["names"].index(hand)]
        assert 0.0 <= min(values) and max(values) <= 1.0
    assert len(exported["start"]) == 25
    assert check_trajectory(from_naoqi(exported)) == []
    proc = topo_nao("export", "--check", holding / "trajectory-a.json")
    assert proc.returncode == 0, proc.stderr


def _edit(data: dict, joint: str, key: int, value: float) -> dict:
    out = json.loads(json.dumps(data))
    out["angleLists"][out["names"].index(joint)][key] = value
    return out


def _head_turned(data: dict) -> dict:
    """HeadYaw turned to 1.0 rad and HeadPitch to 0.4 rad, slowly: inside both joint ranges
    and speeds, outside the HeadPitch limit at that HeadYaw (0.314 rad)."""
    out = json.loads(json.dumps(data))
    n = len(out["timeLists"][0])
    ramp = np.minimum(1.0, np.arange(1, n + 1) / 200)
    out["angleLists"][0] = (1.0 * ramp).tolist()
    out["angleLists"][1] = (0.4 * ramp).tolist()
    return out


def _coupled_apart(data: dict) -> dict:
    out = json.loads(json.dumps(data))
    left = out["names"].index("LHipYawPitch")
    out["names"].append("RHipYawPitch")
    out["angleLists"].append([v + 0.01 for v in out["angleLists"][left]])
    out["timeLists"].append(list(out["timeLists"][left]))
    out["start"].append(out["start"][left])
    return out


@pytest.mark.slow
@pytest.mark.parametrize("case, edit, expected", [
    ("range", lambda d: _edit(d, "LElbowRoll", 150, 0.2), ["LElbowRoll", "t = 3.020 s", "0.2000", "range",
                                                            f"{JOINT_RANGE['LElbowRoll'][1]:.4f}"]),
    ("velocity", lambda d: _edit(d, "RShoulderPitch", 100, d["angleLists"][8][100] + 0.3),
     ["RShoulderPitch", "t = 2.020 s", "velocity", f"{JOINT_VMAX['RShoulderPitch']:.3f}"]),
    ("head", _head_turned, ["HeadPitch", "head", "HeadYaw"]),
    ("coupling", _coupled_apart, ["RHipYawPitch", "t = 0.020 s", "coupling", "LHipYawPitch"]),
    ("times", lambda d: {**d, "timeLists": [[0.0] + t[1:] for t in d["timeLists"]]}, ["HeadYaw", "t = 0.000 s"]),
])
def test_an_edited_trajectory_is_refused(exported, tmp_path, case, edit, expected):
    path = tmp_path / f"{case}.json"
    path.write_text(json.dumps(edit(exported)))
    proc = topo_nao("export", "--check", path)
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    line = proc.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    for text in expected:
        assert text in line, line


@pytest.mark.slow
def test_export_refuses_a_run_that_breaks_a_limit(holding, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(holding, run)
    header, rows = _joints(run)
    rows[120, header.index("a/LShoulderRoll/cmd")] = 1.5  # beyond 1.3264
    lines = [",".join(header)] + [",".join(f"{v:.9g}" for v in r) for r in rows]
    (run / "joints.csv").write_text("\n".join(lines) + "\n")
    (run / "trajectory-a.json").unlink(missing_ok=True)
    proc = topo_nao("export", run)
    assert proc.returncode == 1
    assert "LShoulderRoll at t = 2.400 s: 1.5000 rad" in proc.stderr
    assert not (run / "trajectory-a.json").exists()
    forced = topo_nao("export", run, "--force", "--format", "csv", "--out", tmp_path / "new" / "forced.csv")
    assert forced.returncode == 0 and (tmp_path / "new" / "forced.csv").exists()  # a missing folder is made
    assert topo_nao("export", "--check", tmp_path / "new" / "forced.csv").returncode == 1


@pytest.mark.slow
def test_bad_inputs_exit_2_with_one_line(holding, tmp_path):
    corrupt = tmp_path / "corrupt"
    shutil.copytree(holding, corrupt)
    (corrupt / "joints.csv").write_text("time,a/HeadYaw/cmd\n0.0,zero\n")
    (tmp_path / "bad.json").write_text('{"names": ["HeadYaw"], "angleLists": [')
    (tmp_path / "unknown.json").write_text('{"names": ["Tail"], "angleLists": [[0.1]], "timeLists": [[1.0]]}')
    cases = [(["export", tmp_path / "missing"], "missing"),
             (["export", corrupt], "joints.csv"),
             (["export", holding, "--robot", "c"], "no robot 'c'"),
             (["export", "--check", tmp_path / "bad.json"], "not JSON"),
             (["export", "--check", tmp_path / "unknown.json"], "names: 'Tail' is not a Nao V3.3 joint"),
             (["export", "--check", tmp_path / "none.json"], "missing"),
             (["export", holding, "--out", tmp_path], "--out: is a directory; name a file"),
             (["export", holding, "--out", tmp_path / "bad.json" / "a.json"], "--out: exists and is not a directory"),
             (["export", holding, "--out", holding / "joints.csv"], "--out: is the run's own joints.csv"),
             (["export", holding, "--out", holding / "metrics.json"], "--out: is the run's own metrics.json"),
             (["export", holding, "--out", tmp_path / "t.json", "--format", "csv"], "a csv trajectory is written as .csv"),
             (["export", holding, "--out", tmp_path / "t.txt"], "a trajectory file ends in .json (naoqi) or .csv")]
    for args, text in cases:
        proc = topo_nao(*args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1 and text in proc.stderr, (args, proc.stderr)


def test_a_directory_where_a_file_belongs_and_a_file_where_a_run_directory_belongs_are_named(tmp_path):
    """Not "missing": what is there is named (``--check DIR``, a run whose scenario.yaml is a
    directory, a file given as the run directory)."""
    (tmp_path / "run" / "scenario.yaml").mkdir(parents=True)
    (tmp_path / "afile").write_text("")
    for args, line in ((["export", "--check", tmp_path], f"{tmp_path}: --check: is a directory, not a trajectory file"),
                       (["export", tmp_path / "run"], f"{tmp_path / 'run' / 'scenario.yaml'}: (file): is a directory, "
                                                      f"not a file (is {tmp_path / 'run'} a run directory?)"),
                       (["export", tmp_path / "afile"], f"{tmp_path / 'afile'}: (directory): is a file, not a "
                                                        "directory (a run's directory: `topo-nao run` writes one "
                                                        "under runs/, or where --out says)")):
        proc = topo_nao(*args)
        assert proc.returncode == 2 and proc.stderr.strip() == line, (args, proc.stderr)


def test_check_applies_the_served_time_bound(tmp_path):
    """``export --check`` refuses a key past 3600 s (exit 1, one line naming the joint and
    the bound), as ``serve`` refuses the call, instead of calling it inside every limit."""
    late = tmp_path / "late.json"
    late.write_text(json.dumps({"names": ["HeadYaw", "HeadPitch"], "angleLists": [[0.1], [0.0]],
                                "timeLists": [[100000.0], [1.0]], "isAbsolute": True}))
    proc = topo_nao("export", "--check", late)
    assert proc.returncode == 1 and proc.stdout == "", (proc.stdout, proc.stderr)
    assert proc.stderr.strip() == (f"{late}: HeadYaw at t = 100000.000 s: key time 100000 is outside (0, 3600] s "
                                   "(the longest motion topo-nao serve accepts in one call)")


def test_check_counts_in_words(tmp_path):
    one = tmp_path / "one.json"
    one.write_text(json.dumps({"names": ["HeadYaw"], "angleLists": [[0.1]], "timeLists": [[1.0]], "isAbsolute": True}))
    proc = topo_nao("export", "--check", one)
    assert proc.returncode == 0 and "1 joint, 1 key, up to t = 1.00 s" in proc.stdout, (proc.stdout, proc.stderr)


def test_strand_runs_have_nothing_to_export(tmp_path):
    out = tmp_path / "strands"
    assert topo_nao("run", "strands", "--duration", "0.1", "--no-recording", "--quiet", "--out", out).returncode in (0, 1)
    header, rows = _joints(out)
    assert "a/base/x/meas" not in header and any(k.endswith("/qw/meas") for k in header)
    proc = topo_nao("export", out)
    assert proc.returncode == 2 and "not a Nao" in proc.stderr


def test_the_out_suffix_sets_the_format_and_the_file_reads_back(holding, tmp_path):
    """`--out x.csv` without --format wrote NAOqi JSON into x.csv, which --check and play then
    could not read (they read a file by its suffix); the run's own files stay untouched."""
    before = (holding / "joints.csv").read_bytes()
    for name in ("t.csv", "t.json"):
        proc = topo_nao("export", holding, "--out", tmp_path / name)
        assert proc.returncode == 0, proc.stderr
        check = topo_nao("export", "--check", tmp_path / name)
        assert check.returncode == 0 and "inside every Nao V3.3 limit" in check.stdout, check.stderr
    assert (tmp_path / "t.csv").read_text().startswith("time,") and (tmp_path / "t.json").read_text().startswith("{")
    assert (holding / "joints.csv").read_bytes() == before


def test_a_run_replacing_an_earlier_one_removes_its_exported_trajectories(tmp_path):
    out = tmp_path / "run"
    assert topo_nao("run", "holding", "--duration", "0.3", "--no-recording", "--out", out).returncode in (0, 1)
    assert topo_nao("export", out, "--robot", "a").returncode == 0 and (out / "trajectory-a.json").is_file()
    proc = topo_nao("run", "holding", "--duration", "0.3", "--no-recording", "--out", out)
    assert not (out / "trajectory-a.json").exists() and "trajectory-a.json" in proc.stderr


def test_a_trajectory_source_other_than_cmd_or_meas_is_refused(tmp_path):
    """source="foo" used to read as a missing joints.csv column ("(header): no column
    'a/HeadYaw/foo'"); the argument itself is named now, before the run is read."""
    from topo_nao.export.formats import robot_trajectory

    with pytest.raises(ValueError, match=r"^source: 'foo'; one of cmd, meas \(the servo targets or the measured "
                                         r"angles\)$"):
        robot_trajectory(tmp_path, "a", source="foo")


def test_check_refuses_the_flags_of_an_export(tmp_path):
    """``--check`` reads a file and writes nothing: --out, --robot, --format and --force used
    to be ignored without a word (exit 0); they are refused, as RUN_DIR is (exit 2, one line)."""
    one = tmp_path / "t.json"
    one.write_text(json.dumps({"names": ["HeadYaw"], "angleLists": [[0.1]], "timeLists": [[1.0]], "isAbsolute": True}))
    for flags, named in ((["--out", tmp_path / "zz.json", "--robot", "b", "--format", "naoqi", "--force"],
                          "--out, --robot, --format, --force do not apply"),
                         (["--robot", "a"], "--robot does not apply"),
                         (["--force"], "--force does not apply")):
        proc = topo_nao("export", "--check", one, *flags)
        assert proc.returncode == 2 and proc.stdout == "", (flags, proc.stdout, proc.stderr)
        assert proc.stderr == f"topo-nao export: --check FILE only checks the file: {named}\n", (flags, proc.stderr)
    assert not (tmp_path / "zz.json").exists()
    assert topo_nao("export", "--check", one).returncode == 0  # alone, it checks


@pytest.mark.parametrize("status, reason", [("aborted", "interrupted (Ctrl-C)"),
                                            ("diverged", "non-finite state (t = 0.300 s)")])
def test_an_aborted_run_exports_with_a_warning_that_it_stops_early(status, reason, tmp_path, monkeypatch):
    """A run stopped early (Ctrl-C after 0.3 s of 1 s, or diverged) used to export as 'inside
    every Nao V3.3 limit' without a word that its motion stops there: a warning line now says so."""
    import signal

    from topo_nao.sim.simulation import Simulation

    advance, calls = Simulation.advance, []

    def advance_then_stop(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 15:  # 0.3 s at the 20 ms control period
            signal.raise_signal(signal.SIGINT)
        return advance(self, *args, **kwargs)

    monkeypatch.setattr(Simulation, "advance", advance_then_stop)
    out = tmp_path / "stopped"
    code, _, err = call("run", "holding", "--duration", 1.0, "--no-recording", "--quiet", "--out", out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert code == 3 and metrics["status"] == "aborted" and metrics["reason"] == "interrupted (Ctrl-C)", err
    if status == "diverged":  # as a run that diverged there writes it
        (out / "metrics.json").write_text(json.dumps({**metrics, "status": status, "reason": reason}))
    t = metrics["duration_s"]
    proc = topo_nao("export", out, "--out", tmp_path / "t.json")
    assert proc.returncode == 0 and (tmp_path / "t.json").is_file(), proc.stderr
    assert proc.stderr == (f"warning: {out}: the run {status} at t = {t:.2f} s ({reason}): its trajectory stops "
                           "there, short of the scenario's end\n"), proc.stderr
    assert f"up to t = {t:.2f} s" in proc.stdout
    complete = tmp_path / "complete"
    assert call("run", "holding", "--duration", 0.1, "--no-recording", "--quiet", "--out", complete)[0] in (0, 1)
    assert topo_nao("export", complete).stderr == ""  # a completed run: no warning


def test_a_robot_the_run_lacks_is_blamed_on_the_flag(tmp_path):
    """``export RUN --robot c`` said ``RUN/scenario.yaml: robots: no robot 'c'``, as if the
    run's file were wrong; the flag is: one line naming --robot, the run and its robots."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "scenario.yaml").write_text("robots:\n  a: {x: 0.0}\n  b: {x: 0.2}\n  s: {model: strand}\n")
    proc = topo_nao("export", run, "--robot", "c")
    assert proc.returncode == 2 and proc.stderr == f"--robot: no robot 'c' in {run} (robots: a, b, s)\n"
    proc = topo_nao("export", run, "--robot", "s")
    assert proc.returncode == 2
    assert proc.stderr == f"--robot: robot 's' of {run} is a 'strand', not a Nao: nothing to export\n"


def test_a_bad_value_in_joints_csv_is_quoted_with_its_column(tmp_path):
    """``joints.csv: line 5: not a number in '0.06,…'`` quoted the row's start, not the bad
    value (a row of 50+ columns): the line names the column and the value."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "scenario.yaml").write_text("robots:\n  a: {x: 0.0}\n")
    (run / "joints.csv").write_text("time,a/HeadYaw/cmd,a/HeadPitch/cmd\n0.0,0.06,0.1\n0.02,0.06,0.1x\n")
    proc = topo_nao("export", run)
    assert proc.returncode == 2
    assert proc.stderr == f"{run / 'joints.csv'}: line 3: column 'a/HeadPitch/cmd': '0.1x' is not a number\n"
