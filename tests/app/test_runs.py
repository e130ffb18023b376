"""End-to-end: the CLI and the built-in scenarios, as a user runs them."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from topo_nao.scenario import builtin_scenarios, builtin_sweeps

from cli_inputs import call  # noqa: E402


CLI = [sys.executable, "-m", "topo_nao.app.cli"]
METRICS_KEYS = {"scenario", "mode", "seed", "status", "success", "criteria", "duration_s", "frames",
                "physics_steps", "pairs", "max_penetration_m", "penetration_frames", "robots", "timing_ms",
                "qp", "wall_s", "realtime_factor", "versions"}


def topo_nao(*args: str, timeout: float = 300, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


def cpu_seconds(pid: int) -> float:
    """The CPU time [s] process ``pid`` has used so far (user + system, /proc/PID/stat)."""
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_for_a_while(proc: subprocess.Popen, started, cpu_s: float = 2.0, timeout: float = 300.0) -> None:
    """Wait until ``started()`` (the run has begun: its scene is built), then until the run
    has used ``cpu_s`` more seconds of CPU: some hundred control frames of holding however
    loaded the machine is (a fixed wall-clock wait gave a loaded machine's run a few frames)."""
    deadline = time.time() + timeout
    while not started() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.1)
    assert started(), "the run did not start"
    start = cpu_seconds(proc.pid)
    while cpu_seconds(proc.pid) - start < cpu_s and time.time() < deadline:
        time.sleep(0.1)


def topo_nao_here(*args: str) -> subprocess.CompletedProcess:
    """``topo-nao ARGS`` in this process (``cli.main``, as tests/cli_inputs.py calls it): the
    same exit code, stdout and stderr without a new interpreter's start-up, for the checks
    that need no process of their own (signals, the environment, the recording as a user's
    run writes it: those run ``topo_nao``)."""
    code, out, err = call(*args)
    return subprocess.CompletedProcess(args, code, out, err)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(builtin_scenarios()))
def test_builtin_scenario_meets_its_criteria(name, builtin_run):
    """Each built-in scenario, at its full duration, exits 0 with every criterion passed."""
    run = builtin_run(name)
    proc, metrics = run.proc, run.metrics
    failed = {k: v for k, v in metrics["criteria"].items() if not v["passed"]}
    assert proc.returncode == 0, (proc.stdout, proc.stderr, failed)
    assert metrics["success"] and metrics["status"] == "completed" and not failed
    assert METRICS_KEYS <= set(metrics)
    assert metrics["criteria"], "a built-in scenario must set success criteria"


@pytest.mark.slow
def test_run_directory_and_recording(tmp_path):
    from rerun.chunk import RrdReader

    out = tmp_path / "run"
    proc = topo_nao("run", "holding.yaml", "--duration", "1.0", "--out", str(out))
    assert proc.returncode in (0, 1), proc.stderr
    assert {p.name for p in out.iterdir()} == {"scenario.yaml", "metrics.json", "timeseries.csv", "joints.csv",
                                              "recording.rrd"}
    resolved = yaml.safe_load((out / "scenario.yaml").read_text())
    assert resolved["duration"] == 1.0 and resolved["constraints"]["sigma"] == 0.2  # defaults filled in
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["frames"] == 51 and metrics["duration_s"] == pytest.approx(1.0)
    rows = (out / "timeseries.csv").read_text().splitlines()
    assert len(rows) == 52 and rows[0].startswith("time,hold/w,hold/c1,hold/c2,hold/d,hold/target_w")
    entities, writhe_rows = set(), 0
    for chunk in RrdReader(out / "recording.rrd").stream():
        entities.add(chunk.entity_path)
        if chunk.entity_path == "/topology/hold/writhe" and not chunk.is_static:
            writhe_rows += chunk.to_record_batch().num_rows
    assert {"/world/a/LForeArm", "/world/b/skeleton", "/topology/hold/writhe_matrix",
            "/topology/hold/desired_matrix", "/tangles/a-b/paths", "/timing/control"} <= entities
    assert writhe_rows == 51


