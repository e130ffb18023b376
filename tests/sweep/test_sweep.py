"""Headless sweeps (topo_nao/sweep/): sweep files, expansion, the local backend with a crash
and a hang, --resume, summaries and CLI exit codes. Stops (kills, Ctrl-C, SIGTERM/SIGHUP):
test_sweep_stops.py; Ray and reused workers: test_sweep_workers.py (files of their own, so
that the suite's two workers share the sweeps' minutes).

Runs are the holding scenario cut to 0.6 s with recording off (quick_sweeps.py); faults are
injected with the TOPO_NAO_BATCH_FAULT test hook, so no simulator code is touched.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import socket
import sys

import pytest
import yaml

from topo_nao.sweep import (
    FAULT_ENV,
    BatchError,
    classify,
    expand_sweep,
    format_field_path,
    is_done,
    load_sweep,
    parse_faults,
    parse_field_path,
    plot_success,
    read_metrics,
    run_sweep,
)
from topo_nao.app.cli import main
from topo_nao.errors import ScenarioError
from topo_nao.scenario import builtin_scenarios, load_scenario

from quick_sweeps import BASE, CLI, QUICK, batch_here, rows_of, worker_pids, write  # noqa: E402


# ----------------------------------------------------------------------------- sweep files


def test_field_paths_parse_and_format():
    assert parse_field_path("robots.b.x") == ("robots", "b", "x")
    assert parse_field_path("pairs[0].schedule[1].center[0]") == ("pairs", 0, "schedule", 1, "center", 0)
    for bad in ("", "robots..x", "pairs[a]", "pairs.5.name", "5[0]", "robots.b x", None, 3):
        assert parse_field_path(bad) is None
    # names as the files write them: a variant b-small, long-arms, 2x (was "not a field path")
    assert parse_field_path("variants.b-small.robots.b.scale") == ("variants", "b-small", "robots", "b", "scale")
    assert parse_field_path("variants.2x") == ("variants", "2x")
    for text in ("robots.b.x", "pairs[0].weight", "pairs[0].schedule[1].writhe"):
        assert format_field_path(parse_field_path(text)) == text


def test_null_in_overrides_removes_a_named_entry_as_it_removes_a_field():
    """variants.b-small: null in overrides was the variant with every default ('robots:
    missing (required)'), and the name was no field path at all."""
    names = [v.name for v in load_scenario("morphology").variants]
    assert "b-small" in names
    assert [v.name for v in load_scenario("morphology", {"variants.b-small": None}).variants] == \
        [n for n in names if n != "b-small"]
    assert load_scenario("morphology", {"variants.long-arms.robots.a.proportions.arms": 1.3}).variants
    peers = [p.name for p in load_scenario("interpolation", {"comparison.peers.topology_paper": None}).peers]
    assert peers == ["joint_space", "joint_space_constrained"]
    assert load_scenario("holding", {"robots.b.x": None}).robot("b").x == 0.0  # a field: not given


def test_sweep_file_problems_one_line_each(tmp_path):
    write(tmp_path / "base.yaml", BASE)
    sweep = write(tmp_path / "bad.yaml", """\
base: base.yaml
seed: -1
timeot: 5
overrides: {duration: 0.3, recording: {enable: false}}
grid:
  robots.b.z: [0.1]
  robots.c.x: [0.1]
  robots.b.x: 0.2
  pairs[3].weight: [1.0]
  "robots..x": [1]
  robots.b.yaw: [0.1, 0.1]
  controller.damping: [1.0]
random:
  samples: 0
  ranges: {robots.b.y: [0.02, -0.02], controller.damping: [1, 2], robots.a.x: [0, a]}
""")
    with pytest.raises(ScenarioError) as err:
        load_sweep(sweep)
    assert err.value.problems == [f"{sweep}: {line}" for line in (
        "timeot: unknown key; allowed: name, description, base, seed, timeout, retries, overrides, grid, random; "
        "did you mean timeout?",
        "seed: -1 is out of range; allowed: >= 0 and <= 4294967295",
        "overrides.recording.enable: unknown field 'enable' of recording; fields: enabled, every, tree_tangles; "
        "did you mean enabled?",
        "grid.robots.b.x: expected a non-empty list of values, got float 0.2",
        "grid.robots.b.z: unknown field 'z' of robots.b; fields: model, x, y, yaw, scale, keyframe, "
        "joints, controlled, motion_cost, proportions, skeleton_subdivide, steps, approach, place",
        "grid.robots.c.x: unknown robot 'c' in base.yaml; robots: a, b",
        "grid.pairs[3].weight: index 3 is out of range; pairs has 1 entry in base.yaml",
        "grid.robots..x: not a field path; write names with optional [index], e.g. robots.b.x or pairs[0].weight",
        "grid.robots.b.yaw: value 0.1 is listed twice",
        "random.samples: 0 is out of range; allowed: >= 1 and <= 100000",
        "random.ranges.robots.b.y: low 0.02 is above high -0.02",
        "random.ranges.robots.a.x[1]: expected a number, got 'a'",
        "random.ranges.controller.damping: controller.damping is also set by grid.controller.damping",
    )]


def test_a_base_is_found_next_to_the_sweep_file_never_in_the_current_directory(tmp_path, monkeypatch):
    """base: base1.yaml in the current directory but not beside sub/q.yaml was taken from
    there (the same sweep file then meant another base from each directory; a holding.yaml
    in the current directory shadowed the built-in): refused, and a built-in name is the
    built-in wherever the sweep runs."""
    monkeypatch.chdir(tmp_path)
    write(tmp_path / "base1.yaml", builtin_scenarios()["holding"].read_text())
    write(tmp_path / "holding.yaml", "duration: 1\nrobots: {a: {x: q}}\n")  # would be invalid
    (tmp_path / "sub").mkdir()
    with pytest.raises(ScenarioError) as err:
        load_sweep(write(tmp_path / "sub" / "q.yaml", "base: base1.yaml\ngrid: {robots.b.x: [0.17]}\n"))
    assert "base: 'base1.yaml' is neither a file next to the sweep file nor a built-in scenario" in err.value.problems[0]
    sweep = load_sweep(write(tmp_path / "sub" / "q.yaml", "base: holding.yaml\ngrid: {robots.b.x: [0.17]}\n"))
    assert sweep.base == builtin_scenarios()["holding"]


def test_missing_base_and_invalid_base(tmp_path):
    with pytest.raises(ScenarioError) as err:
        load_sweep(write(tmp_path / "s.yaml", "base: nothere\n"))
    assert err.value.problems == [f"{tmp_path / 's.yaml'}: base: 'nothere' is neither a file next to the sweep file "
                                  f"nor a built-in scenario; built-ins: {', '.join(builtin_scenarios())}"]
    write(tmp_path / "broken.yaml", "duration: 1\nrobots: {a: {x: q}}\n")
    with pytest.raises(ScenarioError) as err:
        load_sweep(write(tmp_path / "s.yaml", "base: broken.yaml\n"))
    assert err.value.problems == [f"{tmp_path / 'broken.yaml'} (base of {tmp_path / 's.yaml'}): robots.a.x: expected a number, "
                                  "got 'q'"]
    with pytest.raises(ScenarioError) as err:
        load_sweep(tmp_path / "missing.yaml")
    assert err.value.problems == [f"{tmp_path / 'missing.yaml'}: no such file, and not a built-in sweep; built-ins: sweep-holding, "
                                  "sweep-placement-b-holds-a, sweep-placement-face-hold, sweep-placement-one-arm-hold, "
                                  "sweep-push, sweep-robust-holding, sweep-robust-mutual-hold, sweep-robust-neck-hold, sweep-robust-neck-reach, "
                                  "sweep-robust-partner-alone, sweep-robust-partner-approach, sweep-robust-partner-steps-control, "
                                  "sweep-robust-partner-steps, sweep-robust-partner"]


def test_built_scenarios_are_validated_before_running(tmp_path):
    write(tmp_path / "base.yaml", BASE)
    sweep = load_sweep(write(tmp_path / "s.yaml", """\
base: base.yaml
overrides: {duration: 0.5}
grid:
  robots.b.yaw: [0.0, 7.0]
  robots.b.scale: [1.0, 3.0]
"""))
    with pytest.raises(ScenarioError) as err:
        expand_sweep(sweep)
    s = tmp_path / "s.yaml"
    assert err.value.problems == [
        f"{s}: grid.robots.b.scale: 3.0 is out of range; allowed: >= 0.5 and <= 2.0 (runs 1, 3)",
        f"{s}: grid.robots.b.yaw: 7.0 is out of range; allowed: >= -6.283185307179586 and <= 6.283185307179586 (runs 2, 3)",
    ]
    sweep = load_sweep(write(tmp_path / "s.yaml", "base: base.yaml\noverrides: {duration: -1}\n"))
    with pytest.raises(ScenarioError) as err:
        expand_sweep(sweep)
    assert err.value.problems == [f"{s}: overrides.duration: -1 is out of range; allowed: > 0.0 and <= 3600.0"]
    sweep = load_sweep(write(tmp_path / "s.yaml", """\
base: base.yaml
random: {samples: 3, ranges: {robots.b.scale: [1.9, 2.2]}}
"""))
    with pytest.raises(ScenarioError) as err:
        expand_sweep(sweep)
    assert len(err.value.problems) == 1
    assert err.value.problems[0].startswith(f"{s}: random.ranges.robots.b.scale: 2.09")
    assert err.value.problems[0].endswith("is out of range; allowed: >= 0.5 and <= 2.0 (run 0)")


def test_expansion_is_deterministic_grid_major(tmp_path):
    write(tmp_path / "base.yaml", BASE)
    text = """\
base: base.yaml
seed: {seed}
overrides:
  recording: {{enabled: false}}
  robots: {{b: {{keyframe: stand}}}}
  pairs[0].weight: 2.0
grid:
  robots.b.x: [0.16, 0.18]
  robots.b.yaw: [-0.1, 0.1]
random:
  samples: 3
  ranges: {{robots.b.y: [-0.02, 0.02], robots.a.joints.HeadYaw: [-0.1, 0.1]}}
"""
    sweep = load_sweep(write(tmp_path / "s.yaml", text.format(seed=7)))
    runs = expand_sweep(sweep)
    again = expand_sweep(load_sweep(tmp_path / "s.yaml"))
    assert len(runs) == 2 * 2 * 3
    assert [(r.index, r.name, r.params) for r in runs] == [(r.index, r.name, r.params) for r in again]
    assert [r.index for r in runs] == list(range(12))
    assert [(r.params["robots.b.x"], r.params["robots.b.yaw"]) for r in runs[::3]] == [
        (0.16, -0.1), (0.16, 0.1), (0.18, -0.1), (0.18, 0.1)]
    # the same three draws are combined with every grid point
    draws = [(r.params["robots.b.y"], r.params["robots.a.joints.HeadYaw"]) for r in runs]
    assert draws[:3] == draws[3:6] == draws[9:12] and len(set(draws[:3])) == 3
    assert all(-0.02 <= y <= 0.02 and -0.1 <= h <= 0.1 for y, h in draws)
    assert list(runs[0].params) == ["robots.b.x", "robots.b.yaw", "robots.b.y", "robots.a.joints.HeadYaw"]
    assert runs[4].name.startswith("004-b.x=0.16_b.yaw=0.1_b.y=") and "HeadYaw=" in runs[4].name
    data = runs[4].data
    assert data["robots"]["b"] == {"x": 0.16, "controlled": False, "keyframe": "stand", "yaw": 0.1,
                                   "y": runs[4].params["robots.b.y"]}
    assert data["robots"]["a"]["joints"] == {"HeadYaw": runs[4].params["robots.a.joints.HeadYaw"]}
    assert data["recording"] == {"enabled": False} and data["pairs"][0]["weight"] == 2.0
    other = expand_sweep(load_sweep(write(tmp_path / "s.yaml", text.format(seed=8))))
    assert [r.params for r in other] != [r.params for r in runs]


def test_builtin_sweep_holding():
    assert "sweep-holding" not in builtin_scenarios()  # `topo-nao list` shows sweeps apart
    sweep = load_sweep("sweep-holding")
    runs = expand_sweep(sweep)
    assert len(runs) >= 8
    assert {"robots.b.x", "robots.b.yaw"} <= set(sweep.varied)
    for run in runs:
        assert run.data["duration"] <= 5.0 and run.data["recording"]["enabled"] is False


def test_fault_hook_parsing():
    assert parse_faults("2:crash, 3:hang") == {2: "crash", 3: "hang"}
    assert parse_faults("") == {} and parse_faults(None) == {}
    with pytest.raises(BatchError, match="TOPO_NAO_BATCH_FAULT: 'x:crash'"):
        parse_faults("x:crash")


def test_only_complete_metrics_count_as_done(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    assert not is_done(run)
    (run / "metrics.json").write_text('{"status": "completed", "succ')  # half-written
    assert read_metrics(run) is None and not is_done(run)
    (run / "metrics.json").write_text('{"status": "aborted", "success": false}')
    assert not is_done(run)  # an interrupted run is run again
    (run / "metrics.json").write_text('{"status": "diverged", "success": false}')
    assert is_done(run) and classify(0, run, 3).failure == "diverged"


# ----------------------------------------------------------------------------- local backend


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """The quick sweep with run 1 crashing (SIGSEGV) and run 2 hanging past a 20 s timeout
    (the suite waits it out: a real 0.6 s run, its worker's start included, takes 2-3 s here,
    6-8 s at load 5, and took 10+ s at load 17)."""
    root = tmp_path_factory.mktemp("local")
    sweep = write(root / "quick.yaml", QUICK.format(timeout=20))
    out = root / "out"
    env = {**os.environ, FAULT_ENV: "1:crash,2:hang"}
    # a process of its own: the progress lines it checks are written to the process's stderr
    proc = subprocess.run([*CLI, "batch", str(sweep), "--workers", "2", "--out", str(out)],
                          capture_output=True, text=True, timeout=120, env=env)
    return sweep, out, proc


@pytest.mark.slow
def test_local_sweep_records_crash_and_timeout(local_sweep):
    sweep, out, proc = local_sweep
    assert proc.returncode == 1, proc.stderr
    rows = rows_of(out)
    assert [(r["index"], r["robots.b.x"], r["success.max_foot_slip_m"], r["status"], r["reason"], r["detail"])
            for r in rows] == [
        ("0", "0.16", "1.0", "ok", "", ""),
        ("1", "0.16", "0.0", "failed", "crashed", "SIGSEGV"),
        ("2", "0.18", "1.0", "failed", "timeout", "after 20 s"),
        ("3", "0.18", "0.0", "failed", "criteria missed", "max_foot_slip_m"),
    ]
    assert rows[1]["exit_code"] == str(-signal.SIGSEGV)
    assert rows[0]["sim_status"] == "completed" and float(rows[0]["hold.writhe_error"]) >= 0
    assert rows[2]["sim_status"] == "" and rows[2]["writhe_error_max"] == ""
    assert 20.0 <= float(rows[2]["wall_s"]) < 30.0
    assert not worker_pids(str(out))  # the hanging worker was killed

    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 4 and summary["ok"] == 1 and summary["failed"] == 3
    assert summary["success_rate"] == 0.25 and summary["complete"] is True
    assert summary["failures"] == {"crashed": 1, "timeout": 1, "criteria missed": 1}
    assert summary["medians"]["max_foot_slip_m"] is not None and summary["wall_s"] > 20.0
    # 4 finished runs (failed ones included) per minute of wall time per worker
    assert summary["workers"] == 2 and summary["runs_per_core_minute"] == 4 / (summary["wall_s"] / 60) / 2
    assert f"{summary['runs_per_core_minute']:.1f} runs per core-minute" in proc.stdout
    assert summary["by_parameter"]["robots.b.x"] == [
        {"value": 0.16, "runs": 2, "ok": 1, "success_rate": 0.5},
        {"value": 0.18, "runs": 2, "ok": 0, "success_rate": 0.0}]
    assert (out / "success.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    plan = json.loads((out / "sweep.json").read_text())
    names = [r["name"] for r in plan["runs"]]
    assert names == ["000-b.x=0.16_max_foot_slip_m=1", "001-b.x=0.16_max_foot_slip_m=0",
                     "002-b.x=0.18_max_foot_slip_m=1", "003-b.x=0.18_max_foot_slip_m=0"]
    first = out / "runs" / names[0]
    assert {p.name for p in first.iterdir()} == {"params.json", "scenario.yaml", "timeseries.csv", "joints.csv",
                                                 "metrics.json", "run.log", "result.json"}
    params = json.loads((first / "params.json").read_text())
    assert params["params"] == {"robots.b.x": 0.16, "success.max_foot_slip_m": 1.0}
    assert yaml.safe_load((first / "scenario.yaml").read_text())["robots"]["b"]["x"] == 0.16
    assert json.loads((out / "runs" / names[1] / "result.json").read_text())["reason"] == "crashed"
    assert "[4/4]" in proc.stderr and "3 failed" in proc.stderr  # progress lines (not a terminal)
    assert "1/4 runs succeeded (success rate 25%)" in proc.stdout


@pytest.mark.slow
def test_resume_reruns_only_missing(local_sweep):
    sweep, out, _ = local_sweep
    names = [r["name"] for r in json.loads((out / "sweep.json").read_text())["runs"]]
    (out / "runs" / names[0] / "metrics.json").unlink()
    kept = out / "runs" / names[3]
    stamps = {p.name: p.stat().st_mtime_ns for p in kept.iterdir()}
    # without --resume the directory is refused
    proc = batch_here(str(sweep), "--out", str(out))
    assert proc.returncode == 2 and "already holds a sweep; pass --resume" in proc.stderr
    proc = batch_here(str(sweep), "--workers", "2", "--out", str(out), "--resume")
    assert proc.returncode == 1, proc.stderr
    assert {p.name: p.stat().st_mtime_ns for p in kept.iterdir()} == stamps  # not re-run
    rows = rows_of(out)
    assert [(r["status"], r["reason"]) for r in rows] == [
        ("ok", ""), ("failed", "criteria missed"), ("ok", ""), ("failed", "criteria missed")]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resumed"] == 1 and summary["success_rate"] == 0.5
    assert summary["runs_per_core_minute"] == 3 / (summary["wall_s"] / 60) / 2  # the resumed run left out
    assert all(is_done(out / "runs" / n) for n in names)
    assert "resuming; 1 of 4 runs already done" in proc.stderr
    # a changed sweep is not resumed into this directory
    changed = write(sweep.with_name("changed.yaml"), QUICK.format(timeout=20).replace("0.18]", "0.19]"))
    with pytest.raises(BatchError, match="holds a different sweep"):
        run_sweep(load_sweep(changed), out, resume=True, progress=False)


# ----------------------------------------------------------------------------- CLI


@pytest.mark.slow
def test_cli_exit_codes(tmp_path, capsys, monkeypatch):
    bad = write(tmp_path / "bad.yaml", "base: holding\ngrid: {robots.b.q: [1]}\n")
    assert main(["batch", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{bad}: grid.robots.b.q: unknown field 'q' of robots.b; fields: model,")
    assert not (tmp_path / "o").exists()
    assert main(["batch", str(tmp_path / "none.yaml")]) == 2
    assert "none.yaml: no such file, and not a built-in sweep" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["batch", str(bad), "--workers", "0"])
    assert exit_.value.code == 2
    monkeypatch.setenv(FAULT_ENV, "9:explode")
    good = write(tmp_path / "one.yaml", QUICK.format(timeout=60).split("grid:")[0])
    assert main(["batch", str(good), "--out", str(tmp_path / "f")]) == 2
    assert "TOPO_NAO_BATCH_FAULT: '9:explode'" in capsys.readouterr().err
    monkeypatch.delenv(FAULT_ENV)
    monkeypatch.setitem(sys.modules, "ray", None)  # as if the extra were not installed
    assert main(["batch", str(good), "--backend", "ray", "--out", str(tmp_path / "r")]) == 2
    assert "install topo-nao[ray]" in capsys.readouterr().err and not (tmp_path / "r").exists()
    monkeypatch.delitem(sys.modules, "ray")
    # one run that meets its criteria: exit 0
    proc = batch_here(str(good), "--out", str(tmp_path / "ok"))
    assert proc.returncode == 0, proc.stderr
    assert "1/1 runs succeeded (success rate 100%)" in proc.stdout
    assert [r["name"] for r in rows_of(tmp_path / "ok")] == ["000-base"]


def test_a_ray_address_where_nothing_listens_is_one_line_at_once(tmp_path, capsys):
    """Ray's own connect retries for minutes, printing its logs; topo-nao tries the port first."""
    pytest.importorskip("ray")
    good = write(tmp_path / "one.yaml", QUICK.format(timeout=60).split("grid:")[0])
    with socket.socket() as closed:  # a port just freed: nothing listens there
        closed.bind(("127.0.0.1", 0))
        port = closed.getsockname()[1]
    assert main(["batch", str(good), "--backend", "ray", "--ray-address", f"127.0.0.1:{port}",
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert f"cannot connect to Ray at 127.0.0.1:{port}: nothing answers there" in err and len(err.splitlines()) == 1
    assert main(["batch", str(good), "--backend", "ray", "--ray-address", "headnode", "--out", str(tmp_path / "r")]) == 2
    assert "expected host:port, ray://host:port, auto or local" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
    assert main(["batch", str(good), "--ray-address", "127.0.0.1:6379", "--out", str(tmp_path / "r")]) == 2
    assert "--ray-address: 127.0.0.1:6379: needs --backend ray" in capsys.readouterr().err  # not ignored
    assert not (tmp_path / "r").exists()


def test_a_ray_address_where_something_else_listens_is_one_line_at_once(tmp_path, capsys, monkeypatch):
    """A web server, or a port that never answers: no gRPC server there (Ray's GCS is one),
    one line within the probe's wait instead of Ray's connect retrying for minutes."""
    pytest.importorskip("ray")
    import threading
    import time

    from topo_nao.sweep import ray_backend

    monkeypatch.setattr(ray_backend, "CONNECT_TIMEOUT_S", 0.5)
    monkeypatch.delenv("RAY_USE_TLS", raising=False)
    good = write(tmp_path / "one.yaml", QUICK.format(timeout=60).split("grid:")[0])
    web, silent = socket.socket(), socket.socket()
    for server in (web, silent):
        server.bind(("127.0.0.1", 0))
        server.listen()

    def answer_as_a_web_server():
        connection, _ = web.accept()
        with connection:
            connection.recv(1024)
            connection.sendall(b"HTTP/1.0 400 Bad request\r\n\r\n")

    threading.Thread(target=answer_as_a_web_server, daemon=True).start()
    with web, silent:
        for server in (web, silent):
            port = server.getsockname()[1]
            start = time.monotonic()
            assert main(["batch", str(good), "--backend", "ray", "--ray-address", f"127.0.0.1:{port}",
                         "--out", str(tmp_path / "r")]) == 2
            err = capsys.readouterr().err
            assert time.monotonic() - start < 10
            assert f"cannot connect to Ray at 127.0.0.1:{port}: something answers there, but not as Ray does" in err
            assert len(err.splitlines()) == 1
    assert not (tmp_path / "r").exists()


class _FakeRay:
    """What RayBackend asks of ray: init (recorded, or raising ``fail``) and the cluster's CPUs."""

    def __init__(self, fail: Exception | None = None):
        self.fail, self.inits = fail, []

    def init(self, **kwargs):
        self.inits.append(kwargs)
        if self.fail is not None:
            raise self.fail

    def cluster_resources(self):
        return {"CPU": 2.0}

    def remote(self, **options):
        return lambda f: f


def test_ray_without_an_address_starts_its_own_local_instance(monkeypatch):
    """ray.init(address=None) would join a Ray already running on this machine (and refuse
    num_cpus there); without --ray-address and RAY_ADDRESS the backend asks for a new one."""
    from topo_nao.sweep.ray_backend import RayBackend

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    fake = _FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    lines = []
    assert RayBackend(1, 60.0, 0, None, lines.append).workers == 1
    assert fake.inits[0]["address"] == "local" and fake.inits[0]["num_cpus"] == 1
    assert lines == ["ray: local instance, 2 CPUs, 1 runs in flight"]
    monkeypatch.setitem(sys.modules, "ray", _FakeRay(RuntimeError("no raylet\n(its logs)")))
    with pytest.raises(BatchError) as failed:
        RayBackend(1, 60.0, 0, None)
    assert str(failed.value) == "--backend ray: cannot start a local Ray instance: RuntimeError: no raylet"


def test_plot_handles_random_categorical_and_no_parameters():
    import random

    rng = random.Random(0)
    rows = [{"robots.b.y": rng.uniform(-0.02, 0.02), "mode": rng.choice(["dynamic", "kinematic"]),
             "status": rng.choice(["ok", "failed", "not run"]), "reason": "timeout"} for _ in range(30)]
    for plan in ({"name": "r", "varied": ["robots.b.y", "mode"]}, {"name": "r", "varied": ["robots.b.y"]},
                 {"name": "none", "varied": []}):
        assert plot_success(plan, rows)[:4] == b"\x89PNG"


def test_worker_refuses_bad_arguments_with_exit_2(tmp_path, capsys):
    from topo_nao.sweep.worker import main as worker_main

    assert worker_main([]) == 2
    assert worker_main([str(tmp_path), "--fault", "explode"]) == 2
    assert "invalid choice: 'explode'" in capsys.readouterr().err
    assert worker_main([str(tmp_path), str(tmp_path)]) == 2
    assert "unrecognized arguments" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # nothing ran, nothing written


@pytest.mark.slow
def test_a_run_too_short_for_its_hold_window_is_not_judged_and_the_sweep_exits_1(tmp_path):
    """Two short runs on one worker, their hold window from 1 s to the end: one of 1.6 s
    (31 frames: judged, ok), one of 1.3 s (16 frames, fewer than 25: not judged): batch reports the second 'not judged' (hold
    window too short), not 'criteria missed'; the success rate is over the judged run alone,
    the run's warning is printed once, and the sweep exits 1 (not every run met its criteria)."""
    text = QUICK.format(timeout=120).split("grid:")[0].replace("hold_window: [0.0, null], ", "max_foot_slip_m: 1.0, ")
    # the default window: from 1 s after the last keyframe (at 0 s here) to the end
    text = text.replace("  duration: 0.6\n", "  pairs[0].schedule: [{time: 0.0, from_current: true}]\n")
    text += "grid:\n  duration: [1.6, 1.3]\n"
    proc = batch_here(write(tmp_path / "short.yaml", text).as_posix(), "--workers", "1", "--out",
                      str(tmp_path / "out"), "--quiet")
    assert proc.returncode == 1, proc.stderr
    rows = rows_of(tmp_path / "out")
    assert [(r["status"], r["success"], r["reason"]) for r in rows] == [
        ("ok", "true", ""), ("not judged", "", "hold window too short")]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["success_rate"] == 1.0 and summary["not_judged"] == 1
    assert proc.stdout.count("fewer than 25") == 1, proc.stdout
    assert "1/1 runs succeeded (success rate 100%), 0 failed, 1 not judged (not counted)" in proc.stdout


def test_a_stop_while_the_summary_is_written_keeps_and_prints_it(tmp_path, capsys, monkeypatch):
    """A stop signal that waited for the summary's write was raised after it: the terminal
    showed no summary and the sweep ended 'interrupted' (exit 3) though every run was done;
    the summary is kept and printed, the sweep's own exit code, a line says the stop came late."""
    import contextlib

    import topo_nao.sweep.runner
    from topo_nao.sim.stop_signals import Stopped

    @contextlib.contextmanager
    def stopped_at_the_end():
        yield
        raise Stopped(signal.SIGTERM)

    monkeypatch.setattr(topo_nao.sweep.runner, "stop_deferred", stopped_at_the_end)
    good = write(tmp_path / "one.yaml", QUICK.format(timeout=120).split("grid:")[0])
    assert main(["batch", str(good), "--out", str(tmp_path / "late"), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert "1/1 runs succeeded (success rate 100%)" in out
    assert "topo-nao: stopped by SIGTERM after the sweep's summary was written (it is complete)" in err
    assert json.loads((tmp_path / "late" / "summary.json").read_text())["ok"] == 1


def test_a_stop_as_the_last_run_ends_is_not_an_interrupted_sweep(tmp_path, capsys, monkeypatch):
    """A SIGTERM while the workers were released after the last run: the summary said
    '0 interrupted, 0 not run' yet 'complete: false' and exit 3; every run is done, so the
    sweep is complete, its own exit code, and a line says the stop came late."""
    from topo_nao.sim.stop_signals import Stopped
    from topo_nao.sweep.local_backend import LocalBackend

    real = LocalBackend.run

    def run_then_stop(self, *args, **kwargs):
        real(self, *args, **kwargs)
        raise Stopped(signal.SIGTERM)

    monkeypatch.setattr(LocalBackend, "run", run_then_stop)
    good = write(tmp_path / "one.yaml", QUICK.format(timeout=120).split("grid:")[0])
    assert main(["batch", str(good), "--out", str(tmp_path / "late"), "--quiet"]) == 0
    out, err = capsys.readouterr()
    summary = json.loads((tmp_path / "late" / "summary.json").read_text())
    assert summary["complete"] is True and summary["interrupted"] == 0 and summary["ok"] == 1
    assert "topo-nao: stopped by SIGTERM after the sweep's last run had ended (every run is done)" in err