@pytest.mark.slow
@pytest.mark.parametrize("name", ["holding", "partner-moves"])
def test_same_scenario_and_seed_give_identical_results(name, tmp_path, builtin_run):
    """Determinism: two full runs, in two processes (the session's, in the process of the
    test worker that ran it first, after whatever that worker ran before; this one in a
    fresh process), write identical time series and the same metrics apart from timings (ProxQP's generic build, see topo_nao/solver_build.py);
    partner-moves' metrics include its frozen peer's."""
    outs = [builtin_run(name).out, tmp_path / "again"]
    topo_nao("run", name, "--no-recording", "--out", str(outs[1]))
    a, b = (json.loads((o / "metrics.json").read_text()) for o in outs)
    assert a["versions"]["proxsuite_build"] == "proxsuite_pywrap"
    untimed = [c for c in (outs[0] / "timeseries.csv").read_text().splitlines()[0].split(",") if c != "control_ms"]
    rows = [[{k: r[k] for k in untimed} for r in csv.DictReader((o / "timeseries.csv").open())] for o in outs]
    assert rows[0] == rows[1]
    for key in ("pairs", "max_penetration_m", "robots", "criteria", "qp", "contact"):
        assert a[key] == b[key], key
    assert a.get("comparison") == b.get("comparison")


def test_missed_criteria_exit_1(tmp_path):
    scenario = yaml.safe_load(builtin_scenarios()["holding"].read_text())
    scenario["duration"] = 0.5
    scenario["success"] = {"writhe_min_abs": 3.0}
    path = tmp_path / "impossible.yaml"
    path.write_text(yaml.safe_dump(scenario))
    proc = topo_nao_here("run", str(path), "--no-recording", "--out", str(tmp_path / "out"))
    assert proc.returncode == 1
    assert "[MISS] writhe_min_abs" in proc.stdout
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["success"] is False


def test_bad_input_exits_2_with_one_line_per_problem(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("duration: 1\nrobots: {a: {scale: 9}}\npairs: [{paths: [a/l_hand-r_hand, z/head-l_foot], "
                   "schedule: [{time: 0, from_current: true}]}]\n")
    proc = topo_nao_here("run", str(bad))
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        f"{bad}: robots.a.scale: 9 is out of range; allowed: >= 0.5 and <= 2.0",
        f"{bad}: pairs[0].paths[1]: unknown robot 'z'; robots: a",
    ]
    assert "Traceback" not in proc.stderr
    proc = topo_nao_here("validate", str(bad), "holding")
    assert proc.returncode == 2 and "holding: ok" in proc.stdout
    proc = topo_nao_here("run", "holding", "--duration", "-1")
    assert proc.returncode == 2 and "expected a positive number of seconds" in proc.stderr
    proc = topo_nao_here("run", "no-such")
    assert proc.returncode == 2 and "not a built-in scenario" in proc.stderr and "did you mean" not in proc.stderr
    proc = topo_nao_here("run", "holdng")  # a near miss of a built-in's name is named
    assert proc.returncode == 2 and proc.stderr.strip().endswith("partner-moves, strands; did you mean holding?")
    proc = topo_nao_here("batch", "sweep-holdng")
    assert proc.returncode == 2 and proc.stderr.strip().endswith("; did you mean sweep-holding?")


def test_list_and_help():
    proc = topo_nao_here("list")
    assert proc.returncode == 0
    scenarios, sweeps = proc.stdout.split("\nsweeps (topo-nao batch NAME):\n")
    assert [line.split()[0] for line in scenarios.splitlines() if line] == list(builtin_scenarios())
    assert [line.split()[0] for line in sweeps.splitlines()] == list(builtin_sweeps())
    starts = {len(line) - len(line.split(maxsplit=1)[1]) for line in (scenarios + "\n" + sweeps).splitlines() if line}
    assert len(starts) == 1  # every description starts in the same column
    from topo_nao.app.commands.scenarios import list_entry  # noqa: PLC0415
    long = "word " * 30
    assert list_entry("name", long.strip(), 6, None) == "name    " + long.strip()  # piped: one line
    wrapped = list_entry("name", long.strip(), 6, 40).splitlines()  # a 40-column terminal
    assert len(wrapped) > 1 and all(len(line) <= 40 for line in wrapped)
    assert all(line.startswith(" " * 8) and line[8] != " " for line in wrapped[1:])
    assert " ".join(" ".join(line.split()) for line in wrapped) == "name " + long.strip()  # nothing lost
    help_text = topo_nao_here("--help").stdout
    assert "l_hand-r_hand" in help_text and "run" in help_text and "validate" in help_text


@pytest.mark.slow
def test_viewer_without_display_says_so_and_runs_headless(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run([*CLI, "run", "strands", "--duration", "0.2", "--no-recording", "--viewer",
                           "--out", str(tmp_path / "v")], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode in (0, 1)
    assert "no display found" in proc.stderr


@pytest.mark.slow
def test_ctrl_c_keeps_what_was_recorded(tmp_path):
    """SIGINT mid-run: status "aborted", exit 3, metrics and a readable recording kept."""
    from rerun.chunk import RrdReader

    out = tmp_path / "aborted"
    proc = subprocess.Popen([*CLI, "run", "holding", "--duration", "120", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run_for_a_while(proc, (out / "recording.rrd").exists)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 3, (stdout, stderr)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "aborted" and metrics["frames"] > 10
    frames = sum(c.to_record_batch().num_rows for c in RrdReader(out / "recording.rrd").stream()
                 if c.entity_path == "/topology/hold/writhe" and not c.is_static)
    assert frames == metrics["frames"]


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_a_scheduler_stop_keeps_what_was_recorded(tmp_path, signum):
    """SIGTERM (Slurm, Kubernetes, systemd, Ray) and SIGHUP end a run as Ctrl-C does: exit 3,
    metrics.json ``status: aborted`` with the signal as the reason, the time series kept."""
    out = tmp_path / "stopped"
    proc = subprocess.Popen([*CLI, "run", "holding", "--duration", "600", "--no-recording", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run_for_a_while(proc, out.exists)  # made once the scene is built
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=120)
    name = signal.Signals(signum).name
    assert proc.returncode == 3, (stdout, stderr)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "aborted" and metrics["reason"] == f"stopped by {name}"
    assert metrics["frames"] > 10
    with open(out / "timeseries.csv", newline="") as f:
        assert sum(1 for _ in csv.reader(f)) - 1 == metrics["frames"]
    assert f"reason: stopped by {name}" in stdout and "Traceback" not in stderr
    assert f"topo-nao: run aborted: stopped by {name}; what was recorded is kept in {out}" in stderr.splitlines()


def test_a_run_too_short_to_judge_its_hold_says_so_and_cannot_succeed(tmp_path):
    """strands cut to 0.3 s: its hold window is the last frame alone; its window criteria
    print 'not judged (window of 1 frames)', a warning says why, exit 1 — and validate warns
    the same of a file that is that short."""
    proc = topo_nao_here("run", "strands", "--duration", "0.3", "--no-recording", "--out", str(tmp_path / "short"))
    assert proc.returncode == 1, proc.stderr
    assert "[MISS] writhe_error_max: not judged (window of 1 frames)" in proc.stdout
    assert "warning: the hold window 0.3-0.3 s holds 1 control frame(s), fewer than 25" in proc.stdout
    metrics = json.loads((tmp_path / "short" / "metrics.json").read_text())
    assert metrics["success"] is False and metrics["hold_window_frames"] == 1
    assert metrics["criteria"]["writhe_error_max"]["judged"] is False
    short = tmp_path / "short.yaml"
    short.write_text(yaml.safe_dump({**yaml.safe_load(builtin_scenarios()["strands"].read_text()), "duration": 0.3}))
    proc = topo_nao_here("validate", str(short))
    assert proc.returncode == 0 and f"{short}: ok" in proc.stdout
    assert f"{short}: warning: the hold window 0.3-0.3 s holds 1 control frame(s)" in proc.stderr


def test_quiet_prints_the_run_directory_and_nothing_else(tmp_path):
    out = tmp_path / "quiet"
    proc = topo_nao_here("run", "strands", "--duration", "0.2", "--no-recording", "--quiet", "--out", str(out))
    assert proc.returncode in (0, 1), proc.stderr
    assert proc.stdout == f"{out}\n" and proc.stderr == ""
    assert (out / "metrics.json").is_file()


def test_robots_placed_inside_each_other_are_invalid_input(tmp_path):
    """b turned 0.2 rad at 16 cm puts its heel inside a's toes: exit 2, no run directory."""
    path = tmp_path / "overlap.yaml"
    path.write_text("duration: 1\nrobots:\n  a: {}\n  b: {x: 0.16, yaw: 0.2, controlled: false}\n")
    proc = topo_nao_here("run", str(path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"{path}: robots: a and b overlap by 18.9 mm at the start (")
    assert "place them further apart: b's root 0.178 m or more from a's (now 0.160 m" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()
    proc = topo_nao_here("validate", "--scene", str(path))
    assert proc.returncode == 2 and proc.stderr.startswith(f"{path}: robots: a and b overlap by 18.9 mm"), proc.stderr
    assert proc.stdout == "" and len(proc.stderr.splitlines()) == 1
    proc = topo_nao_here("validate", str(path))  # the file alone is valid: its placement needs the scene
    assert proc.returncode == 0 and proc.stderr == ""
    assert proc.stdout.endswith("; placement checked when the scene is built (validate --scene))\n"), proc.stdout


# ----------------------------------------------------------------------------- the docs' tables


def _make_tables():
    """docs/make_tables.py, the script that writes the tables of README.md and docs/."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "docs" / "make_tables.py"
    spec = importlib.util.spec_from_file_location("make_tables", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def session_runs(builtin_run):
    """The docs' view (make_tables.Run) of this session's run of every built-in."""
    mt = _make_tables()
    return mt, {name: mt.Run(builtin_run(name).out) for name in mt.BUILTINS}


@pytest.mark.slow
def test_docs_tables_are_what_the_runs_of_the_current_code_give(session_runs):
    """Every table of README.md and docs/reproduction.md made from the built-ins' runs is
    what docs/make_tables.py makes of this session's runs (bit-reproducible, and no
    wall-time figure is in them). Regenerate with `python docs/make_tables.py`."""
    mt, runs = session_runs
    assert set(runs) == set(builtin_scenarios())  # every built-in has its row
    tables = mt.render_run_tables(runs)
    problems = mt.differences(tables)
    assert not problems, "\n".join(problems) + "\n(python docs/make_tables.py rewrites them)"


@pytest.mark.slow
def test_docs_tables_follow_the_runs(session_runs):
    """The control: a run whose hold ends elsewhere, or whose frozen peer keeps the hold,
    gives other tables (the tables are made from the runs, not written by hand)."""
    import copy

    mt, runs = session_runs
    before = mt.render_run_tables(runs)
    changed = dict(runs)
    holding = copy.copy(runs["holding"])
    holding.metrics = copy.deepcopy(holding.metrics)
    holding.metrics["pairs"][0]["final"]["writhe"] += 0.01
    partner = copy.copy(runs["partner-moves"])
    partner.metrics = copy.deepcopy(partner.metrics)
    partner.metrics["comparison"]["frozen"]["max_writhe_error"] = 0.05
    changed.update({"holding": holding, "partner-moves": partner})
    after = mt.render_run_tables(changed)
    assert after["builtins"] != before["builtins"] and after["experiments"] != before["experiments"]
    assert after["frozen-peer"] != before["frozen-peer"]
    assert after["fig8-routes"] == before["fig8-routes"]  # interpolation unchanged



@pytest.mark.slow
def test_a_missed_variant_line_names_the_criteria_it_missed(tmp_path):
    """The terminal said '[MISS] variant tips: missed its criteria' (which ones were in
    metrics.json only). Built from a morphology run's metrics.json, one variant marked missed."""
    from topo_nao.app.commands.terminal import summary_lines
    from topo_nao.app.run import run_scenario
    from topo_nao.scenario import load_scenario

    result = run_scenario(load_scenario("morphology", {"duration": 5.0}), tmp_path / "m", recording=False,
                          progress=False, log=lambda *a, **k: None)
    metrics = json.loads((result.out_dir / "metrics.json").read_text())
    own = metrics["variants"]["b-small"]["criteria"]
    own["upright"]["passed"] = own["writhe_error_max"]["passed"] = False
    metrics["criteria"]["variant b-small"]["passed"] = False
    lines = summary_lines(metrics)
    assert "  [MISS] variant b-small: missed upright, writhe_error_max" in lines, lines
    assert "  [ok  ] variant long-arms: met its criteria" in lines, lines


def test_a_kinematic_runs_later_iterations_are_counted(tmp_path):
    """controller.iterations 2 (strands): the QP's counts covered only each frame's first
    solve, so a fallback in a later iteration went uncounted; qp.later_iterations counts them
    (a dynamic run, one solve a frame, has none)."""
    from topo_nao.app.run import run_scenario
    from topo_nao.scenario import load_scenario

    metrics = run_scenario(load_scenario("strands", {"duration": 0.5}), tmp_path / "s", recording=False,
                           progress=False, log=lambda *a, **k: None).metrics
    later = metrics["qp"]["later_iterations"]
    assert load_scenario("strands").controller.iterations == 2
    assert later["solved"] + later["fallback"] == metrics["frames"] - 1 and later["solved"] > 0
    assert later["control_ms"]["median"] > 0 and (later["fallback"] > 0) == (later["last_fallback_time_s"] is not None)
    dynamic = run_scenario(load_scenario("holding", {"duration": 0.2}), tmp_path / "h", recording=False,
                           progress=False, log=lambda *a, **k: None).metrics
    assert "later_iterations" not in dynamic["qp"]


def test_a_kinematic_runs_contact_figures_are_not_measured(tmp_path):
    """Kinematic mode has no contacts nor forces: metrics.json's contact entries are null
    (not measured), not zeros that read as a measured absence of contact."""
    from topo_nao.app.run import run_scenario
    from topo_nao.scenario import load_scenario

    metrics = run_scenario(load_scenario("strands", {"duration": 0.5}), tmp_path / "s", recording=False,
                           progress=False, log=lambda *a, **k: None).metrics
    assert metrics["mode"] == "kinematic" and list(metrics["contact"]) == ["a-b"]
    assert metrics["contact"]["a-b"] == dict.fromkeys(
        ("fraction", "mean_force_n", "p95_force_n", "frame_peak_force_n", "max_force_n"))
    # timeseries.csv's contact columns say the same (nan: not measured; they read 0)
    rows = list(csv.DictReader((tmp_path / "s" / "timeseries.csv").open()))
    columns = [c for c in rows[0] if c.startswith("contact/a-b/")]
    assert columns == ["contact/a-b/count", "contact/a-b/force_n", "contact/a-b/max_sample_n"]
    assert {r[c] for r in rows for c in columns} == {"nan"}


def test_a_fallback_in_a_kinematic_frames_later_solve_fails_no_fallback_after(tmp_path, monkeypatch):
    """The later solves of a frame (controller.iterations 2) falling back from 0.2 s on: the
    run's qp.later_iterations names the last one's time and no_fallback_after fails on it,
    though every frame's first solve was solved."""
    import dataclasses

    from topo_nao.control.controller import TopologyController
    from topo_nao.app.run import run_scenario
    from topo_nao.scenario import load_scenario

    solve = TopologyController.solve
    calls = {"n": 0}

    def every_second_fails_late(self, q, targets, t, *args, **kwargs):
        result = solve(self, q, targets, t, *args, **kwargs)
        calls["n"] += 1
        late = calls["n"] % 2 == 0 and t >= 0.2  # strands: each frame's second solve
        return dataclasses.replace(result, solved=False, status="forced fallback") if late else result

    monkeypatch.setattr(TopologyController, "solve", every_second_fails_late)
    scenario = load_scenario("strands", {"duration": 0.4, "success": {"no_fallback_after": 0.1}})
    metrics = run_scenario(scenario, tmp_path / "s", recording=False, progress=False,
                           log=lambda *a, **k: None).metrics
    assert metrics["qp"]["fallback"] == 0 and metrics["qp"]["later_iterations"]["fallback"] > 0
    judged = metrics["criteria"]["no_fallback_after"]
    assert judged["passed"] is False and judged["value"] == pytest.approx(metrics["duration_s"] - 0.02)


@pytest.mark.parametrize("stem", ["hält-ü", "拥抱"])
def test_a_non_ascii_file_name_names_its_run_and_sweep_readably(stem, tmp_path, monkeypatch):
    """A scenario file named in letters outside ASCII gave `runs/scenario-<timestamp>`
    (拥抱) or `runs/h_lt-_-<timestamp>` (hält-ü), and a sweep's folder `sw__`: its letters
    are kept now, the name naming the folder, metrics.json's `scenario`, and a name its
    scenario.yaml validates with again."""
    from topo_nao.app.outputs import timestamped_dir
    from topo_nao.scenario import load_scenario, load_yaml
    from topo_nao.sweep import load_sweep

    data = load_yaml(builtin_scenarios()["holding"])
    del data["name"]
    (tmp_path / f"{stem}.yaml").write_text(yaml.safe_dump(data, allow_unicode=True), encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    code, out, err = call("run", f"{stem}.yaml", "--duration", "0.1", "--no-recording", "--quiet")
    run_dir = Path(out.strip())
    assert code in (0, 1) and run_dir.parent == Path("runs") and run_dir.name.startswith(f"{stem}-2"), (out, err)
    assert json.loads((run_dir / "metrics.json").read_text())["scenario"] == stem
    assert load_scenario(run_dir / "scenario.yaml").name == stem
    sweep = tmp_path / f"sw{stem}.yaml"
    sweep.write_text(f"base: {stem}.yaml\noverrides: {{duration: 0.1}}\n", encoding="utf-8")
    assert load_sweep(sweep).name == f"sw{stem}"
    assert timestamped_dir(load_sweep(sweep).name, tmp_path / "sweeps").name.startswith(f"sw{stem}-2")


def test_a_kinematic_run_says_why_its_contact_is_not_judged(tmp_path):
    """``run holding --mode kinematic`` takes the file's contact criteria out; the summary
    said 'not judged: contact (no criterion sets them)' although the file set five: it says
    the mode has nothing to judge the contact by (the aspects left unset as before)."""
    code, out, err = call("run", "holding", "--mode", "kinematic", "--duration", "0.2", "--no-recording",
                          "--out", str(tmp_path / "kin"))
    assert "leaves out success.contact_fraction_min" in err
    assert "  pair hold: not judged: contact (a kinematic run has no contact forces to judge it by)" in \
        out.splitlines(), out
    assert "no criterion sets them" not in out
